# The branch of periodic orbits from the Hopf point (issue 12): shooting in the motor's
# frame, pseudo-arclength continuation, Floquet stability, the fold CF; the cube and the
# computed Fig. 5. A rerun resumes from the stored orbits (each is written at once).
BRANCH := $(VENV)/bin/whirl branch

.PHONY: branch branch-coarse

## make branch: the whirling scene's branch (untilted, HB searched in 1300-1600 Hz) ->
##   results/branch-whirling.nc and results/figures/fig5-branch.{png,pdf}.
branch: $(STAMP)
	$(BRANCH) sweeps/scenes/whirling.toml --set initial.tilt_curvature=0 \
		--set motor.frequency=1450 --range 1300 1600 --steps 192 \
		--max-orbits 90 --out results/branch-whirling.nc --figure results/figures/fig5-branch

## make branch-coarse: the same on the 49-point scene sweeps/scenes/branch_coarse.toml.
branch-coarse: $(STAMP)
	$(BRANCH) sweeps/scenes/branch_coarse.toml --range 900 1100 --steps 128 \
		--out results/branch-coarse.nc --figure results/figures/branch-coarse
