"""HSARL: acoustic link model, beacon views, failures and re-planning, critic scope, validation.

One wrapper step is compiled for the whole file (link numbers, faults and hazards are parameters),
plus one vmapped step.
"""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxauv
from jaxauv.env import asma
from jaxauv.hierarchy import (
    HSARLConfig,
    HSARLWrapper,
    LinkParams,
    TargetView,
    alive_assign,
    augment_observations,
    critic_mask,
    link_delay,
    transmit,
)

STAY = 6
STEPS = 30


class Sim:
    """A 4v2 wrapper with jitted reset / step (step may trace once)."""

    def __init__(self):
        self.env, self.env_params = jaxauv.make("4v2", episode_length=STEPS)
        self.wrapper = HSARLWrapper(self.env, HSARLConfig(beacon_interval=2, failure_timeout=2,
                                                          max_failures=1))
        self.reset = jax.jit(self.wrapper.reset)
        self.step = jax.jit(chex.assert_max_traces(self.wrapper.step, n=1))
        self.dt = self.env.env_config.decision_dt

    def params(self, **link):
        return self.wrapper.default_params(self.env_params, link=LinkParams(**link))

    def run(self, params, seed=0, steps=STEPS):
        """Stay-in-place episode; returns the initial state and per-step (obs, state, r, info)."""
        obs, state = self.reset(jax.random.PRNGKey(seed), params)
        actions = jnp.full((self.env.num_agents,), STAY, jnp.int32)
        out = []
        for k in jax.random.split(jax.random.PRNGKey(seed + 1), steps):
            obs, state, reward, _, info = self.step(k, state, actions, params)
            out.append((obs, state, reward, jax.device_get(info)))
        return state, out


@pytest.fixture(scope="module")
def sim():
    return Sim()


# --- Link model --------------------------------------------------------------------------------


def test_transmit_loss_fraction_delay_and_range():
    link = LinkParams(loss_prob=0.3, bit_rate=1000.0, max_range=3000.0, processing_delay=0.2)
    n = 8000
    distance = jnp.linspace(10.0, 2900.0, n)
    dst = jnp.stack([distance, jnp.zeros(n), jnp.zeros(n)], axis=-1)
    size = jnp.full((n,), 50.0)
    send = jnp.full((n,), 4.0)
    in_flight, arrival, stats = transmit(jax.random.PRNGKey(0), link, jnp.ones(n, bool), send,
                                         jnp.zeros((n, 3)), dst, size)
    lost = 1.0 - float(jnp.mean(in_flight))
    sigma = np.sqrt(0.3 * 0.7 / n)
    assert abs(lost - 0.3) < 4 * sigma
    assert int(stats[0]) == n and int(stats[1]) == n - int(jnp.sum(in_flight))
    assert float(stats[2]) == pytest.approx(50.0 * n)
    expected = 4.0 + 50 * 8 / 1000.0 + distance / 1500.0 + 0.2  # tx + propagation + processing
    np.testing.assert_allclose(4.0 + link_delay(distance, 50.0, link), expected, rtol=1e-6)
    np.testing.assert_allclose(arrival[in_flight], expected[in_flight], rtol=1e-6)
    assert bool(jnp.all(jnp.isinf(arrival[~in_flight])))
    # Beyond max_range nothing is delivered, even on a perfect channel.
    far = transmit(jax.random.PRNGKey(1), link.replace(loss_prob=0.0), jnp.ones(2, bool),
                   jnp.zeros(2), jnp.zeros((2, 3)), jnp.asarray([[2999.0, 0, 0], [3001.0, 0, 0]]),
                   jnp.ones(2))[0]
    assert far.tolist() == [True, False]


