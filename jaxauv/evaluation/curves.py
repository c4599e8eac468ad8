"""Learning curves against data and wall time, and the time a run takes to a tracking policy.

During :func:`jaxauv.training.runner.run` the trainer evaluates the greedy policy after every chunk on the
same ``curve_envs`` episodes (the first episodes of the final evaluation's keys, so the scripted
controller's level on those keys is known from that evaluation). This module scores those
episodes, counts the data and gradient updates behind each point, keeps the record as
``curve.json`` in the run directory and reads the time to accuracy off it.

A curve (:class:`Curve`) has one point per chunk: ``P`` points, ``M`` members.

*Time to accuracy* of a member: the transitions and training seconds at the first point whose
window accuracy reaches ``fraction`` (default 95%) of the scripted controller's on the same
keys and that still does at the next point (:func:`jaxauv.evaluation.metrics.first_reached`). A member
that never does so is counted as not reaching it (NaN), never dropped.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from jaxauv.config import TrainConfig
from jaxauv.evaluation.metrics import first_reached, format_interval, steady_state

#: the per-member scores of every curve point, as :func:`jaxauv.evaluation.metrics.steady_state` names them
SCORES = ("accuracy", "hold_accuracy", "arrival", "error")
#: the share of the scripted controller's window accuracy that counts as a tracking policy
TARGET_FRACTION = 0.95
#: the file a run directory keeps its curve in
FILE = "curve.json"


def score_episodes(distance: np.ndarray, alive: np.ndarray, preset: float
                   ) -> dict[str, np.ndarray]:
    """Each member's :data:`SCORES` of its episodes ``distance`` / ``alive`` ``[M, E, T, N]``
    (m, bool): float64 ``[M]`` each."""
    scores = [steady_state(distance[k], alive[k], preset) for k in range(len(distance))]
    return {name: np.asarray([s[name] for s in scores], np.float64) for name in SCORES}


def updates_done(cfg: TrainConfig, iterations: int) -> int:
    """Gradient steps a member has taken after ``iterations`` training iterations.

    Off-policy: ``updates_per_iter`` per iteration once the replay buffer holds ``min_buffer``
    transitions (the buffer fills by ``update_every * num_envs`` per iteration). On-policy
    (MAPPO): every iteration is one rollout, ``ppo_epochs * num_minibatches`` steps."""
    if cfg.algo.on_policy:
        return iterations * cfg.algo.ppo_epochs * cfg.algo.num_minibatches
    per_iteration = cfg.update_every * cfg.num_envs
    first = -(-cfg.algo.min_buffer // per_iteration)  # the first iteration that updates (1-based)
    return max(0, iterations - first + 1) * cfg.updates_per_iter


def json_array(values: Any, dtype: Any = np.float64) -> np.ndarray:
    """JSON numbers as an array: nested lists become axes, ``null`` becomes NaN."""
    def nan(x):
        return [nan(v) for v in x] if isinstance(x, list | tuple) else \
            (np.nan if x is None else x)

    return np.asarray(nan(values), dtype)


@dataclasses.dataclass
class Curve:
    """A run's learning curve (host numpy).

    Attributes:
        transitions: int ``[P]`` environment transitions per member at each point.
        updates: int ``[P]`` gradient steps per member (:func:`updates_done`).
        seconds: float ``[P]`` wall seconds of the training chunks so far (the whole sweep
            together; compile and the curve's own evaluations left out).
        eval_seconds: float ``[P]`` wall seconds of the curve's evaluations so far.
        compile_seconds: wall seconds to compile the chunk and the curve's evaluation.
        episodes: evaluation episodes per point and member.
        scores: ``{name: float [M, P]}`` for :data:`SCORES` (NaN: no sample, e.g. no arrival).
        scripted: ``{name: float [M]}`` the scripted controller on the same episodes (filled in
            by the final evaluation; empty before).
    """

    transitions: np.ndarray
    updates: np.ndarray
    seconds: np.ndarray
    eval_seconds: np.ndarray
    compile_seconds: float
    episodes: int
    scores: dict[str, np.ndarray]
    scripted: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)

    @staticmethod
    def empty(cfg: TrainConfig, members: int) -> Curve:
        """A curve of ``cfg``'s ``chunks`` points, NaN until :meth:`record` fills them."""
        points = cfg.chunks
        per_chunk = cfg.iterations_per_chunk
        iterations = per_chunk * np.arange(1, points + 1)
        return Curve(transitions=iterations * cfg.update_every * cfg.num_envs,
                     updates=np.asarray([updates_done(cfg, int(i)) for i in iterations]),
                     seconds=np.full(points, np.nan), eval_seconds=np.full(points, np.nan),
                     compile_seconds=float("nan"), episodes=cfg.curve_envs,
                     scores={name: np.full((members, points), np.nan) for name in SCORES})

    def record(self, point: int, scores: Mapping[str, np.ndarray], seconds: float,
               eval_seconds: float) -> None:
        """Fill point ``point`` with the members' ``scores`` and the cumulative seconds."""
        for name in SCORES:
            self.scores[name][:, point] = scores[name]
        self.seconds[point] = seconds
        self.eval_seconds[point] = eval_seconds

    def to_dict(self) -> dict[str, Any]:
        """JSON-able data (NaN as ``None``)."""
        def plain(x):
            return [plain(v) for v in x] if np.ndim(x) else \
                (None if not np.isfinite(x) else float(x) if isinstance(x, float | np.floating)
                 else int(x))

        return {"transitions": plain(self.transitions), "updates": plain(self.updates),
                "seconds": plain(self.seconds), "eval_seconds": plain(self.eval_seconds),
                "compile_seconds": plain(np.float64(self.compile_seconds)),
                "episodes": self.episodes,
                "scores": {k: plain(v) for k, v in self.scores.items()},
                "scripted": {k: plain(v) for k, v in self.scripted.items()}}

    @staticmethod
    def from_dict(data: Mapping[str, Any]) -> Curve:
        """Read :meth:`to_dict`'s data."""
        array = json_array
        return Curve(transitions=np.asarray(data["transitions"], np.int64),
                     updates=np.asarray(data["updates"], np.int64),
                     seconds=array(data["seconds"]), eval_seconds=array(data["eval_seconds"]),
                     compile_seconds=np.nan if data["compile_seconds"] is None
                     else float(data["compile_seconds"]),
                     episodes=int(data["episodes"]),
                     scores={k: array(v) for k, v in data["scores"].items()},
                     scripted={k: array(v) for k, v in data["scripted"].items()})

    def write(self, run_dir: str | Path) -> Path:
        path = Path(run_dir) / FILE
        path.write_text(json.dumps(self.to_dict(), indent=1))
        return path

    @staticmethod
    def read(run_dir: str | Path) -> Curve | None:
        """The curve of ``run_dir``, or ``None`` for a run recorded without one."""
        path = Path(run_dir) / FILE
        return Curve.from_dict(json.loads(path.read_text())) if path.exists() else None


def time_to_accuracy(accuracy: np.ndarray, reference: np.ndarray, transitions: np.ndarray,
                     seconds: np.ndarray, fraction: float = TARGET_FRACTION
                     ) -> dict[str, np.ndarray]:
    """Per member, where its curve first reaches ``fraction`` of the reference accuracy and holds
    it at the next point.

    Args:
        accuracy: ``[M, P]`` window accuracy of each member at each point.
        reference: ``[M]`` the scripted controller's accuracy on the same episodes.
        transitions, seconds: ``[P]`` the points' abscissae.
        fraction: the share of the reference that counts.

    Returns:
        ``{"threshold", "point", "transitions", "seconds"}``, float ``[M]`` each, NaN where the
        member never reaches it, or where the reference is not positive (a level of 0 would be
        reached by any policy: no measure of learning).
    """
    threshold = fraction * np.asarray(reference, np.float64)
    point = np.atleast_1d(first_reached(np.asarray(accuracy, np.float64), threshold))
    point = np.where(threshold > 0, point, np.nan)
    reached = np.isfinite(point)
    index = np.where(reached, point, 0).astype(int)

    def at(x):
        return np.where(reached, np.asarray(x, np.float64)[index], np.nan)

    return {"threshold": threshold, "point": point, "transitions": at(transitions),
            "seconds": at(seconds)}


def describe(curve: Curve, fraction: float = TARGET_FRACTION) -> str:
    """One line for a finished run's curve: the time to accuracy (mean ± 95% t-interval over
    the members that reach it, and how many do), then the training, compile and curve
    evaluation seconds."""
    reached = time_to_accuracy(curve.scores["accuracy"], curve.scripted["accuracy"],
                               curve.transitions, curve.seconds, fraction)
    done = np.isfinite(reached["point"])
    if not (reached["threshold"] > 0).any():
        text = "undefined (the scripted controller scores 0 on these episodes)"
    elif done.any():
        text = (f"{format_interval(reached['seconds'][done], '.0f', '±')} s, "
                f"{format_interval(reached['transitions'][done] / 1e3, '.0f', '±')}k "
                f"transitions; {int(done.sum())} of {len(done)} members reach it")
    else:
        text = f"not reached by any of the {len(done)} members"
    return (f"time to {100 * fraction:.0f}% of the scripted window accuracy (greedy, "
            f"{curve.episodes} episodes per member after every chunk): {text}. Training "
            f"{curve.seconds[-1]:.0f} s, compile {curve.compile_seconds:.0f} s, curve "
            f"evaluations {curve.eval_seconds[-1]:.0f} s.")
