"""End-to-end tests of the trainer on the smoke budget: jitted run, outputs, determinism, resume,
sharded sweep, bad inputs. The compiled chunk function is shared through ``compiled_sweep``'s
cache, so only the first run of the module pays for compilation."""

import csv
import dataclasses
import json
import os
import subprocess
import sys
import textwrap

import jax
import numpy as np
import pytest

from jaxauv import training
from jaxauv.config import AlgoConfig, SweepConfig, budget
from jaxauv.training import runner, trainer

CFG = budget("smoke", sweep=SweepConfig(seeds=2))


@pytest.fixture(scope="module")
def smoke_run(trained):
    out, res = trained("dsbm")
    assert res.config == CFG
    return out, res


def _leaves(carry):
    return [np.asarray(x) for x in jax.tree.leaves(carry)]


def test_smoke_run_is_finite_and_writes_results(smoke_run):
    out, res = smoke_run
    for name, values in res.metrics.items():
        assert values.shape == (2, CFG.num_iterations), name
        assert np.isfinite(values).all(), name
    assert res.metrics["episodes"][:, -1].min() > 0
    assert res.metrics["critic_loss"][:, -1].min() > 0, "updates ran"
    for prefix in ("", "random_", "scripted_"):
        for name in ("distance", "return", "accuracy", "error"):
            values = res.evaluation[prefix + name]
            assert values.shape == (2,) and np.isfinite(values).all(), prefix + name
        assert ((0 <= res.evaluation[prefix + "accuracy"])
                & (res.evaluation[prefix + "accuracy"] <= 1)).all()
    saved = json.loads((out / "config.json").read_text())
    assert saved["algo"]["name"] == "dsbm" and saved["sweep"]["seeds"] == 2
    npz = np.load(out / "metrics.npz")
    assert npz["episode_return"].shape == (2, CFG.num_iterations)
    with open(out / "metrics.csv") as f:
        rows = list(csv.DictReader(f))  # long format: one row per (member, iteration)
    assert len(rows) == 2 * CFG.num_iterations and {"seed", "lr", "episode_return"} <= set(rows[0])
    assert (out / "learning_curve.png").stat().st_size > 1000
    summary = (out / "summary.txt").read_text()
    assert all(word in summary for word in ("learned", "scripted", "random", "accuracy %"))


