# jaxauv developer commands. `make install` once, then any target below.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# marl-eval's reader, without its pins (pyproject.toml, the stats extra, says why)
MARL_EVAL := id-marl-eval==0.0.4

.PHONY: install test test-all demo train sweep tune comparison export paper recipes peers bench bench-train bench-gpu gpu-wheels check-learning docs lint clean

ALGO ?= dsbm
SCENARIO ?= 4v2
CURRENT ?= off
# BUDGET: train and sweep default to `fast` (a third of `small`'s gradient-update work); tune,
# comparison and paper to `small`, the budget of the committed comparison
BUDGET ?=
RUN_BUDGET = $(or $(BUDGET),fast)
STUDY_BUDGET = $(or $(BUDGET),small)
SEEDS ?= 8
RUN_DIR ?= runs/$(ALGO)_$(SCENARIO)_current-$(CURRENT)_$(RUN_BUDGET)
# CPU devices (one per core): `make sweep` shards its members over them, `make bench` its envs
CORES ?= $(shell nproc 2>/dev/null || echo 1)

install: $(STAMP)  ## create .venv and install jaxauv (editable) with its test extras

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	$(PY) -m pip install --quiet --no-deps $(MARL_EVAL)
	touch $(STAMP)

test: $(STAMP)  ## the default test suite (excludes tests marked slow); two workers, one per core
	$(PY) -m pytest -n 2 --dist loadfile --durations=15

test-all: $(STAMP)  ## every test, including the slow end-to-end ones
	$(PY) -m pytest -m ''

demo: $(STAMP)  ## random, pursuit and scripted 12v4 episodes with current; 3D PNGs, GIF, CSV in results/demo
	$(PY) experiments/demo.py

train: $(STAMP)  ## one seed of ALGO on SCENARIO (default: DSBM 4v2, fast budget)
	$(VENV)/bin/jaxauv train --algo $(ALGO) --scenario $(SCENARIO) --current $(CURRENT) --budget $(RUN_BUDGET) --seeds 1 --out $(RUN_DIR)_1seed

sweep: $(STAMP)  ## SEEDS seeds in one vmapped program, members sharded over the CPU cores
	$(VENV)/bin/jaxauv train --algo $(ALGO) --scenario $(SCENARIO) --current $(CURRENT) --budget $(RUN_BUDGET) --seeds $(SEEDS) --cpu-devices $(CORES) --out $(RUN_DIR)

tune: $(STAMP)  ## tune ALGO on SCENARIO: its grid (jaxauv/data/tuning_grids.json) on held-out seeds, the selected config on 8 report seeds; PRECISION=0 for the paper's reward; FROM=<tuning summary> retrains its selection instead
	$(VENV)/bin/jaxauv tune --algo $(ALGO) --scenario $(SCENARIO) --current $(CURRENT) --budget $(STUDY_BUDGET) --summary-dir results/summary $(if $(PRECISION),--precision-weight $(PRECISION)) $(if $(FROM),--selected-from $(FROM)) --cpu-devices $(CORES)

comparison: $(STAMP)  ## every cell of the fair comparison, one run at a time (tune 4v2 and 12v4; cross-ablations; current, retraining each scenario's selection; mean-field encoders; resumable); then make docs
	$(PY) experiments/comparison.py --budget $(STUDY_BUDGET) --cpu-devices $(CORES)

export: $(STAMP)  ## the comparison's cells in marl-eval's JSON (results/marl_eval/comparison.json) and their IQM, probabilities of improvement, profiles and curves by rliable (results/summary/statistics_comparison.json); then make docs
	$(PY) -m jaxauv.study.marl_stats

paper: $(STAMP)  ## the paper's Sec. VI: all algorithms x scenarios x current + ablations, report in results/paper/BUDGET (resumable)
	$(PY) experiments/paper.py --budget $(STUDY_BUDGET) --seeds $(SEEDS)

recipes: $(STAMP)  ## time to a tracking policy: every algorithm on SCENARIO under the fast recipe (DSBM, MAAC, MAPPO under small too), SEEDS seeds, tuned selections; then make docs
	$(PY) experiments/recipes.py --algos dsbm maac mappo maddpg matd3 masac maddpg_sac --scenario $(SCENARIO) --recipes fast small:dsbm,maac,mappo --tuned --tuned-on 4v2 --seeds $(SEEDS) --cpu-devices $(CORES)

peers: $(STAMP)  ## JaxMARL's IPPO and PQN-VDN scripts, unchanged, on SCENARIO with SEEDS seeds (fetches their checkout, installs the peers extra); then make docs
	bash experiments/fetch_jaxmarl.sh
	$(PY) -m pip install --quiet -e '.[peers]'
	$(PY) experiments/peers.py --peers jaxmarl_ippo --scenario $(SCENARIO) --timesteps 250000 500000 --seeds $(SEEDS)
	$(PY) experiments/peers.py --peers jaxmarl_pqn_vdn --scenario $(SCENARIO) --timesteps 100000 200000 --seeds $(SEEDS)

bench: $(STAMP)  ## environment, ocean-solver and JaxMARL-adapter throughput benchmarks (JSON in results/bench)
	$(PY) experiments/bench_env.py --json results/bench/env.json
	$(PY) experiments/bench_env.py --quick --devices $(CORES) --json results/bench/env_sharded.json
	$(PY) experiments/bench_ocean.py --json results/bench/ocean.json
	$(PY) experiments/bench_ocean.py --quick --threads 1 --json results/bench/ocean_1thread.json
	$(PY) experiments/bench_ocean.py --quick --scheme rk2 --json results/bench/ocean_rk2.json
	$(PY) experiments/bench_jaxmarl.py --json results/bench/jaxmarl.json

bench-train: $(STAMP)  ## training throughput, 4v2/12v4, and where an iteration's time goes (JSON + Markdown in results/bench)
	$(PY) experiments/bench_train.py --scenarios 4v2 --seeds 8 --out results/bench/train_4v2.json
	$(PY) experiments/bench_train.py --scenarios 12v4 --seeds 8 --out results/bench/train_12v4.json
	$(PY) experiments/profile_train.py --out results/bench/profile_train.json

bench-gpu:  ## on a GPU machine (its python3 with a CUDA jax; .whl/ from gpu-wheels): 12v4 env at 1k-16k envs, DSBM and MAPPO with 8 seeds, one table
	bash experiments/bench_gpu.sh

gpu-wheels: $(STAMP)  ## the wheels bench-gpu needs beside a GPU image's own jax, flax and optax (Python 3.12, into .whl/)
	$(PY) -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
	    --platform manylinux_2_28_x86_64 --platform manylinux_2_17_x86_64 -d .whl \
	    distrax==0.1.9 tfp-nightly==0.26.0.dev20261128 dm-tree==0.1.10 gast==0.7.0 decorator==5.3.2

check-learning: $(STAMP)  ## every algorithm, SEEDS seeds, 4v2 and 12v4 with and without current, small budget; steady-state table vs scripted and random
	$(PY) experiments/check_learning.py --seeds $(SEEDS)

docs: $(STAMP)  ## regenerate docs/results.md, comparison.md, benchmarks.md, resilience.md, their figures and the README table from results/summary
	$(PY) -m jaxauv.study.docs

lint: $(STAMP)
	$(VENV)/bin/ruff check .

clean:  ## remove runs and generated results (keeps the committed results/summary)
	rm -rf runs .pytest_cache .ruff_cache .hypothesis
	[ ! -d results ] || find results -mindepth 1 -maxdepth 1 ! -name summary -exec rm -rf {} +
