"""Sonar-based observations ``s_i = (eta_i, phi_i, o_i)`` (paper Sec. III-C), with an
egocentric block of the same measurements in front.

One AUV's observation is a float32 vector of named blocks, described once by
:class:`ObservationLayout` (``layout.slice(name)``; code that reads observations uses it and
never hard-codes offsets). N AUVs, M targets, ``K = ceil(N / M) - 1`` formation-mate slots:

================  ========  ========================================================  =========
block             size      content                                                   layout
================  ========  ========================================================  =========
``ego_target``    11        the own (assigned) target as measured by the own sonar:   egocentric
                            relative position / 100 m (3) and relative velocity /
                            1 m/s (3), both clipped to +-10; the signed distance
                            error ``(d - d_be) / 10 m`` clipped to +-10 (1); the unit
                            bearing (3); detected flag (1). All zero when undetected
``ego_limits``    2         own maximum speed / 2.5 m/s, own acceleration from rest   egocentric
                            (max thrust / mass) / 1 m/s^2: drawn per vehicle, not
                            otherwise observable
``ego_mates``     4 K       per formation-mate slot (the same-formation AUVs in       egocentric
                            index order, first K): measured relative position /
                            100 m clipped to +-10 (3), present-and-detected flag (1)
``own``           11        ``eta``: position / 1 km (3), velocity / 2.5 m/s (3),     both
                            water velocity at own position / 2.5 m/s (3, ADCP),
                            remaining energy fraction (1), episode time fraction (1)
``targets``       8 M       ``phi``: per target relative position / 1 km (3),         both
                            relative velocity / 2.5 m/s (3), detected (1),
                            is-my-target (1)
``auvs``          8 (N-1)   ``phi``: per other AUV (index order, self skipped)        both
                            relative position (3), relative velocity (3), detected
                            (1), same-formation flag (1)
``echo_targets``  M         ``kappa``: echo signal excess / 50 dB; 0 if undetected    both
``echo_auvs``     N - 1     ``sigma``: the same for the other AUVs                    both
================  ========  ========================================================  =========

``EnvConfig.observation`` picks the layout: ``"egocentric"`` (default) or ``"paper"`` (Sec.
III-C literally, the last five blocks, ``11 + 9 M + 9 (N - 1)``). The egocentric blocks add
nothing the sonar does not measure: the same noisy echoes, re-expressed at the scale of the task
(a 5 m error is 0.05 there, 0.005 at the paper's 1 km scale) and picked out by the is-my-target
and same-formation flags the paper's layout already carries, so the policy needs no search over
M blocks to find its own target. An undetected target or mate stays hidden (zeros).

A detected echo gives a relative position and (Doppler) velocity with range and radial-velocity
errors along the line of sight that shrink with signal excess: sigma = sigma_0 10^(-EM / 20),
sigma_0 (at EM = 0 dB) from :class:`~jaxauv.env.types.EnvParams`. Undetected entries are zero
with flag 0. Dead AUVs are neither heard nor hear.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxauv.env import sonar
from jaxauv.env.types import OBSERVATION_LAYOUTS as LAYOUTS
from jaxauv.env.types import EnvParams, EnvState

POSITION_SCALE = 1000.0  # m: the paper's normalised distance unit (tracking accuracy 0.005 = 5 m)
VELOCITY_SCALE = 2.5  # m/s: top speed of the fastest AUV class
ECHO_SCALE = 50.0  # dB
EGO_POSITION_SCALE = 100.0  # m: egocentric relative positions (5 m = 0.05)
EGO_VELOCITY_SCALE = 1.0  # m/s
EGO_ERROR_SCALE = 10.0  # m: the signed distance error (d - d_be)
EGO_CLIP = 10.0  # egocentric features are clipped to +-10 (1 km away, 10 m/s)
ACCELERATION_SCALE = 1.0  # m/s^2
OWN_FIELDS = 11
TARGET_FIELDS = 8
AUV_FIELDS = 8
EGO_TARGET_FIELDS = 11
EGO_LIMIT_FIELDS = 2
EGO_MATE_FIELDS = 4


@dataclasses.dataclass(frozen=True)
class ObservationLayout:
    """Where each named block sits in one AUV's observation vector (static, hashable).

    Attributes:
        num_agents, num_targets: N and M.
        mode: ``"egocentric"`` (egocentric blocks in front of the paper's) or ``"paper"``.

    ``blocks`` maps each block name to ``(start, size)`` in order; ``slice(name)`` indexes it;
    ``size`` is the vector length; ``mate_slots`` is K. Within a block, per-entity fields are
    contiguous (``obs[..., layout.slice("targets")].reshape(..., M, 8)``).
    """

    num_agents: int
    num_targets: int
    mode: str = "egocentric"

    def __post_init__(self) -> None:
        if self.mode not in LAYOUTS:
            raise ValueError(f"observation={self.mode!r} is invalid: must be one of {LAYOUTS}")

    @property
    def mate_slots(self) -> int:
        """K = ceil(N / M) - 1: the formation-mates of a balanced assignment's largest formation."""
        return math.ceil(self.num_agents / self.num_targets) - 1

    @property
    def blocks(self) -> dict[str, tuple[int, int]]:
        n, m = self.num_agents, self.num_targets
        sizes = [("own", OWN_FIELDS), ("targets", TARGET_FIELDS * m),
                 ("auvs", AUV_FIELDS * (n - 1)), ("echo_targets", m), ("echo_auvs", n - 1)]
        if self.mode == "egocentric":
            sizes = [("ego_target", EGO_TARGET_FIELDS), ("ego_limits", EGO_LIMIT_FIELDS),
                     ("ego_mates", EGO_MATE_FIELDS * self.mate_slots)] + sizes
        out, start = {}, 0
        for name, size in sizes:
            out[name] = (start, size)
            start += size
        return out

    @property
    def size(self) -> int:
        start, size = list(self.blocks.values())[-1]
        return start + size

    def slice(self, name: str) -> slice:
        """The index range of block ``name`` (``KeyError`` naming the blocks if unknown)."""
        if name not in self.blocks:
            raise KeyError(f"no observation block {name!r} in the {self.mode} layout: "
                           f"{list(self.blocks)}")
        start, size = self.blocks[name]
        return slice(start, start + size)


def obs_dim(num_agents: int, num_targets: int, mode: str = "egocentric") -> int:
    """Length of one AUV's observation vector."""
    return ObservationLayout(num_agents, num_targets, mode).size


def drop_diagonal(pairs: jnp.ndarray) -> jnp.ndarray:
    """``[N, N, ...] -> [N, N-1, ...]`` without the ``i == k`` entries, by slicing (no gather).

    Row-major, the diagonal entries are every (N+1)-th element from the first; dropping the first
    element leaves N-1 rows of N+1 whose last entry is the next diagonal one.
    """
    n = pairs.shape[0]
    rest = pairs.shape[2:]
    flat = pairs.reshape(n * n, *rest)[1:]
    return flat.reshape(n - 1, n + 1, *rest)[:, :n].reshape(n, n - 1, *rest)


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

    Sensor noise needs hundreds of draws per step, and threefry spends 20 rounds on each 32-bit
    word. Unlike XLA's RngBitGenerator keys, this stays identical under ``vmap`` (batch-size
    invariant). Normals come from the inverse CDF rather than Box-Muller: XLA's CPU ``cos`` is
    scalar code, while the ``erfinv`` polynomial vectorises.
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
    # 10^(-EM/20), written as an exp: XLA's CPU power function is far costlier than its exp
    scale = jnp.exp(-jnp.maximum(signal_excess, 0.0) * (np.log(10.0) / 20.0))
    noise = hashed_normals(key, (2, *signal_excess.shape)) * scale
    # The line of sight rel_pos / distance folded into one factor per pair: broadcasts over the
    # 3 components cost more on CPU than the arithmetic per pair.
    seen = detected.astype(jnp.float32)
    range_factor = seen * (1.0 + params.position_noise_m * noise[0] / distance)
    doppler = seen * params.velocity_noise_ms * noise[1] / distance
    return (rel_pos * range_factor[..., None],
            rel_vel * seen[..., None] + rel_pos * doppler[..., None])