@pytest.mark.skipif(not os.path.exists("/proc/self/clear_refs"), reason="Linux /proc only")
def test_a_runs_peak_memory_starts_from_the_memory_it_finds_not_the_processs_peak():
    """A tuning trains many runs in one process: after a reset, a 400 MB array freed earlier
    no longer counts in the peak."""
    from jaxauv.training import provenance

    assert provenance.reset_peak_rss()
    before = provenance.peak_rss_bytes()
    block = np.ones(400 * 2**20 // 8)  # written, so resident
    high = provenance.peak_rss_bytes()
    del block
    assert high > before + 350 * 2**20
    assert provenance.reset_peak_rss()
    assert provenance.peak_rss_bytes() < high - 300 * 2**20


def test_run_directory_gives_its_results_summary(smoke_run, tmp_path):
    """`jaxauv summarise` turns a finished run into its cell: the trainer's per-seed scores of
    the learned, scripted and random policies, and the process's provenance."""
    from jaxauv import cli
    from jaxauv.study import summary

    out, res = smoke_run
    provenance = json.loads((out / "provenance.json").read_text())
    assert provenance["peak_rss_bytes"] > 2**20 and provenance["machine"]["device_count"] >= 1
    assert provenance["wall_seconds"] > 0 and provenance["command"]
    cli.main(["summarise", "--run", str(out), "--out", str(tmp_path)])
    [cell] = summary.load_all(tmp_path)
    assert cell["name"] == "learning_dsbm_4v2_current-off_shaped_smoke"
    assert cell["seeds"] == [0, 1] and cell["scripted"]["seeds"] == [0, 1]
    np.testing.assert_allclose(cell["accuracy"], res.evaluation["accuracy"], atol=1e-6)
    np.testing.assert_allclose(cell["scripted"]["distance_error_m"],
                               res.evaluation["scripted_error"], rtol=1e-6)
    assert (cell["budget"], cell["reward"], cell["layout"]["share_actor"]) == (
        "smoke", "shaped", True)
    assert "checks the pipeline only" in (out / "summary.txt").read_text()


def test_same_key_same_result(smoke_run):
    _, res = smoke_run
    again = training.run(CFG, progress=False)
    for a, b in zip(_leaves(res.carry), _leaves(again.carry), strict=True):
        np.testing.assert_array_equal(a, b)
    # the two seeds differ
    assert not np.array_equal(res.metrics["episode_return"][0], res.metrics["episode_return"][1])


def test_checkpoints_are_minutes_apart_and_the_last_chunk_run_always_has_one(tmp_path,
                                                                             monkeypatch):
    from jaxauv.training import checkpoint

    steps: list[int] = []
    monkeypatch.setattr(checkpoint, "save", lambda directory, step, *_: steps.append(step))
    assert CFG.chunks >= 2
    training.run(CFG, out=tmp_path / "spaced", progress=False, checkpoint_seconds=1e9)
    assert steps == [CFG.chunks]
    steps.clear()
    training.run(CFG, out=tmp_path / "stopped", progress=False, stop_after=1,
                 checkpoint_seconds=1e9)
    assert steps == [1]  # where a stopped run ends, so that it can resume from there
    steps.clear()
    training.run(CFG, out=tmp_path / "every", progress=False, checkpoint_seconds=0)
    assert steps == list(range(1, CFG.chunks + 1))


def test_resume_is_bit_identical(smoke_run, tmp_path, monkeypatch):
    _, full = smoke_run
    partial = training.run(CFG, out=tmp_path, progress=False, stop_after=1)
    assert not partial.evaluation, "a stopped run has not finished"
    fns = training.compiled_sweep(CFG)

    def no_init(keys, hp):  # shapes (traced, eval_shape) only; running it would build a carry
        if not isinstance(keys, jax.core.Tracer):
            raise AssertionError("a resumed run builds no fresh carry beside the restored one")
        return fns.init(keys, hp)

    monkeypatch.setattr(runner, "compiled_sweep", lambda cfg: fns._replace(init=no_init))
    resumed = training.run(CFG, out=tmp_path, resume=True, progress=False)
    for a, b in zip(_leaves(full.carry), _leaves(resumed.carry), strict=True):
        np.testing.assert_array_equal(a, b)
    for name in full.metrics:
        np.testing.assert_array_equal(full.metrics[name], resumed.metrics[name])
    # the summary says that its wall time and memory are the resumed process's, from chunk 1
    from jaxauv.study import docs, summary

    cell = summary.learning_summaries(tmp_path)[0]
    assert (cell["resumed_at_chunk"], cell["chunks"]) == (1, CFG.chunks)
    assert f"(resumed at chunk 1 of {CFG.chunks})" in docs._provenance(cell, "")


def test_chunk_consumes_its_carry(smoke_run):
    """The chunk donates its carry (one copy of the replay buffers, not two): the arrays given
    are deleted and the returned carry is live."""
    from jax.sharding import SingleDeviceSharding

    fns = training.compiled_sweep(CFG)
    _, keys, hp = training.sweep_members(CFG)
    keys, hp = jax.device_put((keys, hp), fns.sharding or SingleDeviceSharding(jax.devices()[0]))
    given = fns.init(keys, hp)
    returned, _ = fns.chunk(given, hp)
    assert all(leaf.is_deleted() for leaf in jax.tree.leaves(given))
    assert not any(leaf.is_deleted() for leaf in jax.tree.leaves(returned))


@pytest.mark.slow
def test_whole_run_is_one_jitted_function():
    cfg = dataclasses.replace(CFG, sweep=SweepConfig(seeds=1))
    trainer = training.make_train(cfg)
    carry, metrics = jax.jit(trainer.train)(jax.random.PRNGKey(0), trainer.hparams)
    assert metrics["episode_return"].shape == (cfg.num_iterations,)
    assert all(np.isfinite(np.asarray(v)).all() for v in metrics.values())


SHARDED = textwrap.dedent("""
    import jax, numpy as np
    from jaxauv import training
    from jaxauv.config import HierarchyConfig, SweepConfig, budget
    assert len(jax.devices()) == 2
    cfg = budget("smoke", sweep=SweepConfig(seeds=2, lr=(3e-3, 1e-3)), hsarl=HIERARCHY)
    members, keys, hp = training.sweep_members(cfg)
    plain, sharded = training.compiled_sweep(cfg, shard=False), training.compiled_sweep(cfg, shard=True)
    start = plain.init(keys, hp)
    copy = jax.tree.map(np.asarray, start)  # chunk donates (consumes) the carry it is given
    outs = [plain.chunk(start, hp),
            sharded.chunk(*jax.device_put((copy, hp), sharded.sharding))]
    assert len(outs[1][0].obs.sharding.device_set) == 2
    # each device runs its own members: no collective between the devices (a gloo round trip
    # each between processes)
    hlo = sharded.chunk.lower(*jax.device_put((copy, hp), sharded.sharding)).compile().as_text()
    for op in ("all-reduce", "all-gather", "all-to-all", "collective-permute", "reduce-scatter"):
        assert op + "(" not in hlo and op + "-start(" not in hlo, op
    # Same program per member; only XLA's fusion differs, so float32 round-off (~1e-6) may
    # appear and grow a little through the updates: compare with a tight tolerance.
    for a, b in zip(*(jax.tree.leaves(o) for o in outs)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-3, atol=1e-4)
    print("SHARDED_OK")
""")


@pytest.mark.slow  # two compiles of the sweep in a 2-device subprocess: `make test-all`
@pytest.mark.parametrize("hierarchy", ["HierarchyConfig()",  # the plain task
                                       "HierarchyConfig(enabled=True, failures=1)"])  # HSARL
def test_sharded_sweep_equals_unsharded(hierarchy):
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2",
           "JAX_PLATFORMS": "cpu"}
    script = SHARDED.replace("hsarl=HIERARCHY", f"hsarl={hierarchy}")
    proc = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                          text=True, timeout=600)
    assert "SHARDED_OK" in proc.stdout, proc.stderr[-3000:]


