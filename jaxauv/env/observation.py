"""Sonar-based observations ``s_i = (eta_i, phi_i, o_i)`` (paper Sec. III-C).

Layout of one AUV's observation vector (N AUVs, M targets), all float32:

==========================  =========  =========================================================
block                       size       content
==========================  =========  =========================================================
``eta`` own state           11         position / 1 km (3), velocity / 2.5 m/s (3), water velocity
                                       at own position / 2.5 m/s (3, from the vehicle's ADCP),
                                       remaining energy fraction (1), episode time fraction (1)
``phi`` targets             8 M        per target: relative position / 1 km (3), relative
                                       velocity / 2.5 m/s (3), detected flag (1), is-my-target (1)
``phi`` other AUVs          8 (N-1)    per other AUV (index order, self skipped): relative position
                                       (3), relative velocity (3), detected flag (1),
                                       same-formation flag (1)
``o = (kappa, sigma)``      M + N-1    echo signal excess / 50 dB from each target (kappa) and each
                                       other AUV (sigma); 0 when not detected
==========================  =========  =========================================================

``obs_dim = 11 + 9 M + 9 (N - 1)``. A detected echo gives a relative position and (Doppler)
velocity with range and radial-velocity errors along the line of sight that shrink with signal
excess: sigma = sigma_0 10^(-EM / 20), sigma_0 (at EM = 0 dB) from
:class:`~jaxauv.env.types.EnvParams`. Undetected entries are zero with flag 0.
Dead AUVs are neither heard nor hear.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxauv.env import sonar
from jaxauv.env.types import EnvParams, EnvState

POSITION_SCALE = 1000.0  # m: the paper's normalised distance unit (tracking accuracy 0.005 = 5 m)
VELOCITY_SCALE = 2.5  # m/s: top speed of the fastest AUV class
ECHO_SCALE = 50.0  # dB
OWN_DIM = 11


def obs_dim(num_agents: int, num_targets: int) -> int:
    """Length of one AUV's observation vector."""
    return OWN_DIM + 9 * num_targets + 9 * (num_agents - 1)


def drop_diagonal(pairs: jnp.ndarray) -> jnp.ndarray:
    """``[N, N, ...] -> [N, N-1, ...]`` without the ``i == k`` entries, by slicing (no gather).

    Row-major, the diagonal entries are every (N+1)-th element from the first; dropping the first
    element leaves N-1 rows of N+1 whose last entry is the next diagonal one.
    """
    n = pairs.shape[0]
    rest = pairs.shape[2:]
    flat = pairs.reshape(n * n, *rest)[1:]
    return flat.reshape(n - 1, n + 1, *rest)[:, :n].reshape(n, n - 1, *rest)


def formation_mask(obs: jnp.ndarray, num_agents: int) -> jnp.ndarray:
    """Who shares a formation, read back from observations ``[..., N, obs_dim]``.

    Returns bool ``[..., N, N]``: entry ``[i, k]`` is AUV i's same-formation flag for AUV k (True on
    the diagonal). This is the HSARL "local" critic scope (the AUVs of one local controller),
    recoverable from any stored observation without keeping the assignment.
    """
    n = num_agents
    m = (obs.shape[-1] - OWN_DIM - 9 * (n - 1)) // 9
    start = OWN_DIM + 8 * m
    blocks = obs[..., start:start + 8 * (n - 1)].reshape(*obs.shape[:-1], n - 1, 8)
    flags = blocks[..., 7] > 0.5  # [..., N, N-1]
    cols = np.arange(n)[None, :]
    rows = np.arange(n)[:, None]
    source = np.clip(cols - (cols > rows), 0, max(n - 2, 0))  # column k of row i -> slot
    full = jnp.take_along_axis(flags, jnp.broadcast_to(source, (*flags.shape[:-2], n, n)), -1) \
        if n > 1 else jnp.ones((*obs.shape[:-1], 1), bool)
    return jnp.where(np.eye(n, dtype=bool), True, full)


def _mix32(x: jnp.ndarray) -> jnp.ndarray:
    """MurmurHash3's 32-bit finaliser (Appleby 2008): a bijective avalanche mix of uint32."""
    x = x ^ (x >> 16)
    x = x * jnp.uint32(0x85EBCA6B)
    x = x ^ (x >> 13)
    x = x * jnp.uint32(0xC2B2AE35)
    return x ^ (x >> 16)


def uniform_bits_to_normal(bits: jnp.ndarray) -> jnp.ndarray:
    """uint32 hash words -> standard normals by the inverse CDF ``sqrt(2) erfinv(2u - 1)``.

    ``u`` is the top 23 bits plus a half step, ``(k + 0.5) / 2^23``: every value and ``2u - 1``
    are exact in float32, so ``|2u - 1| <= 1 - 2^-23`` and the normal is finite (``|z| < 5.3``).
    (With 24 bits the top value rounds to ``u = 1`` and ``erfinv(1) = inf``.)
    """
    u = ((bits >> 9).astype(jnp.float32) + 0.5) * (2.0 ** -23)
    return np.sqrt(2.0) * jax.lax.erf_inv(2.0 * u - 1.0)


