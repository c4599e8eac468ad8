"""Jitted single-episode rollouts and two reference policies (random, axis pursuit)."""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from jaxauv.env.dynamics import ACTION_DIRECTIONS, NUM_ACTIONS, STAY
from jaxauv.env.tracking import TrackingEnv
from jaxauv.env.types import EnvParams, EnvState

#: ``policy(key, obs [N, obs_dim], state) -> int32 actions [N]``
Policy = Callable[[jax.Array, jnp.ndarray, EnvState], jnp.ndarray]


def random_policy(env: TrackingEnv) -> Policy:
    """Uniformly random actions."""
    return lambda key, obs, state: jax.random.randint(key, (env.num_agents,), 0, NUM_ACTIONS)


def pursuit_policy(env: TrackingEnv, stop_distance: float = 80.0) -> Policy:
    """Scripted reference: thrust along the axis of largest displacement toward the assigned
    target (from the true state), stay once within ``stop_distance`` m."""

    def policy(key, obs, state):
        offset = state.target_pos[state.assignment] - state.auv_pos
        best_axis = jnp.argmax(offset @ ACTION_DIRECTIONS[:STAY].T, axis=-1)
        close = jnp.linalg.norm(offset, axis=-1) <= stop_distance
        return jnp.where(close, STAY, best_axis).astype(jnp.int32)

    return policy


def rollout(env: TrackingEnv, params: EnvParams, policy: Policy, key: jax.Array,
            num_steps: int | None = None) -> dict:
    """Run one episode (no auto-reset) and return its trajectory.

    Returns a dict of arrays: ``auv_pos [T+1, N, 3]``, ``target_pos [T+1, M, 3]``, ``reward``,
    ``distance``, ``velocity_difference``, ``energy`` ``[T, N]``, ``actions`` int32 ``[T, N]``,
    ``assignment [N]``. Jit it with ``jax.jit(rollout, static_argnums=(0, 2, 4))`` or wrap.
    """
    steps = env.config.episode_length if num_steps is None else num_steps
    k_reset, k_run = jax.random.split(key)
    obs, state = env.reset(k_reset, params)

    def body(carry, k):
        obs, state = carry
        k_act, k_env = jax.random.split(k)
        actions = policy(k_act, obs, state)
        obs, state, reward, _, info = env.step(k_env, state, actions, params)
        out = {"auv_pos": state.auv_pos, "target_pos": state.target_pos, "reward": reward,
               "distance": info["distance"], "velocity_difference": info["velocity_difference"],
               "energy": state.energy, "actions": actions}
        return (obs, state), out

    _, traj = jax.lax.scan(body, (obs, state), jax.random.split(k_run, steps))
    traj["auv_pos"] = jnp.concatenate([state.auv_pos[None], traj["auv_pos"]])
    traj["target_pos"] = jnp.concatenate([state.target_pos[None], traj["target_pos"]])
    traj["assignment"] = state.assignment
    return traj
