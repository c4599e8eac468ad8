"""Named scenarios of the paper (Sec. VI-A, Table 2) and the ``make`` registry."""

from __future__ import annotations

import dataclasses

from jaxauv.env.tracking import TrackingEnv
from jaxauv.env.types import EnvConfig, EnvParams

#: scenario name -> (ET-AUVs, targets); the paper evaluates 4v2, 6v3 and 12v4. ``1v1`` (one AUV,
#: one target) is not the paper's: the smallest task, for tutorials and fast learning tests.
SCENARIOS: dict[str, tuple[int, int]] = {"1v1": (1, 1), "4v2": (4, 2), "6v3": (6, 3),
                                         "12v4": (12, 4)}

#: what ``current=True`` means: the in-loop RANS solver (paper Sec. III-B, Algorithm 1).
DEFAULT_CURRENT = "rans"


def _current_mode(current: bool | str) -> str:
    if current is True:
        return DEFAULT_CURRENT
    if current is False:
        return "none"
    return current


def make(name: str, current: bool | str = False, **overrides) -> tuple[TrackingEnv, EnvParams]:
    """Build a scenario's environment and default parameters.

    Args:
        name: ``"4v2"``, ``"6v3"`` or ``"12v4"``.
        current: ``False`` (still water), ``True`` (the default current model) or a mode name
            (``"none"``, ``"analytic"``, ``"rans"``); ``True`` means ``"rans"``.
        **overrides: fields of :class:`EnvConfig` (e.g. ``substeps=10``, ``episode_length=100``).

    Returns:
        ``(env, params)``; change physics or reward weights with ``params.replace(...)``.
    """
    if name not in SCENARIOS:
        raise ValueError(f"scenario={name!r} is unknown: choose one of {sorted(SCENARIOS)}")
    allowed = {f.name for f in dataclasses.fields(EnvConfig)} - {"num_agents", "num_targets"}
    unknown = set(overrides) - allowed
    if unknown:
        raise ValueError(f"unknown EnvConfig field(s) {sorted(unknown)}: allowed {sorted(allowed)}")
    num_agents, num_targets = SCENARIOS[name]
    config = EnvConfig(num_agents=num_agents, num_targets=num_targets,
                       current=_current_mode(current), **overrides)
    return TrackingEnv(config), EnvParams().validate()
