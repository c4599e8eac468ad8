"""Pure metrics of tracking episodes and of runs over seeds (host numpy; no trainer, no env).

This module sits below the trainer and the evaluation: :mod:`jaxauv.training.trainer` scores its final
evaluation with :func:`steady_state` on the keys of :func:`evaluation_key`, and
:mod:`jaxauv.evaluation.evaluate`, :mod:`jaxauv.study.resilience`, :mod:`jaxauv.study.report` and the results
summaries (:mod:`jaxauv.study.summary`) use the same functions.

- tracking accuracy (paper Table 5): :func:`tracking_accuracy`, :func:`steady_state`,
  :func:`arrival_steps`, :func:`accuracy_after_arrival`;
- convergence (Fig. 2-3): :func:`convergence`, :func:`steps_to_fraction`; time to accuracy on a
  learning curve: :func:`first_reached`;
- intervals over seeds: :func:`t_interval`, :func:`format_interval`;
- aggregates over seeds and tasks (Agarwal et al. 2021, "Deep RL at the Edge of the
  Statistical Precipice"): :func:`interquartile_mean`, :func:`stratified_bootstrap_ci`,
  :func:`aggregate`;
- :func:`evaluation_key`: the keys every evaluation of a seed runs on.

Distances are in metres; the paper's normalised distances are metres divided by
:data:`jaxauv.env.observation.POSITION_SCALE` (1 km), so its tolerance 0.005 is 5 m.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import jax
import numpy as np
from scipy import stats

from jaxauv.env.observation import POSITION_SCALE

#: Paper Sec. VI-B: "within 0.005 of the preset distance", normalised by POSITION_SCALE (5 m).
TRACKING_TOLERANCE = 0.005
#: Radius (m) inside which an AUV has *arrived* at its target (time to arrival).
ARRIVAL_RADIUS = 100.0


# ------------------------------------------------------------------------------ accuracy
def tracking_accuracy(distance: np.ndarray, preset: float = 80.0,
                      tolerance: float = TRACKING_TOLERANCE, scale: float = POSITION_SCALE,
                      mask: np.ndarray | None = None) -> float:
    """Table 5: fraction of AUV-steps with ``|distance - preset| <= tolerance * scale``.

    Args:
        distance: AUV-target distances in m, any shape (e.g. ``[E, T, N]``).
        preset: the preset tracking distance in m (``params.best_track_distance``, 80 m).
        tolerance: in normalised units; the paper's 0.005 (inclusive at the boundary).
        scale: metres per normalised unit (``POSITION_SCALE`` = 1000 m, so 0.005 is 5 m).
        mask: optional bool, broadcastable; False entries (dead AUVs) are left out.

    Returns:
        The fraction in ``[0, 1]`` (NaN with no sample).
    """
    error = np.abs(np.asarray(distance, np.float64) - float(preset))
    accurate = error <= float(tolerance) * float(scale)
    if mask is not None:
        accurate = accurate[np.broadcast_to(np.asarray(mask, bool), accurate.shape)]
    return float(accurate.mean()) if accurate.size else math.nan


def arrival_steps(distance: np.ndarray, alive: np.ndarray | None = None,
                  radius: float = ARRIVAL_RADIUS) -> np.ndarray:
    """Time to arrival: per episode and AUV, the first step (0-based index into the record)
    at which the AUV is within ``radius`` m of its assigned target.

    Args:
        distance: ``[E, T, N]`` AUV-target distances in m.
        alive: optional bool ``[E, T, N]``; steps of a dead AUV do not count as arrived.
        radius: arrival radius in m (default 100 m: 20 m outside the 80 m tracking distance).

    Returns:
        float ``[E, N]``: the step index, ``NaN`` where the AUV never arrives.
    """
    inside = np.asarray(distance, np.float64) <= float(radius)
    if alive is not None:
        inside &= np.asarray(alive, bool)
    first = np.argmax(inside, axis=1).astype(np.float64)
    return np.where(inside.any(axis=1), first, np.nan)


def accuracy_after_arrival(distance: np.ndarray, alive: np.ndarray | None = None,
                           preset: float = 80.0, tolerance: float = TRACKING_TOLERANCE,
                           radius: float = ARRIVAL_RADIUS) -> float:
    """:func:`tracking_accuracy` over each AUV's steps from its arrival (:func:`arrival_steps`)
    to the end of the episode; AUVs that never arrive contribute no step (NaN if none does)."""
    distance = np.asarray(distance, np.float64)
    arrival = arrival_steps(distance, alive, radius)  # [E, N]
    steps = np.arange(distance.shape[1])[None, :, None]
    mask = steps >= np.where(np.isnan(arrival), np.inf, arrival)[:, None, :]
    if alive is not None:
        mask &= np.asarray(alive, bool)
    return tracking_accuracy(distance, preset, tolerance, mask=mask)


def steady_state(distance: np.ndarray, alive: np.ndarray, preset: float = 80.0,
                 start: int | None = None, tolerance: float = TRACKING_TOLERANCE
                 ) -> dict[str, float]:
    """The steady-state scores of ``distance`` / ``alive`` ``[E, T, N]`` (live AUVs only):
    ``accuracy`` (:func:`tracking_accuracy` over steps ``[start, T)``, default ``T // 2``),
    ``error`` (mean ``|d - preset|`` there, m), ``hold_accuracy`` (:func:`accuracy_after_arrival`:
    the accuracy over each AUV's live steps from its own arrival on, so that arrival time does not
    count), ``arrival`` (mean :func:`arrival_steps` of the AUVs that arrive; NaN if none does),
    ``arrived_fraction`` (of AUV-episodes) and ``final_distance`` (mean at the last step, m)."""
    distance, alive = np.asarray(distance, np.float64), np.asarray(alive, bool)
    start = distance.shape[1] // 2 if start is None else start
    window = distance[:, start:][alive[:, start:]]
    arrival = arrival_steps(distance, alive)
    arrived = arrival[np.isfinite(arrival)]
    final = distance[:, -1][alive[:, -1]]
    return {"accuracy": tracking_accuracy(window, preset, tolerance),
            "error": float(np.mean(np.abs(window - preset))) if window.size else math.nan,
            "hold_accuracy": accuracy_after_arrival(distance, alive, preset, tolerance),
            "arrival": float(arrived.mean()) if arrived.size else math.nan,
            "arrived_fraction": float(np.isfinite(arrival).mean()) if arrival.size else math.nan,
            "final_distance": float(final.mean()) if final.size else math.nan}


# ------------------------------------------------------------------------------ convergence
def first_reached(values: np.ndarray, threshold: float | np.ndarray,
                  confirm: int = 1) -> np.ndarray:
    """Per curve, the index of the first evaluation whose value reaches ``threshold`` and stays
    at or above it for the next ``confirm`` evaluations (a single lucky evaluation does not
    count). The last ``confirm`` evaluations have no such successors and never qualify.

    Args:
        values: ``[S, P]`` one curve per seed (``[P]`` for one), evaluated at ``P`` points; NaN
            counts as not reached.
        threshold: scalar or ``[S]`` (a per-seed reference level).
        confirm: evaluations after the first that must also reach it.

    Returns:
        float ``[S]`` (``[]`` for one curve): the index, NaN where the curve never qualifies.
    """
    values = np.asarray(values, np.float64)
    single = values.ndim == 1
    values = np.atleast_2d(values)
    threshold = np.broadcast_to(np.asarray(threshold, np.float64), values.shape[:1])
    reached = values >= threshold[:, None]  # NaN compares False
    points = values.shape[1] - confirm
    held = np.ones((values.shape[0], max(points, 0)), bool)
    for offset in range(confirm + 1):
        held &= reached[:, offset:offset + max(points, 0)]
    index = np.where(held.any(1), np.argmax(held, axis=1), np.nan) if points > 0 else \
        np.full(values.shape[0], np.nan)
    return index[0] if single else index


def _per_seed_x(x: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    return np.broadcast_to(np.asarray(x, np.float64), shape)


def steps_to_fraction(returns: np.ndarray, x: np.ndarray, fraction: float = 0.9,
                      final_window: int = 1) -> np.ndarray:
    """Per seed, the first ``x`` (env steps or episodes) at which the return has covered
    ``fraction`` of its way from the initial to the final value.

    Progress is ``(R_i - R_0) / (R_final - R_0)``, so negative returns (this task's rewards) and
    decreasing curves are handled alike; ``R_final`` is the mean of the last ``final_window``
    iterations. A seed without change (``R_final = R_0``) reaches it at ``x[0]``.

    Args:
        returns: ``[S, I]`` mean episode return of each seed at each iteration.
        x: ``[I]`` or ``[S, I]`` env steps or episodes at each iteration.
        fraction: in ``(0, 1]``.
        final_window: iterations averaged for the final value (smooths a noisy end).

    Returns:
        float ``[S]`` in the unit of ``x``.
    """
    returns = np.asarray(returns, np.float64)
    x = _per_seed_x(x, returns.shape)
    initial = returns[:, :1]
    span = returns[:, -final_window:].mean(1, keepdims=True) - initial
    safe = np.where(span == 0, 1.0, span)
    progress = np.where(span == 0, 1.0, (returns - initial) / safe)
    first = np.argmax(progress >= fraction, axis=1)  # the final window may not reach it:
    reached = np.any(progress >= fraction, axis=1)  # then the last iteration
    index = np.where(reached, first, returns.shape[1] - 1)
    return x[np.arange(len(x)), index]


def convergence(returns: np.ndarray, x: np.ndarray, confidence: float = 0.95,
                fraction: float = 0.9, final_window: int = 1) -> dict[str, np.ndarray]:
    """Convergence curve (Fig. 2-3): mean over seeds with a Student-t interval, and the
    per-seed :func:`steps_to_fraction`.

    Args:
        returns: ``[S, I]`` episode returns (environment reward units) of ``S`` seeds.
        x: ``[I]`` or ``[S, I]`` env steps or episodes; the curve's abscissa is the seed mean.
        confidence: two-sided level of the interval ``mean +- t_{(1+c)/2, S-1} sd / sqrt(S)``
            (NaN bounds with one seed).
        fraction, final_window: see :func:`steps_to_fraction`.

    Returns:
        ``{"x" [I], "mean" [I], "low" [I], "high" [I], "to_fraction" [S]}``.
    """
    returns = np.asarray(returns, np.float64)
    seeds = returns.shape[0]
    mean = returns.mean(0)
    if seeds > 1:
        half = stats.t.ppf(0.5 + confidence / 2, seeds - 1) * returns.std(0, ddof=1) \
            / math.sqrt(seeds)
    else:
        half = np.full_like(mean, np.nan)
    return {"x": _per_seed_x(x, returns.shape).mean(0), "mean": mean, "low": mean - half,
            "high": mean + half,
            "to_fraction": steps_to_fraction(returns, x, fraction, final_window)}


# ------------------------------------------------------------------------------ aggregates
def interquartile_mean(x: np.ndarray, axis: int | None = None) -> np.ndarray | float:
    """IQM (Agarwal et al. 2021): mean of the middle 50% of ``x`` along ``axis`` (flattened when
    ``None``), dropping ``floor(n / 4)`` values at each end (as ``scipy.stats.trim_mean(x,
    0.25)``; a plain mean for ``n < 4``). Same unit as ``x``."""
    x = np.asarray(x, np.float64)
    if axis is None:
        x, axis = x.ravel(), 0
    x = np.sort(np.moveaxis(x, axis, -1), axis=-1)
    n = x.shape[-1]
    cut = n // 4
    result = x[..., cut:n - cut].mean(-1)
    return float(result) if result.ndim == 0 else result


STATISTICS: dict[str, Callable[..., Any]] = {
    "iqm": interquartile_mean, "mean": np.mean, "median": np.median}


def _tasks(scores: np.ndarray | Mapping[str, np.ndarray]) -> list[np.ndarray]:
    """Scores as a list of per-task run arrays: ``[S]`` (one task), ``[S, T]`` or a mapping."""
    if isinstance(scores, Mapping):
        return [np.asarray(v, np.float64).ravel() for v in scores.values()]
    scores = np.asarray(scores, np.float64)
    return [scores] if scores.ndim == 1 else [scores[:, t] for t in range(scores.shape[1])]


def stratified_bootstrap_ci(scores: np.ndarray | Mapping[str, np.ndarray],
                            statistic: str | Callable[..., Any] = "iqm", reps: int = 2000,
                            confidence: float = 0.95, seed: int = 0) -> dict[str, float]:
    """Point estimate and percentile stratified-bootstrap interval of an aggregate statistic.

    Each replicate resamples, with replacement, the runs (seeds) of every task separately and
    applies ``statistic`` to the pooled runs of all tasks (rliable's stratified bootstrap).

    Args:
        scores: ``[S]`` (one task), ``[S, T]`` (runs x tasks) or ``{task: [S_t]}`` (tasks may
            have different numbers of runs), e.g. final returns or tracking accuracies.
        statistic: ``"iqm"``, ``"mean"``, ``"median"`` or ``f(x, axis=-1)``.
        reps: bootstrap replicates.
        confidence: two-sided level of the interval.
        seed: seed of the ``np.random.Generator`` that draws the resamples.

    Returns:
        ``{"point", "low", "high"}`` in the unit of ``scores``.
    """
    fn = STATISTICS[statistic] if isinstance(statistic, str) else statistic
    tasks = _tasks(scores)
    rng = np.random.default_rng(seed)
    resampled = np.concatenate(
        [runs[rng.integers(0, runs.size, size=(reps, runs.size))] for runs in tasks], axis=1)
    values = np.asarray(fn(resampled, axis=-1))
    alpha = (1.0 - confidence) / 2
    low, high = np.quantile(values, [alpha, 1.0 - alpha])
    return {"point": float(fn(np.concatenate(tasks), axis=-1)), "low": float(low),
            "high": float(high)}


def aggregate(scores: np.ndarray | Mapping[str, np.ndarray], reps: int = 2000,
              confidence: float = 0.95, seed: int = 0) -> dict[str, dict[str, float]]:
    """IQM, mean and median over runs (and tasks), each with its stratified-bootstrap interval
    (:func:`stratified_bootstrap_ci`, the same ``seed`` for each)."""
    return {name: stratified_bootstrap_ci(scores, name, reps, confidence, seed)
            for name in STATISTICS}


# ------------------------------------------------------------------------------ intervals
def t_interval(values: np.ndarray, confidence: float = 0.95) -> tuple[float, float]:
    """Mean and half-width of the Student-t confidence interval of the mean; the half-width is
    NaN for a single value (an interval needs a spread), so callers print it as undefined."""
    values = np.asarray(values, np.float64)
    mean = float(values.mean())
    if len(values) < 2:
        return mean, math.nan
    half = stats.t.ppf(0.5 + confidence / 2, len(values) - 1) * values.std(ddof=1) / math.sqrt(
        len(values))
    return mean, float(half)


def format_mean_interval(mean: float | None, half: float | None, fmt: str, sep: str = " ± ",
                         scale: float = 1.0) -> str:
    """``mean ± half`` times ``scale``: ``mean (1 value)`` where no interval exists (``half``
    ``None`` or NaN), ``n/a`` without a mean. The one way every table writes an interval."""
    if mean is None or math.isnan(mean):
        return "n/a"
    if half is None or math.isnan(half):
        return f"{scale * mean:{fmt}} (1 value)"
    return f"{scale * mean:{fmt}}{sep}{scale * half:{fmt}}"


def format_interval(values: np.ndarray, fmt: str, sep: str = " ± ") -> str:
    """``mean ± half`` of :func:`t_interval` (:func:`format_mean_interval`)."""
    return format_mean_interval(*t_interval(values), fmt, sep)


# ------------------------------------------------------------------------------ evaluation keys
#: base seed of the evaluation episodes (the trainer's final evaluation and `jaxauv evaluate`)
EVALUATION_SEED = 2**20 + 1


def evaluation_key(seed: int, base: int = EVALUATION_SEED) -> jax.Array:
    """The evaluation key of the sweep member with training seed ``seed``: the trainer's final
    evaluation and :func:`evaluate_run` run the episodes of ``split(key, num_envs)`` from it."""
    return jax.random.fold_in(jax.random.PRNGKey(base), seed)
