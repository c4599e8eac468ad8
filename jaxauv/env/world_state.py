"""The true global state of one environment, for centralised critics.

A centralised critic may condition on privileged information during training (centralised
training, decentralised execution). JaxMARL's environments offer such a compact *world state*
beside the per-agent observations for MAPPO; Yu et al. (2022) call the environment-provided
state "EP" and recommend concatenating it with each agent's own observation ("AS"). This is
that state for the tracking task, from the simulator's ground truth (no sonar noise, nothing
hidden), float32 at the observation's scales:

============  ==========  ==============================================================
block         size        content
============  ==========  ==============================================================
AUVs          N x 8       position / 1 km (3), velocity / 2.5 m/s (3), alive (1),
                          remaining energy fraction (1)
assignment    N x M       one-hot of the target each AUV tracks (its formation)
targets       M x 6       position / 1 km (3), velocity / 2.5 m/s (3)
============  ==========  ==============================================================

``W = N (8 + M) + 6 M``: 52 for 4v2, 168 for 12v4, against ``N`` observations of
``obs_dim`` values each (2,004 for 12v4) in the concatenation of all observations.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxauv.env.observation import POSITION_SCALE, VELOCITY_SCALE
from jaxauv.env.types import EnvState


def world_state_dim(num_agents: int, num_targets: int) -> int:
    """``W``, the size of :func:`world_state` for ``N`` AUVs and ``M`` targets."""
    return num_agents * (8 + num_targets) + 6 * num_targets


def world_state(state: EnvState) -> jax.Array:
    """The world state ``[..., W]`` of a (possibly batched) :class:`EnvState`."""
    m = state.target_pos.shape[-2]
    energy = state.energy / jnp.maximum(state.attrs.energy_capacity, 1.0)
    auvs = jnp.concatenate([state.auv_pos / POSITION_SCALE, state.auv_vel / VELOCITY_SCALE,
                            state.alive[..., None].astype(jnp.float32), energy[..., None],
                            jax.nn.one_hot(state.assignment, m, dtype=jnp.float32)], -1)
    targets = jnp.concatenate([state.target_pos / POSITION_SCALE,
                               state.target_vel / VELOCITY_SCALE], -1)
    batch = auvs.shape[:-2]
    return jnp.concatenate([auvs.reshape(*batch, -1), targets.reshape(*batch, -1)], -1)
