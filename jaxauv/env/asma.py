"""ASMA: fuzzy expert-rule scores and constrained formation assignment (paper Sec. V-A).

AUV Scalable Management and Allocation assigns each of N execution AUVs (ET-AUVs) to one of
M targets, N >= M >= 1 (Algorithm 2):

1. Fuzzify each AUV's attributes with the linear membership of Eq. 8,
   ``mu(x) = clip((x - range_min) / (range_max - range_min), 0, 1)``:
   speed -> v_i, acceleration -> alpha_i, remaining battery -> beta_i, carrying capacity ->
   kappa_i, energy consumption -> epsilon_i (Table 1).
2. Sum six expert-rule scores into S_ij (Eq. 9-14), one function each below.
3. Choose the assignment that maximises sum_i S[i, a_i] such that every AUV tracks exactly one
   target and every target is tracked by at least one AUV (optionally: formation sizes differ by
   at most one). :func:`assign` solves this exactly with a Hungarian algorithm on an augmented
   square matrix.

Interpretations of the paper (decided here, not stated there):

* ``v`` in Eq. 13-14 is the speed membership v_i, so the thresholds 0.3 / 0.7 are on the
  normalised scale (with the default speed range 0.5-2.5 m/s: 1.1 m/s and 1.9 m/s).
* D_i is the raw perception range in metres, not a membership. It is clipped to
  ``ranges.perception_range`` (whose minimum is > 0, so the division is safe) and the ratio
  d_ij / D_i is clipped to [0, 1]: beyond the perception range Eq. 9 contributes 0 (not a
  negative score) and Eq. 14 saturates at v_i * beta_i.
* Eq. 10 is taken literally, ``cosh(epsilon_i - kappa_i) * sqrt(|kappa_i - epsilon_i|)``, and
  epsilon_i is the membership of the consumption itself (a power-hungry AUV scores higher in
  Eq. 11, as written), not of an efficiency.
* Eq. 12 ``1 / (1 + exp(alpha_i - v_i))`` is ``sigmoid(v_i - alpha_i)``; Eq. 9's
  ``1 / (1 + exp(-beta_i))`` is ``sigmoid(beta_i)``.
* Only Eq. 9 and Eq. 14 depend on the target j. Eq. 10-13 add the same amount to every entry of
  a row, so they change S but never the assignment (each AUV takes exactly one target). Per AUV,
  S_ij = c_i + (B_i - A_i) d_ij / D_i with A_i = (v_i^3 + 2 alpha_i^2) sigmoid(beta_i) and
  B_i = v_i beta_i [v_i >= 0.7]: a fast AUV with B_i > A_i prefers the *farther* target, which is
  what Eq. 14 ("remote rapid response") asks for.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from collections.abc import Mapping

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

Range = tuple[float, float]


@dataclasses.dataclass(frozen=True)
class AttributeRanges:
    """Normalisation ranges ``(range_min, range_max)`` of Eq. 8 (host-side, static, hashable).

    Defaults describe a REMUS-100-class vehicle (Hydroid REMUS 100 spec sheet; Prestero 2001,
    MIT MSc thesis) on a tracking mission of ~20 min:

    Attributes:
        speed: m/s; REMUS 100 operates at 0.5-2.5 m/s (cruise ~1.5 m/s).
        acceleration: m/s^2 from rest; ~20-40 N of thrust on ~30 kg gives ~0.7-1.3 m/s^2.
        battery: remaining energy in J. The vehicle carries ~1 kWh (3.6 MJ) in all; a 20 min
            mission at the environment's mean ~160 W uses ~1.9e5 J, so the range spans the
            mission allotment 0-4e5 J (``EnvParams.energy_range`` 2e5-4e5 J).
            Pass ``(0.0, 1.0)`` to feed the remaining fraction instead.
        capacity: carrying (payload) capacity in kg, 0-10 kg.
        energy_consumption: power draw in W of a moving action: the environment's propulsion
            power ``T v_max / eta`` is 103.5-231 W for 1.8-2.5 m/s (``EnvParams``).
        perception_range: m. D_i enters the rules raw (not fuzzified); it is clipped to this
            range, whose minimum must be > 0 because d_ij / D_i divides by it. The environment's
            target detection ranges are 2.37-3.05 km.
    """

    speed: Range = (0.5, 2.5)
    acceleration: Range = (0.0, 1.5)
    battery: Range = (0.0, 4.0e5)
    capacity: Range = (0.0, 10.0)
    energy_consumption: Range = (100.0, 240.0)
    perception_range: Range = (100.0, 3100.0)

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> AttributeRanges:
        """Raise ``ValueError`` naming the field unless every range is finite with min < max."""
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if len(value) != 2 or not all(math.isfinite(float(x)) for x in value):
                raise ValueError(
                    f"AttributeRanges.{field.name}={value!r} must be two finite numbers")
            lo, hi = value
            if not lo < hi:
                raise ValueError(
                    f"AttributeRanges.{field.name}={value!r}: range_min must be < range_max")
        if self.perception_range[0] <= 0:
            raise ValueError(
                f"AttributeRanges.perception_range={self.perception_range!r}: range_min must be "
                "> 0 (d_ij / D_i divides by it)")
        return self


DEFAULT_RANGES = AttributeRanges()


@struct.dataclass
class AUVAttributes:
    """Raw per-AUV attributes; every field is float ``[N]`` in the units of :class:`AttributeRanges`."""

    speed: jax.Array  # m/s -> v_i
    acceleration: jax.Array  # m/s^2 -> alpha_i
    battery: jax.Array  # J remaining (or fraction, with matching ranges) -> beta_i
    capacity: jax.Array  # kg -> kappa_i
    energy_consumption: jax.Array  # W -> epsilon_i
    perception_range: jax.Array  # m, D_i (raw)


ATTRIBUTE_FIELDS = tuple(f.name for f in dataclasses.fields(AUVAttributes))


def membership(x: jax.Array, range_min: float, range_max: float) -> jax.Array:
    """Eq. 8, elementwise: 0 below ``range_min``, 1 above ``range_max``, linear in between."""
    x = jnp.asarray(x, jnp.float32)
    return jnp.clip((x - range_min) / (range_max - range_min), 0.0, 1.0)


# --- Expert rules (Eq. 9-14). Inputs are memberships in [0, 1] and ratio = d_ij / D_i in [0, 1];
# they broadcast, so per-AUV terms may be passed as [N, 1] against a ratio of [N, M].


def rule_energy_regulation(v: jax.Array, alpha: jax.Array, beta: jax.Array,
                           ratio: jax.Array) -> jax.Array:
    """Eq. 9: ``(v^3 + 2 alpha^2) * sigmoid(beta) * (1 - d/D)``."""
    return (v**3 + 2.0 * alpha**2) * jax.nn.sigmoid(beta) * (1.0 - ratio)


def rule_load_balancing(kappa: jax.Array, epsilon: jax.Array) -> jax.Array:
    """Eq. 10: ``cosh(epsilon - kappa) * sqrt(|kappa - epsilon|)``."""
    return jnp.cosh(epsilon - kappa) * jnp.sqrt(jnp.abs(kappa - epsilon))


def rule_comprehensive(v: jax.Array, alpha: jax.Array, epsilon: jax.Array) -> jax.Array:
    """Eq. 11: ``(v^2 + alpha^2 + epsilon^2) / 3``."""
    return (v**2 + alpha**2 + epsilon**2) / 3.0


def rule_counter_reaction(v: jax.Array, alpha: jax.Array) -> jax.Array:
    """Eq. 12: ``1 / (1 + exp(alpha - v))``."""
    return jax.nn.sigmoid(v - alpha)


def rule_fine_operation(v: jax.Array, kappa: jax.Array, threshold: float = 0.3) -> jax.Array:
    """Eq. 13: ``v * kappa`` if the speed membership ``v <= threshold``, else 0."""
    return jnp.where(v <= threshold, v * kappa, 0.0)


def rule_remote_response(v: jax.Array, beta: jax.Array, ratio: jax.Array,
                         threshold: float = 0.7) -> jax.Array:
    """Eq. 14: ``v * beta * d/D`` if the speed membership ``v >= threshold``, else 0."""
    return jnp.where(v >= threshold, v * beta * ratio, 0.0)


def _as_attributes(attributes: AUVAttributes | Mapping[str, jax.Array]) -> AUVAttributes:
    if isinstance(attributes, Mapping):
        missing = set(ATTRIBUTE_FIELDS) - set(attributes)
        if missing:
            raise ValueError(f"attributes lack fields {sorted(missing)}")
        return AUVAttributes(**{k: attributes[k] for k in ATTRIBUTE_FIELDS})
    return attributes


def scores(attributes: AUVAttributes | Mapping[str, jax.Array], distances: jax.Array,
           ranges: AttributeRanges = DEFAULT_RANGES) -> jax.Array:
    """ASMA score matrix S (Eq. 8-14), float32 ``[N, M]``.

    Args:
        attributes: :class:`AUVAttributes` or a mapping with its six field names, each ``[N]``,
            raw values in the units of ``ranges``.
        distances: d_ij, AUV i to target j, in m, ``[N, M]``.
        ranges: Eq. 8 normalisation ranges (static; not traced).

    Raises:
        ValueError: at trace time, when shapes disagree or a field is missing.
    """
    attributes = _as_attributes(attributes)
    distances = jnp.asarray(distances, jnp.float32)
    if distances.ndim != 2:
        raise ValueError(f"distances must be [N, M], got shape {distances.shape}")
    n = distances.shape[0]
    for name in ATTRIBUTE_FIELDS:
        shape = jnp.shape(getattr(attributes, name))
        if shape != (n,):
            raise ValueError(f"attributes.{name} has shape {shape}, expected ({n},) "
                             f"to match distances {distances.shape}")

    def mu(name: str) -> jax.Array:
        return membership(getattr(attributes, name), *getattr(ranges, name))[:, None]

    v, alpha, beta = mu("speed"), mu("acceleration"), mu("battery")
    kappa, epsilon = mu("capacity"), mu("energy_consumption")
    perception = jnp.clip(jnp.asarray(attributes.perception_range, jnp.float32),
                          *ranges.perception_range)[:, None]
    ratio = jnp.clip(distances / perception, 0.0, 1.0)
    return (rule_energy_regulation(v, alpha, beta, ratio)
            + rule_load_balancing(kappa, epsilon)
            + rule_comprehensive(v, alpha, epsilon)
            + rule_counter_reaction(v, alpha)
            + rule_fine_operation(v, kappa)
            + rule_remote_response(v, beta, ratio))


# --- Assignment ---------------------------------------------------------------------------------


def _check_scores(S: jax.Array | np.ndarray) -> tuple[int, int]:
    if S.ndim != 2:
        raise ValueError(f"S must be a score matrix [N, M], got shape {S.shape}")
    n, m = S.shape
    if m < 1 or n < m:
        raise ValueError(f"S has shape {S.shape}: need N >= M >= 1 (every target needs an AUV)")
    return n, m


def _solve_lap(cost: jax.Array) -> jax.Array:
    """Minimum-cost perfect matching of a square ``[n, n]`` cost matrix; ``+inf`` forbids an entry.

    Shortest-augmenting-path Hungarian algorithm (Kuhn-Munkres with Jonker-Volgenant style
    Dijkstra on reduced costs, O(n^3)): rows are added one at a time, each by a shortest path in
    the reduced costs ``cost - u - v``, which the dual potentials keep non-negative. Exact in exact
    arithmetic; in float32 the optimum is exact up to rounding of the cost sums. A feasible perfect
    matching must exist among the finite entries. Returns the column of each row, int32 ``[n]``.

    Index 0 of ``u``, ``v``, ``p``, ``way`` is a virtual row/column, so rows and columns are 1..n.
    """
    n = cost.shape[0]
    a = jnp.pad(cost, ((1, 0), (1, 0)))
    inf = jnp.array(jnp.inf, cost.dtype)

    def add_row(i, carry):
        u, v, p, way = carry
        p = p.at[0].set(i)

        def search_cond(s):
            p, j0, it = s[2], s[6], s[7]
            # Each step visits a new column, so n + 1 steps always suffice; the bound only
            # guarantees termination for inputs (NaN) that break the invariants.
            return (p[j0] != 0) & (it <= n)

        def search_step(s):
            u, v, p, way, minv, used, j0, it = s
            used = used.at[j0].set(True)
            i0 = p[j0]
            cur = a[i0] - u[i0] - v
            better = ~used & (cur < minv)
            minv = jnp.where(better, cur, minv)
            way = jnp.where(better, j0, way)
            free_minv = jnp.where(used, inf, minv)
            j1 = jnp.argmin(free_minv)
            delta = free_minv[j1]
            # Columns in the tree keep reduced cost 0 on their matched edges; the rest get closer.
            shift = jnp.where(used, delta, 0.0)
            u = u.at[p].add(shift)
            v = v - shift
            minv = jnp.where(used, minv, minv - delta)
            return u, v, p, way, minv, used, j1, it + 1

        minv = jnp.full(n + 1, inf)
        used = jnp.zeros(n + 1, bool)
        # First step unconditionally (the do-while of the textbook algorithm): column 0 holds row i.
        s = search_step((u, v, p, way, minv, used, jnp.int32(0), jnp.int32(0)))
        u, v, p, way, _, _, j0, _ = jax.lax.while_loop(search_cond, search_step, s)

        def aug_cond(s):
            j0, _, it = s
            return (j0 != 0) & (it <= n)

        def aug_step(s):
            j0, p, it = s
            j1 = way[j0]
            return j1, p.at[j0].set(p[j1]), it + 1

        _, p, _ = jax.lax.while_loop(aug_cond, aug_step, (j0, p, jnp.int32(0)))
        return u, v, p, way

    init = (jnp.zeros(n + 1, cost.dtype), jnp.zeros(n + 1, cost.dtype),
            jnp.zeros(n + 1, jnp.int32), jnp.zeros(n + 1, jnp.int32))
    _, _, p, _ = jax.lax.fori_loop(1, n + 1, add_row, init)
    col_of_row = jnp.zeros(n + 1, jnp.int32).at[p[1:]].set(jnp.arange(1, n + 1, dtype=jnp.int32))
    return col_of_row[1:] - 1


@functools.partial(jax.jit, static_argnames="balanced")
def assign(S: jax.Array, balanced: bool = False) -> jax.Array:
    """Exact score-maximising assignment of N AUVs to M targets, int32 ``[N]`` (target per AUV).

    Maximises ``sum_i S[i, a_i]`` subject to: every AUV tracks exactly one target and every
    target is tracked by at least one AUV; with ``balanced=True`` also every formation has
    floor(N/M) or ceil(N/M) members (which targets get the larger ones is optimised too).
    Jitted (``balanced`` static) and vmappable. Any optimal assignment may be returned under ties.

    Reduction to a square linear assignment (min cost = -score), after the row shift
    ``C[i, j] = max_k S[i, k] - S[i, j] >= 0``. A row shift adds the same constant to every
    column of row i, including augmented ones, so it changes no optimum; it keeps costs small and
    non-negative.

    * Default, an N x N matrix: M *mandatory* columns, column j = target j with cost C[:, j], and
      N - M *free* columns of cost 0 (= the row's best score); a row on a free column is decoded to
      its argmax target. Every perfect matching decodes to a feasible assignment (the M mandatory
      columns are filled, so every target is covered) of equal score, since a free-column row
      gets exactly its best score. Conversely, a feasible assignment a maps to a matching of score
      >= its own: put one member of each formation on its target's column, the others on free
      columns (each scores its row max >= S[i, a_i]). Hence max matching = max feasible score,
      and the decoded optimum matching is an optimal feasible assignment.
    * Balanced, with q = N // M, r = N % M: q copies of each target's column (all must be
      filled, a square matrix has no empty column); if r > 0, one *extra* copy per target (M more
      columns) and M - r *dummy* rows that cost 0 on extra copies and are forbidden (+inf)
      elsewhere, giving a square matrix of side N + M - r = M (q + 1). The dummies fill M - r
      extra copies, so the N real rows fill all M q mandatory copies and exactly r extra copies
      of r distinct targets: formations of q or q + 1. Conversely every balanced assignment is
      such a matching with the same cost, so optima coincide.

    Args:
        S: float scores ``[N, M]``, N >= M >= 1, finite (negative and equal values are fine).
        balanced: also require formation sizes to differ by at most one.

    Raises:
        ValueError: at trace time, if S is not 2-D or N < M.
    """
    S = jnp.asarray(S, jnp.float32)
    n, m = _check_scores(S)
    C = jnp.max(S, axis=1, keepdims=True) - S
    if not balanced:
        cost = jnp.concatenate([C, jnp.zeros((n, n - m), C.dtype)], axis=1)
        col = _solve_lap(cost)
        return jnp.where(col < m, col, jnp.argmax(S, axis=1)).astype(jnp.int32)
    q, r = divmod(n, m)
    copies = q + (r > 0)
    cost = jnp.tile(C, (1, copies))  # column c is a copy of target c % m; the last m are extras
    if r > 0:
        dummy = jnp.concatenate([jnp.full((m - r, m * q), jnp.inf, C.dtype),
                                 jnp.zeros((m - r, m), C.dtype)], axis=1)
        cost = jnp.concatenate([cost, dummy], axis=0)
    return (_solve_lap(cost)[:n] % m).astype(jnp.int32)


def asma_assign(attributes: AUVAttributes | Mapping[str, jax.Array], distances: jax.Array,
                ranges: AttributeRanges = DEFAULT_RANGES, balanced: bool = False) -> jax.Array:
    """Algorithm 2 end to end: :func:`scores` then :func:`assign`; int32 ``[N]``."""
    return assign(scores(attributes, distances, ranges), balanced=balanced)


def total_score(S: jax.Array, assignment: jax.Array) -> jax.Array:
    """Objective ``sum_i S[i, assignment_i]`` of an assignment (scalar)."""
    return jnp.take_along_axis(S, assignment[:, None], axis=1).sum()


def brute_force_assign(S: np.ndarray, balanced: bool = False,
                       max_candidates: int = 2_000_000) -> np.ndarray:
    """Host-side reference for :func:`assign`: enumerate all M**N assignments (tiny problems only).

    Returns an optimal feasible assignment, int32 ``[N]``; raises ``ValueError`` for N < M or when
    M**N exceeds ``max_candidates``.
    """
    S = np.asarray(S, np.float64)
    n, m = _check_scores(S)
    if m**n > max_candidates:
        raise ValueError(f"brute force over {m}**{n} assignments exceeds {max_candidates}")
    cand = np.array(list(itertools.product(range(m), repeat=n)), np.int64).reshape(-1, n)
    sizes = np.stack([(cand == j).sum(axis=1) for j in range(m)], axis=1)
    feasible = sizes.min(axis=1) >= 1
    if balanced:
        feasible &= sizes.max(axis=1) - sizes.min(axis=1) <= 1
    values = np.where(feasible, S[np.arange(n), cand].sum(axis=1), -np.inf)
    return cand[np.argmax(values)].astype(np.int32)
