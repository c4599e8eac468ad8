"""Tuning protocol 2: the edge rule by hand-computed steps, the configurations an extension
trains, and the whole tuning loop on an accuracy surface whose optimum lies past the grid."""

import dataclasses
import math

import numpy as np
import pytest

from jaxauv.config import SweepConfig, TrainConfig
from jaxauv.study import edge_rule, tune
from jaxauv.training.trainer import sweep_members


def test_a_step_past_an_edge_keeps_the_grids_spacing_there():
    # geometric: every value positive, the ratio of the two outermost values
    assert edge_rule.step_past([0.001, 0.003], upward=True) == 0.009
    assert math.isclose(edge_rule.step_past([0.001, 0.003], upward=False), 0.001 / 3, rel_tol=1e-5)
    assert edge_rule.step_past([0.0003, 0.0007, 0.001], upward=True) == pytest.approx(0.001 / 0.7, rel=1e-5)
    # arithmetic: an axis holding 0 steps by the difference
    assert edge_rule.step_past([0.0, 0.2], upward=True) == 0.4
    assert edge_rule.step_past([0.0, 0.2], upward=False) == -0.2
    with pytest.raises(ValueError, match="two values"):
        edge_rule.step_past([0.1], upward=True)


def test_only_edges_grow_up_to_the_limit_and_within_the_fields_range():
    axes = {"lr": [0.001, 0.003, 0.009], "tau": [0.001, 0.01], "target_noise": [0.0, 0.2]}
    selected = {"lr": 0.003, "tau": 0.01, "target_noise": 0.0}

    def nonnegative(name, value):
        return value >= 0

    # lr is interior; tau grows by its ratio; the noise's next value (-0.2) is refused
    assert edge_rule.extensions(axes, selected, {}, 2, nonnegative) == {"tau": 0.1}
    assert edge_rule.extensions(axes, selected, {"tau": 2}, 2, nonnegative) == {}
    assert edge_rule.statuses(axes, selected, {"tau": 2}, 2, nonnegative) == {
        "lr": "interior", "tau": "limit", "target_noise": "bound"}
    with pytest.raises(ValueError, match="has not finished"):
        edge_rule.statuses(axes, selected, {"tau": 1}, 2, nonnegative)
    assert edge_rule.points(selected, {"tau": 0.1}) == [
        {"lr": 0.003, "tau": 0.1, "target_noise": 0.0}]


def test_a_sweep_of_configurations_trains_exactly_those_points_on_every_seed():
    points = (((("lr", 0.009),)), (("tau", 0.1), ("logit_reg", 0.0001)))
    cfg = TrainConfig(sweep=SweepConfig(seeds=2, seed=100, configurations=points)).validate()
    assert cfg.num_members == 4 and cfg.sweep.swept_knobs == ("logit_reg",)
    members, _, hparams = sweep_members(cfg)
    assert members.seed.tolist() == [100, 101, 100, 101]
    np.testing.assert_allclose(members.lr, [0.009, 0.009, cfg.algo.lr, cfg.algo.lr], rtol=1e-6)
    np.testing.assert_allclose(members.tau, [cfg.algo.tau] * 2 + [0.1] * 2, rtol=1e-6)
    np.testing.assert_allclose(members.knobs["logit_reg"],
                               [cfg.algo.logit_reg] * 2 + [1e-4] * 2, rtol=1e-6)
    assert TrainConfig.from_dict(cfg.to_dict()) == cfg  # config.json round trip
    with pytest.raises(ValueError, match="instead of the lr, tau and knobs axes"):
        SweepConfig(lr=(0.001,), configurations=points).validate()
    with pytest.raises(ValueError, match=r"tau.*every value must be in \(0, 1\]"):
        SweepConfig(configurations=((("tau", 2.0),),)).validate()
    with pytest.raises(ValueError, match="lr.*every value must be > 0"):
        SweepConfig(configurations=((("lr", 0.0),),)).validate()
    with pytest.raises(ValueError, match="every value must be finite"):
        SweepConfig(configurations=((("logit_reg", float("nan")),),)).validate()
    with pytest.raises(ValueError, match="sweeps"):  # a knob DSBM does not tune
        dataclasses.replace(cfg, sweep=SweepConfig(
            configurations=((("clip_eps", 0.3),),))).validate()


