"""HSARL: hierarchical control, the SDN beacon framework and an acoustic link model (paper Sec. IV).

Three layers, as data (N AUVs, M targets, one formation per target):

* **USV-GC**, the global controller: a surface vessel at ``LinkParams.gc_pos`` (default the
  origin, above the targets' start area). It holds the *global view* (a status record of every
  AUV and an estimate of every target, each with a timestamp), computes the formation plan with
  the environment's assignment rule (ASMA, Sec. V-A) and designates one LC-AUV per formation.
* **LC-AUVs**, local controllers: *role* j (the controller of formation j) runs on the host AUV
  ``lc_host[j]``. The GC elects as host the member of formation j with the most remaining battery
  in its view (the paper's LC-AUVs carry "high-performance batteries"), ties to the lower index;
  hosts change only at a re-plan. A role holds the *local view*: records of its members and
  target estimates. (Simplification: the role's memory persists across a host change, as if the
  new host received it with the dispatch.)
* **ET-AUVs** act on their own observations only; what they know of targets their sonar does not
  hear comes from their LC (piggybacked on its beacons), see :func:`augment_observations`.

Beacon framework (Sec. IV-B), every ``beacon_interval`` decision steps:

* Phase 1 (view update): the GC sends SYN to each LC host; on receipt the LC replies to the GC
  with its local view (member records + target estimates), then sends SYN to each member; each
  member replies with its status record (ID, position, velocity, energy, held assignment and
  plan version) and its current sonar detections. The LC's reply is sent before this round's
  member replies arrive, so the global view of members lags the local one by a round (a
  pipelined synchronisation: every reply is triggered by exactly one request).
* Phase 2 (task dispatch): when the set of AUVs the GC believes alive differs from the one its
  plan was made for, it re-plans (a new plan version) and sends DISPATCH (the plan, plus its
  records of the formation's members) instead of SYN; an LC whose members report an older plan
  version sends them DISPATCH (their target) instead of SYN. Replies are the Phase-1 replies, so
  they update the views too, and they acknowledge the version: a dispatch is repeated each round
  until acknowledged (a lost dispatch delays a plan, it does not lose it).
* Failure detection: a failed AUV is silent (it neither sends nor receives). A controller
  presumes a direct subordinate failed after ``failure_timeout`` requests in a row without a
  reply (the GC judges LC hosts, an LC its members; the GC learns of members from its LCs).

Acoustic link (one message): it leaves at ``send`` and arrives at
``send + 8 bytes / bit_rate + distance / sound_speed + processing_delay``; it is lost with
probability ``loss_prob``, when ``distance > max_range`` (at sending) or when the receiver is dead
on arrival. A sender's messages of one burst go back to back (the transmission times add up:
the bandwidth limit), and members' replies to an LC are time-slotted by member rank (TDMA) so
they don't collide. Defaults: ``bit_rate`` 2400 bit/s (mid-frequency acoustic modems deliver
~0.1-15 kbit/s: WHOI Micro-Modem 80-5400 bit/s, Teledyne Benthos ATM-900 140-15360 bit/s,
EvoLogics S2C R 18/34 up to 13.9 kbit/s), ``max_range`` 3500 m (such modems reach 1-6 km;
3.5 km covers the 3 km wide domain), ``sound_speed`` 1500 m/s, ``processing_delay`` 0.1 s,
``loss_prob`` 0.1 (packet error rates of 1-30% are typical at these ranges).
Message sizes (bytes, see the constants below): a header of 8 (source, destination, type,
sequence, plan version, CRC-16), 16 per AUV record, 14 per target estimate, 1 per assignment.

Time model: messages live in fixed-shape in-flight slots (arrival time + payload; ``inf`` = none),
one per directed link: GC->role ``[M]`` (stage A), role->member ``[M, N]`` (B), member->role
``[M, N]`` (C), role->GC ``[M]`` (D); a newer message on a link supersedes one still in flight
there. A wrapper step covers ``[t, t + decision_dt)``: it delivers, in causal order A, B, C, D,
every message arriving before ``t + decision_dt`` (a delivery triggers the replies and forwards
at its arrival time, so a whole chain can complete in one step or spread over several), using the
vehicles' state at ``t`` (records are dead-reckoned to their send time). Views are therefore
stale and, under losses, incomplete. At reset all views are synchronised (the launch handshake,
which also gives the GC the targets' initial positions and every vehicle's specification).

Faults (parameters, so failure scenarios share one compiled program): a schedule of
``(auv, step)`` pairs (the AUV fails at the start of that decision step; ``HSARLParams.fault_step``),
``HSARLParams.num_failures`` AUVs drawn at every reset to fail at steps drawn uniformly from
``HSARLParams.failure_window`` (the resilience evaluation's "k failures at random times"),
and/or a per-step hazard (``HSARLParams.fault_hazard``, each alive AUV independently, the
lowest indices first when more would fail) with at most ``HSARLConfig.max_failures`` random
failures per episode. Failed AUVs get ``alive=False`` in the env
state (no thrust, zero reward, not heard). The GC then re-plans over the AUVs it believes alive
with :func:`reassign`; a dead AUV's assignment is meaningless (it keeps the last one it held).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxauv import asma
from jaxauv.env.interface import Wrapper, stack_name
from jaxauv.env.observation import POSITION_SCALE, VELOCITY_SCALE, ObservationLayout
from jaxauv.env.tracking import TrackingEnv
from jaxauv.env.types import EnvParams, EnvState

CRITIC_SCOPES = ("all", "local")
SYN, DISPATCH = 0, 1
HEADER_BYTES = 8.0  # source, destination, type, sequence number, plan version, CRC-16
RECORD_BYTES = 16.0  # ID 1, position 3x2 (0.1 m), velocity 3x1.5, energy 1, status 1, version 1,
#                      assignment 1, timestamp 1 (rounded up)
TARGET_BYTES = 14.0  # ID 1, position 6, velocity 4.5, timestamp 2 (rounded up)
ASSIGN_BYTES = 1.0  # one target or host index
UNKNOWN = -1.0e9  # timestamp (s) of "no information": never wins a merge, never aged


def _fail(owner: str, field: str, value: Any, allowed: str) -> None:
    raise ValueError(f"{owner}.{field}={value!r} is invalid: {allowed}")


def _is_int(value: Any) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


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
            if not _is_int(value) or value < 1:
                _fail("HSARLConfig", name, value, "must be a positive integer")
        if not _is_int(self.max_failures) or self.max_failures < 0:
            _fail("HSARLConfig", "max_failures", self.max_failures, "must be an integer >= 0")
        if self.critic_scope not in CRITIC_SCOPES:
            _fail("HSARLConfig", "critic_scope", self.critic_scope,
                  f"must be one of {CRITIC_SCOPES}")
        if not (isinstance(self.age_scale, int | float) and math.isfinite(self.age_scale)
                and self.age_scale > 0):
            _fail("HSARLConfig", "age_scale", self.age_scale, "must be a finite number > 0")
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
                _fail("LinkParams", field.name, value, "must be finite")
        loss = np.asarray(self.loss_prob)
        if np.any((loss < 0) | (loss > 1)):
            _fail("LinkParams", "loss_prob", loss, "must be in [0, 1]")
        for name in ("sound_speed", "bit_rate", "max_range"):
            if np.any(np.asarray(getattr(self, name)) <= 0):
                _fail("LinkParams", name, getattr(self, name), "must be > 0")
        if np.any(np.asarray(self.processing_delay) < 0):
            _fail("LinkParams", "processing_delay", self.processing_delay, "must be >= 0")
        if np.shape(self.gc_pos)[-1:] != (3,):
            _fail("LinkParams", "gc_pos", self.gc_pos, "must be a position [3] in m")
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
                or not all(_is_int(x) for x in entry) or entry[1] < 0
                or not 0 <= entry[0] < num_agents):
            _fail("HSARLParams", "fault_schedule", schedule,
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
            _fail("HSARLParams", "fault_hazard", hazard, "must be in [0, 1]")
        if np.any(np.asarray(self.num_failures) < 0):
            _fail("HSARLParams", "num_failures", self.num_failures, "must be >= 0")
        window = np.asarray(self.failure_window)
        if window.shape[-1:] != (2,) or np.any(window[..., 0] < 0) or np.any(
                window[..., 1] <= window[..., 0]):
            _fail("HSARLParams", "failure_window", window,
                  "must be decision steps (low, high) with 0 <= low < high")
        return self


# --- Views and messages ---------------------------------------------------------------------------


@struct.dataclass
class Records:
    """Per-AUV status records; every field has the same leading shape ``[..., N]``."""

    pos: jax.Array  # [..., 3] m
    vel: jax.Array  # [..., 3] m/s
    energy: jax.Array  # [...] J remaining
    alive: jax.Array  # [...] bool, status as reported (an LC's reply: its belief)
    assignment: jax.Array  # [...] int32 target the AUV holds
    version: jax.Array  # [...] int32 plan version the AUV holds
    stamp: jax.Array  # [...] s, time the status was valid (UNKNOWN: none)


@struct.dataclass
class TargetView:
    """Target estimates; leading shape ``[..., M]``."""

    pos: jax.Array  # [..., 3] m
    vel: jax.Array  # [..., 3] m/s
    stamp: jax.Array  # [...] s (UNKNOWN: none)


@struct.dataclass
class Link:
    """In-flight messages on a set of directed links (one slot each; leading shape ``S``)."""

    arrival: jax.Array  # [*S] s, inf where no message is in flight
    kind: jax.Array  # [*S] int32 SYN or DISPATCH
    auv: jax.Array  # [*S] int32 AUV at the vehicle end: receiver (A, B) or sender (C, D)
    version: jax.Array  # [*S] int32 plan version carried
    plan: jax.Array  # [*S, P] int32 assignment carried by a dispatch
    records: Records  # [*S, K] status records carried
    targets: TargetView  # [*S, M] target estimates carried


@struct.dataclass
class HSARLState:
    """State of the hierarchy and the channel (N AUVs, M targets = M formations / roles)."""

    gc_records: Records  # [N] global view
    gc_targets: TargetView  # [M]
    gc_plan: jax.Array  # [N] int32 formation plan
    gc_hosts: jax.Array  # [M] int32 designated LC host per formation
    gc_version: jax.Array  # [] int32 plan version
    plan_alive: jax.Array  # [N] bool, the belief the plan was made for
    gc_missed: jax.Array  # [M] int32 requests to each role without reply
    gc_dead_at: jax.Array  # [N] s, time the GC last found the AUV a silent host (UNKNOWN: never)
    role_acked: jax.Array  # [M] int32 plan version each role last reported
    role_records: Records  # [M, N] local views
    role_targets: TargetView  # [M, M]
    role_plan: jax.Array  # [M, N] int32 plan each role holds
    role_version: jax.Array  # [M] int32
    role_missed: jax.Array  # [M, N] int32 requests to each member without reply
    lc_host: jax.Array  # [M] int32 AUV running each role
    auv_targets: TargetView  # [N, M] each AUV's knowledge: own sonar + its LC's beacons
    auv_version: jax.Array  # [N] int32 plan version each AUV holds
    own_detected: jax.Array  # [N, M] bool, detections of the last observation
    link_a: Link  # GC -> role [M]
    link_b: Link  # role -> member [M, N]
    link_c: Link  # member -> role [M, N]
    link_d: Link  # role -> GC [M]
    failures: jax.Array  # [] int32 random failures so far
    fail_at: jax.Array  # [N] int32 this episode's drawn failure step per AUV (NEVER_STEP: none)


def _where(cond: jax.Array, new: Any, old: Any) -> Any:
    """Leafwise ``where`` with ``cond`` broadcast over each leaf's trailing dimensions."""
    def pick(a, b):
        return jnp.where(cond.reshape(cond.shape + (1,) * (a.ndim - cond.ndim)), a, b)
    return jax.tree.map(pick, new, old)


