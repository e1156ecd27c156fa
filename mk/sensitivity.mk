# Sensitivity study (issue 13): which modelling choices that the paper leaves open move the
# length and radius exponents. Hopf sweeps (seconds per point) under each choice, two
# time-domain spot checks, then the section of results/REPRODUCTION.md. Cubes land in
# results/sensitivity/<name>.nc (runs stored beside them, so a rerun resumes).
SENS_HOPF := ramp-length ramp-radius ramp05-bending arclength-length arclength-radius helixangle-radius \
	eps-length eps-radius ds-length ds-radius
SENS_TD := td-tiltangle-length td-ramp8-length td-ramp05-length td-helixangle-radius
.PHONY: sensitivity sensitivity-hopf sensitivity-time-domain

## make sensitivity: the whole study (18 min measured on 2 cores, shared with another
##   computation; 5 min of it the 4 time-domain sweeps), then REPRODUCTION.md.
sensitivity: sensitivity-hopf sensitivity-time-domain
	$(VENV)/bin/whirl reproduction-report

sensitivity-hopf: $(STAMP) | clean-tree
	@for s in $(SENS_HOPF); do \
	  $(WHIRL) sweep sweeps/sensitivity/$$s.toml --results results/sensitivity --no-figure $(SWEEP_OPTS) || exit 1; done

sensitivity-time-domain: $(STAMP) | clean-tree
	@for s in $(SENS_TD); do \
	  $(WHIRL) sweep sweeps/sensitivity/$$s.toml --results results/sensitivity --no-figure $(SWEEP_OPTS) || exit 1; done
