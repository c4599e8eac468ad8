"""Reading a run directory back: its config, recorded metrics, final evaluation, and the trained
algorithm state restored from the latest checkpoint (for evaluation rollouts and figures), and
evaluating its policies into it (:func:`evaluate_run`, ``jaxauv evaluate``).

A run directory is what :func:`jaxauv.training.runner.run` writes: ``config.json``, ``metrics.npz``,
``evaluation.json`` (once finished), ``checkpoints/`` (orbax, latest chunk).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import jax
import numpy as np
from jax.sharding import SingleDeviceSharding

from jaxauv.config import TrainConfig
from jaxauv.evaluation.evaluate import (
    jsonable,
    learned_policy,
    policy_summary,
    record_episodes,
)
from jaxauv.evaluation.metrics import EVALUATION_SEED, evaluation_key
from jaxauv.evaluation.rollout import random_policy, scripted_policy
from jaxauv.training import checkpoint, runner, trainer


@dataclasses.dataclass
class Run:
    """A run directory's contents (host numpy).

    Attributes:
        path: the directory.
        config: its :class:`TrainConfig`.
        members: the sweep members (seed, lr, tau per member).
        metrics: ``{name: float32 [M, num_iterations]}`` as recorded by the trainer.
        evaluation: the trainer's final greedy evaluation (``distance``, ``return`` and the
            random policy's, each ``[M]``), or ``None`` for an unfinished run.
    """

    path: Path
    config: TrainConfig
    members: trainer.Members
    metrics: dict[str, np.ndarray]
    evaluation: dict[str, list] | None

    @property
    def finished(self) -> bool:
        return self.evaluation is not None

    @property
    def label(self) -> str:
        cfg = self.config
        return f"{cfg.algo.name} {cfg.scenario} current={'on' if cfg.current else 'off'}"


def load_run(path: str | Path) -> Run:
    """Load the run in ``path``; ``ValueError`` if it holds no ``config.json``."""
    path = Path(path)
    if not (path / "config.json").exists():
        raise ValueError(f"{path} is not a run directory (no config.json); train one with "
                         f"`jaxauv train --out {path}`")
    cfg = TrainConfig.from_dict(json.loads((path / "config.json").read_text()))
    members, _, _ = trainer.sweep_members(cfg)
    metrics: dict[str, np.ndarray] = {}
    if (path / "metrics.npz").exists():
        with np.load(path / "metrics.npz") as data:
            metrics = {k: data[k] for k in data.files
                       if k not in ("seed", "lr", "tau", "iteration") and not k.startswith("knob_")}
    evaluation = None
    if (path / "evaluation.json").exists():
        evaluation = json.loads((path / "evaluation.json").read_text())
    return Run(path, cfg, members, metrics, evaluation)


#: fields of an algorithm's state that hold experience, not the policy (replay buffer, rollout)
EXPERIENCE = ("buffer", "rollout")


def restore_carry(run: Run, policy_only: bool = False) -> Any:
    """The trained :class:`jaxauv.training.trainer.Carry` of every member (leaves ``[M, ...]``) from the
    run's latest checkpoint; ``ValueError`` if there is none.

    With ``policy_only`` the algorithm's experience (:data:`EXPERIENCE`: the replay buffer, most
    of a member's memory, or the rollout) is not read: its leaves come back as zeros ``[M]``, which
    is all acting greedily needs. Evaluations use it, so they fit beside a training run."""
    fns = trainer.compiled_sweep(run.config, shard=False)
    _, keys, hp = trainer.sweep_members(run.config)
    device = SingleDeviceSharding(jax.devices()[0])
    template = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=device),
                            jax.eval_shape(fns.init, keys, hp))
    if policy_only:
        return checkpoint.restore_without(run.path / "checkpoints", template,
                                          [("carry", "algo", name) for name in EXPERIENCE])
    names = tuple(jax.eval_shape(fns.chunk, template, hp)[1])
    arrays = runner.checkpointed_arrays(run.config, len(run.members), names)
    try:
        restored = checkpoint.restore(run.path / "checkpoints", template, arrays)
    except ValueError:  # a run recorded without a learning curve
        arrays = runner.checkpointed_arrays(dataclasses.replace(run.config, curve_envs=0),
                                           len(run.members), names)
        restored = checkpoint.restore(run.path / "checkpoints", template, arrays)
    if restored is None:
        raise ValueError(f"{run.path} holds no checkpoint to restore")
    return restored[1]


def algorithm(run: Run):
    """The run's :class:`jaxauv.algos.Algorithm` (pure functions; pair it with a restored
    ``carry.algo``), its environment and environment parameters."""
    cfg = run.config
    env, params = trainer.env_for(cfg)
    return trainer.algorithm_for(cfg, env), env, params


def member_state(tree: Any, member: int) -> Any:
    """Member ``member``'s slice of a member-stacked pytree (e.g. ``carry.algo``)."""
    return jax.tree.map(lambda x: x[member], tree)