def test_beacon_messages_delayed_as_configured(sim):
    """Slow sound: the GC's SYNs of round 0 are in flight with arrival = burst + d / c + proc."""
    params = sim.params(loss_prob=0.0, sound_speed=50.0)
    obs, state = sim.reset(jax.random.PRNGKey(3), params)
    actions = jnp.full((4,), STAY, jnp.int32)
    es0, hs0 = state
    _, (es, hs), _, _, info = sim.step(jax.random.PRNGKey(4), state, actions, params)
    distance = jnp.linalg.norm(es0.auv_pos[hs0.gc_hosts], axis=-1)  # GC at the origin
    tx = (8 + 14 * 2) * 8 / 2400.0  # SYN: header + 2 target estimates
    expected = jnp.asarray([0.0, tx]) + tx + distance / 50.0 + 0.1
    np.testing.assert_allclose(hs.link_a.arrival, expected, rtol=1e-5)
    assert int(info["messages_sent"]) == 2 and int(info["messages_delivered"]) == 0
    assert float(jnp.min(expected)) > 2 * sim.dt  # ~1 km at 50 m/s: nothing arrives soon


def test_loss_extremes(sim):
    _, perfect = sim.run(sim.params(loss_prob=0.0))
    _, dead_channel = sim.run(sim.params(loss_prob=1.0))
    assert sum(int(i["messages_lost"]) for *_, i in perfect) == 0
    assert sum(int(i["messages_delivered"]) for *_, i in perfect) > 20
    sent = sum(int(i["messages_sent"]) for *_, i in dead_channel)
    assert sent > 0
    assert sum(int(i["messages_lost"]) for *_, i in dead_channel) == sent
    assert sum(int(i["messages_delivered"]) for *_, i in dead_channel) == 0
    assert sum(float(i["bytes_sent"]) for *_, i in perfect) > 0


# --- Views ---------------------------------------------------------------------------------------


def test_view_staleness_grows_without_updates_and_resets_on_delivery(sim):
    _, lossy = sim.run(sim.params(loss_prob=1.0))
    for k, (*_, info) in enumerate(lossy):
        now = (k + 1) * sim.dt  # views were synchronised at reset (t = 0), nothing arrives since
        assert float(info["gc_staleness_mean"]) == pytest.approx(now)
        assert float(info["gc_staleness_max"]) == pytest.approx(now)
    _, perfect = sim.run(sim.params(loss_prob=0.0))
    ages = np.asarray([float(i["gc_staleness_max"]) for *_, i in perfect])
    interval = 2 * sim.dt
    assert ages.max() <= 3 * interval  # pipelined: the global view lags by about a round
    assert np.any(np.diff(ages) < 0)  # deliveries refresh the records
    lc = np.asarray([float(i["lc_staleness_max"]) for *_, i in perfect])
    assert lc.max() <= 2 * interval


def test_augmented_observation_layout(sim):
    params = sim.params(loss_prob=0.0)
    _, out = sim.run(params, steps=3)
    obs, (es, hs), _, info = out[-1]
    env_dim, m = sim.env.obs_dim, sim.env.num_targets
    assert obs.shape == (4, sim.wrapper.obs_dim) and sim.wrapper.obs_dim == env_dim + 4 * m
    extra = np.asarray(obs[:, env_dim:]).reshape(4, m, 4)
    block = np.asarray(obs[:, sim.env.layout.slice("targets")]).reshape(4, m, 8)
    detected = np.asarray(info["detected_targets"])
    assert detected.any()
    # Detected targets: the own sonar estimate (same relative position), age 0.
    np.testing.assert_allclose(extra[..., :3][detected], block[..., :3][detected], atol=1e-5)
    assert np.all(extra[..., 3][detected] == 0.0)


def test_augment_observations_fills_from_view_with_age():
    knowledge = TargetView(pos=jnp.asarray([[[1000.0, 0, 0], [0, 2000.0, 0]]]),
                           vel=jnp.zeros((1, 2, 3)), stamp=jnp.asarray([[10.0, 40.0]]))
    out = augment_observations(jnp.zeros((1, 5)), jnp.asarray([[0.0, 0.0, -100.0]]), knowledge,
                               now=jnp.float32(70.0), age_scale=30.0)
    assert out.shape == (1, 5 + 8)
    np.testing.assert_allclose(out[0, 5:], [1.0, 0, 0.1, 1.0, 0, 2.0, 0.1, 1.0], rtol=1e-6)


# --- Failures and re-planning -------------------------------------------------------------------


