"""Reward of Eq. 24-28 with the reshaping term of Eq. 29-30.

``R_i = alpha r_track + beta r_collision + delta r_current + gamma r_velocity`` (Eq. 24) and, with
reshaping on, ``Re_i = R_i + w_phi phi_i`` (Eq. 30). One optional term that is not the paper's,
:func:`precision_reward` (weight ``w_precision``, 0 by default), rewards the last metres. Divisions by speeds carry ``speed_eps``
(m/s), so a vehicle or target at rest gives a finite reward. Dead AUVs get zero reward and are
ignored by the others' collision terms.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxauv.env.types import EnvParams


def _norm(x: jnp.ndarray) -> jnp.ndarray:
    return jnp.sqrt(jnp.sum(jnp.square(x), axis=-1) + 1e-12)


def pairwise_distances(pos: jnp.ndarray) -> jnp.ndarray:
    """``[N, N]`` Euclidean distances in m (0 on the diagonal)."""
    diff = pos[:, None, :] - pos[None, :, :]
    return jnp.sqrt(jnp.sum(jnp.square(diff), axis=-1) + 1e-12) * (1.0 - jnp.eye(pos.shape[0]))


def tracking_reward(distance: jnp.ndarray, params: EnvParams) -> jnp.ndarray:
    """Eq. 25: ``-omega_1 |d - d_be| / d_be`` for each AUV's distance to its target."""
    best = params.best_track_distance
    return -params.omega_track * jnp.abs(distance - best) / best


def precision_reward(distance: jnp.ndarray, params: EnvParams) -> jnp.ndarray:
    """Not in the paper: ``exp(-(d - d_be)^2 / (2 sigma^2))``, a bump of height 1 and width
    ``sigma = params.precision_width`` (5 m, the tracking tolerance) at the best tracking
    distance. Eq. 25 pays only 1/80 per metre of error, so the last few metres, which decide the
    tracking accuracy, are worth almost nothing against the other terms; this term makes them
    count. Weighted by ``params.w_precision`` (0 in the paper's reward, the default)."""
    error = distance - params.best_track_distance
    return jnp.exp(-0.5 * jnp.square(error / params.precision_width))


def collision_reward(auv_distances: jnp.ndarray, same_formation: jnp.ndarray,
                     alive: jnp.ndarray, params: EnvParams, mode: str) -> jnp.ndarray:
    """Eq. 26 and two variants, summed over the other live AUVs.

    * ``"all_pairs"``: the literal Eq. 26, every pair pulled toward ``d_be``. No swarm of more than
      four can satisfy it when formations follow different targets.
    * ``"formation"`` (default): formation-mates pulled toward ``d_be`` as in Eq. 26; AUVs of other
      formations only penalised when closer than ``d_be``, by ``(d_be - d) / d_be``.
    * ``"repulsive"``: every pair penalised only when closer than ``d_be``.
    """
    best = params.best_auv_distance
    n = auv_distances.shape[0]
    others = (1.0 - jnp.eye(n)) * alive[None, :]
    attract = jnp.abs(auv_distances - best) / best
    repel = jnp.maximum(best - auv_distances, 0.0) / best
    if mode == "all_pairs":
        terms = attract
    elif mode == "formation":
        terms = jnp.where(same_formation, attract, repel)
    elif mode == "repulsive":
        terms = repel
    else:
        raise ValueError(f"collision_mode={mode!r} must be 'formation', 'all_pairs' or 'repulsive'")
    return -params.omega_collision * jnp.sum(terms * others, axis=1)


def current_stability_reward(vel: jnp.ndarray, prev_vel: jnp.ndarray,
                             params: EnvParams) -> jnp.ndarray:
    """Eq. 27: ``-omega_3 |v_cur - v_pre| / (|v_pre| + eps)``."""
    return -params.omega_current * _norm(vel - prev_vel) / (_norm(prev_vel) + params.speed_eps)


def velocity_matching_reward(vel: jnp.ndarray, target_vel: jnp.ndarray,
                             params: EnvParams) -> jnp.ndarray:
    """Eq. 28: ``-omega_4 |v_auv - v_target| / (|v_target| + eps)``."""
    return -params.omega_velocity * _norm(vel - target_vel) / (_norm(target_vel) + params.speed_eps)


def reshaping_term(pos: jnp.ndarray, vel: jnp.ndarray, target_pos: jnp.ndarray,
                   params: EnvParams) -> jnp.ndarray:
    """Eq. 29: cosine of the angle between the AUV's velocity and the direction to its target."""
    to_target = target_pos - pos
    return jnp.sum(to_target * vel, axis=-1) / (_norm(to_target) * (_norm(vel) + params.speed_eps))


def compute(params: EnvParams, collision_mode: str, auv_pos: jnp.ndarray, auv_vel: jnp.ndarray,
            auv_prev_vel: jnp.ndarray, target_pos: jnp.ndarray, target_vel: jnp.ndarray,
            assignment: jnp.ndarray, alive: jnp.ndarray) -> tuple[jnp.ndarray, dict]:
    """Per-AUV reward ``[N]`` and its terms (each ``[N]``, already weighted by Eq. 24's weights).

    Args:
        auv_pos, auv_vel, auv_prev_vel: ``[N, 3]`` (m, m/s) after the step, and velocity before it.
        target_pos, target_vel: ``[M, 3]``.
        assignment: int32 ``[N]`` target index of each AUV.
        alive: bool ``[N]``.
    """
    my_target_pos = target_pos[assignment]
    my_target_vel = target_vel[assignment]
    same_formation = assignment[:, None] == assignment[None, :]
    terms = {
        "track": params.w_track * tracking_reward(_norm(auv_pos - my_target_pos), params),
        "collision": params.w_collision * collision_reward(
            pairwise_distances(auv_pos), same_formation, alive, params, collision_mode),
        "current": params.w_current * current_stability_reward(auv_vel, auv_prev_vel, params),
        "velocity": params.w_velocity * velocity_matching_reward(auv_vel, my_target_vel, params),
        "reshape": params.reshape_weight * reshaping_term(auv_pos, auv_vel, my_target_pos, params),
        "precision": params.w_precision * precision_reward(_norm(auv_pos - my_target_pos),
                                                           params),
    }
    total = sum(terms.values())
    return jnp.where(alive, total, 0.0), terms