#: where the stand-in for training puts its best hyperparameters
OPTIMUM = {"lr": 0.05, "tau": 0.003, "logit_reg": 0.003}


def _log_distance_stage(optimum, stages):
    """A stand-in for training that records ``(run directory name, config)`` of each stage:
    each member's accuracy falls with the log-distance of its hyperparameters from
    ``optimum`` (so a member's score depends on it alone)."""
    def fake_stage(cfg, run_dir, resume, progress):
        members, _, _ = sweep_members(cfg)
        stages.append((run_dir.name, cfg))
        accuracy = np.ones(len(members))
        for name, best in optimum.items():
            values = members.knobs[name] if name in members.knobs else getattr(members, name)
            accuracy -= 0.1 * np.abs(np.log10(values) - np.log10(best))
        return members, {"accuracy": accuracy, "error": 1.0 - accuracy}

    return fake_stage


def test_the_tuning_loop_follows_the_optimum_past_the_grid_and_records_every_round(
        tmp_path, monkeypatch):
    """Accuracy falls with the log-distance from lr 0.05, tau 0.003 and logit_reg 0.003: by
    hand, the grid selects lr 0.003 (upper edge), tau 0.001 and logit_reg 0.001 (lower edges,
    0.477 decades from their optimum against 0.523); round 1 tries lr 0.009, tau 1e-4 and
    logit_reg 1e-4 and keeps lr 0.009; round 2 tries lr 0.027 and keeps it; lr has then grown
    twice (the limit), tau and logit_reg are interior."""
    stages = []
    monkeypatch.setattr(tune, "_run_stage", _log_distance_stage(OPTIMUM, stages))
    cfg = tune.tuning_config("dsbm", "4v2", False, "smoke")
    spec = tune.load_grids()
    record, run_dirs = tune.tune_on_grid(cfg, spec, tmp_path, resume=False, progress=False)
    assert [d.name for d in run_dirs] == ["tuning", "extension-1", "extension-2"]
    assert [name for name, _ in stages] == ["tuning", "extension-1", "extension-2"]
    assert record["protocol"] == 2 and len(record["tuning_seeds"]) == 4
    assert all(stage.sweep.seeds == 4 for _, stage in stages)
    first, second = record["extensions"]
    assert first["from"] == {"lr": 0.003, "tau": 0.001, "logit_reg": 0.001}
    assert first["grown"] == {"lr": 0.009, "tau": 0.0001, "logit_reg": 0.0001}
    assert len(first["configurations"]) == 3
    assert second["grown"] == {"lr": 0.027}
    assert record["selected"] == {"lr": 0.027, "tau": 0.001, "logit_reg": 0.001}
    assert record["axis_status"] == {"lr": "limit", "tau": "interior", "logit_reg": "interior"}
    assert record["axes"]["lr"] == [0.001, 0.003, 0.009, 0.027]
    assert len(record["scores"]) == 8 + 3 + 1
    assert all(len(score["seeds"]) == 4 for score in record["scores"])


def test_a_tuning_summary_counts_the_time_of_every_stage(tmp_path):
    import json

    from jaxauv.study import summary

    cfg = tune.tuning_config("maddpg", "4v2", False, "smoke")
    dirs = [tmp_path / "tuning", tmp_path / "extension-1"]
    for run_dir, wall, rss in zip(dirs, (100.0, 40.5), (3 * 2**30, 5 * 2**30), strict=True):
        run_dir.mkdir()
        (run_dir / "config.json").write_text(json.dumps(cfg.to_dict()))
        (run_dir / "provenance.json").write_text(json.dumps(
            {"command": "jaxauv tune", "commit": "abc", "machine": {}, "date": "2000-01-01",
             "wall_seconds": wall, "peak_rss_bytes": rss}))
    record = {"protocol": 2, "grid": [], "scores": [], "selected": {}, "axes": {},
              "extensions": [], "axis_status": {}, "tuning_seeds": [100, 101, 102, 103],
              "report_seeds": list(range(8))}
    cell = summary.tuning_summary(record, dirs)
    assert cell["wall_seconds"] == 140.5 and cell["peak_rss_bytes"] == 5 * 2**30
    assert cell["name"] == "tuning_maddpg_4v2_current-off_shaped_smoke_protocol-2"
    assert cell["protocol"] == 2 and cell["axis_status"] == {}


