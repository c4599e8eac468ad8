"""The comparison's run plan (:func:`jaxauv.study.protocols.comparison_plan`, run by
``experiments/comparison.py``): stage order, each retrained cell
pointing at its own algorithm's 4v2 selection under the same reward, and finished runs skipped.
Plans only: nothing is trained."""

from __future__ import annotations

from pathlib import Path

import pytest

from jaxauv.config import ALGORITHMS, reward_label
from jaxauv.study import protocols
from jaxauv.study.ablations import CROSS_ABLATIONS, ENCODER_ABLATIONS
from jaxauv.study.plans import Step


def _plan(tmp_path: Path, **changes) -> list[Step]:
    values = {"stages": list(protocols.COMPARISON_STAGES),
              "algos": list(protocols.COMPARISON_ALGORITHMS), "budget": "small",
              "cpu_devices": 2, "runs": tmp_path / "runs", "summary_dir": tmp_path / "summary"}
    return protocols.comparison_plan(**{**values, **changes})


def _flag(command: list[str], name: str) -> str | None:
    return command[command.index(name) + 1] if name in command else None


def test_the_plan_tunes_each_scenario_first_and_retrains_its_own_selection(tmp_path):
    runs = _plan(tmp_path)
    assert sorted(protocols.COMPARISON_ALGORITHMS) == sorted(ALGORITHMS)  # an order, no new names
    algos = len(protocols.COMPARISON_ALGORITHMS)
    # 2 rewards x 7 tunings on 4v2, 2 x 7 on 12v4, every ablation on 2 scenarios, 2 rewards x
    # 2 x 7 with current
    assert len(runs) == 2 * algos + 2 * algos + 2 * len(CROSS_ABLATIONS) + 4 * algos
    tunes = [r.argv() for r in runs if "tune" in r.argv() and
             _flag(r.argv(), "--selected-from") is None]
    assert len(tunes) == 4 * algos and all(_flag(c, "--current") == "off" for c in tunes)
    assert [_flag(c, "--scenario") for c in tunes] == ["4v2"] * 2 * algos + ["12v4"] * 2 * algos
    assert [r.argv() for r in runs].index(tunes[-1]) == len(tunes) - 1
    assert [r.tunes for r in runs] == [True] * len(tunes) + [False] * (len(runs) - len(tunes))
    for run in runs:
        command, done = run.argv(), run.done[0]
        source = _flag(command, "--selected-from")
        if source is None or "jaxauv.study.cross_ablations" in command:
            continue
        weight = _flag(command, "--precision-weight")
        reward = reward_label(None if weight is None else float(weight))
        algo, scenario = _flag(command, "--algo"), _flag(command, "--scenario")
        # the selection of the same scenario without current, under the current protocol
        assert Path(source).name == \
            f"tuning_{algo}_{scenario}_current-off_{reward}_small_protocol-2.json"
        assert done.name == \
            f"learning_{algo}_{scenario}_current-on_{reward}_small_protocol-2_tuned.json"
    commands = [r.argv() for r in runs]
    current = [c for c in commands if _flag(c, "--current") == "on"]
    shaped = [c for c in current if _flag(c, "--precision-weight") is None]
    paper = [c for c in current if _flag(c, "--precision-weight") == "0"]
    assert len(shaped) == len(paper) == 2 * algos
    # the shaped cells with current, then the mean-field encoders of the flat critics (the
    # ablations that explain the baselines' collapse), then the paper's reward with current
    encoders = [c for c in commands if (_flag(c, "--only") or "").endswith("-mean-field-encoder")]
    assert len(encoders) == 2 * 4
    first = commands.index(shaped[0])
    assert commands[first:] == shaped + encoders + paper
    assert {_flag(c, "--scenario") for c in paper} == {"4v2", "12v4"}


def test_one_scenarios_part_is_complete_alone_and_a_wrong_name_is_refused(tmp_path):
    whole = _plan(tmp_path)
    small = _plan(tmp_path, scenarios=["4v2"])
    large = _plan(tmp_path, scenarios=["12v4"])
    assert {r.scenario for r in small} == {"4v2"} and {r.scenario for r in large} == {"12v4"}
    assert len(small) + len(large) == len(whole)
    assert [r.argv() for r in small] == [r.argv() for r in whole if r.scenario == "4v2"]
    # every selection a 4v2 retraining reads is a tuning of the 4v2 part itself
    made = {str(r.done[0]).replace("learning_", "tuning_").replace("_tuned", "")
            for r in small if r.tunes}
    read = {_flag(r.argv(), "--selected-from") for r in small if "tune" in r.argv()} - {None}
    assert read and read <= made
    with pytest.raises(ValueError, match="6v3"):
        _plan(tmp_path, scenarios=["4v2", "6v3"])


