"""Command line: ``jaxauv train | tune | evaluate | plot | summarise`` (generated from typed dataclasses
by tyro).

Examples::

    jaxauv train --budget smoke
    jaxauv train --algo dsbm --scenario 4v2 --current off --seeds 8 --budget small --out runs/x
    jaxauv train --seeds 4 --lr 3e-3 1e-3 --tau 0.01 0.05      # 4 seeds x 2 lr x 2 tau
    jaxauv train --out runs/x --resume                          # continue a killed run
    jaxauv train --algo matd3 --seeds 8 --evaluate --references # then the paper's metrics
    jaxauv evaluate --run runs/x [--references]                 # episodes.json, record.npz
    jaxauv plot --run runs/x                                    # figures, GIF, CSV
    jaxauv summarise --run runs/x                               # results/summary/<cell>.json
    jaxauv tune --algo maddpg --scenario 4v2 --precision-weight 0   # equal grid, held-out seeds
    jaxauv tune --algo maddpg --scenario 12v4 --precision-weight 0 \
        --selected-from runs/tune/maddpg_4v2_current-off_paper_small   # retrain 4v2's selection
"""

from __future__ import annotations

import dataclasses
import os
import time
import typing
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import tyro

from jaxauv.config import (
    ALGORITHMS,
    BUDGETS,
    SMOKE_NOTE,
    AlgoConfig,
    HierarchyConfig,
    SweepConfig,
    TrainConfig,
    budget,
    reward_label,
)
from jaxauv.config.fields import CHOICES, CONFIG_OPTIONS, attribute_docs, budget_values, flag, plain
from jaxauv.evaluation.metrics import format_interval, format_mean_interval
from jaxauv.training import distributed


@dataclasses.dataclass(frozen=True)
class RunOptions:
    """What a training run is (the options that are not a config field of their own)."""

    algo: Literal[ALGORITHMS] = "dsbm"
    """algorithm: DSBM or one of the paper's six baselines"""
    scenario: str = "4v2"
    """4v2, 6v3 or 12v4 (or 1v1, a single AUV: the smallest task)"""
    current: Literal["on", "off"] = "off"
    """ocean current"""
    seeds: int = 1
    """independent seeds"""
    seed: int = 0
    """first seed number: the members train seeds SEED .. SEED + SEEDS - 1"""
    budget: Literal[BUDGETS] = "small"
    """smoke (seconds), fast (the default of make train), small (96k transitions per seed),
    paper (Table 2: 3M); docs/training.md tabulates them"""
    out: Path | None = None
    """run directory (default runs/<algo>_<scenario>_current-<on|off>_<budget>)"""
    resume: bool = False
    """continue the run in --out from its latest checkpoint (same config required)"""
    checkpoint_minutes: float = 5.0
    """checkpoint after the last chunk and after any chunk that ends this many minutes or more
    after the previous checkpoint (0: after every chunk); a killed run resumes from the last
    and repeats the chunks since, with the same result"""
    lr: tuple[float, ...] = ()
    """learning rates to sweep (default: the algorithm's own, jaxauv.config.algo_config(ALGO).lr:
    3e-3 for the off-policy methods, 7e-4 for MAPPO)"""
    tau: tuple[float, ...] = ()
    """soft-update coefficients to sweep (default: the algorithm's own, 0.01 for every one)"""
    hsarl: bool = False
    """train under the HSARL hierarchy (paper Sec. IV): formations planned by the USV global
    controller, beacons over a lossy acoustic link, AUV failures (HierarchyConfig.enabled)"""
    progress: bool = True
    """show a progress bar"""
    evaluate: bool = False
    """after training, evaluate the policies with every metric (as `jaxauv evaluate`) and write
    the run's results summary (one JSON per cell) into --summary-dir"""
    references: bool = False
    """with --evaluate: also the scripted controller and the random policy on the same keys"""
    summary_dir: Path | None = None
    """with --evaluate: where the results summaries go (default: OUT/summary, beside the run;
    results/summary records them among the data `make docs` reads, smoke budget excepted)"""
    label: str = ""
    """with --evaluate: appended to the summary's name (e.g. an ablation's)"""
    cpu_devices: int = 1
    """CPU devices to shard the members over (one per core: training runs on all of them)"""
    distributed: bool = False
    """join a multi-process sweep (jax.distributed): the members spread over every process's
    devices; without the three options below the cluster is detected (SLURM, Open MPI)"""
    coordinator: str | None = None
    """with --distributed: host:port of process 0"""
    num_processes: int | None = None
    """with --distributed: how many processes the sweep runs in"""
    process_id: int | None = None
    """with --distributed: this process's index, 0 .. num-processes - 1"""

    def config(self) -> TrainConfig:
        """The resolved, validated :class:`TrainConfig`: the budget's, with every config field
        given on the command line in its place."""
        given = {name: getattr(self, name) for name in CONFIG_OPTIONS
                 if getattr(self, name) is not None}
        algo = {k: v for k, v in given.items() if CONFIG_OPTIONS[k] is AlgoConfig}
        top = {k: v for k, v in given.items() if CONFIG_OPTIONS[k] is TrainConfig}
        hierarchy = {k: v for k, v in given.items() if CONFIG_OPTIONS[k] is HierarchyConfig}
        if hierarchy and not self.hsarl:
            flags = ", ".join(flag(name) for name in hierarchy)
            raise ValueError(f"{flags} need --hsarl")
        if "num_currents" in top:  # 0: one ocean per environment
            top["num_currents"] = top["num_currents"] or None
        cfg = budget(self.budget, algo=self.algo, scenario=self.scenario,
                     current=self.current == "on",
                     sweep=SweepConfig(seeds=self.seeds, seed=self.seed, lr=tuple(self.lr),
                                       tau=tuple(self.tau)), **top)
        return dataclasses.replace(
            cfg, algo=dataclasses.replace(cfg.algo, **algo),
            hsarl=HierarchyConfig(enabled=self.hsarl, **hierarchy)).validate()

    def run_dir(self) -> Path:
        return self.out or Path("runs") / f"{self.algo}_{self.scenario}_current-{self.current}_" \
                                          f"{self.budget}"


