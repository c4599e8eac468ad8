"""Training recipes: how a run buys its learning (data, updates, their size), measured as the
time to a tracking policy.

A :class:`Recipe` sets the fields of the ``small`` budget that decide wall time per unit of
learning and leaves everything else (algorithm, reward, exploration schedule as a fraction of
the run, evaluation) as the budget has it. Every algorithm gets the same recipe: off-policy
methods take one gradient update every ``update_every`` vectorised steps; MAPPO collects
``rollout_transitions`` per PPO update whatever the number of environments.

:func:`run_and_summarise` trains one recipe with its learning curve and writes its ``learning``
and ``time_to_accuracy`` summaries (:func:`jaxauv.study.summary.time_to_accuracy_summary`);
``experiments/recipes.py`` runs a list of them.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from pathlib import Path

from jaxauv.config import ON_POLICY_ROLLOUT, SweepConfig, TrainConfig, budget


@dataclasses.dataclass(frozen=True)
class Recipe:
    """The wall-time knobs of a run.

    Attributes:
        num_envs: environments per member.
        total_steps: vectorised steps per member (transitions = ``total_steps * num_envs``).
        update_every: off-policy: vectorised steps per gradient update.
        rollout_transitions: on-policy: transitions per PPO update (the rollout is
            ``rollout_transitions // num_envs`` steps).
        batch_size: off-policy batch (``None``: the budget's).
        hidden: network width (``None``: the algorithm's).
        points: learning-curve points wanted (the run gets the largest number of chunks up
            to this that divides its iterations).
    """

    num_envs: int
    total_steps: int
    update_every: int
    rollout_transitions: int = 16 * ON_POLICY_ROLLOUT["small"]
    batch_size: int | None = None
    hidden: int | None = None
    points: int = 20


#: the recipes measured; ``small`` and ``fast`` are the budgets' own
RECIPES: dict[str, Recipe] = {
    "small": Recipe(num_envs=16, total_steps=6_000, update_every=2),
    "updates-4": Recipe(num_envs=16, total_steps=6_000, update_every=4),
    "updates-8": Recipe(num_envs=16, total_steps=6_000, update_every=8),
    "envs-32": Recipe(num_envs=32, total_steps=3_000, update_every=2),
    "envs-64": Recipe(num_envs=64, total_steps=1_800, update_every=2),
    "envs-64-long": Recipe(num_envs=64, total_steps=2_400, update_every=2),
    "batch-128": Recipe(num_envs=16, total_steps=6_000, update_every=2, batch_size=128),
    "batch-64": Recipe(num_envs=16, total_steps=6_000, update_every=2, batch_size=64),
    "fast": Recipe(num_envs=16, total_steps=4_000, update_every=2, batch_size=128),
    "batch-64-short": Recipe(num_envs=16, total_steps=4_000, update_every=2, batch_size=64),
    "fast-width-32": Recipe(num_envs=16, total_steps=4_000, update_every=2, batch_size=128,
                            hidden=32),
    "fast-width-128": Recipe(num_envs=16, total_steps=4_000, update_every=2, batch_size=128,
                             hidden=128),
}


def config(name: str, algo: str, scenario: str, current: bool, seeds: int,
           selected: Mapping[str, float] | None = None, **overrides) -> TrainConfig:
    """The ``small`` budget of ``algo`` on ``scenario`` under recipe ``name``, ``seeds`` seeds;
    ``selected``: hyperparameters (lr, tau, knobs) to use as the algorithm's own, e.g. a
    tuning's selection (:func:`tuned_selection`); ``overrides`` replace top-level fields last."""
    if name not in RECIPES:
        raise ValueError(f"recipe {name!r} is unknown: choose one of {sorted(RECIPES)}")
    recipe = RECIPES[name]
    cfg = budget("small", algo=algo, scenario=scenario, current=current,
                 sweep=SweepConfig(seeds=seeds), num_envs=recipe.num_envs,
                 total_steps=recipe.total_steps)
    if cfg.algo.on_policy:
        every = recipe.rollout_transitions // recipe.num_envs
    else:
        every = recipe.update_every
    algo_fields = {k: v for k, v in (("batch_size", recipe.batch_size),
                                     ("hidden", recipe.hidden)) if v is not None}
    algo_fields.update(selected or {})
    iterations = recipe.total_steps // every
    chunks = max(c for c in range(1, recipe.points + 1) if iterations % c == 0)
    return dataclasses.replace(cfg, update_every=every, chunks=chunks,
                               algo=dataclasses.replace(cfg.algo, **algo_fields),
                               **overrides).validate()


def tuned_selection(algo: str, scenario: str = "4v2", current: bool = False,
                    summary_dir: Path = Path("results/summary")) -> dict[str, float]:
    """The configuration ``jaxauv tune`` selected for ``algo`` under the shaped reward at the
    ``small`` budget (its tuning summary in ``summary_dir``)."""
    from jaxauv.study.summary import cell_name

    path = Path(summary_dir) / (cell_name("tuning", algo, scenario, current, "shaped", "small")
                                + ".json")
    if not path.exists():
        raise ValueError(f"no tuning summary {path}: run `jaxauv tune --algo {algo} --scenario "
                         f"{scenario}` first, or leave the selection out")
    return dict(json.loads(path.read_text())["selected"])


def run_and_summarise(cfg: TrainConfig, out: Path, label: str, summary_dir: Path) -> list[Path]:
    """Train ``cfg`` into ``out`` without checkpoints (a finished run of the same config is
    read back; an interrupted one starts again) and write its learning and time-to-accuracy
    summaries, named with ``label``, into ``summary_dir``. Returns the paths written."""
    from jaxauv import training
    from jaxauv.study import summary

    out = Path(out)
    finished = (out / "evaluation.json").exists() and (out / "curve.json").exists()
    if finished:
        training.check_resume(cfg, out)
    else:  # no checkpoints: a measurement, restarted if interrupted (saving costs seconds)
        print(training.summary_table(training.run(cfg, out=out, checkpoints=False)), flush=True)
    paths = []
    for cell in summary.learning_summaries(out, label):
        paths.append(summary.write(cell, summary_dir))
        saved = TrainConfig.from_dict(json.loads((out / "config.json").read_text()))
        recipe = summary.recipe_of(saved)
        paths.append(summary.write(summary.time_to_accuracy_summary(cell, recipe), summary_dir))
    return paths
