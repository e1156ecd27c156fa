# Hopf curves (issue 29): omega_HB continued in a second parameter over the Fig. 3/4 ranges
# and beyond (sweeps/curve-<study>.toml, mode = "continuation"): results/curve-<study>.nc, a
# state diagram each (results/curve-<study>.png), and the state diagrams in
# results/figures/state-*.{png,pdf}. Points are stored under results/curve-<study>/curve/ as
# they are computed, so an interrupted target resumes where it stopped.
#   make maps                      # every curve, then the figures
#   make map-bending               # one study (bending twist viscosity length radius-a radius-length)
#   make map-bending WORKERS=2     # LocalCluster with 2 workers
MAP_STUDIES := bending twist viscosity length radius-a radius-length

.PHONY: maps map-figures $(addprefix map-,$(MAP_STUDIES))

$(addprefix map-,$(MAP_STUDIES)): map-%: $(STAMP) | clean-tree
	$(WHIRL) map sweeps/curve-$*.toml $(SWEEP_OPTS)

## make map-figures: the state diagrams (Figs. 3 and 4 in (p, omega)) from the curve cubes.
map-figures: $(STAMP) | clean-tree
	$(PY) -c "from pipeline.studies.maps import write_all; [print(p) for p in write_all()]"

## make maps: every Hopf curve and the state diagrams.
maps: $(addprefix map-,$(MAP_STUDIES))
	$(MAKE) map-figures

# CF curves (issue 29 item 2): the cyclic fold of the overwhirling branch continued in a
# second parameter from results/diagram-whirling.nc's fold (pipeline/studies/cf_curve.py),
# both segments as Dask tasks, each point stored under results/cf-<study>/ (a rerun resumes):
#   make cf-curves                 # bending (moduli.a), twist (moduli.a3), length (rod.filament_length),
#                                  # r0 for Fig. 4: radius-a-0.005 (also Fig. 4b's 4.5 um), radius-a-0.01,
#                                  # radius-length-5.5, radius-length-6.5 (each carries the diagram's
#                                  # fold to its scene first: results/cf-<study>/base.nc)
#   make cf-curve-bending          # one
#   make cf-checks                 # ramp-down runs at CF(p) +- 1 % at a = 0.0035 and 0.015
#                                  # (at 0.0035 also about CF with 2 x steps: its tol is 1.4 %)
CF_STUDIES := bending twist length radius-a-0.005 radius-a-0.01 radius-length-5.5 radius-length-6.5

.PHONY: cf-curves cf-checks cf-pair-recheck $(addprefix cf-curve-,$(CF_STUDIES))

$(addprefix cf-curve-,$(CF_STUDIES)): cf-curve-%: $(STAMP) | clean-tree
	$(WHIRL) cf-curve $* $(SWEEP_OPTS)

## make cf-curves: every CF curve, then the state diagrams and REPRODUCTION.md.
cf-curves: $(addprefix cf-curve-,$(CF_STUDIES))
	$(MAKE) map-figures
	$(WHIRL) reproduction-report

## make cf-pair-recheck: the fold pairs recomputed with the fixed Floquet step at the stored
## fold orbits of the segment ends (results/cf-<study>/*.nc, left by make cf-curves and not
## committed; results/cf-pair-recheck.json, about 10 min on 2 cores).
cf-pair-recheck: $(STAMP) | clean-tree
	$(VENV)/bin/python -m pipeline.reports.cf_pair_recheck

## make cf-checks: the time-domain check of two CF points (about 10 min on 2 cores).
cf-checks: $(STAMP) | clean-tree
	$(WHIRL) cf-check bending --at 0.0035 $(SWEEP_OPTS)
	$(WHIRL) cf-check bending --at 0.0035 --cf 601.6989 $(SWEEP_OPTS)
	$(WHIRL) cf-check bending --at 0.015 $(SWEEP_OPTS)
