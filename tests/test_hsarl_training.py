"""Training under HSARL (``TrainConfig.hsarl``): the hierarchy inside the trainer's vectorised,
auto-resetting, logged environments; failures re-plan mid-episode and the formation stored with
each transition (what the critics' scope is built from) follows the re-plan; checkpoints resume.
One compile of the smoke trainer is shared by the module (``compiled_sweep``'s cache)."""

import dataclasses

import jax
import numpy as np
import pytest

from jaxauv import training
from jaxauv.config import HierarchyConfig, SweepConfig, budget
from jaxauv.hierarchy import HSARLWrapper, critic_mask

# a lossless link, so no reply is missed and only the failure at step 5 re-plans; beacons
# every 5 steps detect it after 3 silent rounds, well inside a 60-step episode
HIERARCHY = HierarchyConfig(enabled=True, beacon_interval=5, link_loss=0.0, failures=1,
                            failure_window=(5, 6))
BASE = budget("smoke", sweep=SweepConfig(seeds=2), hsarl=HIERARCHY, episode_length=60)
CFG = dataclasses.replace(BASE, algo=dataclasses.replace(BASE.algo, critic_scope="local"))


@pytest.fixture(scope="module")
def hsarl_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("hsarl_run")
    return out, training.run(CFG, out=out, progress=False)