def test_a_stage_larger_than_max_members_runs_in_parts_with_the_same_scores(
        tmp_path, monkeypatch):
    """8 grid configurations x 4 tuning seeds under a cap of 8 members: 4 parts of 2 whole
    configurations; the first round's 3 configurations (12 members) in parts of 2 and 1; the
    second round's one configuration (4 members) whole. The record is the one-program record."""
    cfg = tune.tuning_config("dsbm", "4v2", False, "smoke")
    spec = tune.load_grids()
    whole, parts = [], []
    monkeypatch.setattr(tune, "_run_stage", _log_distance_stage(OPTIMUM, whole))
    one, _ = tune.tune_on_grid(cfg, spec, tmp_path / "a", False, False, max_members=64)
    monkeypatch.setattr(tune, "_run_stage", _log_distance_stage(OPTIMUM, parts))
    split, run_dirs = tune.tune_on_grid(cfg, spec, tmp_path / "b", False, False, max_members=8)
    sizes = [(name, stage.num_members) for name, stage in parts]
    assert [(name, stage.num_members) for name, stage in whole] == [
        ("tuning", 32), ("extension-1", 12), ("extension-2", 4)]
    assert sizes == [("tuning-part-1", 8), ("tuning-part-2", 8), ("tuning-part-3", 8),
                     ("tuning-part-4", 8), ("extension-1-part-1", 8),
                     ("extension-1-part-2", 4), ("extension-2", 4)]
    assert [d.name for d in run_dirs] == [name for name, _ in sizes]
    assert split["programs"] == [{"run": name, "members": m} for name, m in sizes]
    assert {k: v for k, v in split.items() if k != "programs"} == \
        {k: v for k, v in one.items() if k != "programs"}
    # every grid configuration ran exactly once, on every tuning seed
    configs = [tuple(sorted(s["config"].items())) for s in split["scores"]]
    assert len(configs) == len(set(configs)) == 8 + 3 + 1
    assert all(s["seeds"] == [100, 101, 102, 103] for s in split["scores"])
    with pytest.raises(ValueError, match="max_members must be >= 1"):
        tune.grid_groups(cfg, 0)
    # a cap below one configuration's seeds still runs whole configurations
    assert [g.num_members for g in tune.grid_groups(cfg, 3)] == [4] * 8


def test_a_sweeps_state_is_sized_from_its_shapes_and_refused_when_it_cannot_fit(monkeypatch):
    import jax
    import jax.numpy as jnp

    from jaxauv import training
    from jaxauv.config import budget
    from jaxauv.env.observation import obs_dim
    from jaxauv.training import memory, runner

    assert memory.tree_bytes({"a": jnp.zeros((3, 4), jnp.float32),
                              "b": jax.ShapeDtypeStruct((2,), jnp.int8)}) == 3 * 4 * 4 + 2
    memory.check_fits(100, 1, available=100)
    with pytest.raises(ValueError, match=r"0\.0 GiB .*3 members.*--max-members"):
        memory.check_fits(101, 3, available=100)
    one = budget("smoke", algo="maddpg", sweep=SweepConfig(seeds=1))
    two = dataclasses.replace(one, sweep=SweepConfig(seeds=2))
    per_member = memory.sweep_state_bytes(one)
    assert memory.sweep_state_bytes(two) == 2 * per_member
    # at least the replay buffer's observations (4v2: 4 AUVs, float32), at most twice them
    observations = one.algo.buffer_size * 4 * obs_dim(4, 2) * 4
    assert observations <= per_member <= 2 * observations
    # a tuning program takes the members whose state fits in the share of memory
    assert tune.members_that_fit(two, available=int(5.5 * per_member / 0.6)) == 5
    assert tune.members_that_fit(two, available=1) == 1
    # a run is refused before anything compiles

    def no_compile(*args, **kwargs):
        raise AssertionError("compiled before checking its memory")

    monkeypatch.setattr(runner, "compiled_functions", no_compile)
    monkeypatch.setattr(memory, "physical_memory_bytes", lambda: per_member)
    with pytest.raises(ValueError, match="more than this machine's"):
        training.run(two, progress=False)
