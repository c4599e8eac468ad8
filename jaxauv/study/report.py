"""The paper's Sec. VI from a results directory: figures (PNG) and markdown tables beside the
paper's own numbers (:mod:`jaxauv.study.paper_numbers`).

A results directory holds run directories under ``runs/`` (one sweep each, as
``experiments/paper.py`` lays them out: ``<algo>_<scenario>_current-<on|off>[_<ablation>]``),
each evaluated by ``jaxauv evaluate`` (``episodes.json``, ``record.npz``).
:func:`write_report` draws what the finished runs allow and writes ``README.md`` with the tables.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from jaxauv.config import SMOKE_NOTE
from jaxauv.env.observation import POSITION_SCALE
from jaxauv.evaluation import plots
from jaxauv.evaluation.metrics import format_interval, format_mean_interval
from jaxauv.evaluation.plots import ALGO_LABELS
from jaxauv.study import resilience
from jaxauv.study.paper_numbers import paper_value
from jaxauv.training import run_dir as results
from jaxauv.training import trainer


def load_runs(out: str | Path) -> list[results.Run]:
    """Every finished run under ``out/runs`` (unfinished ones are left out)."""
    runs = []
    for path in sorted((Path(out) / "runs").glob("*/config.json")):
        run = results.load_run(path.parent)
        if run.finished:
            runs.append(run)
    return runs


def ablation_of(run: results.Run) -> str:
    """The ablation suffix of a protocol run directory ('' for a main run)."""
    cfg = run.config
    base = f"{cfg.algo.name}_{cfg.scenario}_current-{'on' if cfg.current else 'off'}"
    return run.path.name[len(base) + 1:] if run.path.name.startswith(base + "_") else ""


def _ci(values) -> str:
    return format_interval(np.asarray(values, np.float64), ".1f")


def _ci_norm(values) -> str:
    return format_interval(np.asarray(values, np.float64), ".4f")


def _order(runs: list[results.Run]) -> list[results.Run]:
    algos = list(ALGO_LABELS)
    return sorted(runs, key=lambda r: (int(r.config.scenario.split("v")[0]), r.config.current,
                                       algos.index(r.config.algo.name), ablation_of(r)))


def episodes_to_fraction(run: results.Run, fraction: float = 0.9) -> np.ndarray:
    """Per seed, the training episodes (all envs) until the episode return covered ``fraction``
    of its way from its first recorded value to its final one (the mean of the last tenth of
    the run), counted from the first finished episode (:func:`jaxauv.evaluation.metrics.steps_to_fraction`)."""
    from jaxauv.evaluation.metrics import steps_to_fraction

    started = run.metrics["episodes"].min(0) > 0
    returns, episodes = run.metrics["episode_return"][:, started], \
        run.metrics["episodes"][:, started]
    return steps_to_fraction(returns, episodes, fraction, max(returns.shape[1] // 10, 1))


def _percent(evaluation: dict, key: str) -> str:
    """``evaluation[key]`` (fractions, one per seed) as a percentage interval, or n/a."""
    return _ci(np.asarray(evaluation[key]) * 100) if key in evaluation else "n/a"


def final_table(runs: list[results.Run]) -> str:
    """Markdown: final greedy evaluation of each sweep (steady-state tracking accuracy, distance
    m, normalised, return; mean and 95% t-interval over seeds) with the scripted controller's
    accuracy and the random policy's distance on the same keys, and the training episodes to 90%
    of the final return. Runs from before the steady-state metrics show n/a there."""
    lines = ["| scenario | current | algorithm | seeds | steady-state accuracy % "
             "| final distance (m) | normalised (1 km = 1) | return per AUV | episodes to 90% "
             "| scripted: accuracy % | random: distance (m) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for run in _order(runs):
        ev, cfg = run.evaluation, run.config
        name = ALGO_LABELS.get(cfg.algo.name, cfg.algo.name)
        if ablation_of(run):
            name += f" ({ablation_of(run)})"
        dist = np.asarray(ev["distance"])

        lines.append(f"| {cfg.scenario} | {'on' if cfg.current else 'off'} | {name} | "
                     f"{len(dist)} | {_percent(ev, 'accuracy')} | {_ci(dist)} | "
                     f"{_ci_norm(dist / POSITION_SCALE)} | {_ci(ev['return'])} | "
                     f"{_ci(episodes_to_fraction(run))} | {_percent(ev, 'scripted_accuracy')} | "
                     f"{_ci(ev['random_distance'])} |")
    return "\n".join(lines)


def load_episodes(run: results.Run) -> dict | None:
    """``episodes.json`` of an evaluated run, or ``None``."""
    path = run.path / "episodes.json"
    return json.loads(path.read_text()) if path.exists() else None


def _pct(x: float | None) -> str:
    return "n/a" if x is None else f"{100 * x:.1f}"


def _member_values(episodes: dict, key: str) -> list[float]:
    return [m[key] for m in episodes["learned"]["members"] if m[key] is not None]


def metrics_table(evaluated: list[tuple[results.Run, dict]]) -> str:
    """Markdown: Table 5 (tracking accuracy) and Tables 3-4 (three-AUV formation consistency)
    per sweep, ours (mean over seeds, 95% t-interval for accuracy) beside the paper's 12v4
    numbers, plus the scripted controller and the random policy where evaluated."""
    lines = ["| scenario | current | policy | tracking accuracy % (paper, 12v4) | |d - 80 m| (m) "
             "| velocity diff. (m/s) | all different % (paper) | two alike % (paper) "
             "| all alike % (paper) | energy left % |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for run, ep in evaluated:
        cfg = run.config
        rows = [(ALGO_LABELS.get(cfg.algo.name, cfg.algo.name), ep["learned"], cfg.algo.name)]
        rows += [(name, ep[name], None) for name in ("scripted", "random") if name in ep]
        for label, summary, algo in rows:
            mean, c3 = summary["mean"], summary["consistency_size3"]
            acc = [m["tracking_accuracy"] for m in summary["members"]
                   if m["tracking_accuracy"] is not None]
            acc_text = f"{_ci(np.asarray(acc) * 100)}" if acc else "n/a"

            def paper(table: str, column: str | None = None, algo=algo, cfg=cfg) -> str:
                """The paper's number in parentheses: it reports 12v4 only."""
                value = paper_value(table, algo, cfg.current, column) \
                    if algo and cfg.scenario == "12v4" else None
                return "" if value is None else f" ({value:.1f})"

            lines.append(
                f"| {cfg.scenario} | {'on' if cfg.current else 'off'} | {label} | "
                f"{acc_text}{paper('accuracy')} | {mean['distance_error_mean_m']:.1f} | "
                f"{mean['velocity_difference_mean_ms']:.2f} | "
                f"{_pct(c3['all_different'])}{paper('consistency', 'all_different')} | "
                f"{_pct(c3['partly_alike'])}{paper('consistency', 'two_alike')} | "
                f"{_pct(c3['all_alike'])}{paper('consistency', 'all_alike')} | "
                f"{_pct(mean['energy_final_fraction'])} |")
    return "\n".join(lines)