#: one more name an option answers to
_ALIASES = {"precision_weight": ("--precision",)}


def _config_option(name: str, cls: type) -> tuple[str, Any, Any]:
    """The ``jaxauv train`` option of config field ``name``: unset (``None``) keeps the budget's
    value; the help is the field's own documentation and the value each algorithm gets."""
    hint = typing.get_type_hints(cls)[name]
    if name in CHOICES:
        hint = Literal[CHOICES[name]]
    default = (f"default {budget_values(name, DEFAULT_BUDGET)}; needs --hsarl"
               if cls is HierarchyConfig else
               f"the budget's; {DEFAULT_BUDGET}: {budget_values(name, DEFAULT_BUDGET)}")
    doc = plain(attribute_docs(cls)[name])
    arg = tyro.conf.arg(help=f"{doc} [{default}]", aliases=_ALIASES.get(name, ()))
    return name, Annotated[hint | None, arg], dataclasses.field(default=None)


#: the budget whose values the help shows
DEFAULT_BUDGET = "small"

TrainArgs = dataclasses.make_dataclass(
    "TrainArgs", [_config_option(name, cls) for name, cls in CONFIG_OPTIONS.items()],
    bases=(RunOptions,), frozen=True)
TrainArgs.__doc__ = """Train an algorithm: all seeds and the lr x tau grid in one vmapped (sharded) program.

Every field of AlgoConfig, TrainConfig and HierarchyConfig is an option; unset, it keeps the
budget's value. Prints a summary table at the end and writes config.json, metrics.npz /
metrics.csv, evaluation.json, summary.txt, learning_curve.png and checkpoints/ to the run
directory."""


