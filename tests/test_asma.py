"""Tests of ASMA (paper Sec. V-A): Eq. 8 membership, Eq. 9-14 rules, exact constrained assignment.

`assign` is jitted per (shape, balanced); the tests reuse a few shapes so compiles stay few.
"""

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linear_sum_assignment

from jaxauv.env import asma
from jaxauv.env.asma import (
    DEFAULT_RANGES,
    AttributeRanges,
    AUVAttributes,
    assign,
    brute_force_assign,
    membership,
    scores,
)

SMALL_SHAPES = [(n, m) for m in range(1, 4) for n in range(m, 7)]  # N <= 6, M <= 3, N >= M


def sigmoid(x: float) -> float:
    return 1.0 / (1.0 + math.exp(-x))


# --- Eq. 8 and the rules, against hand-computed values -------------------------------------------


def test_membership_eq8():
    x = jnp.array([0.0, 0.5, 1.0, 1.5, 2.5, 3.0])
    # range [0.5, 2.5]: below -> 0, (1.0 - 0.5) / 2 = 0.25, (1.5 - 0.5) / 2 = 0.5, above -> 1.
    np.testing.assert_allclose(membership(x, 0.5, 2.5), [0.0, 0.0, 0.25, 0.5, 1.0, 1.0])
    assert membership(x, 0.5, 2.5).dtype == jnp.float32


def test_rule_energy_regulation_eq9():
    # (v^3 + 2 alpha^2) * sigmoid(beta) * (1 - d/D) = (0.125 + 2 * 0.0625) * sigmoid(1) * 0.5
    got = asma.rule_energy_regulation(0.5, 0.25, 1.0, 0.5)
    np.testing.assert_allclose(got, 0.25 * 0.7310585786 * 0.5, rtol=1e-6)
    # At the perception range the rule vanishes.
    assert float(asma.rule_energy_regulation(1.0, 1.0, 1.0, 1.0)) == 0.0


def test_rule_load_balancing_eq10():
    # cosh(epsilon - kappa) * sqrt|kappa - epsilon| = cosh(0.4) * sqrt(0.4) = 1.0810724 * 0.6324555
    np.testing.assert_allclose(asma.rule_load_balancing(0.2, 0.6), 1.0810724 * 0.6324555,
                               rtol=1e-6)
    # Symmetric in the sign of the difference; zero when the two memberships agree.
    np.testing.assert_allclose(asma.rule_load_balancing(0.6, 0.2), 1.0810724 * 0.6324555,
                               rtol=1e-6)
    assert float(asma.rule_load_balancing(0.3, 0.3)) == 0.0


def test_rule_comprehensive_eq11():
    # (0.5^2 + 0.25^2 + 0.6^2) / 3 = (0.25 + 0.0625 + 0.36) / 3
    np.testing.assert_allclose(asma.rule_comprehensive(0.5, 0.25, 0.6), 0.6725 / 3, rtol=1e-6)


def test_rule_counter_reaction_eq12():
    # 1 / (1 + exp(alpha - v)) = 1 / (1 + exp(-0.25)) = 1 / 1.7788008
    np.testing.assert_allclose(asma.rule_counter_reaction(0.5, 0.25), 1 / 1.7788008, rtol=1e-6)


def test_rule_fine_operation_eq13():
    # v * kappa when v <= 0.3 (inclusive), else 0.
    got = asma.rule_fine_operation(jnp.array([0.2, 0.3, 0.31]), 0.5)
    np.testing.assert_allclose(got, [0.1, 0.15, 0.0], rtol=1e-6)


def test_rule_remote_response_eq14():
    # v * beta * d/D when v >= 0.7 (inclusive), else 0: 0.8 * 0.5 * 0.25, 0.7 * 0.5 * 0.25, 0.
    got = asma.rule_remote_response(jnp.array([0.8, 0.7, 0.69]), 0.5, 0.25)
    np.testing.assert_allclose(got, [0.1, 0.0875, 0.0], rtol=1e-6)