def aggregate_table(evaluated: list[tuple[results.Run, dict]], key: str = "tracking_accuracy"
                    ) -> str:
    """Markdown: per algorithm, the interquartile mean of ``key`` over seeds and scenarios with
    its stratified-bootstrap 95% interval (Agarwal et al. 2021), per current setting."""
    from jaxauv.evaluation.metrics import stratified_bootstrap_ci

    lines = [f"| algorithm | current | tasks | IQM {key} [95% CI] | mean [95% CI] |",
             "|---|---|---|---|---|"]
    groups: dict[tuple[str, bool], dict[str, np.ndarray]] = {}
    for run, ep in evaluated:
        values = _member_values(ep, key)
        if values:
            groups.setdefault((run.config.algo.name, run.config.current), {})[
                run.config.scenario] = np.asarray(values)
    for (algo, current), tasks in sorted(groups.items(),
                                         key=lambda g: (g[0][1], list(ALGO_LABELS).index(g[0][0]))):
        iqm = stratified_bootstrap_ci(tasks, "iqm")
        mean = stratified_bootstrap_ci(tasks, "mean")
        lines.append(f"| {ALGO_LABELS.get(algo, algo)} | {'on' if current else 'off'} | "
                     f"{', '.join(sorted(tasks))} | {iqm['point']:.3f} [{iqm['low']:.3f}, "
                     f"{iqm['high']:.3f}] | {mean['point']:.3f} [{mean['low']:.3f}, "
                     f"{mean['high']:.3f}] |")
    return "\n".join(lines)