def train_command(args: TrainArgs) -> None:
    """Run ``jaxauv train``."""
    from jaxauv import training

    cfg = args.config()
    out = args.run_dir()
    if args.checkpoint_minutes < 0:
        raise SystemExit(f"--checkpoint-minutes must be 0 or more, got {args.checkpoint_minutes}")
    results = training.run(cfg, out=out, resume=args.resume, progress=args.progress,
                           checkpoint_seconds=60 * args.checkpoint_minutes)
    if not distributed.is_writer():
        return
    print(f"\n{cfg.algo.name} {cfg.scenario} current={args.current} budget={args.budget}: "
          f"{len(results.members)} member(s), {cfg.total_steps * cfg.num_envs:,} transitions each; "
          f"final greedy evaluation ({cfg.eval_envs} episodes per member; mean ± 95% t-interval)")
    print(training.summary_table(results))
    if args.budget == "smoke":
        print(f"\nnote: {SMOKE_NOTE}")
    # the evaluation restores the trained carry from its checkpoint: let this one go first
    # (a sweep's replay buffers are most of the memory; two copies may not fit)
    del results
    if args.evaluate:
        evaluate_command(EvaluateArgs(run=out, references=args.references))
        summarise_command(SummariseArgs(run=out, out=args.summary_dir or out / "summary",
                                        label=args.label))
    print(f"results in {out}")


@dataclasses.dataclass(frozen=True)
class TuneArgs:
    """Tune an algorithm on its grid (jaxauv/data/tuning_grids.json, the same size for every
    algorithm) on the tuning seeds, select by steady-state accuracy, grow an axis whose selected
    value lies on its edge one step past it (the edge rule, at most twice per axis) and select
    again, retrain the selected configuration on the report seeds and evaluate it there (with
    the scripted and random controllers on the same keys). Writes OUT/tuning.json, OUT/tuning/,
    OUT/extension-<round>/ and OUT/report/ (run directories; a stage too large for memory in
    parts, OUT/<stage>-part-<k>/) and the summaries."""

    algo: Literal[ALGORITHMS] = "dsbm"
    """algorithm"""
    scenario: str = "4v2"
    """4v2, 6v3 or 12v4"""
    current: Literal["on", "off"] = "off"
    """ocean current"""
    budget: Literal[BUDGETS] = "small"
    """training budget of every member"""
    precision_weight: Annotated[float | None, tyro.conf.arg(aliases=("--precision",))] = None
    """weight of the precision term, TrainConfig.precision_weight (0 = the paper's reward;
    default: the budget's)"""
    out: Path | None = None
    """tuning directory (default runs/tune/<algo>_<scenario>_current-<on|off>_<reward>_<budget>,
    then _protocol-<n> after the first tuning protocol)"""
    resume: bool = False
    """continue an interrupted tuning in --out (finished stages are read back)"""
    summary_dir: Path | None = None
    """where the report's learning summary and the tuning summary go (default: OUT/summary,
    beside the tuning; results/summary records them among the data `make docs` reads, smoke
    budget excepted)"""
    selected_from: Path | None = None
    """a finished tuning (its tuning.json, directory or tuning summary) of the same algorithm,
    reward and budget in another condition: retrain its selection here (e.g. 12v4 from 4v2)"""
    cpu_devices: int = 1
    """CPU devices to shard the members over"""
    max_members: int | None = None
    """most members in one program: a tuning or extension stage with more runs as consecutive
    parts of whole configurations, OUT/<stage>-part-<k>/ (default: as many as fit in 60% of
    this machine's memory; a member's result agrees to float32 round-off)"""
    progress: bool = True
    """show progress bars"""

    def run_dir(self) -> Path:
        from jaxauv.study.summary import condition_name, with_protocol
        from jaxauv.study.tune import current_protocol

        reward = reward_label(self.precision_weight)
        name = condition_name(self.algo, self.scenario, self.current == "on", reward, self.budget)
        return self.out or Path("runs") / "tune" / with_protocol(name, current_protocol())


