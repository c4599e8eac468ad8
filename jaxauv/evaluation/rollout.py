"""The one episode loop of jaxauv (:func:`rollout`, its record :data:`RECORD_FIELDS`) and three
reference policies: random, axis pursuit and a scripted tracking controller (the non-learning
baseline of the evaluation)."""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from jaxauv.env.dynamics import ACTION_DIRECTIONS, NUM_ACTIONS, STAY
from jaxauv.env.reward import pairwise_distances
from jaxauv.env.tracking import TrackingEnv
from jaxauv.env.types import EnvParams, EnvState
from jaxauv.hierarchy import tracking_state

#: ``policy(key, obs [N, obs_dim], state) -> int32 actions [N]``
Policy = Callable[[jax.Array, jnp.ndarray, EnvState], jnp.ndarray]


#: The episode record (:func:`rollout`; :func:`jaxauv.evaluation.evaluate.record_episodes` adds the leading
#: ``E``). Step ``t`` holds the state *after* the ``t``-th decision (``t = 0 .. T-1``) and the
#: actions taken in it; ``initial_*`` is the reset row (the state before the first decision).
#: ``E`` environments, ``T`` steps, ``N`` AUVs, ``M`` targets.
RECORD_FIELDS: dict[str, str] = {
    "auv_pos": "float32 [E, T, N, 3] AUV positions, m (z up, surface z = 0)",
    "auv_vel": "float32 [E, T, N, 3] AUV ground velocities, m/s",
    "target_pos": "float32 [E, T, M, 3] target positions, m",
    "target_vel": "float32 [E, T, M, 3] target velocities, m/s",
    "actions": "int32 [E, T, N] actions taken (0-5 thrust along an axis, 6 stay)",
    "distance": "float32 [E, T, N] distance of each AUV to its assigned target, m",
    "velocity_difference": "float32 [E, T, N] |v_auv - v_target| for the assigned target, m/s",
    "energy": "float32 [E, T, N] energy remaining after the step, J",
    "energy_used": "float32 [E, T, N] energy drawn in the step, J",
    "reward": "float32 [E, T, N] reward of the step (Eq. 24-30, environment units)",
    "assignment": "int32 [E, T, N] assigned target index: AUVs sharing it form a formation",
    "alive": "bool [E, T, N] AUV alive",
    "initial_auv_pos": "float32 [E, N, 3] AUV positions at reset, m",
    "initial_auv_vel": "float32 [E, N, 3] AUV velocities at reset, m/s",
    "initial_target_pos": "float32 [E, M, 3] target positions at reset, m",
    "initial_target_vel": "float32 [E, M, 3] target velocities at reset, m/s",
    "initial_energy": "float32 [E, N] energy at reset, J",
    "initial_assignment": "int32 [E, N] assignment at reset",
    "initial_alive": "bool [E, N] AUV alive at reset",
    "initial_distance": "float32 [E, N] distance to the assigned target at reset, m",
}
#: what an HSARL environment (:class:`jaxauv.hierarchy.HSARLWrapper`) adds to the record, per step
HSARL_RECORD_FIELDS: dict[str, str] = {
    "messages_sent": "int32 [E, T] acoustic messages sent",
    "messages_lost": "int32 [E, T] messages lost (channel, range, dead receiver)",
    "bytes_sent": "float32 [E, T] bytes sent",
    "gc_staleness_mean": "float32 [E, T] mean age of the global controller's records, s",
    "lc_staleness_mean": "float32 [E, T] mean age of each AUV's record at its LC, s",
    "replanned": "bool [E, T] the global controller re-planned the formations",
    "coverage": "bool [E, T] every target held by an alive AUV",
}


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


