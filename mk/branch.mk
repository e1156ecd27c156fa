# The bifurcation diagram of periodic orbits (issues 12, 28): shooting in the motor's frame,
# pseudo-arclength continuation, Floquet stability, the fold CF; the cubes and the computed
# Fig. 5. A rerun resumes from the stored orbits (each is written at once).
BRANCH := $(VENV)/bin/whirl branch
DIAGRAM := sweeps/diagrams/whirling.toml

.PHONY: branch branch-coarse branch-validate diagram diagram-check

## make diagram: Fig. 5 complete (sweeps/diagrams/whirling.toml): the overwhirling run, then
##   the HB branch and the overwhirling branch (down through CF, up past HB) as Dask tasks
##   -> results/diagram-whirling.nc (+ results/branch-whirling*.nc, one per segment) and
##   results/figures/fig5-branch.{png,pdf}; then REPRODUCTION.md.
diagram: $(STAMP) | clean-tree
	$(VENV)/bin/whirl diagram $(DIAGRAM) --figure results/figures/fig5-branch
	$(VENV)/bin/whirl reproduction-report

## make diagram-check: ramp-down runs at CF x 1.01 (must stay overwhirled 0.4 s) and
##   CF x 0.99 (must return to twirling), and settled amplitudes between CF and HB
##   -> results/diagram-whirling-rampdown.nc; then the figure and REPRODUCTION.md.
diagram-check: $(STAMP) | clean-tree
	$(VENV)/bin/whirl diagram-check $(DIAGRAM)
	$(VENV)/bin/whirl diagram $(DIAGRAM) --combine-only --figure results/figures/fig5-branch
	$(VENV)/bin/whirl reproduction-report

## make branch: the HB segment of the diagram alone -> results/branch-whirling.nc.
branch: $(STAMP) | clean-tree
	$(VENV)/bin/whirl diagram $(DIAGRAM) --only hopf

## make branch-coarse: the branch of the 49-point scene sweeps/scenes/branch_coarse.toml from
##   HB through its fold (CF) to 6 orbits past it (~5 min).
branch-coarse: $(STAMP) | clean-tree
	$(BRANCH) sweeps/scenes/branch_coarse.toml --range 900 1100 --steps 256 --max-orbits 60 \
		--past-fold 6 --floquet-every 2 --fresh \
		--out results/branch-coarse.nc --figure results/figures/branch-coarse

## make branch-validate: +-1 % of an unstable orbit run in the lab with rkc2 (rtol 1e-7, up to
##   0.3 s): +1 % must leave outwards, -1 % towards twirling. The overwhirling branch's unstable
##   orbit nearest 115 degrees (between CF and 90 degrees), re-solved with 1024 steps per period
##   first (its position along the unstable direction has condition number 1/(mu - 1) ~ 18)
##   -> results/branch-whirling-down-validation.json (~15 min on one core).
##   (results/branch-whirling-validation.json: the same check of two orbits of the earlier
##   192-step HB branch, at 1442 and 1405 Hz, kept as it was measured.)
branch-validate: $(STAMP) | clean-tree
	$(VENV)/bin/whirl branch-validate results/branch-whirling-down.nc \
		--index $$($(PY) -c "import xarray as x, numpy as n; d = x.open_dataset('results/branch-whirling-down.nc'); print(int(n.argmin(abs(d.axis_angle_max.values - 115) + 1e3 * (d.stability.values != 0))))") \
		--steps 1024 --integrator rkc2 --rtol 1e-7 --t-max 0.3 \
		--out results/branch-whirling-down-validation.json
