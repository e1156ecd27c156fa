# The branch of periodic orbits from the Hopf point (issue 12): shooting in the motor's
# frame, pseudo-arclength continuation, Floquet stability, the fold CF; the cube and the
# computed Fig. 5. A rerun resumes from the stored orbits (each is written at once).
BRANCH := $(VENV)/bin/whirl branch

.PHONY: branch branch-coarse branch-validate

## make branch: the whirling scene's branch (untilted, HB searched in 1300-1600 Hz) ->
##   results/branch-whirling.nc and results/figures/fig5-branch.{png,pdf}.
branch: $(STAMP)
	$(BRANCH) sweeps/scenes/whirling.toml --set initial.tilt_curvature=0 \
		--set motor.frequency=1450 --range 1300 1600 --steps 192 \
		--max-orbits 90 --out results/branch-whirling.nc --figure results/figures/fig5-branch

## make branch-coarse: the same on the 49-point scene sweeps/scenes/branch_coarse.toml.
branch-coarse: $(STAMP)
	$(BRANCH) sweeps/scenes/branch_coarse.toml --range 900 1100 --steps 256 --max-orbits 60 \
		--out results/branch-coarse.nc --figure results/figures/branch-coarse

## make branch-validate: +-1 % of two unstable orbits of the whirling branch (1442 and 1405 Hz
##   after a re-solve at 384 steps per period) run in the lab with rkc2 (rtol 1e-6, 0.3 s):
##   +1 % must leave outwards, -1 % towards twirling -> results/branch-whirling-validation.json
##   (~13 min on one core; the indices are those of the committed cube).
branch-validate: $(STAMP)
	$(VENV)/bin/whirl branch-validate results/branch-whirling.nc --index 15 19 --steps 384 \
		--integrator rkc2 --rtol 1e-6 --t-max 0.3 --out results/branch-whirling-validation.json
