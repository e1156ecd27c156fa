# Hook buckling studies (issue 6, paper section III.B, Figs. 6-8). Each target runs its
# sweep(s) (stored runs are reused: a rerun resumes), adds the buckling series, metrics,
# fit and threshold to results/<study>.nc, and draws results/figures/fig{6,7,8}.{png,pdf}.
# Full resolution (ds = 0.03125 um) with rosw at rtol 3e-5 (each sweep file says why): 2-5 s of
# CPU per 60 ms run, ~35 s where the hook buckles.
HOOK := $(VENV)/bin/whirl
HOOK_SWEEP = $(VENV)/bin/whirl sweep --no-figure $(if $(WORKERS),--workers $(WORKERS)) $(if $(SCHEDULER),--scheduler $(SCHEDULER))

.PHONY: fig6 hook-bending hook-twist hook-length hook-studies

## make fig6: paper Fig. 6, CW loaded -> CCW relaxed -> CCW loaded with fluid markers (~1 min).
fig6: $(STAMP) | clean-tree
	$(HOOK) hook-fig6

## make hook-bending: paper Fig. 7 (a: a_load, b: a_relax with the power-law fit, c: grid + threshold).
hook-bending: $(STAMP) | clean-tree
	$(HOOK_SWEEP) sweeps/hook-bending-load.toml
	$(HOOK_SWEEP) sweeps/hook-bending-relax.toml
	$(HOOK_SWEEP) sweeps/hook-bending-grid.toml
	$(HOOK) hook-cube hook-bending-load hook-bending-relax hook-bending-grid
	$(HOOK) hook-figure fig7

## make hook-twist: paper Fig. 8a, hook twist modulus 0.1..1 x a3.
hook-twist: $(STAMP) | clean-tree
	$(HOOK_SWEEP) sweeps/hook-twist.toml
	$(HOOK) hook-cube hook-twist
	$(HOOK) hook-figure fig8

## make hook-length: paper Fig. 8b, hook length 2..13 ds.
hook-length: $(STAMP) | clean-tree
	$(HOOK_SWEEP) sweeps/hook-length.toml
	$(HOOK) hook-cube hook-length
	$(HOOK) hook-figure fig8

hook-studies: fig6 hook-bending hook-twist hook-length

# The hook's instability as a bifurcation diagram (issue 30, pipeline/studies/hook_bifurcation.py),
# in the frame turning with the motor (570 Hz, hook relaxed: the schedule's first entry).
.PHONY: hook-thresholds hook-branch hook-diagram hook-validate hook-branch-512 hook-length-branches hook-protocol hook-validate-512 hook-floquet-512 hook-floquet-512-sizes hook-length-4ds-paper hook-branch-1024 hook-branch-2048 hook-branch-measures hook-floquet-512-2048

## make hook-thresholds: Hopf points of twirling in a_relax at L_h = 2..13 ds, in omega at
## a_relax = 2e-4 (3 ds), the ds/2 check with eps held; Greenhill's M_t L_h / 2 pi beside each
## (results/hook-thresholds.nc; one Dask task per part, a few minutes).
hook-thresholds: $(STAMP) | clean-tree
	$(HOOK) hook-thresholds --out results/hook-thresholds.nc $(if $(WORKERS),--workers $(WORKERS)) $(if $(SCHEDULER),--scheduler $(SCHEDULER))

## make hook-branch: the buckled branch (periodic orbits in the motor's frame) from the HB in
## a_relax, continued over 0.6e-4..2.5e-4 at 256 steps per period, Floquet stability, fold(s)
## with the doubled-steps check (results/hook-branch.nc; resumes from the stored orbits).
hook-branch: $(STAMP) | clean-tree
	$(HOOK) hook-branch --out results/hook-branch.nc

## make hook-diagram: the whole diagram in one go: the thresholds' parts, the branch and its
## 512-step continuation past 2e-4 as Dask tasks, then Figs. 7b/8b redrawn from them
## (results/figures/hook-diagram.png; where the time went: results/hook-diagram-cost.json).
## A stored results/hook-thresholds.nc is kept; the branches resume.
hook-diagram: $(STAMP) | clean-tree
	$(HOOK) hook-diagram $(if $(WORKERS),--workers $(WORKERS)) $(if $(SCHEDULER),--scheduler $(SCHEDULER))

## make hook-validate: the +-1 % time-domain check of the most unstable branch orbit (re-solved
## at 1024 steps per period first; rosw rtol 1e-6 in the lab; results/hook-branch-validation.json).
hook-validate: $(STAMP) | clean-tree
	$(HOOK) hook-validate --out results/hook-branch-validation.json

## make hook-branch-512: the buckled branch continued from orbit 40 of results/hook-branch.nc
## at 512 steps per period (where 256 stop resolving it), up to a fold (+3 orbits), 170 degree
## or a_relax 4e-4 (results/hook-branch-512.nc; resumes; ~25-40 min on 2 cores).
hook-branch-512: $(STAMP) | clean-tree
	$(VENV)/bin/python -m pipeline.reports.hook_continue --orbit 40 --steps 512 --out results/hook-branch-512.nc

