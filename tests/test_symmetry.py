"""A fair comparison by construction: every off-policy algorithm offers the same options with the
same defaults, every tuning grid has the same size, and tuning and report seeds are disjoint."""

from __future__ import annotations

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxauv import cli
from jaxauv.algos import REGISTRY, dsbm
from jaxauv.algos.common import EnvSpec, Transition, clip_by_network_norm, hparams_of
from jaxauv.config import (
    ALGO_SPECIFIC,
    CRITIC_STATE_CHOICES,
    CRITIC_STATES,
    FLAT_CRITICS,
    OFF_POLICY,
    TUNABLE_KNOBS,
    AlgoConfig,
    SweepConfig,
    algo_config,
    budget,
)
from jaxauv.env.observation import ObservationLayout
from jaxauv.env.world_state import world_state_dim
from jaxauv.study import tune

#: the layout options a comparison must offer every off-policy algorithm alike
LAYOUT_OPTIONS = {"share_actor": (True, False), "share_critic": (True, False),
                  "critic_state": CRITIC_STATES}
LAYOUT = ObservationLayout(3, 1)
SPEC = EnvSpec(3, LAYOUT.size, 7, LAYOUT, world_state_dim(3, 1))


def test_every_off_policy_algorithm_has_every_layout_option_with_one_default():
    for option, values in LAYOUT_OPTIONS.items():
        owners = ALGO_SPECIFIC.get(option, OFF_POLICY)
        assert set(OFF_POLICY) <= set(owners), f"{option} is not offered to every algorithm"
        defaults = {name: getattr(algo_config(name), option) for name in OFF_POLICY}
        assert len(set(defaults.values())) == 1, f"{option} defaults differ: {defaults}"
        for name in OFF_POLICY:
            allowed = CRITIC_STATE_CHOICES.get(name, CRITIC_STATES) \
                if option == "critic_state" else values
            for value in allowed:
                algo_config(name, **{option: value}).validate()
    # the options no off-policy algorithm may lack beyond the layout: one default for all
    shared = [f.name for f in dataclasses.fields(AlgoConfig)
              if f.name not in ALGO_SPECIFIC and f.name != "name"]
    for option in shared:
        values = {name: getattr(algo_config(name), option) for name in OFF_POLICY}
        assert len(set(values.values())) == 1, f"{option} defaults differ: {values}"


def test_the_command_line_hands_every_layout_option_through():
    import tyro

    args = tyro.cli(cli.TrainArgs, args=[
        "--algo", "matd3", "--budget", "smoke", "--share-actor", "False", "--share-critic",
        "False", "--critic-state", "observations", "--critic-encoder", "mean_field"])
    algo = args.config().algo
    assert (algo.share_actor, algo.share_critic, algo.critic_encoder) == (False, False,
                                                                          "mean_field")
    with pytest.raises(ValueError, match="critic_encoder"):
        tyro.cli(cli.TrainArgs, args=["--algo", "maac", "--budget", "smoke",
                                      "--critic-encoder", "mean_field"]).config()


def test_every_algorithm_has_a_tunable_knob_and_an_equal_grid():
    spec = tune.load_grids()
    grids = spec["grids"]
    assert set(grids) == set(TUNABLE_KNOBS)
    sizes = {name: len(tune.configurations(grid)) for name, grid in grids.items()}
    assert len(set(sizes.values())) == 1 and 8 <= next(iter(sizes.values())) <= 12, sizes
    for name, grid in grids.items():
        assert set(grid) - {"lr", "tau"} <= set(TUNABLE_KNOBS[name]), name
        assert set(grid) - {"lr", "tau"}, f"{name} tunes none of its own knobs"
    tuning, report = tune.seeds_of(spec["tuning_seeds"]), tune.seeds_of(spec["report_seeds"])
    assert not set(tuning) & set(report) and len(report) == 8
    cfg = tune.tuning_config("maddpg", "4v2", False, "smoke")
    assert cfg.num_members == sizes["maddpg"] * len(tuning)
    chosen = {"lr": 1e-3, "tau": 1e-3, "logit_reg": 1e-2}
    reported = tune.report_config(cfg, chosen)
    assert (reported.algo.lr, reported.algo.tau, reported.algo.logit_reg) == (1e-3, 1e-3, 1e-2)
    assert reported.num_members == 8 and reported.sweep.seed == report[0]


