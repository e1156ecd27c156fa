# whirl: every target bootstraps its own virtual environment (.venv) first.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
export PYTHONUNBUFFERED := 1

.PHONY: venv test bench lint clean-runs relax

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