def _episodes(res, member):
    """The member's stored transitions split into ``(formation [T, N], done [T])`` per env."""
    data = jax.tree.map(np.asarray, res.carry.algo.buffer.data)
    count = int(np.asarray(res.carry.algo.buffer.size)[member])
    e = CFG.num_envs
    formation = data.formation[member, :count].reshape(count // e, e, -1)
    done = data.done[member, :count].reshape(count // e, e)
    return [(formation[:, k], done[:, k]) for k in range(e)]


def test_the_trainer_runs_the_hierarchy(hsarl_run):
    env, params = training.env_for(CFG)
    assert isinstance(env, HSARLWrapper) and env.hsarl_config.critic_scope == "local"
    assert env.obs_dim == env.env.obs_dim + 4 * env.num_targets  # the LC's target estimates
    _, res = hsarl_run
    assert res.carry.obs.shape[-1] == env.obs_dim
    for name, values in res.metrics.items():
        assert np.isfinite(values).all(), name
    assert res.metrics["critic_loss"][:, -1].min() > 0, "updates ran"
    for prefix in ("", "scripted_"):
        assert np.isfinite(res.evaluation[prefix + "accuracy"]).all()


def test_a_failure_replans_and_the_stored_formation_follows_it(hsarl_run):
    """Every episode loses one AUV at step 5 (-1 in the stored formation from then on); the
    global controller re-plans, so the survivors' formations change mid-episode (and only
    then), and the local critic scope built from the stored formation changes with them."""
    _, res = hsarl_run
    replans = episodes = 0
    for member in range(2):
        for formation, done in _episodes(res, member):
            ends = np.flatnonzero(done)
            for start, end in zip(np.r_[0, ends[:-1] + 1], ends, strict=True):
                ep = formation[start:end + 1]
                dead = ep < 0
                assert not dead[:5].any() and (dead[5:].sum(1) == 1).all()
                assert (ep[:5] == ep[0]).all(), "no re-plan before the failure"
                who = int(np.flatnonzero(dead[5])[0])
                assert dead[5:, who].all(), "a failed AUV stays failed until the reset"
                alive = np.arange(ep.shape[1]) != who
                before, after = ep[4, alive], ep[-1, alive]
                episodes += 1
                if not np.array_equal(before, after):
                    replans += 1
                    old = np.asarray(critic_mask(ep[4], "local"))
                    new = np.asarray(critic_mask(ep[-1], "local"))
                    assert not np.array_equal(old, new)
                    assert not new[:, who][alive].any(), "no critic draws on the failed AUV"
    assert episodes == 8 and replans >= 2  # one full episode per env


def test_hsarl_resume_is_bit_identical(hsarl_run, tmp_path):
    _, full = hsarl_run
    training.run(CFG, out=tmp_path, progress=False, stop_after=1)
    resumed = training.run(CFG, out=tmp_path, resume=True, progress=False)
    for a, b in zip(jax.tree.leaves(full.carry), jax.tree.leaves(resumed.carry), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_hierarchy_options_are_checked():
    for change, field in ((dict(failures=4), "failures"), (dict(link_loss=1.5), "link_loss"),
                          (dict(failure_window=(50, 70)), "failure_window"),
                          (dict(beacon_interval=0), "beacon_interval")):
        with pytest.raises(ValueError, match=f"HierarchyConfig.{field}"):
            dataclasses.replace(CFG, hsarl=dataclasses.replace(HIERARCHY, **change)).validate()
    with pytest.raises(ValueError, match="enabled=True"):
        dataclasses.replace(CFG, hsarl=HierarchyConfig(failures=1)).validate()


@pytest.mark.slow  # the resilience sweep end to end (two policy programs): `make test-all`
def test_resilience_sweep_on_the_trained_run(hsarl_run, capsys):
    """`jaxauv evaluate --hsarl` on a tiny grid: every setting fails exactly k AUVs for both
    policies (same keys), a lossless link loses nothing without failures, a 0.5 link about
    half, and the JSON and figure are written."""
    import json

    from jaxauv import cli
    from jaxauv.study import report

    out, _ = hsarl_run
    cli.main(["evaluate", "--run", str(out), "--hsarl", "--link-loss", "0", "0.5",
              "--failures", "0", "2", "--num-envs", "2"])
    assert "resilience.json" in capsys.readouterr().out
    result = json.loads((out / "resilience.json").read_text())
    assert result["trained_under_hsarl"] and result["members"] == 2
    settings = {(s["link_loss"], s["failures"]): s for s in result["settings"]}
    assert set(settings) == {(0.0, 0), (0.0, 2), (0.5, 0), (0.5, 2)}
    for (_, k), s in settings.items():
        for policy in ("learned", "scripted"):
            assert s[policy]["failed"]["members"] == [float(k)] * 2
            assert 0.0 <= s[policy]["accuracy"]["mean"] <= 1.0
            assert s[policy]["messages"]["mean"] > 0
    assert settings[(0.0, 0)]["learned"]["messages_lost_fraction"]["mean"] == 0.0
    assert 0.3 < settings[(0.5, 0)]["learned"]["messages_lost_fraction"]["mean"] < 0.7
    assert settings[(0.0, 0)]["learned"]["replan_delay_s"]["mean"] is None  # nothing failed
    assert (out / "figures" / "resilience.png").stat().st_size > 1000
    with pytest.raises(SystemExit, match="failures"):
        cli.main(["evaluate", "--run", str(out), "--hsarl", "--failures", "4"])
    # the report's table of it (make paper)
    table = report.resilience_table({"DSBM (HSARL, local scope)": result}).splitlines()
    assert table[2].startswith("| policy | 0 failed | 2 failed | loss 0.5 |")
    rows = [line for line in table if line.startswith(("| DSBM", "| scripted"))]
    assert len(rows) == 2 and all(line.count("±") == 3 for line in rows)


def test_paper_plans_the_resilience_comparison():
    """`make paper` trains DSBM under HSARL with both critic scopes on 12v4 and ends every
    12v4 no-current run with the resilience sweep."""
    from pathlib import Path

    from jaxauv.study.protocols import paper_plan

    jobs = paper_plan(Path("x"), "smoke", 2, Path("s"), ["4v2", "12v4"], ["dsbm", "mappo"],
                      ["off", "on"], ablations=False)
    swept = {job[0].directories[0].name for job in jobs if len(job) == 2}
    assert swept == {"dsbm_12v4_current-off", "mappo_12v4_current-off",
                     "dsbm_12v4_current-off_hsarl-global", "dsbm_12v4_current-off_hsarl-local"}
    assert all(job[1].argv()[3:5] == ["evaluate", "--run"] and "--hsarl" in job[1].argv()
               for job in jobs if len(job) == 2)
    local = next(job[0] for job in jobs
                 if job[0].directories[0].name.endswith("hsarl-local")).argv()
    assert "--hsarl" in local and local[local.index("--critic-scope") + 1] == "local"
    assert local[local.index("--summary-dir") + 1] == "s"
    assert local[local.index("--label") + 1] == "hsarl-local"


def test_policy_only_restore_reads_no_experience(hsarl_run):
    """Evaluations restore the carry without its replay buffer: every other leaf equals the
    full restore, the buffer's leaves are zeros with only the member axis."""
    from jaxauv.algos.common import EnvSpec, buffer_init, example_transition
    from jaxauv.training import run_dir as results

    out, _ = hsarl_run
    run = results.load_run(out)
    full = jax.tree_util.tree_flatten_with_path(results.restore_carry(run))[0]
    lean = jax.tree_util.tree_flatten_with_path(results.restore_carry(run, policy_only=True))[0]
    assert len(full) == len(lean)
    buffers = 0
    for (path, a), (other, b) in zip(full, lean, strict=True):
        assert path == other
        if ".algo.buffer" in jax.tree_util.keystr(path):
            buffers += 1
            assert b.shape == a.shape[:1] and not np.asarray(b).any()
        else:
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    # every leaf of DSBM's compact buffer (no world states): the stored fields, size, pos, the
    # tail and ring of next observations, their slots and position
    compact = jax.eval_shape(lambda: buffer_init(8, example_transition(2, 3),
                                                 EnvSpec(2, 3, 7, num_envs=2, episode_length=5)))
    assert buffers == len(jax.tree.leaves(compact)) == 7 + 2 + 4