def merge(view: Any, incoming: Any, mask: jax.Array) -> Any:
    """Take ``incoming`` entries (Records or TargetView) where ``mask`` and not older than ``view``.

    Equal stamps take the incoming entry, so a controller's changed belief about an unchanged
    measurement (e.g. "presumed failed") propagates upwards.
    """
    return _where(mask & (incoming.stamp >= view.stamp), incoming, view)


def merge_newest(view: Any, incoming: Any, mask: jax.Array, axis: int) -> Any:
    """Merge, per view entry, the newest of several incoming copies stacked along ``axis``.

    ``incoming`` has ``view``'s shape with an extra source axis at ``axis``; ``mask`` is its
    delivery mask (same leading shape as ``incoming.stamp``).
    """
    mask = jnp.broadcast_to(mask, incoming.stamp.shape)
    stamp = jnp.where(mask, incoming.stamp, -jnp.inf)
    best = jnp.expand_dims(jnp.argmax(stamp, axis=axis), axis)

    def pick(x):
        index = best.reshape(best.shape + (1,) * (x.ndim - best.ndim))
        return jnp.squeeze(jnp.take_along_axis(x, index, axis=axis), axis)

    return merge(view, jax.tree.map(pick, incoming), jnp.any(mask, axis=axis))


def _empty_records(shape: tuple[int, ...]) -> Records:
    return Records(pos=jnp.zeros(shape + (3,), jnp.float32),
                   vel=jnp.zeros(shape + (3,), jnp.float32),
                   energy=jnp.zeros(shape, jnp.float32), alive=jnp.zeros(shape, bool),
                   assignment=jnp.zeros(shape, jnp.int32), version=jnp.zeros(shape, jnp.int32),
                   stamp=jnp.full(shape, UNKNOWN, jnp.float32))