def hand_attributes() -> dict[str, list[float]]:
    """Three AUVs whose memberships under DEFAULT_RANGES are round numbers."""
    return {
        # (1.5 - 0.5) / 2 = 0.5;   (2.5 - 0.5) / 2 = 1;   (0.9 - 0.5) / 2 = 0.2
        "speed": [1.5, 2.5, 0.9],
        # 0.375 / 1.5 = 0.25;      3 / 1.5 -> 1 (clipped);  0
        "acceleration": [0.375, 3.0, 0.0],
        # 4e5 / 4e5 = 1;           2e5 / 4e5 = 0.5;     0
        "battery": [4.0e5, 2.0e5, 0.0],
        # 2 / 10 = 0.2;            10 / 10 = 1;         5 / 10 = 0.5
        "capacity": [2.0, 10.0, 5.0],
        # (184 - 100) / 140 = 0.6; 0;                   1
        "energy_consumption": [184.0, 100.0, 240.0],
        # D = 1000 m;  50 m -> clipped up to the range minimum 100 m;  1000 m
        "perception_range": [1000.0, 50.0, 1000.0],
    }


HAND_DISTANCES = [[500.0, 2000.0],  # d/D = 0.5, 2 -> clipped to 1
                  [50.0, 25.0],  # d/D = 0.5, 0.25 (D = 100 m)
                  [0.0, 1000.0]]  # d/D = 0, 1


def hand_scores() -> np.ndarray:
    # AUV 0: v=0.5 alpha=0.25 beta=1 kappa=0.2 eps=0.6; Eq. 13 and 14 off (0.3 < v < 0.7).
    common0 = (math.cosh(0.4) * math.sqrt(0.4)  # Eq. 10
               + (0.25 + 0.0625 + 0.36) / 3  # Eq. 11
               + sigmoid(0.5 - 0.25))  # Eq. 12
    row0 = [0.25 * sigmoid(1.0) * (1 - 0.5) + common0,  # Eq. 9 at d/D = 0.5
            0.25 * sigmoid(1.0) * (1 - 1.0) + common0]  # Eq. 9 at d/D = 1
    # AUV 1: v=1 alpha=1 beta=0.5 kappa=1 eps=0; Eq. 14 on (v >= 0.7), Eq. 13 off.
    common1 = math.cosh(-1.0) * 1.0 + (1 + 1 + 0) / 3 + sigmoid(0.0)
    row1 = [3 * sigmoid(0.5) * (1 - 0.5) + common1 + 1 * 0.5 * 0.5,
            3 * sigmoid(0.5) * (1 - 0.25) + common1 + 1 * 0.5 * 0.25]
    # AUV 2: v=0.2 alpha=0 beta=0 kappa=0.5 eps=1; Eq. 13 on (v <= 0.3): 0.2 * 0.5.
    common2 = (math.cosh(0.5) * math.sqrt(0.5) + (0.04 + 0 + 1) / 3 + sigmoid(0.2 - 0.0)
               + 0.2 * 0.5)
    row2 = [0.008 * 0.5 * (1 - 0.0) + common2,
            0.008 * 0.5 * (1 - 1.0) + common2]
    return np.array([row0, row1, row2])


def test_scores_hand_computed():
    attrs = {k: jnp.array(v) for k, v in hand_attributes().items()}
    S = scores(attrs, jnp.array(HAND_DISTANCES))
    assert S.shape == (3, 2) and S.dtype == jnp.float32
    np.testing.assert_allclose(S, hand_scores(), rtol=1e-5)
    # The struct form gives the same matrix.
    np.testing.assert_array_equal(scores(AUVAttributes(**attrs), jnp.array(HAND_DISTANCES)), S)


# --- Bad input ----------------------------------------------------------------------------------


@pytest.mark.parametrize("field, value", [
    ("speed", (2.5, 2.5)),
    ("acceleration", (1.0, 0.0)),
    ("battery", (0.0, math.inf)),
    ("capacity", (math.nan, 1.0)),
    ("energy_consumption", (120.0, 20.0)),
    ("perception_range", (0.0, 1000.0)),
])
def test_attribute_ranges_validation_names_field(field, value):
    with pytest.raises(ValueError, match=field):
        AttributeRanges(**{field: value})
    # validate() on an instance whose field was replaced behind the constructor's back.
    bad = AttributeRanges()
    object.__setattr__(bad, field, value)
    with pytest.raises(ValueError, match=field):
        bad.validate()


def test_scores_bad_shapes():
    attrs = {k: jnp.array(v) for k, v in hand_attributes().items()}
    with pytest.raises(ValueError, match="speed"):
        scores({**attrs, "speed": jnp.ones(4)}, jnp.array(HAND_DISTANCES))
    with pytest.raises(ValueError, match="battery"):
        scores({k: v for k, v in attrs.items() if k != "battery"}, jnp.array(HAND_DISTANCES))
    with pytest.raises(ValueError, match=r"\[N, M\]"):
        scores(attrs, jnp.ones(3))