def tune_command(args: TuneArgs) -> None:
    """Run ``jaxauv tune``."""
    from jaxauv.study import tune

    out = args.run_dir()
    record = tune.tune(args.algo, args.scenario, args.current == "on", args.budget, out,
                       precision_weight=args.precision_weight,
                       summary_dir=args.summary_dir or out / "summary",
                       resume=args.resume, progress=args.progress,
                       selected_from=args.selected_from, max_members=args.max_members)
    if "tuned_on" in record:
        print(f"\nselection tuned on {record['tuned_on']} ({args.selected_from})")
    print(f"\n{args.algo} {args.scenario} current={args.current} reward={record['reward']}: "
          f"{len(record['scores'])} configurations x {len(record['tuning_seeds'])} tuning "
          f"seeds (mean steady-state accuracy ± 95% t-interval)")
    for score in record["scores"]:
        mark = "*" if score["config"] == record["selected"] else " "
        print(f" {mark} {format_mean_interval(score['mean'], score['interval'], '5.1f', scale=100)} %  "
              f"{score['config']}")
    for extension in record.get("extensions", []):
        print(f"edge extension {extension['round']}: {extension['grown']} grown from "
              f"{extension['from']}")
    if "axis_status" in record:
        print("selected values on their axes: "
              + ", ".join(f"{name} {status}" for name, status in record["axis_status"].items()))
    report = np.asarray(record["report_accuracy"], np.float64)
    print(f"selected {record['selected']}: {format_interval(100 * report, '.1f')} % on the "
          f"{len(report)} report seeds {record['report_seeds']}")
    if args.budget == "smoke":
        print(f"\nnote: {SMOKE_NOTE}")
    print(f"results in {out}")


@dataclasses.dataclass(frozen=True)
class SummariseArgs:
    """Write the results summaries of a finished run directory (one JSON per cell: the data
    behind the docs' tables) from its config.json, metrics.npz, evaluation.json and
    provenance.json."""

    run: Path
    """run directory (written by `jaxauv train`)"""
    out: Path = Path("results/summary")
    """directory of the summaries"""
    label: str = ""
    """appended to the summary's name (e.g. an ablation's)"""


def summarise_command(args: SummariseArgs) -> None:
    """Run ``jaxauv summarise``."""
    from jaxauv.study import summary

    for cell in summary.learning_summaries(args.run, args.label):
        print(f"wrote {summary.write(cell, args.out)}")


@dataclasses.dataclass(frozen=True)
class EvaluateArgs:
    """Evaluate a trained run with the paper's metrics (tracking accuracy, distances, velocity
    differences, strategy consistency, energy); writes episodes.json and record.npz into it."""

    run: Path
    """run directory (written by `jaxauv train`)"""
    num_envs: int | None = None
    """episodes per seed (default: the run's eval_envs)"""
    references: bool = False
    """also evaluate the scripted controller and the random policy on the same keys"""
    settle_steps: int | None = None
    """steps left out before window metrics (default: half the episode)"""
    hsarl: bool = False
    """instead: the resilience sweep under HSARL, learned and scripted policies on the same keys
    (writes resilience.json and figures/resilience.png)"""
    link_loss: tuple[float, ...] = (0.0, 0.1, 0.3, 0.5)
    """with --hsarl: acoustic message loss probabilities to sweep"""
    failures: tuple[int, ...] = (0, 1, 2, 3)
    """with --hsarl: numbers of AUVs failing per episode (at random times) to sweep"""
    summary_dir: Path | None = None
    """with --hsarl: also write the resilience summary (the data `make docs` reads) there"""


def evaluate_command(args: EvaluateArgs) -> None:
    """Run ``jaxauv evaluate``."""
    from jaxauv.evaluation.evaluate import episodes_table
    from jaxauv.training import run_dir

    if args.hsarl:
        resilience_command(args)
        return

    out = run_dir.evaluate_run(args.run, args.num_envs, args.references, args.settle_steps)
    print("\n" + episodes_table(out))
    print(f"wrote {Path(args.run) / 'episodes.json'} and record.npz")


