"""HSARL's configuration: the hierarchy's static options (:class:`HSARLConfig`), the acoustic
link (:class:`LinkParams`) and the failure schedule (:class:`HSARLParams`, :func:`fault_steps`),
with the message sizes of the beacon framework."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxauv.env.checks import fail, is_int
from jaxauv.env.types import EnvParams

#: the AUVs a critic may select from: all N, or those of its own formation (local controller)
CRITIC_SCOPES = ("all", "local")


@dataclasses.dataclass(frozen=True)
class HSARLConfig:
    """Static HSARL configuration (hashable; part of the compiled program).

    Attributes:
        beacon_interval: decision steps between beacon rounds (>= 1; default 5 = 10 s).
        critic_scope: ``"all"`` (a critic sees all N AUVs, Eq. 15-20 as written) or ``"local"``
            (only the AUVs of its own formation / local controller); see :func:`critic_mask`.
        failure_timeout: requests in a row without reply after which a controller presumes a
            subordinate failed (>= 1).
        max_failures: most random (hazard) failures per episode (>= 0, <= N; checked by
            :class:`HSARLWrapper`). Scheduled failures are parameters: see
            :meth:`HSARLWrapper.default_params`.
        age_scale: s; ages in the augmented observation are ``age / age_scale`` clipped to 1.
    """

    beacon_interval: int = 5
    critic_scope: str = "all"
    failure_timeout: int = 3
    max_failures: int = 0
    age_scale: float = 60.0

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> HSARLConfig:
        """Raise ``ValueError`` naming the field, the value and what is allowed."""
        for name in ("beacon_interval", "failure_timeout"):
            value = getattr(self, name)
            if not is_int(value) or value < 1:
                fail("HSARLConfig", name, value, "must be a positive integer")
        if not is_int(self.max_failures) or self.max_failures < 0:
            fail("HSARLConfig", "max_failures", self.max_failures, "must be an integer >= 0")
        if self.critic_scope not in CRITIC_SCOPES:
            fail("HSARLConfig", "critic_scope", self.critic_scope,
                  f"must be one of {CRITIC_SCOPES}")
        if not (isinstance(self.age_scale, int | float) and math.isfinite(self.age_scale)
                and self.age_scale > 0):
            fail("HSARLConfig", "age_scale", self.age_scale, "must be a finite number > 0")
        return self


@struct.dataclass
class LinkParams:
    """Acoustic link model (dynamic leaves: sweep them without recompiling). See module doc."""

    sound_speed: jax.Array = 1500.0  # m/s
    processing_delay: jax.Array = 0.1  # s added to every message
    loss_prob: jax.Array = 0.1  # per message, in [0, 1]
    bit_rate: jax.Array = 2400.0  # bit/s, > 0
    max_range: jax.Array = 3500.0  # m, > 0; no delivery beyond
    gc_pos: jax.Array = dataclasses.field(
        default_factory=lambda: jnp.zeros(3, jnp.float32))  # m, the USV at the surface

    def validate(self) -> LinkParams:
        """Host-side check; returns ``self``. Raises ``ValueError`` naming the field."""
        for field in dataclasses.fields(self):
            value = np.asarray(getattr(self, field.name), np.float64)
            if not np.all(np.isfinite(value)):
                fail("LinkParams", field.name, value, "must be finite")
        loss = np.asarray(self.loss_prob)
        if np.any((loss < 0) | (loss > 1)):
            fail("LinkParams", "loss_prob", loss, "must be in [0, 1]")
        for name in ("sound_speed", "bit_rate", "max_range"):
            if np.any(np.asarray(getattr(self, name)) <= 0):
                fail("LinkParams", name, getattr(self, name), "must be > 0")
        if np.any(np.asarray(self.processing_delay) < 0):
            fail("LinkParams", "processing_delay", self.processing_delay, "must be >= 0")
        if np.shape(self.gc_pos)[-1:] != (3,):
            fail("LinkParams", "gc_pos", self.gc_pos, "must be a position [3] in m")
        return self


NEVER_STEP = np.iinfo(np.int32).max


def fault_steps(num_agents: int, schedule: Any = ()) -> np.ndarray:
    """Host-side: ``((auv, step), ...)`` -> int32 ``[N]`` failure step per AUV (NEVER_STEP: none).

    AUV ``auv`` fails at the start of decision step ``step``; raises ``ValueError`` naming
    ``fault_schedule`` for malformed pairs or indices outside ``[0, N)``.
    """
    steps = np.full(num_agents, NEVER_STEP, np.int64)
    for entry in schedule:
        if (not isinstance(entry, tuple | list) or len(entry) != 2
                or not all(is_int(x) for x in entry) or entry[1] < 0
                or not 0 <= entry[0] < num_agents):
            fail("HSARLParams", "fault_schedule", schedule,
                  f"must be (auv index in [0, {num_agents}), step >= 0) integer pairs")
        steps[entry[0]] = min(steps[entry[0]], entry[1])
    return steps.astype(np.int32)


@struct.dataclass
class HSARLParams:
    """Dynamic parameters of :class:`HSARLWrapper` (sweep them without recompiling)."""

    env: EnvParams
    fault_step: jax.Array  # [N] int32 decision step at which each AUV fails (see fault_steps)
    link: LinkParams = dataclasses.field(default_factory=LinkParams)
    fault_hazard: jax.Array = 0.0  # per alive AUV and decision step, in [0, 1]
    #: AUVs that fail in each episode, drawn at reset: which ones uniformly without replacement,
    #: when uniformly in the decision steps ``[failure_window[0], failure_window[1])``
    num_failures: jax.Array = 0  # int32 []
    failure_window: jax.Array = dataclasses.field(
        default_factory=lambda: jnp.asarray([0, 1], jnp.int32))  # int32 [2]

    def validate(self) -> HSARLParams:
        """Host-side check of all three parts; returns ``self``."""
        self.env.validate()
        self.link.validate()
        hazard = np.asarray(self.fault_hazard, np.float64)
        if np.any(~np.isfinite(hazard) | (hazard < 0) | (hazard > 1)):
            fail("HSARLParams", "fault_hazard", hazard, "must be in [0, 1]")
        if np.any(np.asarray(self.num_failures) < 0):
            fail("HSARLParams", "num_failures", self.num_failures, "must be >= 0")
        window = np.asarray(self.failure_window)
        if window.shape[-1:] != (2,) or np.any(window[..., 0] < 0) or np.any(
                window[..., 1] <= window[..., 0]):
            fail("HSARLParams", "failure_window", window,
                  "must be decision steps (low, high) with 0 <= low < high")
        return self