def out_of(command: list[str]) -> Path:
    return Path(_flag(command, "--out"))


def test_finished_runs_are_skipped_and_an_interrupted_one_resumes(tmp_path):
    plan = dict(stages=["12v4"], algos=["maddpg"])
    run = _plan(tmp_path, **plan)[0]
    command, done = run.argv(), run.done[0]
    assert run.directories == (out_of(command),)  # its stages and parts are released
    assert "--resume" not in command
    out = Path(_flag(command, "--out"))
    out.mkdir(parents=True)
    assert "--resume" in _plan(tmp_path, **plan)[0].argv()
    done.parent.mkdir(parents=True)
    done.write_text("{}")
    todo = [r.argv() for r in _plan(tmp_path, **plan) if not r.finished]
    assert len(todo) == 1 and _flag(todo[0], "--precision-weight") == "0"


def test_an_ablation_is_named_after_the_learner_it_trains_and_listed_with_its_source(tmp_path):
    # maddpg-mean-field-critic starts from MADDPG's selection and trains DSBM's learner: its
    # summary is a dsbm cell, and it belongs to MADDPG's runs
    runs = _plan(tmp_path, stages=["ablations"], algos=["maddpg"])
    named = {_flag(r.argv(), "--only"): r.done[0].name for r in runs
             if _flag(r.argv(), "--scenario") == "4v2"}
    learners = {_flag(r.argv(), "--only"): r.algo for r in runs}
    # each scenario's ablations read that scenario's selections (cross_ablations' default)
    assert {_flag(r.argv(), "--scenario") for r in runs} == {"4v2", "12v4"}
    assert all("--tuned-on" not in r.argv() for r in runs)
    assert learners["maddpg-mean-field-critic"] == "dsbm" and learners["maddpg-dsr"] == "maddpg"
    assert named["maddpg-mean-field-critic"] == (
        "learning_dsbm_4v2_current-off_shaped_small_protocol-2_ablation-maddpg-mean-field-critic"
        ".json")
    assert named["maddpg-dsr"].startswith("learning_maddpg_4v2_")
    assert "dsbm-no-dsa-dsr" not in named
    assert len(runs) == 2 * sum(ablation.base == "maddpg" and name not in ENCODER_ABLATIONS
                                for name, ablation in CROSS_ABLATIONS.items())


def test_a_runs_estimate_is_the_median_wall_time_of_finished_cells_like_it(tmp_path):
    def cell(kind, algo, scenario, current, wall, **extra):
        return {"kind": kind, "algo": algo, "scenario": scenario, "current": current,
                "wall_seconds": wall, **extra}

    walls = protocols.wall_times([
        cell("learning", "maddpg", "12v4", False, 600.0),
        cell("learning", "maddpg", "12v4", False, 1000.0),
        cell("learning", "maddpg", "12v4", False, 1200.0),
        cell("learning", "maddpg", "12v4", False, 60.0, resumed_at_chunk=9),  # partial: out
        cell("learning", "maddpg", "4v2", False, 300.0),
        cell("tuning", "maddpg", "4v2", False, 500.0, protocol=2),
        cell("tuning", "maddpg", "4v2", False, 100.0),  # protocol 1: fewer seeds, no rounds
        cell("reward", "scripted", "4v2", False, 9.0),
    ])
    plan = {(r.scenario, r.current, r.tunes): r for r in _plan(
        tmp_path, algos=["maddpg"], stages=["tune", "12v4", "current"])}
    # 12v4 with current: no finished cell with current, so those without: median 1000 s
    assert protocols.estimate_seconds(plan["12v4", True, False], walls) == 1000.0
    # 12v4 without current tunes there, and no 12v4 tuning has finished: its report's time
    # scaled by 4v2's tuning-to-report ratio, 1000 s x (1 + 500 / 300)
    assert protocols.estimate_seconds(plan["12v4", False, True], walls) == pytest.approx(
        1000.0 * (1 + 500.0 / 300.0))
    # with no tuning anywhere under the current protocol: no estimate
    assert protocols.estimate_seconds(plan["12v4", False, True], {
        key: value for key, value in walls.items() if key[0] == "learning"}) is None
    # a tuning run adds its tuning cell's wall time to its report's
    assert protocols.estimate_seconds(plan["4v2", False, True], walls) == 800.0
    assert protocols.estimate_seconds(plan["4v2", False, True], {}) is None