@pytest.mark.parametrize("change, field", [
    (dict(algo=AlgoConfig(name="nope")), "AlgoConfig.name"),
    (dict(scenario="9v9"), "TrainConfig.scenario"),
    (dict(algo=AlgoConfig(batch_size=64, buffer_size=32, min_buffer=8)), "AlgoConfig.batch_size"),
    (dict(algo=AlgoConfig(lr=-1.0)), "AlgoConfig.lr"),
    (dict(algo=AlgoConfig(lr=0.0)), "AlgoConfig.lr"),
    (dict(sweep=SweepConfig(lr=(1e-3, -2.0))), "SweepConfig.lr"),
    (dict(chunks=3), "TrainConfig.chunks"),
    (dict(num_currents=3), "TrainConfig.num_currents"),
])
def test_bad_config_raises_before_compiling(change, field, monkeypatch):
    def no_compile(*args, **kwargs):
        raise AssertionError("compiled before validating")

    monkeypatch.setattr(trainer, "make_train", no_compile)
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        training.run(dataclasses.replace(CFG, **change), progress=False)


def test_resume_with_different_config_raises(smoke_run):
    out, _ = smoke_run
    other = dataclasses.replace(CFG, algo=dataclasses.replace(CFG.algo, tau=0.5))
    with pytest.raises(ValueError, match=r"algo\.tau"):
        training.run(other, out=out, resume=True, progress=False)