@pytest.mark.parametrize("shape", [(2, 3), (3, 0), (4,)])
def test_assign_bad_shapes(shape):
    for balanced in (False, True):
        with pytest.raises(ValueError, match="N >= M|score matrix"):
            assign(jnp.zeros(shape), balanced=balanced)
        with pytest.raises(ValueError, match="N >= M|score matrix"):
            brute_force_assign(np.zeros(shape), balanced=balanced)


# --- assign against brute force -----------------------------------------------------------------


def objective(S: np.ndarray, a: np.ndarray) -> float:
    S = np.asarray(S, np.float64)
    return float(S[np.arange(S.shape[0]), np.asarray(a)].sum())


def check_feasible(a: np.ndarray, m: int, balanced: bool) -> None:
    a = np.asarray(a)
    assert a.dtype == np.int32
    assert a.min() >= 0 and a.max() < m
    sizes = np.bincount(a, minlength=m)
    assert sizes.min() >= 1, f"a target is untracked: sizes {sizes}"
    if balanced:
        q = a.size // m
        assert set(sizes.tolist()) <= {q, q + 1}, f"unbalanced formations {sizes}"


def check_optimal(S: np.ndarray, balanced: bool) -> bool:
    """Assert ``assign`` reaches the brute-force optimum on ``S``; return whether the coverage
    constraints bind there (each AUV's own best target would score more than the optimum)."""
    a = np.asarray(assign(jnp.asarray(S), balanced=balanced))
    check_feasible(a, S.shape[1], balanced)
    best = objective(S, brute_force_assign(S, balanced))
    # Exact for the integer-valued instances; float32 rounding of the cost sums otherwise.
    tol = 1e-5 * S.shape[0] * float(np.abs(S).max())
    assert objective(S, a) >= best - tol, (S, a, best)
    return float(S.max(axis=1).astype(np.float64).sum()) > best + tol


def random_instance(rng: np.random.Generator, kind: int, n: int, m: int) -> np.ndarray:
    """Score matrices with many ties, negative values and extreme scales."""
    shape = (n, m)
    makers = [
        lambda: rng.integers(-3, 4, shape),  # small integers: ties everywhere
        lambda: rng.normal(0.0, 10.0, shape),  # mixed signs
        lambda: np.full(shape, rng.normal()),  # all equal
        lambda: np.tile(rng.integers(-2, 3, (1, m)), (n, 1)),  # identical AUVs
        lambda: rng.integers(0, 2, shape),  # binary
        lambda: rng.uniform(-101.0, -100.0, shape),  # all negative
        lambda: rng.normal(0.0, 1e-6, shape),  # tiny
        lambda: rng.normal(0.0, 1e6, shape),  # large
    ]
    return makers[kind % len(makers)]().astype(np.float32)


INSTANCES_PER_SHAPE = 40


@pytest.mark.parametrize("balanced", [False, True])
def test_assign_matches_brute_force_all_small_shapes(balanced):
    rng = np.random.default_rng(1234 + balanced)
    binding = [check_optimal(random_instance(rng, k, n, m), balanced)
               for n, m in SMALL_SHAPES for k in range(INSTANCES_PER_SHAPE)]
    # the instances must exercise the constraints: where every AUV may take its own best
    # target, a per-AUV argmax would pass this test without any assignment logic
    assert sum(binding) >= 0.1 * len(binding), sum(binding)  # 101 of 600 without balance


@settings(max_examples=150, deadline=None, database=None)
@given(data=st.data())
def test_assign_property_vs_brute_force(data):
    n, m = data.draw(st.sampled_from(SMALL_SHAPES))
    balanced = data.draw(st.booleans())
    values = st.one_of(st.integers(-3, 3).map(float),
                       st.floats(-1e3, 1e3, allow_nan=False, width=32))
    S = np.array(data.draw(st.lists(values, min_size=n * m, max_size=n * m)),
                 np.float32).reshape(n, m)
    check_optimal(S, balanced)


# --- Paper scenario sizes -----------------------------------------------------------------------


@functools.partial(jax.jit, static_argnums=(1, 2))
def random_scores(key: jax.Array, n: int, m: int) -> jax.Array:
    """ASMA scores of random REMUS-100-class AUVs ~1 km from targets near the origin."""
    keys = jax.random.split(key, 8)
    lo = {name: getattr(DEFAULT_RANGES, name)[0] for name in asma.ATTRIBUTE_FIELDS}
    hi = {name: getattr(DEFAULT_RANGES, name)[1] for name in asma.ATTRIBUTE_FIELDS}
    attrs = {name: jax.random.uniform(k, (n,), minval=lo[name], maxval=hi[name])
             for k, name in zip(keys[:6], asma.ATTRIBUTE_FIELDS, strict=True)}
    auv = jax.random.uniform(keys[6], (n, 3), minval=-1100.0, maxval=1100.0)
    target = jax.random.uniform(keys[7], (m, 3), minval=-50.0, maxval=50.0)
    return scores(attrs, jnp.linalg.norm(auv[:, None] - target[None], axis=-1))