def test_reports_recorded_by_older_code_are_scaled_by_the_speed_up_measured_beside_them(tmp_path):
    """MADDPG has a report under both protocols in each scenario: 12v4 now takes 0.4 of its
    older time, 4v2 0.8. DSBM has only older reports, so its estimates take its scenario's
    factor; a scenario with no such pair takes the median over every scenario's."""
    def cell(algo, scenario, wall, protocol=None, current=False):
        return {"kind": "learning", "algo": algo, "scenario": scenario, "current": current,
                "wall_seconds": wall, "protocol": protocol}

    walls = protocols.wall_times([
        cell("maddpg", "12v4", 1000.0), cell("maddpg", "12v4", 400.0, protocol=2),
        cell("maddpg", "4v2", 300.0), cell("maddpg", "4v2", 240.0, protocol=2),
        cell("dsbm", "12v4", 1500.0), cell("dsbm", "6v3", 500.0),
    ])
    assert protocols.earlier_code_factor("12v4", walls) == pytest.approx(0.4)
    assert protocols.earlier_code_factor("4v2", walls) == pytest.approx(0.8)
    assert protocols.earlier_code_factor("6v3", walls) == pytest.approx(0.6)
    assert protocols.earlier_code_factor("12v4", {}) == 1.0
    # a report under the current protocol is used as it is, with current or without
    assert protocols.report_seconds("maddpg", "12v4", True, walls) == 400.0
    assert protocols.report_seconds("dsbm", "12v4", False, walls) == pytest.approx(600.0)
    assert protocols.report_seconds("dsbm", "6v3", False, walls) == pytest.approx(300.0)
    assert protocols.report_seconds("mappo", "12v4", False, walls) is None
    retrain = {(r.scenario, r.current, r.tunes): r for r in _plan(
        tmp_path, algos=["dsbm"], stages=["current"])}["12v4", True, False]
    assert protocols.estimate_seconds(retrain, walls) == pytest.approx(600.0)


def test_a_resumed_tuning_counts_its_finished_stages_as_spent(tmp_path):
    """A 4v2 MADDPG tuning is estimated at 800 s (report 300 s + tuning 500 s). With a grid
    part finished in 350 s, 450 s are left; with stages of 700 s finished, its report's 300 s
    still is. Unfinished stages (no summary.txt) and a step not started count nothing."""
    import json

    walls = protocols.wall_times([
        {"kind": "learning", "algo": "maddpg", "scenario": "4v2", "current": False,
         "wall_seconds": 300.0},
        {"kind": "tuning", "algo": "maddpg", "scenario": "4v2", "current": False,
         "wall_seconds": 500.0, "protocol": 2},
    ])
    step = _plan(tmp_path, algos=["maddpg"], stages=["tune"])[0]
    assert protocols.seconds_left(step, walls) == 800.0

    def stage(name: str, wall: float, finished: bool = True) -> None:
        run_dir = step.directories[0] / name
        run_dir.mkdir(parents=True)
        (run_dir / "config.json").write_text("{}")
        (run_dir / "provenance.json").write_text(json.dumps({"wall_seconds": wall}))
        if finished:
            (run_dir / "summary.txt").write_text("done")

    stage("tuning-part-2", 900.0, finished=False)
    assert protocols.finished_stage_seconds(step) == 0.0
    stage("tuning-part-1", 350.0)
    assert protocols.finished_stage_seconds(step) == 350.0
    assert protocols.seconds_left(step, walls) == pytest.approx(450.0)
    assert protocols.plan_cost([step], walls, protocols.seconds_left) == (pytest.approx(450.0), 0)
    assert protocols.plan_cost([step], walls) == (800.0, 0)  # the estimate alone
    stage("extension-1", 350.0)
    assert protocols.seconds_left(step, walls) == pytest.approx(300.0)