def test_checkpoint_of_another_structure_raises_a_clear_error(tmp_path):
    # E.g. a run written before the state gained a field: say what is wrong, not only which key.
    from jaxauv.training import checkpoint
    metrics = {"m": np.zeros(2, np.float32)}
    checkpoint.save(tmp_path, 1, {"a": np.ones(3, np.float32)}, metrics)
    newer = {"a": np.ones(3, np.float32), "b": np.ones(2, np.float32)}
    with pytest.raises(ValueError, match="does not match this run's training state"):
        checkpoint.restore(tmp_path, newer, metrics)


def test_config_round_trip_and_format_version():
    from jaxauv.config import CONFIG_FORMAT, TrainConfig
    for algo in ("dsbm", "matd3", "mappo"):
        cfg = budget("smoke", algo=algo)
        data = json.loads(json.dumps(cfg.to_dict()))
        assert data["format"] == CONFIG_FORMAT == 1
        assert TrainConfig.from_dict(data) == cfg
    for version in (None, 2):
        other = {**budget("smoke").to_dict(), "format": version}
        with pytest.raises(ValueError, match="config format"):
            TrainConfig.from_dict(other)
    unknown = budget("smoke").to_dict()
    unknown["algo"]["entropy_coef"] = 0.1  # a field this version does not have
    with pytest.raises(ValueError, match="does not know"):
        TrainConfig.from_dict(unknown)


def test_algorithm_specific_fields_are_refused_for_other_algorithms():
    """A field another algorithm owns is refused (it would do nothing)."""
    from jaxauv.config import algo_config
    for name, field, value in (("maddpg", "policy_delay", 3), ("mappo", "feature_dim", 8),
                               ("dsbm", "ppo_epochs", 4), ("matd3", "maac_temperature", 0.1),
                               ("maac", "critic_scope", "local")):
        with pytest.raises(ValueError, match=f"AlgoConfig.{field}=.*{name} would ignore it"):
            algo_config(name, **{field: value}).validate()
    assert algo_config("matd3", policy_delay=3).validate().policy_delay == 3


def test_unknown_budget_raises():
    with pytest.raises(ValueError, match="budget"):
        budget("huge")


@pytest.mark.slow  # a RANS trainer compile; VecEnv's sharing is tested in test_ocean_env
def test_shared_currents_step_one_solver_per_group():
    """With num_currents=K the member's environments live in K shared oceans (VecEnv): after
    reset and after training steps, each environment's water at its AUVs is its own group's
    field sampled there (environment b is in group b // (B / K)), not the other group's."""
    from jaxauv.env import current as current_model

    cfg = dataclasses.replace(CFG, current=True, num_envs=4, num_currents=2)
    trainer = training.make_train(cfg)
    env, params = training.env_for(cfg)

    def check_groups(carry):
        vstate = carry.env_state.env_state
        assert all(leaf.shape[0] == 2 for leaf in jax.tree.leaves(vstate.currents))
        for b in range(4):
            fields = [current_model.sample(env.env_config, params,
                                           jax.tree.map(lambda x, g=g: x[g], vstate.currents),
                                           vstate.envs.auv_pos[b], 0.0)[0] for g in range(2)]
            own, other = fields[b // 2], fields[1 - b // 2]
            np.testing.assert_allclose(vstate.envs.water[b], own, rtol=1e-5, atol=1e-6)
            assert np.abs(np.asarray(vstate.envs.water[b] - other)).max() > 1e-3

    carry = jax.jit(trainer.init)(jax.random.PRNGKey(0), trainer.hparams)
    assert carry.env_state.returned_episode_return.shape == (4, 4)
    check_groups(carry)
    carry, metrics = jax.jit(trainer.chunk)(carry, trainer.hparams)
    assert all(np.isfinite(np.asarray(v)).all() for v in metrics.values())
    check_groups(carry)


def test_cli_rejects_a_bad_cpu_device_count_before_training(monkeypatch):
    from jaxauv import cli

    monkeypatch.setattr(training, "run", lambda *a, **k: pytest.fail("trained with a bad count"))
    with pytest.raises(SystemExit, match=r"--cpu-devices=0 is invalid"):
        cli.main(["train", "--budget", "smoke", "--cpu-devices", "0"])