def best_cover_value(S: np.ndarray) -> float:
    """Independent optimum of the default mode: DP over AUVs with the set of covered targets."""
    n, m = S.shape
    best = {0: 0.0}
    for i in range(n):
        nxt: dict[int, float] = {}
        for mask, value in best.items():
            for j in range(m):
                key = mask | (1 << j)
                nxt[key] = max(nxt.get(key, -math.inf), value + float(S[i, j]))
        best = nxt
    return best[(1 << m) - 1]


@pytest.mark.parametrize("n, m", [(4, 2), (6, 3), (12, 4)])
def test_paper_scenarios(n, m):
    for seed in range(5):
        S = np.asarray(random_scores(jax.random.PRNGKey(seed), n, m), np.float64)
        a = np.asarray(assign(jnp.asarray(S, jnp.float32)))
        check_feasible(a, m, balanced=False)
        np.testing.assert_allclose(objective(S, a), best_cover_value(S), rtol=1e-6)
        b = np.asarray(assign(jnp.asarray(S, jnp.float32), balanced=True))
        check_feasible(b, m, balanced=True)
        if n % m == 0:  # equal formations: a plain LAP on q copies per target (scipy)
            assert (np.bincount(b, minlength=m) == n // m).all()
            copies = np.tile(S, (1, n // m))
            rows, cols = linear_sum_assignment(copies, maximize=True)
            np.testing.assert_allclose(objective(S, b), copies[rows, cols].sum(), rtol=1e-6)


def test_balanced_with_remainder_gives_extra_member_to_best_target():
    # 5 AUVs, 2 targets: sizes 3 + 2. Every AUV prefers target 1 by a margin that decides which
    # target gets the third member; the unconstrained optimum puts 4 on target 1.
    S = np.array([[0.0, 1.0], [0.0, 2.0], [0.0, 3.0], [0.0, 4.0], [0.0, 5.0]], np.float32)
    np.testing.assert_array_equal(assign(jnp.asarray(S), balanced=True), [0, 0, 1, 1, 1])
    np.testing.assert_array_equal(assign(jnp.asarray(S)), [0, 1, 1, 1, 1])


# --- jit and vmap -------------------------------------------------------------------------------


def test_scores_jit_and_vmap():
    batch, n, m = 64, 6, 3
    keys = jax.random.split(jax.random.PRNGKey(0), batch)
    batched = jax.jit(jax.vmap(lambda k: random_scores(k, n, m)))(keys)
    assert batched.shape == (batch, n, m) and batched.dtype == jnp.float32
    assert bool(jnp.all(jnp.isfinite(batched)))
    for b in (0, 17, 63):
        np.testing.assert_allclose(batched[b], random_scores(keys[b], n, m), rtol=1e-6)


@pytest.mark.parametrize("balanced", [False, True])
def test_assign_vmap_matches_single(balanced):
    batch, n, m = 64, 6, 3
    rng = np.random.default_rng(7)
    S = np.stack([random_instance(rng, k, n, m) for k in range(batch)])
    batched = np.asarray(jax.jit(jax.vmap(functools.partial(assign, balanced=balanced)))(S))
    assert batched.shape == (batch, n) and batched.dtype == np.int32
    for s, a in zip(S, batched, strict=True):
        check_feasible(a, m, balanced)
        single = np.asarray(assign(jnp.asarray(s), balanced=balanced))
        tol = 1e-5 * n * float(np.abs(s).max())
        assert abs(objective(s, a) - objective(s, single)) <= tol


def test_asma_assign_end_to_end():
    attrs = {k: jnp.array(v) for k, v in hand_attributes().items()}
    # 3 AUVs, 2 targets, from the hand-computed S: every target covered, the best such plan.
    a = np.asarray(asma.asma_assign(attrs, jnp.array(HAND_DISTANCES)))
    check_feasible(a, 2, balanced=False)
    S = hand_scores()
    assert objective(S, a) == pytest.approx(objective(S, brute_force_assign(S)), rel=1e-6)
