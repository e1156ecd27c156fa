# whirl: every target bootstraps its own virtual environment (.venv) first.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
export PYTHONUNBUFFERED := 1

.PHONY: venv test bench lint clean-runs relax clean-tree

# clean-tree: the guard of every target that writes committed results (mk/*.mk list it as an
# order-only prerequisite, `| clean-tree`). Outputs record the commit that made them
# (code_version); with uncommitted changes to tracked files outside results/ (the outputs
# themselves do not count: `make fig3` writes several) that commit is not the code, so the
# guard refuses. `make TARGET ALLOW_DIRTY=1` overrides it knowingly: the override is
# exported as WHIRL_ALLOW_DIRTY=1 and every output's code_version then ends in
# `.dirty.allow-dirty` (solver/version.py), so the override is recorded where the result is.
ifdef ALLOW_DIRTY
export WHIRL_ALLOW_DIRTY := 1
endif
clean-tree:
	@if [ -z "$(ALLOW_DIRTY)" ] && [ -n "$$(git status --porcelain --untracked-files=no -- . ':(exclude)results' 2>/dev/null)" ]; then \
	  echo "make: uncommitted changes to tracked files outside results/ (git status): commit them first, or give ALLOW_DIRTY=1 (recorded in the outputs' code_version as .dirty.allow-dirty)" >&2; \
	  exit 2; fi

# The venv is (re)built when it is missing or older than pyproject.toml.
$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	@touch $(STAMP)

venv: $(STAMP)

## make test: the whole test suite (physics on small scenes, short times).
test: $(STAMP)
	$(PY) -m pytest -q

## make bench: timings of one right-hand side and of the paper's scheme (M = 149).
bench: $(STAMP)
	$(PY) -m pipeline.reports.bench

## make relax: the Olson et al. relaxation benchmark (writes results/runs/relax.nc).
relax: $(STAMP)
	$(VENV)/bin/whirl run sweeps/scenes/relax.toml --out results/runs/relax.nc

lint: $(STAMP)
	$(VENV)/bin/ruff check .

clean-runs:
	rm -rf results/runs

# Targets of the later studies live in mk/*.mk, one file per area.
-include mk/*.mk