def _empty_link(slots: tuple[int, ...], k: int, p: int, m: int) -> Link:
    # a link that carries no records (k = 0) or no plan (p = 0) keeps one unused entry:
    # checkpoints (orbax) cannot store zero-size arrays
    k, p = max(k, 1), max(p, 1)
    zeros = jnp.zeros(slots, jnp.int32)
    return Link(arrival=jnp.full(slots, jnp.inf, jnp.float32), kind=zeros, auv=zeros,
                version=zeros, plan=jnp.zeros(slots + (p,), jnp.int32),
                records=_empty_records(slots + (k,)),
                targets=TargetView(pos=jnp.zeros(slots + (m, 3), jnp.float32),
                                   vel=jnp.zeros(slots + (m, 3), jnp.float32),
                                   stamp=jnp.full(slots + (m,), UNKNOWN, jnp.float32)))


def status(state: EnvState, version: jax.Array, t: jax.Array, at: jax.Array) -> Records:
    """True status records of all AUVs dead-reckoned from time ``t`` to ``at`` (s, ``[...,N]``)."""
    at = jnp.broadcast_to(jnp.asarray(at, jnp.float32), jnp.broadcast_shapes(
        jnp.shape(at), state.energy.shape))
    lead = at.shape
    return Records(pos=state.auv_pos + state.auv_vel * (at - t)[..., None],
                   vel=jnp.broadcast_to(state.auv_vel, lead + (3,)),
                   energy=jnp.broadcast_to(state.energy, lead),
                   alive=jnp.ones(lead, bool),
                   assignment=jnp.broadcast_to(state.assignment, lead),
                   version=jnp.broadcast_to(version, lead), stamp=at)


# --- Link model -----------------------------------------------------------------------------------


def transmission_time(size_bytes: jax.Array, link: LinkParams) -> jax.Array:
    """Time in s to put a message of ``size_bytes`` on the channel."""
    return size_bytes * 8.0 / link.bit_rate


def link_delay(distance: jax.Array, size_bytes: jax.Array, link: LinkParams) -> jax.Array:
    """Send-to-delivery time in s: transmission + propagation (distance / c) + processing."""
    return (transmission_time(size_bytes, link) + distance / link.sound_speed
            + link.processing_delay)