def _unit(x: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Unit vectors and norms of ``x [..., 3]`` (norm regularised by 1e-6 m)."""
    norm = jnp.sqrt(jnp.sum(jnp.square(x), axis=-1) + 1e-12) + 1e-6
    return x / norm[..., None], norm


def desired_velocity(state: EnvState, params: EnvParams, approach_gain: float,
                     spacing_gain: float) -> jnp.ndarray:
    """Velocity ``[N, 3]`` in m/s the scripted controller steers each AUV toward.

    ``v_target + clip(k_a (d - d_be), +-v_max) r_hat + k_s sum_j max(d_ae - d_ij, 0) e_ij``,
    limited to the AUV's maximum speed ``v_max``: the assigned target's velocity (matched once on
    station), a radial term that closes (or opens) the distance ``d`` to the best tracking
    distance ``d_be`` (``params.best_track_distance``) along the unit vector ``r_hat`` toward the
    target, and a repulsion from every other live AUV ``j`` closer than the best inter-AUV
    distance ``d_ae`` (``params.best_auv_distance``), along the unit vector ``e_ij`` from ``j``
    to ``i``. Gains ``k_a``, ``k_s`` in 1/s.
    """
    toward, distance = _unit(state.target_pos[state.assignment] - state.auv_pos)
    max_speed = state.attrs.max_speed[:, None]
    radial = jnp.clip(approach_gain * (distance - params.best_track_distance)[:, None],
                      -max_speed, max_speed)
    away, _ = _unit(state.auv_pos[:, None] - state.auv_pos[None])  # [N, N, 3], i from j
    others = (1.0 - jnp.eye(state.auv_pos.shape[0])) * state.alive[None, :]
    overlap = jnp.maximum(params.best_auv_distance - pairwise_distances(state.auv_pos), 0.0)
    repel = spacing_gain * jnp.sum((overlap * others)[..., None] * away, axis=1)
    desired = state.target_vel[state.assignment] + radial * toward + repel
    direction, speed = _unit(desired)
    return direction * jnp.minimum(speed, state.attrs.max_speed)[:, None]


def scripted_policy(env: TrackingEnv, params: EnvParams, approach_gain: float = 0.5,
                    spacing_gain: float = 0.05) -> Policy:
    """Scripted tracking controller: the non-learning reference of the evaluation.

    Uses the true state (no sonar). Each decision it

    1. computes the desired velocity of :func:`desired_velocity`: approach the assigned target
       to the best tracking distance (``params.best_track_distance``, 80 m), match the target's
       velocity there, and repel from other AUVs closer than ``params.best_auv_distance``;
    2. predicts the velocity each of the seven actions would leave after one decision in the
       linear still-water model: ``v_a = v e^{-D dt} + g e_a`` with damping ``D``, decision
       interval ``dt``, thrust direction ``e_a`` (zero for ``stay``) and the speed one decision
       of full thrust adds, ``g = a (1 - e^{-D dt}) / D`` (``a`` the AUV's acceleration),
       limited to the AUV's maximum speed; drag and current are left out;
    3. takes the action whose predicted velocity lies nearest the desired one. Away from the
       speed limit this is the thrust direction that best matches the desired change
       ``dv = v_desired - v e^{-D dt}`` (largest ``dv . e_a``), or ``stay`` when that component
       is below ``g / 2``; at the speed limit it keeps thrusting where a pure direction match
       would coast every other step across a diagonal.

    Only the seven discrete actions are used, as for the learned policies.

    Args:
        env: the environment (its decision interval).
        params: parameters (best distances, damping).
        approach_gain: ``k_a`` in 1/s, radial speed per metre of distance error.
        spacing_gain: ``k_s`` in 1/s, repulsion speed per metre of spacing deficit.
    """
    dt = env.env_config.decision_dt

    def policy(key, obs, state):
        decay = jnp.exp(-params.damping * dt)
        coast = state.auv_vel * decay  # [N, 3] after a stay decision
        gain = state.attrs.acceleration * (1.0 - decay) / params.damping  # [N] m/s
        predicted = coast[:, None] + gain[:, None, None] * ACTION_DIRECTIONS[None]  # [N, 7, 3]
        direction, speed = _unit(predicted)
        predicted = direction * jnp.minimum(speed, state.attrs.max_speed[:, None])[..., None]
        desired = desired_velocity(state, params, approach_gain, spacing_gain)
        error = jnp.sum(jnp.square(predicted - desired[:, None]), axis=-1)  # [N, 7]
        return jnp.argmin(error, axis=-1).astype(jnp.int32)

    return policy


def rollout(env: TrackingEnv, params: EnvParams, policy: Policy, key: jax.Array,
            num_steps: int | None = None) -> dict[str, jax.Array]:
    """Run one episode (no auto-reset) and record it: the one episode record of jaxauv.

    Every episode jaxauv runs for a metric or a picture comes from this loop: the trainer's final
    evaluation, :func:`jaxauv.evaluation.evaluate.record_episodes` (``jaxauv evaluate``, vmapped),
    the resilience sweep and, through ``record.npz``, the renderer and the notebooks.

    Keys: ``split(key)`` gives the reset key (the one :func:`jaxauv.env.render.episode_current_sampler`
    re-runs the current from) and the key of the steps; step ``t`` splits its key into the
    policy's and the environment's. ``env`` may be a :class:`TrackingEnv` or an
    :class:`jaxauv.hierarchy.HSARLWrapper` (the policy gets the tracking task's state either way).

    Returns the fields of :data:`RECORD_FIELDS` (without the leading ``E``): per step
    ``[T, ...]`` (step ``t`` the state after decision ``t``) and the reset row ``initial_*``;
    under HSARL also :data:`HSARL_RECORD_FIELDS`. Jit it with
    ``jax.jit(rollout, static_argnums=(0, 2, 4))`` or wrap it.
    """
    steps = env.env_config.episode_length if num_steps is None else num_steps
    k_reset, k_run = jax.random.split(key)
    obs, state = env.reset(k_reset, params)

    def body(carry, k):
        obs, state = carry
        k_act, k_env = jax.random.split(k)
        actions = jnp.asarray(policy(k_act, obs, tracking_state(state)), jnp.int32)
        obs, state, reward, _, info = env.step(k_env, state, actions, params)
        es = tracking_state(state)
        out = {"auv_pos": es.auv_pos, "auv_vel": es.auv_vel, "target_pos": es.target_pos,
               "target_vel": es.target_vel, "reward": reward}
        out.update({name: info[name] for name in ("actions", "distance", "velocity_difference",
                                                   "energy", "energy_used", "assignment",
                                                   "alive")})
        out.update({name: info[name] for name in HSARL_RECORD_FIELDS if name in info})
        return (obs, state), out

    _, record = jax.lax.scan(body, (obs, state), jax.random.split(k_run, steps))
    start = tracking_state(state)
    record.update(
        initial_auv_pos=start.auv_pos, initial_auv_vel=start.auv_vel,
        initial_target_pos=start.target_pos, initial_target_vel=start.target_vel,
        initial_energy=start.energy, initial_assignment=start.assignment,
        initial_alive=start.alive,
        initial_distance=jnp.linalg.norm(start.auv_pos - start.target_pos[start.assignment],
                                         axis=-1))
    return record
