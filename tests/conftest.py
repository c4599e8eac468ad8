"""Shared fixtures: compiled environments are reused across tests to keep compile time down.

XLA's persistent compilation cache is on for the whole session (and for the subprocesses tests
start, through the environment), so a program compiled once (e.g. the smoke trainer) is loaded,
not recompiled, by the notebooks and pipeline runs that use it again, and by the next session.

The suite is compile-bound (small configurations, seconds of running after each compile), so it
compiles at XLA's backend optimisation level 0, as smoke-budget runs of ``make paper`` do, and
with XLA CPU's legacy loop emitters (``--xla_cpu_use_fusion_emitters=false``), which compile
the environment's reset and step in about half the time. Together they shorten the suite's
wall time and only slow the little running the tests do. The arithmetic is the same;
programs compiled apart may round differently in the last bit, which tests that compare two
programs allow for.
"""

import os
from pathlib import Path

CACHE = Path(__file__).resolve().parent.parent / ".pytest_cache" / "jax-xla"
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(CACHE))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
for flag in ("--xla_backend_optimization_level=0", "--xla_cpu_use_fusion_emitters=false"):
    if flag.split("=")[0] not in os.environ.get("XLA_FLAGS", ""):
        os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {flag}".strip()

import jax  # noqa: E402
import pytest  # noqa: E402

import jaxauv  # noqa: E402


class Compiled:
    """An environment with jitted reset / step (compiled once per test session)."""

    def __init__(self, name: str, current, **overrides):
        self.env, self.params = jaxauv.make(name, current=current, **overrides)
        self.reset = jax.jit(self.env.reset)
        self.step = jax.jit(self.env.step)


@pytest.fixture(scope="session")
def env4():
    return Compiled("4v2", False)


@pytest.fixture(scope="session")
def env4_short():
    """4v2 with analytic current and 5-step episodes (auto-reset tests)."""
    return Compiled("4v2", "analytic", episode_length=5)


def load_results(out: Path):
    """A finished run directory as the :class:`jaxauv.training.trainer.Results` that trained it (the carry
    from its checkpoint, bit for bit; no timing)."""
    import numpy as np

    from jaxauv import training
    from jaxauv.training import run_dir as results

    run = results.load_run(out)
    evaluation = {k: np.asarray(v, np.float32) for k, v in run.evaluation.items()}
    return training.Results(run.config, run.members, run.metrics, evaluation,
                         results.restore_carry(run), 0.0, 0.0)


@pytest.fixture(scope="session")
def trained(tmp_path_factory, worker_id):
    """``trained(algo) -> (run_dir, Results)``: the smoke budget's 2-seed run of ``algo``,
    trained once per test run and shared by every test and every xdist worker (the first worker
    to ask trains it under a file lock; the others load its run directory)."""
    import fcntl

    from jaxauv import training
    from jaxauv.config import SweepConfig, budget

    root = tmp_path_factory.getbasetemp()
    if worker_id != "master":  # each worker has its own base temp; their parent is shared
        root = root.parent
    cache: dict[str, tuple[Path, object]] = {}

    def get(algo: str):
        if algo not in cache:
            out = root / "trained" / algo
            with open(root / f"trained-{algo}.lock", "w") as lock:
                fcntl.flock(lock, fcntl.LOCK_EX)
                if (out / "evaluation.json").exists():
                    cache[algo] = out, load_results(out)
                else:
                    cfg = budget("smoke", algo=algo, sweep=SweepConfig(seeds=2))
                    cache[algo] = out, training.run(cfg, out=out, progress=False)
        return cache[algo]

    return get