def plot_run(path: str | Path) -> list[Path]:
    """Figures of one evaluated run into ``<run>/figures``: distance and velocity-difference
    distributions and the energy curve (learned, and scripted / random where evaluated); 3D
    phases with the current slice, an animated GIF and a trajectory CSV of member 0's first
    episode (learned, and scripted where evaluated)."""
    from jaxauv.env import render

    run = results.load_run(path)
    episodes = load_episodes(run)
    if episodes is None:
        raise ValueError(f"{run.path} has no episodes.json; run `jaxauv evaluate --run {path}`")
    figures = run.path / "figures"
    env, params = trainer.env_for(run.config)
    policies = {name: episodes[name] for name in ("learned", "scripted", "random")
                if name in episodes}
    written = [plots.distributions(policies, figures / "distributions.png", run.label),
               plots.energy_curves({k: v["energy_fraction_curve"] for k, v in policies.items()},
                                   figures / "energy_episode.png", env.env_config.decision_dt,
                                   run.label)]
    with np.load(run.path / "record.npz") as data:
        record = {k: data[k] for k in data.files}
    sampler = None
    if run.config.current:
        sampler = render.episode_current_sampler(env, params, record["reset_keys"][0])
    for policy in ("learned", "scripted"):
        traj = {k.split("/", 1)[1]: v for k, v in record.items() if k.startswith(policy + "/")}
        if not traj:
            continue
        title = f"{run.label}: {policy} policy"
        written.append(render.plot_phases_3d(traj, figures / f"phases_{policy}.png",
                                             current=sampler, env_index=0, title=title,
                                             dt=env.env_config.decision_dt))
        written += render.animate_episode(traj, figures / f"episode_{policy}.gif", env_index=0,
                                          dt=env.env_config.decision_dt, title=title)
        written.append(render.export_csv(traj, figures / f"trajectories_{policy}.csv",
                                         env_index=0, dt=env.env_config.decision_dt))
    return written


def write_report(out: str | Path, paper_budget: str = "") -> Path:
    """Draw every figure the finished runs in ``out`` allow and write ``out/README.md``."""
    out = Path(out)
    runs = load_runs(out)
    main = [r for r in runs if not ablation_of(r)]
    evaluated = [(r, ep) for r in _order(runs) if (ep := load_episodes(r)) is not None]
    figures = out / "figures"
    sections = [f"# jaxauv: the paper's evaluation (budget {paper_budget or 'unknown'})", "",
                f"{len(runs)} finished sweeps in `runs/`. Means with 95% t-intervals over seeds "
                "unless stated. Paper numbers (12v4, its Tables 3-5) in parentheses.", ""]
    if paper_budget == "smoke":
        sections += [f"**{SMOKE_NOTE}**", ""]
    if main:
        plots.training_curves(main, figures / "convergence_return.png")
        plots.training_curves(main, figures / "convergence_distance.png", "final_distance",
                              "final AUV-target distance (m)", reference=80.0)
        plots.training_curves(main, figures / "energy_training.png", "final_energy",
                              "remaining system energy at episode end (J)")
        sections += ["## Convergence (Fig. 2-3) and energy over training (Fig. 9)", "",
                     "![return](figures/convergence_return.png)", "",
                     "![distance](figures/convergence_distance.png)", "",
                     "![energy](figures/energy_training.png)", "",
                     "## Final greedy evaluation (trainer)", "", final_table(runs), ""]
    main_eval = [(r, ep) for r, ep in evaluated if not ablation_of(r)]
    if main_eval:
        sections += ["## Tracking accuracy (Table 5), strategy consistency (Tables 3-4), energy",
                     "", "Window: second half of each episode. Accuracy: |d - 80 m| <= 5 m "
                     "(0.005 on the 1 km scale). Consistency: formations of exactly three AUVs.",
                     "", metrics_table(main_eval), "",
                     "## Aggregates over scenarios (IQM, stratified bootstrap)", "",
                     aggregate_table(main_eval), ""]
        by_task: dict[tuple[str, bool], dict[str, dict]] = {}
        energy: dict[tuple[str, bool], dict[str, list]] = {}
        for run, ep in main_eval:
            task = (run.config.scenario, run.config.current)
            by_task.setdefault(task, {})[ALGO_LABELS[run.config.algo.name]] = ep["learned"]
            energy.setdefault(task, {})[ALGO_LABELS[run.config.algo.name]] = \
                ep["learned"]["energy_fraction_curve"]
            for name in ("scripted", "random"):
                if name in ep:
                    by_task[task][name] = ep[name]
                    energy[task][name] = ep[name]["energy_fraction_curve"]
        sections += ["## Distributions (Fig. 4-7) and energy over an episode (Fig. 9)", ""]
        dt = trainer.env_for(main_eval[0][0].config)[0].env_config.decision_dt
        for (scenario, current), series in sorted(by_task.items()):
            tag = f"{scenario}_current-{'on' if current else 'off'}"
            title = f"{scenario}, current {'on' if current else 'off'}"
            plots.distributions(series, figures / f"distributions_{tag}.png", title)
            plots.energy_curves(energy[(scenario, current)], figures / f"energy_{tag}.png", dt,
                                title)
            sections += [f"![distributions {tag}](figures/distributions_{tag}.png)",
                         f"![energy {tag}](figures/energy_{tag}.png)", ""]
    ablations = [(r, ep) for r, ep in evaluated if ablation_of(r) or r.config.algo.name == "dsbm"]
    if any(ablation_of(r) for r, _ in ablations):
        sections += ["## DSBM ablations", "", ablation_table(ablations), ""]
    resilient = [(r, json.loads((r.path / "resilience.json").read_text())) for r in _order(runs)
                 if (r.path / "resilience.json").exists()]
    if resilient:
        sections += ["## Resilience under HSARL (link loss, failed AUVs)", "",
                     RESILIENCE_NOTE, ""]
        for scenario in sorted({r.config.scenario for r, _ in resilient}):
            series = {resilience.label_of(res): res for r, res in resilient
                      if r.config.scenario == scenario}
            path = plots.resilience(series, figures / f"resilience_{scenario}.png",
                                    f"{scenario} under HSARL, current off")
            sections += [resilience_table(series), "", resilience_table(series, "tracked"), "",
                         f"![resilience]({path.relative_to(out)})", ""]
    pictures = [r for r in main if r.config.algo.name == "dsbm" and load_episodes(r)]
    if pictures:
        sections += ["## 3D trajectories (Fig. 8)", ""]
        for run in pictures:
            for path in plot_run(run.path):
                if path.name.startswith(("phases_", "episode_")) and path.suffix != ".mp4":
                    sections.append(f"![{run.label}]({path.relative_to(out)})")
            sections.append("")
    report = out / "README.md"
    report.write_text("\n".join(sections) + "\n")
    return report


