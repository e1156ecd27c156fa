# Sweep targets (issue 4): each writes results/<sweep>.nc (the result cube) and
# results/<sweep>.png (the figure). Runs are stored under results/<sweep>/runs/ as they
# finish, so an interrupted target resumes where it stopped when run again.
#   make sweep-bending                       # LocalCluster, one worker per core
#   make sweep-bending WORKERS=8             # LocalCluster with 8 workers
#   make sweep-bending SCHEDULER=tcp://host:8786   # an existing Dask cluster
WHIRL := $(VENV)/bin/whirl
SWEEP_OPTS = $(if $(WORKERS),--workers $(WORKERS)) $(if $(SCHEDULER),--scheduler $(SCHEDULER))

.PHONY: smoke sweep-bending sweep-twist sweep-viscosity sweep-length sweep-radius sweeps

## make smoke: the tiny sweeps (both modes, coarse rod, well under a minute on 2 cores).
smoke: $(STAMP) | clean-tree
	$(WHIRL) sweep sweeps/smoke-grid.toml $(SWEEP_OPTS)
	$(WHIRL) sweep sweeps/smoke.toml $(SWEEP_OPTS)

## make sweep-bending: paper Fig. 3a, omega_c against the bending modulus a.
sweep-bending: $(STAMP) | clean-tree
	$(WHIRL) sweep sweeps/bending.toml $(SWEEP_OPTS)

## make sweep-twist: paper Fig. 3b, omega_c against the twist modulus a3.
sweep-twist: $(STAMP) | clean-tree
	$(WHIRL) sweep sweeps/twist.toml $(SWEEP_OPTS)

## make sweep-viscosity: paper Fig. 3c, omega_c against the viscosity mu.
sweep-viscosity: $(STAMP) | clean-tree
	$(WHIRL) sweep sweeps/viscosity.toml $(SWEEP_OPTS)

## make sweep-length: paper Fig. 3d, omega_c against the filament length L_f.
sweep-length: $(STAMP) | clean-tree
	$(WHIRL) sweep sweeps/length.toml $(SWEEP_OPTS)

## make sweep-radius: paper Fig. 4a (two bending moduli) and 4b (three lengths), omega_c against r0.
sweep-radius: $(STAMP) | clean-tree
	$(WHIRL) sweep sweeps/radius-a.toml $(SWEEP_OPTS)
	$(WHIRL) sweep sweeps/radius-length.toml $(SWEEP_OPTS)

## make sweeps: every paper sweep above (hours with forward Euler; see README).
sweeps: sweep-bending sweep-twist sweep-viscosity sweep-length sweep-radius

# Hopf sweeps (issue 10): omega_HB from the linear stability of the twirling state at the
# same points as each time-domain study (sweeps/<study>-hopf.toml): one Hopf point per grid
# point, seconds each; results/<study>-hopf.nc with the power-law fits of omega_HB.
.PHONY: hopf-bending hopf-twist hopf-viscosity hopf-length hopf-radius hopf-bifurcation hopf-fig3 hopf-fig4

hopf-bending hopf-twist hopf-viscosity hopf-length: hopf-%: $(STAMP) | clean-tree
	$(WHIRL) sweep sweeps/$*-hopf.toml $(SWEEP_OPTS)

## make hopf-bifurcation: omega_HB of the whirling scene (Fig. 5), one point, no figure.
hopf-bifurcation: $(STAMP) | clean-tree
	$(WHIRL) sweep sweeps/bifurcation-hopf.toml --no-figure $(SWEEP_OPTS)

## make hopf-radius: Fig. 4a and 4b from linear stability.
hopf-radius: $(STAMP) | clean-tree
	$(WHIRL) sweep sweeps/radius-a-hopf.toml $(SWEEP_OPTS)
	$(WHIRL) sweep sweeps/radius-length-hopf.toml $(SWEEP_OPTS)

## make hopf-fig3 / hopf-fig4: the Hopf sweeps of the Fig. 3 / Fig. 4 studies.
hopf-fig3: hopf-bending hopf-twist hopf-viscosity hopf-length
hopf-fig4: hopf-radius
