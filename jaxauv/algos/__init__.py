"""Multi-agent RL algorithms sharing one interface (:class:`jaxauv.algos.common.Algorithm`).

``REGISTRY[name](cfg: AlgoConfig, spec: EnvSpec, total_steps: int) -> Algorithm`` builds any of
them; modules are imported on first use, so importing :mod:`jaxauv.algos` stays cheap.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping

from jaxauv.algos.common import Algorithm, EnvSpec, HParams, Transition
from jaxauv.config import ALGORITHMS

#: algorithm name (the registry of names, :data:`jaxauv.config.ALGORITHMS`) -> (its module under
#: jaxauv.algos, its builder function): each algorithm ``x`` is ``jaxauv.algos.x.make_x``
_BUILDERS = {name: (name, f"make_{name}") for name in ALGORITHMS}


class _Registry(Mapping):
    """``name -> builder``, importing each builder's module on first access."""

    def __getitem__(self, name: str) -> Callable[..., Algorithm]:
        if name not in _BUILDERS:
            raise KeyError(f"unknown algorithm {name!r}; known: {sorted(_BUILDERS)}")
        module, function = _BUILDERS[name]
        return getattr(importlib.import_module(f"jaxauv.algos.{module}"), function)

    def __iter__(self):
        return iter(_BUILDERS)

    def __len__(self) -> int:
        return len(_BUILDERS)


REGISTRY: Mapping[str, Callable[..., Algorithm]] = _Registry()

__all__ = ["REGISTRY", "Algorithm", "EnvSpec", "HParams", "Transition"]
