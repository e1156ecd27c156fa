# Reproduction of the whirling studies (issue 5): runs, cubes, figures, REPRODUCTION.md.
# Every figure is drawn from stored runs and cubes: `make figures` never simulates.
.PHONY: fig2 fig3 fig4 bifurcation figures reproduction resolution-check

## make fig2: the whirling scene at 1400 and 1500 Hz (runs, figure, animations).
fig2: $(STAMP) | clean-tree
	$(VENV)/bin/whirl fig2

## make fig3: the four Fig. 3 sweeps, then the combined figure.
fig3: sweep-bending sweep-twist sweep-viscosity sweep-length hopf-fig3
	$(VENV)/bin/whirl figures

## make fig4: the two radius sweeps, then the figure.
fig4: sweep-radius hopf-fig4
	$(VENV)/bin/whirl figures

## make bifurcation: paper Fig. 5 (tilt bisection per frequency, the overwhirling runs, the
##   complete diagram of periodic orbits and its ramp-down check).
bifurcation: $(STAMP) | clean-tree hopf-bifurcation
	$(VENV)/bin/whirl sweep sweeps/bifurcation.toml $(SWEEP_OPTS) --no-figure
	$(VENV)/bin/whirl sweep sweeps/bifurcation-band.toml $(SWEEP_OPTS) --no-figure
	$(VENV)/bin/whirl sweep sweeps/bifurcation-branch.toml $(SWEEP_OPTS) --no-figure
	$(MAKE) diagram diagram-check
	$(VENV)/bin/whirl figures

## make figures: redraw every figure from the committed results (the sweep figures
##   results/<sweep>.png, Figs. 2-8); then REPRODUCTION.md. Never simulates.
##   (results/accuracy.png is redrawn by make report-accuracy, which times runs.)
SWEEP_CUBES := $(filter-out results/accuracy.nc results/fig6.nc results/hook-%.nc results/bifurcation%.nc results/branch-%.nc \
	results/length-ds2.nc,$(wildcard results/*.nc))
figures: $(STAMP) | clean-tree
	@for c in $(SWEEP_CUBES); do $(VENV)/bin/whirl sweep-figure $$c || exit 1; done
	$(VENV)/bin/whirl figures
	$(VENV)/bin/whirl hook-fig6 --figure-only
	$(VENV)/bin/whirl hook-figure fig7 fig8
	$(VENV)/bin/whirl diagram sweeps/diagrams/whirling.toml --combine-only --figure results/figures/fig5-branch
	$(VENV)/bin/whirl branch-figure results/branch-coarse.nc --out results/figures/branch-coarse
	$(VENV)/bin/whirl reproduction-report

## make reproduction: everything of issue 5 from scratch (about an hour on 2 cores).
reproduction: fig2 fig3 fig4 bifurcation resolution-check figures

## make resolution-check: the length sweep at ds x 2 (the Fig. 3d exponent against resolution).
resolution-check: $(STAMP) | clean-tree
	$(VENV)/bin/whirl sweep sweeps/length-ds2.toml $(SWEEP_OPTS) --no-figure
	$(VENV)/bin/whirl reproduction-report