def resilience_command(args: EvaluateArgs) -> None:
    """Run ``jaxauv evaluate --hsarl``: print one row per (link loss, failures) setting."""
    from jaxauv.study import resilience

    started = time.perf_counter()
    out = resilience.resilience_run(args.run, args.link_loss, args.failures, args.num_envs)
    if args.summary_dir is not None:
        from jaxauv.study import summary
        from jaxauv.training import provenance
        from jaxauv.training import run_dir as results

        run = results.load_run(args.run)
        cell = summary.resilience_summary(out, run.config, run.members.seed,
                                          provenance.command_line(), time.perf_counter() - started)
        print(f"wrote {summary.write(cell, args.summary_dir)}")
    print("\n" + resilience.settings_table(out))
    print(f"wrote {Path(args.run) / 'resilience.json'} and figures/resilience.png")


@dataclasses.dataclass(frozen=True)
class PlotArgs:
    """Draw a run's figures: learning curves, distance / velocity-difference distributions,
    energy over the episode, 3D trajectory phases with the current, an animated GIF and a CSV of
    the trajectories (evaluates the run first if it has no episodes.json)."""

    run: Path
    """run directory (written by `jaxauv train`)"""


def plot_command(args: PlotArgs) -> None:
    """Run ``jaxauv plot``."""
    from jaxauv.study import report

    if not (Path(args.run) / "episodes.json").exists():
        evaluate_command(EvaluateArgs(run=args.run))
    for path in report.plot_run(args.run):
        print(f"wrote {path}")


def enable_compilation_cache() -> None:
    """Keep compiled XLA programs on disk (``$JAXAUV_XLA_CACHE``, default
    ``~/.cache/jaxauv/xla``; set it empty to turn this off), so a repeated or resumed run of the
    same configuration loads its program instead of compiling it again. A cache directory set
    through JAX's own ``JAX_COMPILATION_CACHE_DIR`` wins."""
    import jax

    path = os.environ.get("JAXAUV_XLA_CACHE", str(Path.home() / ".cache" / "jaxauv" / "xla"))
    if path and "JAX_COMPILATION_CACHE_DIR" not in os.environ:
        jax.config.update("jax_compilation_cache_dir", path)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


def use_cpu_devices(count: int) -> None:
    """Give JAX ``count`` CPU devices, so that a sweep's members are sharded over them and each
    device's share runs on its own core. Must run before JAX's first computation (jaxauv's
    imports do not compute)."""
    import jax

    if count < 1:
        raise SystemExit(f"jaxauv: error: --cpu-devices={count} is invalid: need >= 1")
    if count > 1:
        jax.config.update("jax_num_cpu_devices", count)


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``jaxauv`` console script."""
    args = tyro.extras.subcommand_cli_from_dict(
        {"train": TrainArgs, "tune": TuneArgs, "evaluate": EvaluateArgs, "plot": PlotArgs,
         "summarise": SummariseArgs}, args=argv)
    enable_compilation_cache()
    if isinstance(args, TuneArgs):
        use_cpu_devices(args.cpu_devices)
    if isinstance(args, TrainArgs):
        use_cpu_devices(args.cpu_devices)
        if args.distributed:
            if args.evaluate:
                raise SystemExit("jaxauv: error: --evaluate runs in one process: after a "
                                 "--distributed sweep, run `jaxauv evaluate --run DIR`")
            try:
                distributed.initialize(args.coordinator, args.num_processes, args.process_id)
            except ValueError as error:
                raise SystemExit(f"jaxauv: error: {error}") from None
        elif any(v is not None for v in (args.coordinator, args.num_processes,
                                         args.process_id)):
            raise SystemExit("jaxauv: error: --coordinator, --num-processes and --process-id "
                             "need --distributed")
    commands = {TrainArgs: train_command, TuneArgs: tune_command, EvaluateArgs: evaluate_command,
                PlotArgs: plot_command, SummariseArgs: summarise_command}
    try:
        commands[type(args)](args)
    except ValueError as error:  # bad configuration: a one-line message, exit status 2
        raise SystemExit(f"jaxauv: error: {error}") from None


if __name__ == "__main__":
    main()