def test_failed_formation_is_reassigned_and_coverage_holds(sim):
    _, (es0, _) = sim.reset(jax.random.PRNGKey(0), sim.params())
    lost_formation = [int(i) for i in np.flatnonzero(np.asarray(es0.assignment) == 0)]
    assert len(lost_formation) == 2  # balanced 4v2: both members of formation 0 fail at step 3
    params = sim.wrapper.default_params(sim.env_params, link=LinkParams(loss_prob=0.0),
                                        fault_schedule=[(i, 3) for i in lost_formation])
    (es, hs), out = sim.run(params)
    alive = np.asarray(es.alive)
    assert alive.sum() == 2 and not alive[lost_formation].any()
    coverage = np.asarray([bool(i["coverage"]) for *_, i in out])
    assert coverage[:3].all() and not coverage[3]  # lost at the failure ...
    recovered = int(np.argmax(coverage[3:])) + 3
    assert coverage[recovered:].all() and recovered < STEPS - 5  # ... restored by the re-plan
    assert any(bool(i["replanned"]) for *_, i in out)
    held = np.asarray(es.assignment)[alive]
    assert sorted(held.tolist()) == [0, 1]
    assert all(alive[int(h)] for h in np.asarray(hs.lc_host))  # new LCs are alive AUVs
    for obs, _, reward, info in out:
        assert np.isfinite(np.asarray(obs)).all() and np.isfinite(np.asarray(reward)).all()
        assert np.isfinite(info["gc_staleness_max"]) and np.isfinite(info["bytes_sent"])


def test_random_failures_respect_the_cap(sim):
    params = sim.wrapper.default_params(sim.env_params, fault_hazard=1.0)
    (es, _), out = sim.run(params, steps=6)
    assert [int(i["num_alive"]) for *_, i in out] == [3] * 6  # hazard 1, max_failures 1
    assert np.asarray(es.alive).tolist() == [False, True, True, True]  # lowest index first
    assert all(np.isfinite(np.asarray(o)).all() for o, *_ in out)


@pytest.mark.parametrize("balanced", [False, True])
def test_alive_assign_matches_asma_when_all_alive(balanced):
    scores = jax.random.uniform(jax.random.PRNGKey(5), (6, 3)) * 4.0
    ours = alive_assign(scores, jnp.ones(6, bool), balanced)
    reference = asma.assign(scores, balanced=balanced)
    assert float(asma.total_score(scores, ours)) == pytest.approx(
        float(asma.total_score(scores, reference)), rel=1e-5)
    sizes = np.bincount(np.asarray(ours), minlength=3)
    assert sizes.min() >= 1 and (not balanced or sizes.max() - sizes.min() <= 1)


@pytest.mark.parametrize("balanced", [False, True])
def test_alive_assign_skips_dead_auvs(balanced):
    scores = jax.random.uniform(jax.random.PRNGKey(6), (6, 3)) * 4.0
    # Dead AUVs 0 and 3 would be everyone's favourites on target 2: they must not cover it.
    scores = scores.at[jnp.asarray([0, 3]), 2].set(100.0)
    alive = jnp.asarray([False, True, True, False, True, True])
    ours = np.asarray(alive_assign(scores, alive, balanced))
    live = np.asarray(alive)
    sizes = np.bincount(ours[live], minlength=3)
    assert sizes.min() >= 1 and (not balanced or sizes.max() - sizes.min() <= 1)
    best = asma.brute_force_assign(np.asarray(scores)[live], balanced=balanced)
    assert float(np.asarray(scores)[live][np.arange(4), ours[live]].sum()) == pytest.approx(
        float(np.asarray(scores)[live][np.arange(4), best].sum()), rel=1e-5)


def test_alive_assign_fewer_alive_than_targets_covers_as_many_as_possible():
    scores = jax.random.uniform(jax.random.PRNGKey(7), (4, 3))
    alive = jnp.asarray([False, True, False, True])
    ours = np.asarray(alive_assign(scores, alive))
    assert len(set(ours[[1, 3]].tolist())) == 2


# --- Critic scope ---------------------------------------------------------------------------------


