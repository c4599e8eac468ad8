"""What the global controller plans over the AUVs it believes alive (formations, LC hosts) and
what the AUVs learn from it: beliefs, the critic's scope and the observations' target estimates."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from jaxauv.env import asma
from jaxauv.env.observation import POSITION_SCALE, VELOCITY_SCALE, ObservationLayout
from jaxauv.env.types import EnvState
from jaxauv.hierarchy.link import HSARLState, Records, TargetView
from jaxauv.hierarchy.params import CRITIC_SCOPES

# --- Assignment under failures ----------------------------------------------------------------------


def alive_assign(scores: jax.Array, alive: jax.Array, balanced: bool = False) -> jax.Array:
    """Exact score-maximising assignment of the *alive* AUVs, int32 ``[N]``.

    With A alive AUVs: if A >= M every target gets at least one alive AUV (and, if ``balanced``,
    formations of alive AUVs have floor(A/M) or ceil(A/M) members); if A < M, A distinct targets
    get one each (as many as possible), chosen by score. Subject to that, ``sum S`` over alive
    AUVs is maximal. Entries of dead AUVs are meaningless (callers mask them).

    Why not ``asma.assign`` with a low score for dead rows: its row shift makes a constant row
    cost nothing anywhere, so a dead AUV could fill a mandatory slot. Instead: a square matching
    (solved by ``asma.assign``, which on a square matrix is a max-weight perfect matching) over
    K copies of each target (K = ceil(N/M) if balanced else N-M+1) and padding rows. An alive AUV
    on copy k of target j weighs ``S[i, j]`` plus a bonus ``P`` for k = 0 (unbalanced: covering
    a target) or minus ``k P`` (balanced: a convex size penalty, least for balanced sizes); dead
    and padding rows weigh 0 everywhere. ``P = N (max S - min S) + 1`` exceeds any score gain, so
    coverage / balance come first.

    Args:
        scores: float ``[N, M]``, N >= M >= 1, finite.
        alive: bool ``[N]``.
        balanced: also balance the formation sizes of alive AUVs.
    """
    scores = jnp.asarray(scores, jnp.float32)
    n, m = scores.shape
    copies = -(-n // m) if balanced else n - m + 1
    size = m * copies
    copy = jnp.arange(size) // m
    bonus_unit = n * (jnp.max(scores) - jnp.min(scores)) + 1.0
    bonus = (-copy * bonus_unit) if balanced else jnp.where(copy == 0, bonus_unit, 0.0)
    weights = jnp.where(alive[:, None], scores[:, jnp.arange(size) % m] + bonus[None], 0.0)
    weights = jnp.concatenate([weights, jnp.zeros((size - n, size), jnp.float32)], axis=0)
    return (asma.assign(weights)[:n] % m).astype(jnp.int32)


def assignment_scores(rule: str, records: Records, targets: TargetView,
                      state: EnvState) -> tuple[jax.Array, bool]:
    """Score matrix ``[N, M]`` of the env's assignment ``rule`` on a view, and whether balanced.

    ``"asma"`` / ``"asma_balanced"``: ASMA scores (Eq. 8-14) from the viewed positions and
    batteries and the vehicles' specifications. ``"balanced_nearest"``: minus the distance in km,
    balanced; the exact matching replaces the env's greedy rule, which cannot skip dead AUVs.
    """
    distances = jnp.linalg.norm(records.pos[:, None] - targets.pos[None], axis=-1)
    if rule == "balanced_nearest":
        return -distances / POSITION_SCALE, True
    attrs = asma.AUVAttributes(
        speed=state.attrs.max_speed, acceleration=state.attrs.acceleration,
        battery=records.energy, capacity=state.attrs.payload,
        energy_consumption=state.attrs.power, perception_range=state.attrs.perception_range)
    return asma.scores(attrs, distances), rule == "asma_balanced"


def reassign(rule: str, records: Records, targets: TargetView, state: EnvState,
             believed_alive: jax.Array, previous: jax.Array) -> jax.Array:
    """New plan ``[N]`` over the AUVs believed alive; the others keep ``previous``."""
    scores, balanced = assignment_scores(rule, records, targets, state)
    return jnp.where(believed_alive, alive_assign(scores, believed_alive, balanced), previous)


def elect_hosts(plan: jax.Array, believed_alive: jax.Array, energy: jax.Array,
                previous: jax.Array) -> jax.Array:
    """LC host per formation ``[M]``: the believed-alive member with most energy (lowest index on
    ties); a formation without one keeps its ``previous`` host."""
    m = previous.shape[0]
    members = (plan[None] == jnp.arange(m)[:, None]) & believed_alive[None]
    score = jnp.where(members, energy[None], -jnp.inf)
    return jnp.where(jnp.any(members, axis=1), jnp.argmax(score, axis=1), previous).astype(
        jnp.int32)


def coverage(assignment: jax.Array, alive: jax.Array, num_targets: int) -> jax.Array:
    """bool ``[M]``: target j is held by at least one alive AUV."""
    held = (assignment[:, None] == jnp.arange(num_targets)[None]) & alive[:, None]
    return jnp.any(held, axis=0)


# --- Beliefs, critic scope, observations ----------------------------------------------------------


def silent_hosts(state: HSARLState, timeout: int) -> jax.Array:
    """bool ``[N]``: designated LC hosts that missed ``timeout`` GC requests in a row."""
    silent_role = state.gc_missed >= timeout
    n = state.gc_plan.shape[0]
    return jnp.any((state.gc_hosts[:, None] == jnp.arange(n)[None]) & silent_role[:, None], axis=0)


def gc_belief(state: HSARLState, timeout: int) -> jax.Array:
    """bool ``[N]``: AUVs the GC believes alive: reported alive (by their LC), with a status
    newer than any verdict of the GC on them, and not a silent LC host."""
    records = state.gc_records
    return records.alive & (records.stamp > state.gc_dead_at) & ~silent_hosts(state, timeout)


def critic_mask(formation: jax.Array, scope: str) -> jax.Array:
    """bool ``[..., N, N]``: row i marks the AUVs whose (o, a) critic i may use.

    ``formation [..., N]`` int32 is the target each AUV holds, -1 for a failed AUV (as in
    :attr:`jaxauv.algos.Transition.formation`). ``"all"``: every alive AUV (Eq. 15-20 as
    written). ``"local"``: the alive AUVs of i's formation, i.e. under the same local
    controller. The diagonal is always set. Shapes are static either way: the mask selects, it
    does not resize.
    """
    if scope not in CRITIC_SCOPES:
        raise ValueError(f"critic_scope={scope!r} is invalid: must be one of {CRITIC_SCOPES}")
    n = formation.shape[-1]
    mask = jnp.broadcast_to((formation >= 0)[..., None, :], formation.shape + (n,))
    if scope == "local":
        mask = mask & (formation[..., :, None] == formation[..., None, :])
    return mask | jnp.eye(n, dtype=bool)


def sonar_estimates(obs: jax.Array, state: EnvState,
                    layout: ObservationLayout) -> tuple[jax.Array, TargetView]:
    """Own detections from the env's observation (its ``targets`` block).

    Returns ``detected [N, M]`` bool and absolute estimates ``[N, M]`` (stamp 0; set by caller).
    """
    n = obs.shape[0]
    block = obs[:, layout.slice("targets")].reshape(n, layout.num_targets, 8)
    detected = block[..., 6] > 0.5
    pos = state.auv_pos[:, None] + block[..., 0:3] * POSITION_SCALE
    vel = state.auv_vel[:, None] + block[..., 3:6] * VELOCITY_SCALE
    return detected, TargetView(pos=pos, vel=vel, stamp=jnp.zeros((n, layout.num_targets), jnp.float32))


def augment_observations(obs: jax.Array, auv_pos: jax.Array, knowledge: TargetView,
                         now: jax.Array, age_scale: float) -> jax.Array:
    """Append what each AUV knows of every target: ``[N, D] -> [N, D + 4 M]``.

    Per target j (in order): its estimated position relative to the AUV / 1000 m (3) and the
    estimate's age ``(now - stamp) / age_scale`` clipped to [0, 1] (1). ``knowledge`` is the
    AUV's own sonar estimate where it detects the target now (age 0), else the latest estimate
    its local controller sent it.
    """
    rel = (knowledge.pos - auv_pos[:, None]) / POSITION_SCALE
    age = jnp.clip((now - knowledge.stamp) / age_scale, 0.0, 1.0)
    extra = jnp.concatenate([rel, age[..., None]], axis=-1).reshape(obs.shape[0], -1)
    return jnp.concatenate([obs, extra.astype(jnp.float32)], axis=-1)


def tracking_state(state: Any) -> EnvState:
    """The tracking task's :class:`EnvState` in the state of a :class:`TrackingEnv` or of an
    :class:`HSARLWrapper` (``(env_state, hsarl_state)``); batched states work alike."""
    return state[0] if isinstance(state, tuple) else state