def transmit(key: jax.Array, link: LinkParams, mask: jax.Array, send_time: jax.Array,
             src: jax.Array, dst: jax.Array, size_bytes: jax.Array):
    """Send messages over the channel (elementwise over a leading shape ``S``).

    Args:
        key: PRNG key of the loss draws.
        mask: bool ``[*S]``, which messages are sent.
        send_time: s ``[*S]``; src, dst: positions ``[*S, 3]`` in m; size_bytes: ``[*S]``.
    Returns:
        ``(in_flight [*S] bool, arrival [*S] s (inf where not in flight), stats)`` with
        stats ``(sent, lost, bytes)`` scalars; losses are random or beyond ``max_range``.
    """
    distance = jnp.linalg.norm(dst - src, axis=-1)
    lost = (jax.random.uniform(key, mask.shape) < link.loss_prob) | (distance > link.max_range)
    in_flight = mask & ~lost
    arrival = jnp.where(in_flight, send_time + link_delay(distance, size_bytes, link), jnp.inf)
    stats = jnp.stack([jnp.sum(mask), jnp.sum(mask & lost),
                       jnp.sum(jnp.where(mask, size_bytes, 0.0))]).astype(jnp.float32)
    return in_flight, arrival.astype(jnp.float32), stats


def _post(link: Link, in_flight: jax.Array, arrival: jax.Array, **payload) -> Link:
    """Write new messages into their slots (superseding what was in flight there)."""
    new = link.replace(arrival=arrival, **payload)
    return _where(in_flight, new, link)


def _exclusive_cumsum(x: jax.Array, axis: int = -1) -> jax.Array:
    return jnp.cumsum(x, axis=axis) - x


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


# --- The wrapper ------------------------------------------------------------------------------------


