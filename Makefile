# Two commands for a fresh machine: `make demo` and `make test`. Both run `setup` first.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
CNX := .venv-causalnex
CNX_STAMP := $(CNX)/.installed

.PHONY: setup demo test bench bench-check causalnex-venv clean

setup: $(STAMP)

# torch first, pinned: an unpinned torch pulls a multi-GB CUDA build.
$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e ".[dev]"
	$(BIN)/python -c "from causalbench_sar.learners.notears_solver import warm_up; warm_up()"
	touch $(STAMP)

demo: setup
	$(BIN)/causalbench reproduce discovery

test: setup
	$(BIN)/python -m pytest

bench: setup
	$(BIN)/python -m pytest tests/benchmarks --benchmark-enable --benchmark-only --benchmark-autosave

# Gate the newest `make bench` run on tests/benchmarks/baseline.json (ratios to the reference loop).
bench-check: setup
	$(BIN)/python tests/benchmarks/check.py

# CausalNex 0.12.2 pins numpy<1.24 and pandas<2, so it lives in its own venv (the reference peer).
causalnex-venv: $(CNX_STAMP)

$(CNX_STAMP):
	test -x $(CNX)/bin/python || $(PY) -m venv $(CNX)
	$(CNX)/bin/pip install -q --upgrade pip
	$(CNX)/bin/pip install -q --ignore-requires-python causalnex==0.12.2 torch==2.13.0 \
	    numpy==1.23.5 pandas==1.5.3 "scipy<1.12" "scikit-learn<1.3"
	touch $(CNX_STAMP)

clean:
	rm -rf $(VENV) $(CNX) dist build
