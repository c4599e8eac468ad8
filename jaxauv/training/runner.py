"""Running a sweep chunk by chunk on the host: compile apart, progress, curve points, checkpoints
minutes apart, resume, and the run directory's files (:mod:`jaxauv.training.run_dir` reads
them back).
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any

import jax
import numpy as np
from jax.sharding import SingleDeviceSharding

from jaxauv.config import SMOKE_NOTE, TrainConfig, budget_of
from jaxauv.env.observation import POSITION_SCALE
from jaxauv.evaluation.curves import Curve, describe, score_episodes
from jaxauv.evaluation.metrics import evaluation_key, format_interval, steady_state
from jaxauv.training import distributed, memory, provenance
from jaxauv.training.trainer import (
    EVALUATION_SCORES,
    METRICS,
    Members,
    compiled_functions,
    compiled_sweep,
    env_for,
    sweep_members,
)


# ------------------------------------------------------------------------------ runs
@dataclasses.dataclass
class Results:
    """What :func:`run` returns (host numpy).

    Attributes:
        config: the resolved config.
        members: the sweep members.
        metrics: ``{name: float32 [M, num_iterations]}``.
        evaluation: ``{"distance", "return", "accuracy", "hold_accuracy", "error",
            "arrival": [M]}`` of the greedy policy (:attr:`Trainer.evaluate` episodes scored by
            :func:`jaxauv.evaluation.metrics.steady_state`: final distance m, return per AUV, steady-state
            window accuracy over the second half, accuracy after each AUV's own arrival, mean
            ``|d - 80 m|`` over the second half, mean arrival step), the same with prefixes
            ``random_`` and ``scripted_`` for the references on the same keys.
        carry: the final :class:`Carry` (leaves ``[M, ...]``).
        seconds: wall time of the training chunks (compile and curve evaluations excluded).
        compile_seconds: wall time to compile the chunk and the curve's evaluation.
        curve: the learning curve (:class:`jaxauv.evaluation.curves.Curve`; ``None`` with
            ``curve_envs=0``), its scripted level filled in when the run finished.
    """

    config: TrainConfig
    members: Members
    metrics: dict[str, np.ndarray]
    evaluation: dict[str, np.ndarray]
    carry: Any
    seconds: float
    compile_seconds: float
    curve: Curve | None = None


#: the default spacing of a run's checkpoints, in seconds of wall time (see :func:`run`)
CHECKPOINT_SECONDS = 300.0


def check_resume(cfg: TrainConfig, out: Path) -> None:
    """Raise ``ValueError`` naming the fields where ``out/config.json`` differs from ``cfg``
    (a config of another format version is compared as written, so the message names it)."""
    saved = json.loads((out / "config.json").read_text())
    try:
        saved = json.loads(json.dumps(TrainConfig.from_dict(saved).to_dict()))
    except (TypeError, KeyError, ValueError):
        pass  # not a config this version reads: compare it as written
    now = json.loads(json.dumps(cfg.to_dict()))

    def diff(a, b, prefix=""):
        keys = sorted(set(a) | set(b))
        out = []
        for k in keys:
            if isinstance(a.get(k), dict) and isinstance(b.get(k), dict):
                out += diff(a[k], b[k], f"{prefix}{k}.")
            elif a.get(k) != b.get(k):
                out.append(f"{prefix}{k} (saved {a.get(k)!r}, now {b.get(k)!r})")
        return out

    fields = diff(saved, now)
    if fields:
        raise ValueError(f"resume directory {out} holds a different config: {', '.join(fields)}")


#: the checkpointed arrays of the learning curve, beside the per-iteration metrics
#: (``[M, chunks]`` scores; ``[1, chunks]`` cumulative seconds)
_CURVE_PREFIX = "curve_"


def checkpointed_arrays(cfg: TrainConfig, members: int, names: tuple[str, ...]
                        ) -> dict[str, np.ndarray]:
    """Zeros shaped like the host arrays a checkpoint holds beside the carry: the per-iteration
    metrics ``names`` (``[M, num_iterations]``) and, with a curve, its arrays (the template
    :func:`jaxauv.training.checkpoint.restore` reads them into)."""
    metrics = {name: np.zeros((members, cfg.num_iterations), np.float32) for name in names}
    return {**metrics, **(_curve_arrays(Curve.empty(cfg, members)) if cfg.curve_envs else {})}


def _curve_arrays(curve: Curve) -> dict[str, np.ndarray]:
    return {**{_CURVE_PREFIX + name: v for name, v in curve.scores.items()},
            _CURVE_PREFIX + "seconds": curve.seconds[None],
            _CURVE_PREFIX + "eval_seconds": curve.eval_seconds[None]}


def _restore_curve(curve: Curve, arrays: dict[str, np.ndarray]) -> None:
    for name in curve.scores:
        curve.scores[name] = np.asarray(arrays.pop(_CURVE_PREFIX + name), np.float64)
    curve.seconds = np.asarray(arrays.pop(_CURVE_PREFIX + "seconds")[0], np.float64)
    curve.eval_seconds = np.asarray(arrays.pop(_CURVE_PREFIX + "eval_seconds")[0], np.float64)


def run(cfg: TrainConfig, out: str | Path | None = None, resume: bool = False,
        progress: bool = True, stop_after: int | None = None,
        checkpoints: bool = True,
        checkpoint_seconds: float = CHECKPOINT_SECONDS) -> Results:
    """Train all sweep members of ``cfg``, chunk by chunk.

    The chunk function (and the curve's evaluation) are compiled first, timed apart; after
    every chunk the greedy policy of every member plays the curve's ``curve_envs`` episodes
    (:mod:`jaxauv.evaluation.curves`), and the progress bar shows their mean window accuracy.

    Args:
        cfg: the config (validated first; a bad field raises ``ValueError`` before compiling).
        out: run directory (config.json, checkpoints/, metrics, curve, plots); ``None`` = in
            memory.
        resume: continue from the latest checkpoint in ``out`` (its config must equal ``cfg``).
        progress: show a tqdm bar (env-steps/s, latest mean return, curve accuracy).
        stop_after: stop after this many chunks (to simulate a killed run in tests).
        checkpoints: with ``out``, checkpoint after the last chunk and after any chunk that
            ends ``checkpoint_seconds`` or more after the previous checkpoint (``False``: write
            the results only, for measurements that will not be resumed or evaluated again).
        checkpoint_seconds: the spacing of checkpoints within a run (0: after every chunk).
            A sweep's replay buffers take seconds to write (a 12v4 sweep's are gigabytes),
            so a spacing of minutes keeps that off the wall time; a killed run resumes from
            the last one and repeats the chunks since, with the same result.
    """
    from tqdm.auto import tqdm

    from jaxauv.training import checkpoint

    started = time.perf_counter()
    provenance.reset_peak_rss()  # this run's peak, not that of earlier runs in the process
    cfg.validate()
    out = None if out is None else Path(out)
    if resume:
        if out is None or not (out / "config.json").exists():
            raise ValueError(f"resume=True needs an existing run directory with config.json, "
                             f"got out={out}")
        check_resume(cfg, out)
    fns = compiled_sweep(cfg)
    members, keys, hp = sweep_members(cfg)
    # Commit every input to one placement: jit's cache key includes committed-ness, and a
    # restored checkpoint is committed, so mixing them would compile the chunk twice.
    place = fns.sharding or SingleDeviceSharding(jax.devices()[0])
    keys, hp = jax.device_put(jax.device_get((keys, hp)), place)  # host values: any process
    # the keys of `jaxauv evaluate`: the trainer's scores are its numbers for the same number
    # of episodes (one source: jaxauv.evaluation.rollout.rollout); the curve plays the first of them
    eval_keys = jax.device_put(np.stack([np.asarray(evaluation_key(int(s)))
                                         for s in members.seed]), place)
    m, per_chunk = len(members), cfg.iterations_per_chunk
    # the carry's shapes without building it: a resumed run holds only the restored copy
    # (a sweep's replay buffers are most of its memory; two copies may not fit)
    template = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=place),
                            jax.eval_shape(fns.init, keys, hp))
    if jax.default_backend() == "cpu":  # each process holds its share of the members
        memory.check_fits(memory.tree_bytes(template) // jax.process_count(), m)
    tick = time.perf_counter()
    chunk_fn, curve_fn = compiled_functions(fns, template, hp, eval_keys, cfg.curve_envs > 0)
    compile_seconds = time.perf_counter() - tick
    algo_names = set(jax.eval_shape(fns.chunk, template, hp)[1]) - set(METRICS)
    names = METRICS + tuple(sorted(algo_names))  # the trainer's, then the algorithm's
    metrics = {name: np.zeros((m, cfg.num_iterations), np.float32) for name in names}
    curve = Curve.empty(cfg, m) if cfg.curve_envs else None
    writer = distributed.is_writer()  # process 0 writes the files; every process checkpoints
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        if writer:
            (out / "config.json").write_text(json.dumps(cfg.to_dict(), indent=2))
    saved = checkpointed_arrays(cfg, m, names)
    restored = checkpoint.restore(out / "checkpoints", template, saved) if resume else None
    if restored is None:
        carry, start = fns.init(keys, hp), 0
    else:
        start, carry, saved = restored
        carry = jax.device_put(carry, place)
        if curve is not None:
            _restore_curve(curve, saved)
        metrics = saved
    env, params = env_for(cfg)
    preset = float(env.env_params(params).best_track_distance)
    seconds = 0.0 if curve is None or start == 0 else float(curve.seconds[start - 1])
    eval_seconds = 0.0 if curve is None or start == 0 else float(curve.eval_seconds[start - 1])
    steps_per_chunk = per_chunk * cfg.update_every * cfg.num_envs * m
    bar = tqdm(total=cfg.chunks, initial=start, disable=not (progress and writer), unit="chunk",
               desc=f"{cfg.algo.name} {cfg.scenario}")
    end = cfg.chunks if stop_after is None else min(cfg.chunks, start + stop_after)
    warned = False
    saved_at = time.perf_counter()
    for index in range(start, end):
        tick = time.perf_counter()
        carry, chunk_metrics = chunk_fn(carry, hp)
        # every member's metrics on the host (blocks); host work between chunks only
        chunk_metrics = distributed.host_values(chunk_metrics)
        elapsed = time.perf_counter() - tick
        seconds += elapsed
        for name in names:
            metrics[name][:, index * per_chunk:(index + 1) * per_chunk] = chunk_metrics[name]
        broken = [name for name in names if not np.isfinite(chunk_metrics[name]).all()]
        if broken and not warned:  # a NaN / inf in the learner: say so once, loudly
            warned = True
            members_hit = sorted({int(k) for name in broken
                                  for k in np.nonzero(~np.isfinite(chunk_metrics[name]))[0]})
            bar.write(f"WARNING: non-finite {', '.join(broken)} in chunk {index + 1} (members "
                      f"{members_hit}); the run continues but its results are suspect")
        postfix = {"steps_s": f"{steps_per_chunk / elapsed:,.0f}",
                   "ret": f"{chunk_metrics['episode_return'][:, -1].mean():.1f}",
                   "dist": f"{chunk_metrics['final_distance'][:, -1].mean():.0f}m"}
        if curve is not None:
            tick = time.perf_counter()
            episodes = distributed.host_values(curve_fn(carry, eval_keys))
            eval_seconds += time.perf_counter() - tick
            scores = score_episodes(episodes["distance"], episodes["alive"], preset)
            curve.record(index, scores, seconds, eval_seconds)
            postfix["acc"] = f"{100 * np.nanmean(scores['accuracy']):.0f}%"
        if out is not None and checkpoints and (
                index + 1 == end or time.perf_counter() - saved_at >= checkpoint_seconds):
            checkpoint.save(out / "checkpoints", index + 1, carry,
                            {**metrics, **(_curve_arrays(curve) if curve else {})})
            saved_at = time.perf_counter()
        bar.set_postfix(postfix)
        bar.update(1)
    bar.close()
    evaluation: dict[str, np.ndarray] = {}
    if end == cfg.chunks:
        for index, prefix in enumerate(("", "random_", "scripted_")):
            which = jax.device_put(np.full(m, index, np.int32), place)
            episodes = distributed.host_values(fns.evaluate(carry, eval_keys, which))
            scores = [steady_state(episodes["distance"][k], episodes["alive"][k], preset)
                      for k in range(m)]
            for name, key in EVALUATION_SCORES.items():
                evaluation[prefix + name] = np.asarray([s[key] for s in scores], np.float32)
            evaluation[prefix + "return"] = episodes["return"].mean((1, 2))
            if prefix == "scripted_" and curve is not None:  # its level on the curve's episodes
                e = cfg.curve_envs
                curve.scripted = score_episodes(episodes["distance"][:, :e],
                                                episodes["alive"][:, :e], preset)
    if curve is not None:
        curve.compile_seconds = compile_seconds
    results = Results(cfg, members, metrics, evaluation, carry, seconds, compile_seconds, curve)
    if out is not None and evaluation and writer:
        write_results(results, out, wall_seconds=time.perf_counter() - started,
                      first_chunk=start)
    return results


# ------------------------------------------------------------------------------ outputs
def summary_table(results: Results) -> str:
    """Per-member final greedy evaluation, then the mean (95% t-interval over members) of the
    learned policy, the scripted controller and the random policy on the same keys: steady-state
    window accuracy (second half of each episode, |d - 80 m| <= 5 m), hold accuracy (the same
    test on each AUV's steps after its own arrival), mean |d - 80 m| in the window, final
    distance, mean arrival step (first step within 100 m) and return per AUV."""
    ev, mem = results.evaluation, results.members
    swept = list(results.config.sweep.swept_knobs)
    lines = [f"{'member':>6} {'seed':>4} {'lr':>9} {'tau':>7} "
             + "".join(f"{name[:12]:>13}" for name in swept)
             + f"{'accuracy %':>11} {'hold %':>7} {'|d-80| m':>9} {'dist m':>8} {'arrival':>8} "
               f"{'return':>9}"]
    for k in range(len(mem)):
        knobs = "".join(f"{mem.knobs[name][k]:>13.4g}" for name in swept)
        lines.append(f"{k:>6} {mem.seed[k]:>4} {mem.lr[k]:>9.2e} {mem.tau[k]:>7.3f} {knobs}"
                     f"{100 * ev['accuracy'][k]:>10.1f} {100 * ev['hold_accuracy'][k]:>7.1f} "
                     f"{ev['error'][k]:>9.1f} {ev['distance'][k]:>8.1f} {ev['arrival'][k]:>8.0f} "
                     f"{ev['return'][k]:>9.1f}")
    lines.append("")
    lines.append(f"{'policy':>9} {'accuracy %':>13} {'hold %':>13} {'|d-80| m':>13} "
                 f"{'final dist m':>15} {'arrival step':>13} {'return':>17}")
    for label, prefix in (("learned", ""), ("scripted", "scripted_"), ("random", "random_")):
        cells = []
        for name, scale, width in (("accuracy", 100.0, 13), ("hold_accuracy", 100.0, 13),
                                   ("error", 1.0, 13), ("distance", 1.0, 15),
                                   ("arrival", 1.0, 13), ("return", 1.0, 17)):
            values = np.asarray(ev[prefix + name], np.float64) * scale
            values = values[np.isfinite(values)]
            if values.size:
                cells.append(f"{format_interval(values, '.1f', '±'):>{width}}")
            else:  # e.g. no AUV ever arrived
                cells.append(f"{'n/a':>{width}}")
        lines.append(f"{label:>9} " + " ".join(cells))
    if results.curve is not None and results.curve.scripted:
        lines += ["", describe(results.curve)]
    return "\n".join(lines)


def write_results(results: Results, out: Path, wall_seconds: float | None = None,
                  first_chunk: int = 0) -> None:
    """metrics.npz ([M, iterations] arrays + member columns), metrics.csv (long format),
    evaluation.json, summary.txt, timing.json, curve.json and accuracy_curve.png (with a
    curve), provenance.json (the command, commit, machine,
    date, this process's wall time and peak memory: what :mod:`jaxauv.study.summary` records; with
    ``first_chunk``, the chunk a resumed process started from, since its wall time covers
    only the chunks from there) and learning_curve.png in ``out``."""
    from jaxauv.evaluation import plots

    mem, metrics = results.members, results.metrics
    np.savez(out / "metrics.npz", seed=mem.seed, lr=mem.lr, tau=mem.tau,
             iteration=np.arange(results.config.num_iterations),
             **{f"knob_{name}": values for name, values in mem.knobs.items()}, **metrics)
    iters = results.config.num_iterations
    names = tuple(metrics)
    with open(out / "metrics.csv", "w") as f:
        f.write(",".join(("member", "seed", "lr", "tau", "iteration") + names) + "\n")
        for k in range(len(mem)):
            for it in range(iters):
                row = [str(k), str(mem.seed[k]), f"{mem.lr[k]:g}", f"{mem.tau[k]:g}", str(it)]
                row += [f"{metrics[name][k, it]:.6g}" for name in names]
                f.write(",".join(row) + "\n")
    evaluation = {name: np.asarray(v).tolist() for name, v in results.evaluation.items()}
    evaluation["distance_normalised"] = (np.asarray(results.evaluation["distance"])
                                         / POSITION_SCALE).tolist()
    (out / "evaluation.json").write_text(json.dumps(evaluation, indent=2))
    note = f"\n{SMOKE_NOTE}\n" if budget_of(results.config) == "smoke" else ""
    (out / "summary.txt").write_text(summary_table(results) + "\n" + note)
    (out / "timing.json").write_text(json.dumps({  # a resume: the chunks of every process
        "train_seconds": results.seconds,
        "compile_seconds": results.compile_seconds,
        "transitions_per_member": results.config.total_steps * results.config.num_envs}))
    if results.curve is not None:
        results.curve.write(out)
        plots.accuracy_curve(results.curve, out / "accuracy_curve.png",
                             title=f"{results.config.algo.name} {results.config.scenario}")
    (out / "provenance.json").write_text(json.dumps(
        {**provenance.provenance(provenance.command_line(), wall_seconds),
         "resumed_at_chunk": first_chunk, "chunks": results.config.chunks}, indent=1))
    plots.learning_curves(metrics, mem, out / "learning_curve.png",
                          title=f"{results.config.algo.name} {results.config.scenario} "
                                f"current={'on' if results.config.current else 'off'}")