class HSARLWrapper(Wrapper):
    """The tracking environment run under HSARL: faults, beacon rounds, re-plans, stale views.

    ``reset(key, params) -> (obs [N, obs_dim], (env_state, hsarl_state))``;
    ``step(key, state, actions, params) -> (obs, state, reward [N], done, info)``, with
    ``obs_dim = env.obs_dim + 4 M`` (see :func:`augment_observations`). ``params`` is
    :class:`HSARLParams` or a bare :class:`EnvParams` (then the wrapper's ``link`` and no random
    faults). The assignment each AUV acts on (``env_state.assignment``, used by the reward) is the
    one it last received. Pure, jittable and vmappable. It wraps a :class:`TrackingEnv` directly
    (it reads and writes the env state) and goes under the other wrappers: auto-reset, logging
    and :class:`jaxauv.env.wrappers.VecEnv`, with or without shared currents. Its static
    configuration is ``hsarl_config``; ``env_config`` stays the tracking task's.

    ``info`` adds (this step): ``messages_sent``, ``messages_delivered``, ``messages_lost``,
    ``bytes_sent``, ``gc_staleness_mean`` / ``gc_staleness_max`` (s, the GC's records of alive
    AUVs), ``lc_staleness_mean`` / ``lc_staleness_max`` (s, each alive AUV's record at its LC),
    ``num_alive``, ``coverage`` (every target held by an alive AUV), ``replanned``, ``plan``
    (the GC's), ``lc_hosts``, ``critic_mask`` ``[N, N]``.
    """

    supports_shared_current = True

    def __init__(self, env: TrackingEnv, config: HSARLConfig = HSARLConfig(),
                 link: LinkParams | None = None):
        if not isinstance(env, TrackingEnv):
            raise ValueError(f"HSARLWrapper wraps a TrackingEnv directly (it reads the env "
                             f"state), got {stack_name(env)}: put the other wrappers around it")
        super().__init__(env)
        config.validate()
        if config.max_failures > env.num_agents:
            _fail("HSARLConfig", "max_failures", config.max_failures,
                  f"must be <= num_agents={env.num_agents}")
        self.hsarl_config = config
        self.link = (link if link is not None else LinkParams()).validate()
        self.obs_dim = env.obs_dim + 4 * env.num_targets
        self.layout = env.layout  # its blocks keep their offsets; the augmentation follows them

    def __repr__(self) -> str:
        return f"HSARLWrapper({self.env!r}, {self.hsarl_config})"

    def env_params(self, params: HSARLParams | EnvParams) -> EnvParams:
        return self._split(params)[0]

    def default_params(self, env_params: EnvParams, link: LinkParams | None = None,
                       fault_schedule: Any = (), fault_hazard: float = 0.0,
                       num_failures: int = 0,
                       failure_window: tuple[int, int] | None = None) -> HSARLParams:
        """Validated ``HSARLParams``: the env's, ``link`` (default: the wrapper's), scheduled
        failures ``((auv, step), ...)``, a random-failure hazard, and ``num_failures`` AUVs
        drawn per episode to fail at a step drawn from ``failure_window`` (default: the middle
        two thirds of the episode, ``[T/6, 5T/6)``)."""
        steps = fault_steps(self.num_agents, fault_schedule)
        scheduled = int(np.sum(steps != NEVER_STEP))
        if scheduled + self.hsarl_config.max_failures > self.num_agents:
            _fail("HSARLConfig", "max_failures", self.hsarl_config.max_failures,
                  f"with {scheduled} scheduled failure(s) at most "
                  f"{self.num_agents - scheduled} (num_agents={self.num_agents})")
        if not _is_int(num_failures) or not 0 <= num_failures < self.num_agents:
            _fail("HSARLParams", "num_failures", num_failures,
                  f"must be an integer in [0, num_agents={self.num_agents}) (one AUV survives)")
        if failure_window is None:
            length = self.env.env_config.episode_length
            failure_window = (length // 6, max(5 * length // 6, length // 6 + 1))
        return HSARLParams(env=env_params, fault_step=jnp.asarray(steps),
                           link=self.link if link is None else link,
                           fault_hazard=jnp.float32(fault_hazard),
                           num_failures=jnp.int32(num_failures),
                           failure_window=jnp.asarray(failure_window, jnp.int32)).validate()

    def _split(self, params: HSARLParams | EnvParams):
        if isinstance(params, HSARLParams):
            return params.env, params.link, params.fault_hazard, params.fault_step
        never = jnp.full((self.num_agents,), NEVER_STEP, jnp.int32)
        return params, self.link, jnp.float32(0.0), never

    # ---------------------------------------------------------------------------------- reset
    def reset(self, key: jax.Array, params: HSARLParams | EnvParams):
        """Start an episode with synchronised views (the launch handshake)."""
        return self._start(self.env.reset(key, self.env_params(params)), key, params)

    def reset_in_current(self, key: jax.Array, params: HSARLParams | EnvParams, current):
        return self._start(self.env.reset_in_current(key, self.env_params(params), current), key,
                           params)

    def _draw_failures(self, key: jax.Array, params: HSARLParams | EnvParams) -> jax.Array:
        """int32 ``[N]``: this episode's failure step per AUV (``params.num_failures`` AUVs)."""
        never = jnp.full((self.num_agents,), NEVER_STEP, jnp.int32)
        if not isinstance(params, HSARLParams):
            return never
        # its own stream: the wrapped env sees the same reset key as without HSARL
        k_who, k_when = jax.random.split(jax.random.fold_in(key, 0x4641494C))
        rank = jnp.argsort(jnp.argsort(jax.random.uniform(k_who, (self.num_agents,))))
        low, high = params.failure_window[0], params.failure_window[1]
        when = jax.random.randint(k_when, (self.num_agents,), low, high, jnp.int32)
        return jnp.where(rank < params.num_failures, when, never)

    def _start(self, env_start, key, params):
        obs, es = env_start
        n, m = self.num_agents, self.num_targets
        zero_n = jnp.zeros((n,), jnp.int32)
        records = status(es, zero_n, 0.0, 0.0)
        targets = TargetView(pos=es.target_pos, vel=es.target_vel,
                             stamp=jnp.zeros((m,), jnp.float32))
        all_alive = jnp.ones((n,), bool)
        hosts = elect_hosts(es.assignment, all_alive, es.energy, jnp.zeros((m,), jnp.int32))
        detected, estimates = sonar_estimates(obs, es, self.env.layout)
        knowledge = merge(jax.tree.map(lambda x: jnp.broadcast_to(x, (n,) + x.shape), targets),
                          estimates, detected)
        broadcast_m = lambda x: jnp.broadcast_to(x, (m,) + x.shape)  # noqa: E731
        hs = HSARLState(
            gc_records=records, gc_targets=targets, gc_plan=es.assignment, gc_hosts=hosts,
            gc_version=jnp.zeros((), jnp.int32), plan_alive=all_alive,
            gc_missed=jnp.zeros((m,), jnp.int32),
            gc_dead_at=jnp.full((n,), UNKNOWN, jnp.float32), role_acked=jnp.zeros((m,), jnp.int32),
            role_records=jax.tree.map(broadcast_m, records),
            role_targets=jax.tree.map(broadcast_m, targets),
            role_plan=broadcast_m(es.assignment), role_version=jnp.zeros((m,), jnp.int32),
            role_missed=jnp.zeros((m, n), jnp.int32), lc_host=hosts, auv_targets=knowledge,
            auv_version=zero_n, own_detected=detected,
            link_a=_empty_link((m,), n, n, m), link_b=_empty_link((m, n), 0, 1, m),
            link_c=_empty_link((m, n), 1, 0, m), link_d=_empty_link((m,), n, 0, m),
            failures=jnp.zeros((), jnp.int32), fail_at=self._draw_failures(key, params))
        obs = augment_observations(obs, es.auv_pos, knowledge, 0.0, self.hsarl_config.age_scale)
        return obs, (es, hs)

    # ----------------------------------------------------------------------------------- step
    def step(self, key: jax.Array, state: tuple[EnvState, HSARLState], actions: jax.Array,
             params: HSARLParams | EnvParams):
        """One decision step: faults at ``t``, the channel over ``[t, t + dt)``, physics, views."""
        return self._step(key, state, actions, params, self.env.step)

    def step_in_current(self, key: jax.Array, state: tuple[EnvState, HSARLState],
                        actions: jax.Array, params: HSARLParams | EnvParams, next_current):
        def env_step(k, es, a, p):
            return self.env.step_in_current(k, es, a, p, next_current)
        return self._step(key, state, actions, params, env_step)

    def _step(self, key, state, actions, params, env_step):
        env_params, link, hazard, fault_step = self._split(params)
        es, hs = state
        k_fault, k_comm, k_env = jax.random.split(key, 3)
        dt = self.env.env_config.decision_dt
        t = es.step.astype(jnp.float32) * dt
        es, hs = self._apply_faults(k_fault, es, hs, hazard, fault_step)
        es, hs, comm = self._communicate(k_comm, es, hs, link, t, t + dt)
        obs, es, reward, done, info = env_step(k_env, es, actions, env_params)
        hs = self._observe(hs, es, obs, t + dt)
        obs = augment_observations(obs, es.auv_pos, hs.auv_targets, t + dt,
                                   self.hsarl_config.age_scale)
        info = {**info, **comm, **self._view_metrics(es, hs, t + dt),
                "critic_mask": critic_mask(jnp.where(es.alive, es.assignment, -1),
                                           self.hsarl_config.critic_scope)}
        return obs, (es, hs), reward, done, info

    def _apply_faults(self, key, es: EnvState, hs: HSARLState, hazard, fault_step):
        """Scheduled and drawn failures at their step, then hazard ones up to ``max_failures``."""
        scheduled = es.step >= jnp.minimum(fault_step, hs.fail_at)
        alive = es.alive & ~scheduled
        candidates = alive & (jax.random.uniform(key, alive.shape) < hazard)
        room = self.hsarl_config.max_failures - hs.failures
        random_fail = candidates & (jnp.cumsum(candidates) <= room)
        return (es.replace(alive=alive & ~random_fail),
                hs.replace(failures=hs.failures + jnp.sum(random_fail, dtype=jnp.int32)))

    def _gc_round(self, key, es: EnvState, hs: HSARLState, link: LinkParams, t):
        """Beacon round start: re-plan if the believed-alive set changed, then SYN / DISPATCH."""
        n, m = self.num_agents, self.num_targets
        timeout = self.hsarl_config.failure_timeout
        # Date the verdict on a silent host: after a re-plan it is no longer polled as a host, and
        # only a status newer than the verdict (a reply via an LC) may revive it.
        hs = hs.replace(gc_dead_at=jnp.where(silent_hosts(hs, timeout), t, hs.gc_dead_at))
        belief = gc_belief(hs, timeout)

        def replan(hs):
            plan = reassign(self.env.env_config.assignment, hs.gc_records, hs.gc_targets, es,
                            belief, hs.gc_plan)
            hosts = elect_hosts(plan, belief, hs.gc_records.energy, hs.gc_hosts)
            # A new host has not been asked anything yet: restart its silence count.
            return hs.replace(gc_plan=plan, gc_hosts=hosts, gc_version=hs.gc_version + 1,
                              plan_alive=belief,
                              gc_missed=jnp.where(hosts == hs.gc_hosts, hs.gc_missed, 0))

        replanned = jnp.any(belief != hs.plan_alive)
        hs = jax.lax.cond(replanned, replan, lambda h: h, hs)
        dispatch = hs.role_acked != hs.gc_version
        members = hs.gc_plan[None] == jnp.arange(m)[:, None]  # [M, N]
        size = jnp.where(dispatch,
                         HEADER_BYTES + ASSIGN_BYTES * (n + m)
                         + RECORD_BYTES * jnp.sum(members, axis=1) + TARGET_BYTES * m,
                         HEADER_BYTES + TARGET_BYTES * m)
        send = t + _exclusive_cumsum(transmission_time(size, link))  # one burst from the GC
        dest = hs.gc_hosts
        in_flight, arrival, stats = transmit(key, link, jnp.ones((m,), bool), send,
                                             jnp.broadcast_to(link.gc_pos, (m, 3)),
                                             es.auv_pos[dest], size)
        records = jax.tree.map(lambda x: jnp.broadcast_to(x, (m,) + x.shape), hs.gc_records)
        records = records.replace(stamp=jnp.where(members, records.stamp, UNKNOWN))
        targets = jax.tree.map(lambda x: jnp.broadcast_to(x, (m,) + x.shape), hs.gc_targets)
        link_a = _post(hs.link_a, in_flight, arrival, kind=jnp.where(dispatch, DISPATCH, SYN),
                       auv=dest, version=jnp.full((m,), hs.gc_version),
                       plan=jnp.broadcast_to(hs.gc_plan, (m, n)), records=records,
                       targets=targets)
        hs = hs.replace(link_a=link_a, gc_missed=hs.gc_missed + 1)
        return hs, stats, replanned

    def _communicate(self, key, es: EnvState, hs: HSARLState, link: LinkParams, t, t_end):
        """Beacon traffic over ``[t, t_end)``: stages A (GC->LC), B (LC->members), C, D."""
        n, m = self.num_agents, self.num_targets
        k_a, k_b, k_c, k_d = jax.random.split(key, 4)
        roles = jnp.arange(m)
        auvs = jnp.arange(n)
        stats = jnp.zeros(3, jnp.float32)  # sent, lost, bytes
        delivered = jnp.zeros((), jnp.float32)
        lost_dead = jnp.zeros((), jnp.float32)

        def no_round(hs):
            return hs, jnp.zeros(3, jnp.float32), jnp.asarray(False)

        round_due = es.step % self.hsarl_config.beacon_interval == 0
        hs, round_stats, replanned = jax.lax.cond(
            round_due, lambda h: self._gc_round(k_a, es, h, link, t), no_round, hs)
        stats = stats + round_stats

        # Stage A delivery at the LC hosts: adopt dispatches, then reply to the GC (D) and beacon
        # the members (B) in one burst.
        a = hs.link_a
        due = a.arrival < t_end
        got = due & es.alive[a.auv]
        delivered += jnp.sum(got)
        lost_dead += jnp.sum(due & ~got)
        dispatched = got & (a.kind == DISPATCH)
        role_plan = jnp.where(dispatched[:, None], a.plan, hs.role_plan)
        hs = hs.replace(
            lc_host=jnp.where(got, a.auv, hs.lc_host), role_plan=role_plan,
            role_version=jnp.where(dispatched, a.version, hs.role_version),
            role_records=merge(hs.role_records, a.records, dispatched[:, None]),
            role_targets=merge(hs.role_targets, a.targets, got[:, None]),
            link_a=a.replace(arrival=jnp.where(due, jnp.inf, a.arrival)))
        es, hs = self._hosts_adopt(es, hs)
        hs, st_d, tx_d = self._send_d(k_d, es, hs, link, got, a.arrival)
        members = (role_plan == roles[:, None]) & (auvs[None] != hs.lc_host[:, None])
        hs, st_b = self._send_b(k_b, es, hs, link, got[:, None] & members,
                                a.arrival[:, None] + tx_d[:, None])
        stats = stats + st_d + st_b

        # Stage B delivery at the members: adopt the newest dispatch, learn targets, reply (C).
        b = hs.link_b
        due = b.arrival < t_end
        got = due & es.alive[None]
        delivered += jnp.sum(got)
        lost_dead += jnp.sum(due & ~got)
        version = jnp.where(got & (b.kind == DISPATCH), b.version, -1)
        newest = jnp.argmax(version, axis=0)
        adopt = jnp.max(version, axis=0) > hs.auv_version
        es = es.replace(assignment=jnp.where(adopt, b.plan[newest, auvs, 0], es.assignment))
        hs = hs.replace(auv_version=jnp.where(adopt, jnp.max(version, axis=0), hs.auv_version),
                        auv_targets=merge_newest(hs.auv_targets, b.targets, got[..., None], 0),
                        link_b=b.replace(arrival=jnp.where(due, jnp.inf, b.arrival)))
        hs, st_c = self._send_c(k_c, es, hs, link, got, b.arrival, t)
        stats = stats + st_c

        # Stage C delivery at the LC hosts: member records and their detections.
        c = hs.link_c
        due = c.arrival < t_end
        got = due & es.alive[hs.lc_host][:, None]
        delivered += jnp.sum(got)
        lost_dead += jnp.sum(due & ~got)
        hs = hs.replace(
            role_records=merge(hs.role_records, jax.tree.map(lambda x: x[:, :, 0], c.records),
                               got),
            role_targets=merge_newest(hs.role_targets, c.targets, got[..., None], 1),
            role_missed=jnp.where(got, 0, hs.role_missed),
            link_c=c.replace(arrival=jnp.where(due, jnp.inf, c.arrival)))

        # Stage D delivery at the GC (always alive): local views, plan acknowledgements.
        d = hs.link_d
        got = d.arrival < t_end
        delivered += jnp.sum(got)
        hs = hs.replace(
            gc_records=merge_newest(hs.gc_records, d.records, got[:, None], 0),
            gc_targets=merge_newest(hs.gc_targets, d.targets, got[:, None], 0),
            role_acked=jnp.where(got, d.version, hs.role_acked),
            gc_missed=jnp.where(got & (d.auv == hs.gc_hosts), 0, hs.gc_missed),
            link_d=d.replace(arrival=jnp.where(got, jnp.inf, d.arrival)))
        comm = {"messages_sent": stats[0].astype(jnp.int32),
                "messages_lost": (stats[1] + lost_dead).astype(jnp.int32),
                "messages_delivered": delivered.astype(jnp.int32),
                "bytes_sent": stats[2], "replanned": replanned,
                "plan": hs.gc_plan, "lc_hosts": hs.lc_host}
        return es, hs, comm

    def _hosts_adopt(self, es: EnvState, hs: HSARLState):
        """An LC host takes its own target from its role's plan when that plan is newer."""
        n = self.num_agents
        hosted = (hs.lc_host[:, None] == jnp.arange(n)[None]) & es.alive[hs.lc_host][:, None]
        version = jnp.where(hosted, hs.role_version[:, None], -1)  # [M, N]
        role = jnp.argmax(version, axis=0)
        adopt = jnp.max(version, axis=0) > hs.auv_version
        own = hs.role_plan[role, jnp.arange(n)]
        return (es.replace(assignment=jnp.where(adopt, own, es.assignment)),
                hs.replace(auv_version=jnp.where(adopt, jnp.max(version, axis=0),
                                                 hs.auv_version)))

    def _send_d(self, key, es, hs: HSARLState, link, trigger, when):
        """LC -> GC replies with the local view (member records carry the LC's belief)."""
        m = self.num_targets
        members = hs.role_plan == jnp.arange(m)[:, None]
        belief = hs.role_records.alive & (hs.role_missed < self.hsarl_config.failure_timeout)
        records = hs.role_records.replace(
            alive=belief, stamp=jnp.where(members, hs.role_records.stamp, UNKNOWN))
        size = HEADER_BYTES + RECORD_BYTES * jnp.sum(members, axis=1) + TARGET_BYTES * m
        host = hs.lc_host
        in_flight, arrival, stats = transmit(key, link, trigger, when, es.auv_pos[host],
                                             jnp.broadcast_to(link.gc_pos, (m, 3)), size)
        link_d = _post(hs.link_d, in_flight, arrival, auv=host, version=hs.role_version,
                       records=records, targets=hs.role_targets)
        return hs.replace(link_d=link_d), stats, jnp.where(trigger, transmission_time(size, link),
                                                           0.0)

    def _send_b(self, key, es, hs: HSARLState, link, mask, start):
        """LC -> member SYN (with the LC's target estimates) or DISPATCH (plus its target)."""
        n, m = self.num_agents, self.num_targets
        dispatch = hs.role_records.version < hs.role_version[:, None]  # member reported older
        size = HEADER_BYTES + TARGET_BYTES * m + jnp.where(dispatch, ASSIGN_BYTES, 0.0)
        tx = jnp.where(mask, transmission_time(size, link), 0.0)
        send = start + _exclusive_cumsum(tx, axis=1)  # members in index order, back to back
        src = jnp.broadcast_to(es.auv_pos[hs.lc_host][:, None], (m, n, 3))
        dst = jnp.broadcast_to(es.auv_pos[None], (m, n, 3))
        in_flight, arrival, stats = transmit(key, link, mask, send, src, dst, size)
        targets = jax.tree.map(lambda x: jnp.broadcast_to(x[:, None], (m, n) + x.shape[1:]),
                               hs.role_targets)
        link_b = _post(hs.link_b, in_flight, arrival, kind=jnp.where(dispatch, DISPATCH, SYN),
                       auv=jnp.broadcast_to(jnp.arange(n)[None], (m, n)),
                       version=jnp.broadcast_to(hs.role_version[:, None], (m, n)),
                       plan=hs.role_plan[..., None], targets=targets)
        return hs.replace(link_b=link_b, role_missed=hs.role_missed + mask), stats

    def _send_c(self, key, es, hs: HSARLState, link, trigger, when, t):
        """Member -> LC status replies with current detections, TDMA-slotted by member rank."""
        n, m = self.num_agents, self.num_targets
        members = (hs.role_plan == jnp.arange(m)[:, None]) & (jnp.arange(n)[None]
                                                              != hs.lc_host[:, None])
        rank = _exclusive_cumsum(members.astype(jnp.float32), axis=1)
        slot = transmission_time(HEADER_BYTES + RECORD_BYTES + TARGET_BYTES * m, link)
        send = jnp.where(trigger, when + rank * slot, t)  # `when` includes the processing
        records = status(es, hs.auv_version, t, send)  # [M, N]
        detections = hs.auv_targets.replace(
            stamp=jnp.where(hs.own_detected, hs.auv_targets.stamp, UNKNOWN))
        size = HEADER_BYTES + RECORD_BYTES + TARGET_BYTES * jnp.sum(hs.own_detected, axis=1)
        size = jnp.broadcast_to(size[None], (m, n))
        in_flight, arrival, stats = transmit(key, link, trigger, send,
                                             jnp.broadcast_to(es.auv_pos[None], (m, n, 3)),
                                             jnp.broadcast_to(es.auv_pos[hs.lc_host][:, None],
                                                              (m, n, 3)), size)
        link_c = _post(hs.link_c, in_flight, arrival,
                       records=jax.tree.map(lambda x: x[:, :, None], records),
                       targets=jax.tree.map(lambda x: jnp.broadcast_to(x[None], (m,) + x.shape),
                                            detections))
        return hs.replace(link_c=link_c), stats

    def _observe(self, hs: HSARLState, es: EnvState, obs, now):
        """After physics: own detections into each AUV's knowledge; LC hosts refresh their view."""
        n, m = self.num_agents, self.num_targets
        detected, estimates = sonar_estimates(obs, es, self.env.layout)
        estimates = estimates.replace(stamp=jnp.full((n, m), now, jnp.float32))
        knowledge = merge(hs.auv_targets, estimates, detected)
        host_alive = es.alive[hs.lc_host]
        is_host = (hs.lc_host[:, None] == jnp.arange(n)[None]) & host_alive[:, None]
        own = jax.tree.map(lambda x: jnp.broadcast_to(x[None], (m,) + x.shape),
                           status(es, hs.auv_version, now, now))
        role_targets = merge(hs.role_targets, jax.tree.map(lambda x: x[hs.lc_host], knowledge),
                             host_alive[:, None])
        # The host knows its role's view: newest over the roles it hosts.
        knowledge = merge_newest(knowledge, jax.tree.map(
            lambda x: jnp.broadcast_to(x[:, None], (m, n) + x.shape[1:]), role_targets),
            jnp.broadcast_to(is_host[..., None], (m, n, m)), 0)
        return hs.replace(role_records=merge(hs.role_records, own, is_host),
                          role_targets=role_targets, auv_targets=knowledge,
                          own_detected=detected)

    def _view_metrics(self, es: EnvState, hs: HSARLState, now) -> dict:
        """Staleness (s) of the views of alive AUVs, alive count, coverage."""
        alive = es.alive
        count = jnp.maximum(jnp.sum(alive), 1)
        gc_age = jnp.where(alive, now - hs.gc_records.stamp, 0.0)
        lc_age = jnp.where(alive, now - hs.role_records.stamp[es.assignment,
                                                             jnp.arange(self.num_agents)], 0.0)
        return {"gc_staleness_mean": jnp.sum(gc_age) / count, "gc_staleness_max": jnp.max(gc_age),
                "lc_staleness_mean": jnp.sum(lc_age) / count, "lc_staleness_max": jnp.max(lc_age),
                "num_alive": jnp.sum(alive, dtype=jnp.int32),
                "coverage": jnp.all(coverage(es.assignment, alive, self.num_targets))}