def test_option_words_write_each_kind_of_value():
    from jaxauv.study.plans import option_words

    assert option_words("precision_weight", 0.0) == ["--precision-weight", "0"]
    assert option_words("progress", False) == ["--no-progress"]
    assert option_words("resume", True) == ["--resume"]
    assert option_words("label", None) == []
    assert option_words("lr", (3e-3, 1e-3)) == ["--lr", "0.003", "0.001"]


def test_the_runner_skips_done_steps_and_stops_a_task_at_its_first_failure(tmp_path):
    from jaxauv.study.plans import run_plan

    def writes(name: str, code: int = 0) -> Step:
        path = tmp_path / name
        script = f"open({str(path)!r}, 'w').write('x'); raise SystemExit({code})"
        return Step(("-c", script), {}, (path,))

    (tmp_path / "done").write_text("x")
    done = Step(("-c", "raise SystemExit(3)"), {}, (tmp_path / "done",))  # would fail if run
    seen = []
    failed = run_plan([(done,), (writes("a"), writes("b", 1), writes("c")), (writes("d"),)],
                      after=lambda task, seconds, code: seen.append(code))
    assert seen == [1, 0]  # the finished task is not run; the failing one reports its status
    assert [p.name for p in sorted(tmp_path.iterdir())] == ["a", "b", "d", "done"]
    assert len(failed) == 1 and failed[0][0].done[0].name == "a"
    with pytest.raises(SystemExit, match="failed"):
        run_plan([(writes("e", 2),), (writes("f"),)], stop_on_failure=True)
    assert not (tmp_path / "f").exists()
    assert len(run_plan([(writes("g", 1),), (writes("h"),)], workers=2)) == 1
    assert (tmp_path / "h").exists()


def test_what_the_rest_of_the_comparison_would_take_counts_the_runs_without_a_cell():
    """With one 4v2 MADDPG tuning committed (report 300 s, tuning 500 s) the plan has every
    other run left; only MADDPG's 4v2 runs have estimates: its paper-reward tuning 800 s, its
    two retrainings with current 300 s each, and each 4v2 cross-ablation MADDPG trains 300 s."""
    tuned = {"kind": "learning", "name": "learning_maddpg_4v2_current-off_shaped_small_protocol-2"
             "_tuned", "algo": "maddpg", "scenario": "4v2", "current": False,
             "wall_seconds": 300.0}
    tuning = {"kind": "tuning", "name": "tuning_maddpg_4v2_current-off_shaped_small_protocol-2",
              "algo": "maddpg", "scenario": "4v2", "current": False, "wall_seconds": 500.0,
              "protocol": 2}
    left, total, seconds, unknown = protocols.remaining_cost([tuned, tuning], "small")
    scenarios, algorithms = 2, 7
    ablations = sum(name not in ENCODER_ABLATIONS for name in CROSS_ABLATIONS)
    encoders = len(ENCODER_ABLATIONS)
    # tunings under two rewards, retrainings with current under two rewards, per scenario
    assert total == scenarios * (4 * algorithms + ablations + encoders)
    assert left == total - 1
    by_maddpg = sum(ablation.trained_algo == "maddpg" for ablation in CROSS_ABLATIONS.values())
    assert seconds == 800.0 + 2 * 300.0 + by_maddpg * 300.0
    assert unknown == left - 3 - by_maddpg


def test_a_finished_tunings_buffers_are_released_in_every_stage_and_part(tmp_path, monkeypatch):
    from jaxauv.training import checkpoint

    released = []
    monkeypatch.setattr(checkpoint, "release",
                        lambda directory, prefixes: released.append(directory.parent.name) or 7)
    for name, checkpointed in (("tuning-part-1", True), ("tuning-part-2", True),
                               ("extension-1", True), ("report", True), ("summary", False),
                               ("extension-2", False)):
        (tmp_path / name).mkdir()
        if name != "summary":  # a summary folder is no run directory
            (tmp_path / name / "config.json").write_text("{}")
        if checkpointed:
            (tmp_path / name / "checkpoints").mkdir()
    assert protocols.release_buffers(tmp_path) == 4 * 7
    assert sorted(released) == ["extension-1", "report", "tuning-part-1", "tuning-part-2"]
    assert protocols.release_buffers(tmp_path / "missing") == 0
