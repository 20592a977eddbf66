# Two commands for a fresh clone: `make repro` and `make test`. Both create .venv when missing.
PYTHON ?= python3
VENV := .venv
BIN := $(CURDIR)/$(VENV)/bin
STAMP := $(VENV)/.installed-stamp
export PATH := $(BIN):$(PATH)
# Nothing a target runs sends usage data: rerun's viewer and SDK (DVC's is off in .dvc/config).
export RERUN_ANALYTICS := false

.PHONY: venv repro smoke test test-kernels lab bench bench-chapters plan gpu-check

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

## The test suite (unit tests, one smoke execution per notebook, the pipeline no-op check), in
## TEST_WORKERS pytest-xdist workers of one torch thread each; tests that share a trained fixture share a worker.
TEST_WORKERS ?= 2
test: venv
	python -m pytest -n $(TEST_WORKERS) --dist loadgroup

## The tests marked `trains` under each CPU kernel set torch can pick (ATEN_CPU_CAPABILITY) and
## 1 and 2 threads: a trained value that passes on one CPU must pass on all of them.
## `native` is this CPU's own set; `make test-kernels KERNELS=avx2 THREADS=1` runs one combination.
KERNELS ?= default avx2 native
THREADS ?= 1 2
test-kernels: venv
	@set -e; for k in $(KERNELS); do for t in $(THREADS); do \
	  echo "== $$k kernels, $$t torch threads"; \
	  if [ "$$k" = native ]; then unset ATEN_CPU_CAPABILITY; else export ATEN_CPU_CAPABILITY=$$k; fi; \
	  OMP_NUM_THREADS=$$t python -m pytest -q -m trains -p no:cacheprovider; \
	done; done

## JupyterLab with the project's kernel (the venv's python3); its kernels take their share of the
## cores beside running semstruct jobs (runtime.threads auto), without counting as jobs themselves.
lab: venv
	SEMSTRUCT_THREADS=auto jupyter lab notebooks/

## Speed and accuracy benchmarks against the peer implementations, and one training job alone
## against two at once (bench_threads.py). The ones that run chapters are `make bench-chapters`.
CHAPTER_BENCHES := benchmarks/bench_chapters.py benchmarks/bench_pipeline_noop.py
bench: venv
	@set -e; for b in $(filter-out $(CHAPTER_BENCHES),$(wildcard benchmarks/bench_*.py)); do \
	  echo "== $$b"; start=$$(date +%s); python $$b; echo "== $$b: $$(( $$(date +%s) - start )) s"; done

## Every chapter in the smoke and the default profile against its time budget (about two hours here),
## then the no-op `dvc repro` against its 2 s (after a smoke repro of a scratch copy when this
## repository is not reproduced); `make bench-chapters CHAPTERS="ch6_cuts ch7_wireframes"` times some
## chapters only.
CHAPTERS ?=
bench-chapters: venv
	python benchmarks/bench_chapters.py $(CHAPTERS)
	python benchmarks/bench_pipeline_noop.py

## What the paper profile's trainings would cost on this machine, for 1, 2 and 8 processes.
plan: venv
	semstruct plan --profile paper --nproc 1 2 8

## On a CUDA machine: a few paper-sized steps of each probed training in bf16; the losses must be
## finite and fall and the parameters sit on the GPU.
gpu-check: venv
	semstruct plan --profile paper --steps 6 --check
