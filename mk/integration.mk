# Time integration (issue 3): work-precision report and stiff cases.
.PHONY: report-accuracy stiff-cases stability

## make report-accuracy: error vs wall time, euler vs rkc2, Table I at 1500 Hz, 10 ms
##   (results/accuracy.{nc,md,png}; several minutes). ACC_ARGS adds options, e.g.
##   make report-accuracy ACC_ARGS="--t-end 0.002"
report-accuracy: $(STAMP) | clean-tree
	$(VENV)/bin/whirl accuracy sweeps/scenes/table1.toml --out-dir results $(ACC_ARGS)

## make stiff-cases: Table I with b3 x 100, a x 10, eps = 2 ds, ds/2, 5000 Hz, 2 L
##   (results/stiff-cases.md; `make stability` is the old name)
stiff-cases: $(STAMP) | clean-tree
	$(VENV)/bin/whirl stiff-cases sweeps/scenes/table1.toml --out results/stiff-cases.md $(STAB_ARGS)

stability: stiff-cases

## make hopf-check: the Hopf point of the whirling scene against the time domain (runs at
##   0.95 and 1.05 omega_HB from the steady state + the critical mode; results/hopf-check.md).
hopf-check: $(STAMP) | clean-tree
	$(PY) -m pipeline.reports.hopf_check sweeps/scenes/whirling.toml --out results/hopf-check.md
