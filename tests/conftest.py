"""Shared fixtures: compiled environments are reused across tests to keep compile time down."""

import jax
import pytest

import jaxauv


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
