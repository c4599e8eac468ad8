"""The views the hierarchy holds (status records, target estimates, their merges), its state, and
the acoustic channel: messages in flight, transmission time, propagation delay and loss."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from jaxauv.env.types import EnvState
from jaxauv.hierarchy.params import LinkParams

SYN, DISPATCH = 0, 1
HEADER_BYTES = 8.0  # source, destination, type, sequence number, plan version, CRC-16
RECORD_BYTES = 16.0  # ID 1, position 3x2 (0.1 m), velocity 3x1.5, energy 1, status 1, version 1,
#                      assignment 1, timestamp 1 (rounded up)
TARGET_BYTES = 14.0  # ID 1, position 6, velocity 4.5, timestamp 2 (rounded up)
ASSIGN_BYTES = 1.0  # one target or host index
UNKNOWN = -1.0e9  # timestamp (s) of "no information": never wins a merge, never aged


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


def empty_link(slots: tuple[int, ...], k: int, p: int, m: int) -> Link:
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


def post(link: Link, in_flight: jax.Array, arrival: jax.Array, **payload) -> Link:
    """Write new messages into their slots (superseding what was in flight there)."""
    new = link.replace(arrival=arrival, **payload)
    return _where(in_flight, new, link)


def exclusive_cumsum(x: jax.Array, axis: int = -1) -> jax.Array:
    return jnp.cumsum(x, axis=axis) - x
