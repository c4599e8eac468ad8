"""Shared fixtures: compiled environments are reused across tests to keep compile time down.

XLA's persistent compilation cache is on for the whole session (and for the subprocesses tests
start, through the environment), so a program compiled once (e.g. the smoke trainer) is loaded,
not recompiled, by the notebooks and pipeline runs that use it again, and by the next session.

The suite is compile-bound (small configurations, seconds of running after each compile), so it
compiles at XLA's backend optimisation level 0, as smoke-budget runs of ``make paper`` do: that
halves a smoke training job's CPU time and only slows the little running the tests do.
"""

import os
from pathlib import Path

CACHE = Path(__file__).resolve().parent.parent / ".pytest_cache" / "jax-xla"
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(CACHE))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
if "xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "")
                               + " --xla_backend_optimization_level=0").strip()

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