def hashed_normals(key: jax.Array, shape: tuple[int, ...]) -> jnp.ndarray:
    """Standard normals that are a pure function of ``key``: two threefry words seed a counter-based
    hash, mapped to normals by :func:`uniform_bits_to_normal`.

    Sensor noise needs hundreds of draws per step; threefry spends 20 rounds on each 32-bit word
    and dominated the step time on CPU. Unlike XLA's RngBitGenerator keys, this stays identical
    under ``vmap`` (batch-size invariant). The inverse CDF replaced Box-Muller because XLA's CPU
    ``cos`` is scalar code, about 4x the cost of the vectorised ``erfinv`` polynomial here.
    """
    seed = jax.random.bits(key, (2,), jnp.uint32)
    count = int(np.prod(shape))
    counter = jnp.arange(count, dtype=jnp.uint32)
    bits = _mix32(_mix32(counter * jnp.uint32(0x9E3779B9) + seed[0]) ^ seed[1])
    return uniform_bits_to_normal(bits).reshape(shape)


def _distance(rel_pos: jnp.ndarray) -> jnp.ndarray:
    """``|rel_pos|`` in m over the last axis (kept positive so the line of sight is defined)."""
    # written out: a reduction over a minor axis of 3 costs more than these adds on CPU
    x, y, z = rel_pos[..., 0], rel_pos[..., 1], rel_pos[..., 2]
    return jnp.sqrt(x * x + y * y + z * z + 1e-6)


def _echo_measurements(key, rel_pos, rel_vel, distance, signal_excess, detected, params):
    """Noisy relative position / velocity of detected echoes; zero where undetected.

    Active sonar measures range (time of flight) and radial velocity (Doppler) with errors that
    grow as the echo weakens; a beamforming array resolves bearing far better, so it is taken as
    exact. Both errors therefore lie along the line of sight: two normals per echo.
    """
    # 10^(-EM/20), written as an exp: XLA's CPU power function costs ~8x its exp
    scale = jnp.exp(-jnp.maximum(signal_excess, 0.0) * (np.log(10.0) / 20.0))
    noise = hashed_normals(key, (2, *signal_excess.shape)) * scale
    # The line of sight rel_pos / distance folded into one factor per pair: broadcasts over the
    # 3 components cost more on CPU than the arithmetic per pair.
    seen = detected.astype(jnp.float32)
    range_factor = seen * (1.0 + params.position_noise_m * noise[0] / distance)
    doppler = seen * params.velocity_noise_ms * noise[1] / distance
    return (rel_pos * range_factor[..., None],
            rel_vel * seen[..., None] + rel_pos * doppler[..., None])


def sense(key: jax.Array, state: EnvState, params: EnvParams, water_velocity: jnp.ndarray,
          episode_length: int) -> tuple[jnp.ndarray, dict]:
    """Observations ``[N, obs_dim]`` and the raw detections (for ``info``)."""
    n, m = state.auv_pos.shape[0], state.target_pos.shape[0]
    key_t, key_a = jax.random.split(key)
    source = state.attrs.source_level[:, None]

    rel_t = state.target_pos[None] - state.auv_pos[:, None]  # [N, M, 3]
    relv_t = state.target_vel[None] - state.auv_vel[:, None]
    dist_t = _distance(rel_t)
    em_t = sonar.signal_excess_db(dist_t, source, params.target_strength_target, params)
    det_t = (em_t > 0) & state.alive[:, None]
    pos_t, vel_t = _echo_measurements(key_t, rel_t, relv_t, dist_t, em_t, det_t, params)
    mine = jax.nn.one_hot(state.assignment, m, dtype=jnp.float32)

    rel_a = drop_diagonal(state.auv_pos[None] - state.auv_pos[:, None])  # [N, N-1, 3]
    relv_a = drop_diagonal(state.auv_vel[None] - state.auv_vel[:, None])
    dist_a = _distance(rel_a)
    em_a = sonar.signal_excess_db(dist_a, source, params.target_strength_auv, params)
    det_a = (em_a > 0) & drop_diagonal(state.alive[:, None] & state.alive[None, :])
    pos_a, vel_a = _echo_measurements(key_a, rel_a, relv_a, dist_a, em_a, det_a, params)
    same = drop_diagonal(state.assignment[None] == state.assignment[:, None]).astype(jnp.float32)

    energy_fraction = state.energy / jnp.maximum(state.attrs.energy_capacity, 1.0)
    time_fraction = jnp.full((n,), state.step / episode_length, jnp.float32)
    own = jnp.concatenate([state.auv_pos / POSITION_SCALE, state.auv_vel / VELOCITY_SCALE,
                           water_velocity / VELOCITY_SCALE, energy_fraction[:, None],
                           time_fraction[:, None]], axis=-1)
    targets = jnp.concatenate([pos_t / POSITION_SCALE, vel_t / VELOCITY_SCALE,
                               det_t[..., None].astype(jnp.float32), mine[..., None]], axis=-1)
    others = jnp.concatenate([pos_a / POSITION_SCALE, vel_a / VELOCITY_SCALE,
                              det_a[..., None].astype(jnp.float32), same[..., None]], axis=-1)
    kappa = jnp.where(det_t, em_t, 0.0) / ECHO_SCALE
    sigma = jnp.where(det_a, em_a, 0.0) / ECHO_SCALE
    obs = jnp.concatenate([own, targets.reshape(n, -1), others.reshape(n, -1), kappa, sigma], -1)
    return obs.astype(jnp.float32), {"detected_targets": det_t, "detected_auvs": det_a,
                                     "echo_targets_db": em_t, "echo_auvs_db": em_a}
