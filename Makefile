# jaxauv developer commands. `make install` once, then any target below.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: install test test-all demo bench lint clean

install: $(STAMP)  ## create .venv and install jaxauv (editable) with its test extras

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

test: $(STAMP)  ## the default test suite (fast; excludes tests marked slow)
	$(PY) -m pytest

test-all: $(STAMP)  ## every test, including the slow end-to-end ones
	$(PY) -m pytest -m ''

demo: $(STAMP)  ## a random and a scripted episode of 12v4 with current; 3D PNGs in results/demo
	$(PY) experiments/demo.py

bench: $(STAMP)  ## environment and ocean-solver throughput benchmarks (JSON in results/bench)
	$(PY) experiments/bench_env.py --json results/bench/env.json
	$(PY) experiments/bench_ocean.py --json results/bench/ocean.json

lint: $(STAMP)
	$(VENV)/bin/ruff check .

clean:
	rm -rf results .pytest_cache .ruff_cache .hypothesis
