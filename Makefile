# Two commands for a fresh clone: `make repro` and `make test`. Both create .venv when missing.
PYTHON ?= python3
VENV := .venv
BIN := $(CURDIR)/$(VENV)/bin
STAMP := $(VENV)/.installed-stamp
export PATH := $(BIN):$(PATH)

.PHONY: venv repro smoke test lab bench

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

venv: $(STAMP)

## Every chapter in the profile of params.yaml (default), through DVC.
repro: venv
	dvc repro

## Every chapter in the smoke profile (about a minute each), outside DVC's bookkeeping.
smoke: venv
	semstruct run all --profile smoke

## The test suite (unit tests, one smoke execution per notebook, the pipeline no-op check).
test: venv
	python -m pytest

## JupyterLab with the project's kernel (the venv's python3).
lab: venv
	jupyter lab notebooks/

## Speed and accuracy benchmarks against the peer implementations.
bench: venv
	@set -e; for b in benchmarks/bench_*.py; do echo "== $$b"; python $$b; done