def test_critic_mask_scopes():
    formation = jnp.asarray([0, 1, 0, -1, 1])  # AUV 3 failed
    alive = np.asarray(formation) >= 0
    everyone = np.asarray(critic_mask(formation, "all"))
    np.testing.assert_array_equal(everyone, alive[None, :] | np.eye(5, dtype=bool))
    local = np.asarray(critic_mask(formation, "local"))
    same = np.asarray(formation)[:, None] == np.asarray(formation)[None, :]
    np.testing.assert_array_equal(local, (same & alive[None, :]) | np.eye(5, dtype=bool))
    assert local[0].tolist() == [True, False, True, False, False]
    assert local[3].tolist() == [False, False, False, True, False]  # a dead AUV: itself only
    batched = np.asarray(critic_mask(jnp.stack([formation, jnp.zeros(5, jnp.int32)]), "local"))
    np.testing.assert_array_equal(batched[0], local)
    assert batched[1].all()
    with pytest.raises(ValueError, match="critic_scope"):
        critic_mask(formation, "global")


def test_info_carries_the_configured_critic_mask(sim):
    _, out = sim.run(sim.params(), steps=1)
    _, (es, _), _, info = out[0]
    np.testing.assert_array_equal(info["critic_mask"], np.ones((4, 4), bool))


# --- jit / vmap ----------------------------------------------------------------------------------


def test_vmap_step_matches_single_steps(sim):
    params = sim.params(loss_prob=0.2)
    resets = [sim.reset(jax.random.PRNGKey(s), params) for s in (10, 11)]
    states = jax.tree.map(lambda *x: jnp.stack(x), *[s for _, s in resets])
    keys = jax.random.split(jax.random.PRNGKey(12), 2)
    actions = jnp.full((2, 4), 4, jnp.int32)
    vstep = jax.jit(jax.vmap(sim.wrapper.step, in_axes=(0, 0, 0, None)))
    obs, _, reward, _, info = vstep(keys, states, actions, params)
    assert obs.shape == (2, 4, sim.wrapper.obs_dim)
    for b in range(2):
        single = sim.step(keys[b], resets[b][1], actions[b], params)
        # the whole observation, sonar noise and stale views included (threefry keys draw the
        # same bits under vmap)
        np.testing.assert_allclose(obs[b], single[0], rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(reward[b], single[2], rtol=1e-4, atol=1e-5)
        for name in ("messages_sent", "messages_delivered", "messages_lost", "num_alive"):
            assert int(info[name][b]) == int(single[4][name])


# --- Validation -----------------------------------------------------------------------------------


@pytest.mark.parametrize("field, value", [("loss_prob", 1.5), ("loss_prob", -0.1),
                                          ("bit_rate", 0.0), ("max_range", -1.0),
                                          ("sound_speed", 0.0)])
def test_link_params_validation_names_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        LinkParams(**{field: value}).validate()


@pytest.mark.parametrize("field, value", [("beacon_interval", 0), ("beacon_interval", 1.5),
                                          ("critic_scope", "global"), ("failure_timeout", 0),
                                          ("max_failures", -1), ("age_scale", 0.0)])
def test_config_validation_names_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        HSARLConfig(**{field: value})


def test_fleet_validation_names_the_field(sim):
    with pytest.raises(ValueError, match="max_failures"):
        HSARLWrapper(sim.env, HSARLConfig(max_failures=5))
    with pytest.raises(ValueError, match="fault_schedule"):
        sim.wrapper.default_params(sim.env_params, fault_schedule=[(4, 1)])
    with pytest.raises(ValueError, match="fault_schedule"):
        sim.wrapper.default_params(sim.env_params, fault_schedule=[(1, -2)])
    with pytest.raises(ValueError, match="max_failures"):  # 4 scheduled + 1 random > 4 AUVs
        sim.wrapper.default_params(sim.env_params, fault_schedule=[(i, 1) for i in range(4)])
    with pytest.raises(ValueError, match="fault_hazard"):
        sim.wrapper.default_params(sim.env_params, fault_hazard=2.0)