def run_directories(folder: str | Path) -> list[Path]:
    """The run directories in ``folder``, sorted: ``folder`` itself if it is one, else those in
    it (``runs/``, as ``make sweep`` and ``make train`` fill it) and those in its ``runs/`` (a
    ``make paper`` results folder). Finished or not; none for a folder that does not exist."""
    folder = Path(folder)
    if (folder / "config.json").exists():
        return [folder]
    found = [*folder.glob("*/config.json"), *folder.glob("runs/*/config.json")]
    return sorted(path.parent for path in found)


def result_folders(start: str | Path = ".") -> list[Path]:
    """The folders of run directories in a clone, absolute: its ``runs/`` and each ``make paper``
    results folder (``results/paper/<budget>/``) that holds a run. ``start`` is the clone or a
    folder directly in it (a notebook runs in ``notebooks/``): they are looked for in ``start``,
    else in its parent; ``[]`` if neither holds any."""
    start = Path(start).resolve()
    for base in (start, start.parent):
        folders = [base / "runs"] if run_directories(base / "runs") else []
        folders += [paper for paper in sorted((base / "results" / "paper").glob("*"))
                    if run_directories(paper / "runs")]
        if folders:
            return folders
    return []


def evaluate_run(path: Any, num_envs: int | None = None, references: bool = False,
                 settle_steps: int | None = None, seed: int = EVALUATION_SEED) -> dict[str, Any]:
    """Evaluate the trained policies of a run directory with every metric of :mod:`jaxauv.evaluation.evaluate`.

    Each member (seed) runs ``num_envs`` greedy episodes (default: the run's ``eval_envs``) of
    the run's full episode length; with ``references`` the scripted controller
    (:func:`jaxauv.evaluation.rollout.scripted_policy`) and the uniform random policy run on the same keys.
    Writes ``episodes.json`` (per-member summaries, means, distributions, energy curves, Tables
    3-4 consistency; ``null`` where undefined) and ``record.npz`` (member 0's episodes, for
    pictures; keys of :data:`RECORD_FIELDS` prefixed ``learned/``, ``scripted/``, and
    ``reset_keys`` for :func:`jaxauv.env.render.episode_current_sampler`) into the run directory
    and returns the ``episodes.json`` content.
    """
    run = load_run(path)
    carry = restore_carry(run, policy_only=True)  # acting needs no replay buffer
    algo, env, params = algorithm(run)
    task_params = env.env_params(params)  # EnvParams (params: HSARLParams under HSARL)
    cfg = run.config
    num_envs = cfg.eval_envs if num_envs is None else num_envs
    keys = [evaluation_key(int(s), seed) for s in run.members.seed]
    records = [jax.device_get(record_episodes(env, params, learned_policy(
        algo, member_state(carry.algo, m)), keys[m], num_envs)) for m in range(len(keys))]
    out: dict[str, Any] = {"run": str(run.path), "algo": cfg.algo.name, "scenario": cfg.scenario,
                           "current": cfg.current, "num_envs": num_envs,
                           "learned": policy_summary(records, task_params, settle_steps)}
    saved = {f"learned/{k}": v for k, v in records[0].items()}
    if references:
        for name, policy in (("scripted", scripted_policy(env, task_params)),
                             ("random", random_policy(env))):
            refs = [jax.device_get(record_episodes(env, params, policy, k, num_envs))
                    for k in keys]
            out[name] = policy_summary(refs, task_params, settle_steps)
            if name == "scripted":
                saved.update({f"scripted/{k}": v for k, v in refs[0].items()})
    episode_keys = jax.random.split(keys[0], num_envs)
    saved["reset_keys"] = np.asarray(jax.vmap(lambda k: jax.random.split(k)[0])(episode_keys))
    np.savez_compressed(run.path / "record.npz", **saved)
    out = jsonable(out)
    (run.path / "episodes.json").write_text(json.dumps(out, indent=1))
    return out