def test_a_selection_is_retrained_only_for_its_own_algorithm_reward_and_budget(tmp_path):
    cfg = tune.tuning_config("maddpg", "12v4", False, "smoke")
    record = {"algo": "maddpg", "scenario": "4v2", "current": False, "budget": "smoke",
              "reward": "shaped", "grid": [{"lr": 1e-3}], "scores": [], "selected": {"lr": 1e-3},
              "tuning_seeds": [100, 101]}
    (tmp_path / "tuning.json").write_text(json.dumps(record))
    loaded = tune.load_selection(tmp_path, cfg)
    assert loaded["tuned_on"] == {"scenario": "4v2", "current": False}
    assert loaded["selected"] == {"lr": 1e-3}
    summary_file = tmp_path / "tuning_maddpg_4v2_current-off_shaped_smoke.json"
    summary_file.write_text(json.dumps({**record, "kind": "tuning", "report_seeds": [0]}))
    assert tune.load_selection(summary_file, cfg) == loaded
    for change in ({"reward": "paper"}, {"algo": "matd3"}, {"budget": "small"},
                   {"tuned_on": {"scenario": "4v2", "current": True}}):
        (tmp_path / "tuning.json").write_text(json.dumps({**record, **change}))
        with pytest.raises(ValueError, match="tuned with|retrained from"):
            tune.load_selection(tmp_path / "tuning.json", cfg)
    with pytest.raises(ValueError, match="does not exist"):
        tune.load_selection(tmp_path / "missing.json", cfg)
    # the command line hands --selected-from through (refused here before anything compiles)
    with pytest.raises(SystemExit, match="error: .* was tuned with"):
        cli.main(["tune", "--algo", "masac", "--scenario", "12v4", "--budget", "smoke",
                  "--out", str(tmp_path / "out"), "--selected-from", str(summary_file)])


def test_selection_takes_the_best_mean_then_the_lower_error():
    scores = [{"config": {"lr": 1.0}, "mean": 0.5, "distance_error_m": [9.0, 9.0]},
              {"config": {"lr": 2.0}, "mean": 0.7, "distance_error_m": [20.0, np.nan]},
              {"config": {"lr": 3.0}, "mean": 0.7, "distance_error_m": [8.0, 8.0]}]
    assert tune.select(scores) == {"lr": 3.0}


def _batch(b: int, spec: EnvSpec, seed: int = 0) -> Transition:
    k = jax.random.split(jax.random.PRNGKey(seed), 5)
    n, d = spec.num_agents, spec.obs_dim
    zeros = jnp.zeros(b)
    state = jax.random.normal(k[4], (b, spec.state_dim))
    return Transition(jax.random.normal(k[0], (b, n, d)), jax.random.randint(k[1], (b, n), 0, 7),
                      -jax.random.uniform(k[2], (b, n)), jax.random.normal(k[3], (b, n, d)),
                      zeros, zeros, -jax.random.uniform(k[2], (b, n)),
                      jnp.zeros((b, n), jnp.int32), state, state)


@pytest.mark.parametrize("name", [n if n in ("maddpg", "maac") else
                                  pytest.param(n, marks=pytest.mark.slow) for n in OFF_POLICY])
def test_every_layout_builds_and_updates_with_its_shapes(name):
    """Each option away from the default builds, stacks its networks as it says, and traces one
    update (abstractly: no compilation)."""
    tiny = {"batch_size": 8, "buffer_size": 32, "min_buffer": 8, "hidden": 8}
    variants = [{}, {"share_actor": False}, {"share_critic": False}]
    variants += [{"critic_state": s} for s in CRITIC_STATE_CHOICES.get(name, CRITIC_STATES)
                 if s != "observations"]
    if name in FLAT_CRITICS:
        variants += [{"critic_encoder": "mean_field", "share_critic": share}
                     for share in (True, False)]
    for variant in variants:
        cfg = algo_config(name, **tiny, **variant).validate()
        algo = REGISTRY[name](cfg, SPEC, 100)
        hp = hparams_of(cfg)
        state = jax.eval_shape(algo.init, jax.random.PRNGKey(0), hp)
        actor_stacked = [leaf.shape[0] == 3 for leaf in jax.tree.leaves(state.actor)]
        assert all(actor_stacked) == (not cfg.share_actor), (name, variant)
        assert algo.world_state == (cfg.critic_state != "observations"), (name, variant)
        items = _batch(8, SPEC)
        if not algo.world_state:
            items = items._replace(state=None, next_state=None)
        full = jax.eval_shape(algo.observe, state, items)
        new, metrics = jax.eval_shape(algo.update, full, jax.random.PRNGKey(1), hp)
        assert jax.tree.structure(new) == jax.tree.structure(state)
        assert all(m.shape == () for m in metrics.values())