def ablation_table(evaluated: list[tuple[results.Run, dict]]) -> str:
    """Markdown: DSBM and its ablations (same scenario and current), final distance, tracking
    accuracy and return, mean and 95% t-interval over seeds."""
    lines = ["| scenario | current | variant | final distance (m) | tracking accuracy % "
             "| return per AUV |", "|---|---|---|---|---|---|"]
    ablated = {(r.config.scenario, r.config.current) for r, _ in evaluated if ablation_of(r)}
    for run, ep in evaluated:
        cfg = run.config
        if (cfg.scenario, cfg.current) not in ablated:
            continue
        acc = np.asarray(_member_values(ep, "tracking_accuracy")) * 100
        lines.append(f"| {cfg.scenario} | {'on' if cfg.current else 'off'} | "
                     f"{ablation_of(run) or 'DSBM (default)'} | "
                     f"{_ci(run.evaluation['distance'])} | {_ci(acc) if acc.size else 'n/a'} | "
                     f"{_ci(run.evaluation['return'])} |")
    return "\n".join(lines)


RESILIENCE_NOTE = (
    "Each trained policy and the scripted controller run under the HSARL hierarchy on the same "
    "keys (`jaxauv evaluate --hsarl`): k AUVs fail per episode at random steps in [T/6, 5T/6), "
    "the global controller re-plans over the AUVs it believes alive. Steady-state accuracy of the "
    "alive AUVs over the second half of the episode, mean ± 95% t over seeds. Policies trained "
    "without HSARL see their own observation (the LC's relayed estimates are cut off).")


def _mean_ci(entry: dict) -> str:
    return format_mean_interval(entry["mean"], entry["ci95"], ".1f", scale=100)


def resilience_table(series: dict[str, dict], score: str = "accuracy") -> str:
    """Markdown: ``score`` (%; steady-state ``"accuracy"`` or ``"tracked"``, the share of
    targets tracked) per policy at each number of failed AUVs (link loss closest to 0.1) and at
    each link loss (fewest failures), from ``resilience.json`` files."""
    first = next(iter(series.values()))
    loss_ref = min(first["link_losses"], key=lambda p: abs(p - 0.1))
    fewest = min(first["failures"])
    columns = ([("failures", k, "link_loss", loss_ref) for k in first["failures"]]
               + [("link_loss", p, "failures", fewest) for p in first["link_losses"]
                  if p != loss_ref])
    head = [f"{k} failed" if name == "failures" else f"loss {k:g}"
            for name, k, _, _ in columns]
    title = "Accuracy" if score == "accuracy" else "Targets tracked"
    lines = [f"{title} %: failures at link loss {loss_ref:g}; link losses with {fewest} failed.",
             "", "| policy | " + " | ".join(head) + " |", "|---" * (len(head) + 1) + "|"]
    rows = [(label, res, "learned") for label, res in series.items()]
    rows.append(("scripted controller", first, "scripted"))
    for label, res, policy in rows:
        cells = []
        for name, value, other, fixed in columns:
            match = [s for s in res["settings"] if s[name] == value and s[other] == fixed]
            cells.append(_mean_ci(match[0][policy][score]) if match else "n/a")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