def _clip(x: jnp.ndarray) -> jnp.ndarray:
    return jnp.clip(x, -EGO_CLIP, EGO_CLIP)


def egocentric_blocks(pos_t: jnp.ndarray, vel_t: jnp.ndarray, det_t: jnp.ndarray,
                      pos_a: jnp.ndarray, det_a: jnp.ndarray, same: jnp.ndarray,
                      state: EnvState, params: EnvParams, mate_slots: int) -> jnp.ndarray:
    """The ``ego_target``, ``ego_limits`` and ``ego_mates`` blocks, ``[N, 13 + 4 K]``, from the
    sonar measurements (``pos_t``/``vel_t`` ``[N, M, 3]`` relative to each AUV, zero where
    undetected; ``pos_a [N, N-1, 3]``) and the assignment flags the observation carries."""
    n, m = pos_t.shape[:2]
    mine = jax.nn.one_hot(state.assignment, m, dtype=jnp.float32)  # [N, M]
    rel = jnp.einsum("nm,nmc->nc", mine, pos_t)  # measured; zero when undetected
    rel_vel = jnp.einsum("nm,nmc->nc", mine, vel_t)
    seen = jnp.sum(mine * det_t, -1)  # 1.0 / 0.0
    distance = _distance(rel)
    error = (distance - params.best_track_distance) / EGO_ERROR_SCALE
    target = jnp.concatenate([
        _clip(rel / EGO_POSITION_SCALE), _clip(rel_vel / EGO_VELOCITY_SCALE),
        (seen * _clip(error))[:, None], rel / distance[:, None] * seen[:, None], seen[:, None]],
        -1)
    limits = jnp.stack([state.attrs.max_speed / VELOCITY_SCALE,
                        state.attrs.acceleration / ACCELERATION_SCALE], -1)
    if mate_slots == 0:
        return jnp.concatenate([target, limits], -1)
    # the j-th detected formation-mate in index order fills slot j
    mate = same * det_a  # [N, N-1]
    rank = jnp.cumsum(mate, -1) - 1.0
    pick = mate[..., None] * (rank[..., None] == jnp.arange(mate_slots))  # [N, N-1, K]
    mates = jnp.concatenate([_clip(jnp.einsum("nkj,nkc->njc", pick, pos_a) / EGO_POSITION_SCALE),
                             jnp.sum(pick, 1)[..., None]], -1)  # [N, K, 4]
    return jnp.concatenate([target, limits, mates.reshape(n, -1)], -1)


def sense(key: jax.Array, state: EnvState, params: EnvParams, water_velocity: jnp.ndarray,
          episode_length: int, layout: ObservationLayout) -> tuple[jnp.ndarray, dict]:
    """Observations ``[N, layout.size]`` and the raw detections (for ``info``)."""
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
    blocks = [own, targets.reshape(n, -1), others.reshape(n, -1), kappa, sigma]
    if layout.mode == "egocentric":
        blocks.insert(0, egocentric_blocks(pos_t, vel_t, det_t.astype(jnp.float32), pos_a,
                                           det_a.astype(jnp.float32), same, state, params,
                                           layout.mate_slots))
    obs = jnp.concatenate(blocks, -1)
    return obs.astype(jnp.float32), {"detected_targets": det_t, "detected_auvs": det_a,
                                     "echo_targets_db": em_t, "echo_auvs_db": em_a}