def test_per_network_clipping_scales_each_network_on_its_own():
    # two stacked networks: one with gradient norm 5 (3-4-0), one with norm 0.5
    grads = {"w": jnp.asarray([[3.0, 4.0], [0.3, 0.4]]), "b": jnp.asarray([0.0, 0.0])}
    clipped = clip_by_network_norm(grads, 1.0, stacked=1)
    np.testing.assert_allclose(clipped["w"], [[0.6, 0.8], [0.3, 0.4]], rtol=1e-6)
    # one network: the global norm sqrt(25 + 0.25) scales everything alike
    whole = clip_by_network_norm(grads, 1.0, stacked=0)
    np.testing.assert_allclose(whole["w"], np.asarray(grads["w"]) / np.sqrt(25.25), rtol=1e-6)


def test_measured_errors_read_the_own_targets_echo():
    obs = np.zeros((3, LAYOUT.size), np.float32)
    targets = LAYOUT.slice("targets")
    # AUV 0 sees its target 100 m away (0.1 km), AUV 1 at 75 m; AUV 2 does not detect it
    for auv, (distance_km, detected) in enumerate(((0.1, 1.0), (0.075, 1.0), (0.5, 0.0))):
        row = np.zeros(8)
        row[0], row[6], row[7] = distance_km, detected, 1.0
        obs[auv, targets] = row
    errors = np.asarray(dsbm.measured_errors(jnp.asarray(obs), LAYOUT))
    np.testing.assert_allclose(errors, [20.0, 5.0, dsbm.UNDETECTED_ERROR_M], rtol=1e-5)


def test_tuned_knobs_are_leaves_of_one_compiled_update():
    """Two values of MATD3's smoothing rate run through one compiled update and give different
    targets: the knob is traced, not baked in."""
    cfg = algo_config("matd3", batch_size=8, buffer_size=32, min_buffer=8, hidden=8)
    spec = EnvSpec(3, 5, 7)
    algo = REGISTRY["matd3"](cfg, spec, 100)
    update = jax.jit(algo.update)
    hp = hparams_of(cfg)
    state = algo.observe(algo.init(jax.random.PRNGKey(0), hp),
                         _batch(16, spec)._replace(state=None, next_state=None))
    out = [update(state, jax.random.PRNGKey(2), hp.replace(knobs={"target_noise": jnp.float32(v)}))
           for v in (0.0, 0.9)]
    assert update._cache_size() == 1
    assert float(out[0][1]["target_mean"]) != float(out[1][1]["target_mean"])


def test_sweep_members_take_every_knob_value_on_every_seed():
    from jaxauv.training.trainer import sweep_members

    cfg = budget("smoke", algo="masac", sweep=SweepConfig(
        seeds=2, seed=5, lr=(1e-3, 3e-3), knobs=(("target_entropy_ratio", (0.2, 0.5)),)))
    members, keys, hp = sweep_members(cfg.validate())
    assert len(members) == cfg.num_members == 8
    assert sorted(set(members.seed.tolist())) == [5, 6]
    assert hp.knobs["target_entropy_ratio"].shape == (8,)
    pairs = {(float(a), float(b)) for a, b in zip(members.lr, members.knobs["target_entropy_ratio"],
                                                  strict=True)}
    assert len(pairs) == 4
    # the same seed trains from the same key whatever its configuration
    same = members.seed == 5
    assert (np.asarray(keys)[same] == np.asarray(keys)[same][0]).all()
    with pytest.raises(ValueError, match="sweeps"):
        budget("smoke", algo="masac", sweep=SweepConfig(knobs=(("logit_reg", (0.1,)),))).validate()
