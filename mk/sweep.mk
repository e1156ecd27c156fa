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
smoke: $(STAMP)
	$(WHIRL) sweep sweeps/smoke-grid.toml $(SWEEP_OPTS)
	$(WHIRL) sweep sweeps/smoke.toml $(SWEEP_OPTS)

## make sweep-bending: paper Fig. 3a, omega_c against the bending modulus a.
sweep-bending: $(STAMP)
	$(WHIRL) sweep sweeps/bending.toml $(SWEEP_OPTS)

## make sweep-twist: paper Fig. 3b, omega_c against the twist modulus a3.
sweep-twist: $(STAMP)
	$(WHIRL) sweep sweeps/twist.toml $(SWEEP_OPTS)

## make sweep-viscosity: paper Fig. 3c, omega_c against the viscosity mu.
sweep-viscosity: $(STAMP)
	$(WHIRL) sweep sweeps/viscosity.toml $(SWEEP_OPTS)

## make sweep-length: paper Fig. 3d, omega_c against the filament length L_f.
sweep-length: $(STAMP)
	$(WHIRL) sweep sweeps/length.toml $(SWEEP_OPTS)

## make sweep-radius: paper Fig. 4a (two bending moduli) and 4b (three lengths), omega_c against r0.
sweep-radius: $(STAMP)
	$(WHIRL) sweep sweeps/radius-a.toml $(SWEEP_OPTS)
	$(WHIRL) sweep sweeps/radius-length.toml $(SWEEP_OPTS)

## make sweeps: every paper sweep above (hours with forward Euler; see README).
sweeps: sweep-bending sweep-twist sweep-viscosity sweep-length sweep-radius