## make hook-length-branches: the buckled branch at L_h = 2, 4-8 ds from each threshold up to
## 32 degree (Dask tasks; results/hook-branches/L<n>.nc, summary results/hook-length-branches.nc).
hook-length-branches: $(STAMP) | clean-tree
	$(HOOK) hook-length-branches $(if $(WORKERS),--workers $(WORKERS)) $(if $(SCHEDULER),--scheduler $(SCHEDULER))

## make hook-protocol: the Fig. 6 run's relaxed phase against twirling's basin edge at 2e-4
## (needs results/fig6.nc and results/hook-branch-512.nc; results/hook-protocol.json, seconds).
hook-protocol: $(STAMP) | clean-tree
	$(HOOK) hook-protocol

## make hook-validate-512: the +-1 % check of the 512-step branch's orbit 12 (a_relax 1.98e-4,
## next to the paper's 2e-4; re-solved at 1024 steps; results/hook-branch-512-validation.json).
hook-validate-512: $(STAMP) | clean-tree
	$(HOOK) hook-validate --branch results/hook-branch-512.nc --index 12 --out results/hook-branch-512-validation.json

## make hook-floquet-512: the same orbit started +-1 % (of its deviation from twirling) along
## its unstable Floquet direction, the flow's component removed, where the radial +-1 % cannot
## cross its stable manifold (results/hook-branch-512-floquet.json; ~15 min on 2 cores).
hook-floquet-512: $(STAMP) | clean-tree
	$(HOOK) hook-validate --branch results/hook-branch-512.nc --index 12 --along floquet --out results/hook-branch-512-floquet.json

## make hook-floquet-512-sizes: the same at +-0.1 % and +-5 % (the lab flow's own orbit lies
## ~1.1 % along +v from the 1024-step one: +-1 % and +-0.1 % both start on its twirling side;
## results/hook-branch-512-floquet-{0.001,0.05}.json; ~10 min each).
hook-floquet-512-sizes: $(STAMP) | clean-tree
	$(HOOK) hook-validate --branch results/hook-branch-512.nc --index 12 --along floquet --frac 0.001 --out results/hook-branch-512-floquet-0.001.json
	$(HOOK) hook-validate --branch results/hook-branch-512.nc --index 12 --along floquet --frac 0.05 --out results/hook-branch-512-floquet-0.05.json

## make hook-floquet-512-2048: +-1 % along the unstable Floquet direction with the orbit
## re-solved at 2048 steps (the lab flow's orbit then lies +0.4 % along v from it, inside
## the +-1 %: the + side leaves, the - side twirls; results/hook-branch-512-floquet-2048.json,
## ~10 min on 2 cores).
hook-floquet-512-2048: $(STAMP) | clean-tree
	$(HOOK) hook-validate --branch results/hook-branch-512.nc --index 12 --along floquet --steps 2048 --out results/hook-branch-512-floquet-2048.json

## make hook-length-4ds-paper: the 4 ds branch continued past 32 degree to the paper's 2e-4
## (its basin edge there), then the summary cube of all lengths rebuilt (~10 min).
hook-length-4ds-paper: $(STAMP) | clean-tree
	$(HOOK) hook-length-branches --lengths 4 --angle-max 75 --max-orbits 70
	$(HOOK) hook-length-branches --stored-only

## make hook-branch-1024: the 512-step branch's orbit 43 (112.6 degree, where its corrector
## stalls one orbit later) re-solved at 1024 steps and followed on up to a_relax 4e-4 or 40
## orbits (results/hook-branch-1024.nc; resumes; ~1 min per orbit on 2 cores).
hook-branch-1024: $(STAMP) | clean-tree
	$(VENV)/bin/python -m pipeline.reports.hook_continue --cube results/hook-branch-512.nc --orbit 43 --steps 1024 --out results/hook-branch-1024.nc --hi 4e-4 --max-orbits 40

## make hook-branch-2048: the 1024-step branch's orbit 15 (126.1 degree, before its steps shrink)
## re-solved at 2048 steps and followed on up to a_relax 5e-4 or 30 orbits
## (results/hook-branch-2048.nc; resumes; ~3 min per orbit on 2 cores).
hook-branch-2048: $(STAMP) | clean-tree
	$(VENV)/bin/python -m pipeline.reports.hook_continue --cube results/hook-branch-1024.nc --orbit 15 --steps 2048 --out results/hook-branch-2048.nc --hi 5e-4 --max-orbits 30

## make hook-branch-measures: the per-orbit measures, the strain extremes included, of the
## committed hook branches recomputed in place (one recorded period per orbit, ~5 min).
hook-branch-measures: $(STAMP) | clean-tree
	for c in hook-branch hook-branch-512 hook-branch-1024 hook-branch-2048; do \
	  test ! -f results/$$c.nc || $(HOOK) branch-measures results/$$c.nc; done
