"""The MARL community's statistics of the comparison, from the maintained libraries: marl-eval
(Gorsane et al. 2022) reads the export (:mod:`jaxauv.study.export`) and builds the score
matrices, rliable (Agarwal et al. 2021) computes from them, per task (a condition):

- the interquartile mean (IQM) of each algorithm's final accuracy over its seeds, with a 95%
  stratified-bootstrap interval (percentile method; one task, so the strata are its runs);
- the probability of improvement ``P(X > Y)`` of every pair (Mann-Whitney over the seeds, ties
  counted half), with its bootstrap interval; ``P(Y > X) = 1 - P(X > Y)``;
- performance profiles: the fraction of seeds whose accuracy exceeds each threshold, with
  bootstrap intervals;
- learning curves, where every cell of the task carries a curve of the same points: the IQM
  over the seeds at every point, with bootstrap intervals, against transitions and wall time.

The bootstraps are seeded (:data:`SEED`), so the same cells give the same numbers in any
process (:func:`seeded_global_numpy`: rliable's stratified bootstraps draw their resampling
indices from NumPy's global generator, whatever ``random_state`` they are given), and each
algorithm's (or pair's) estimate is seeded on its own, so it does not depend on the other rows
of its task. They are slow (minutes for the whole comparison), so they run in ``make export``,
which writes them as a ``statistics`` summary (``results/summary/statistics_comparison.json``)
beside the export, and bootstraps again only the tasks whose cells changed; ``make docs``
renders the tasks whose cells are as they were when it ran.

    python -m jaxauv.study.marl_stats [--summary-dir results/summary] [--export FILE]
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import hashlib
import json
import time
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from jaxauv.study import export, summary

#: bootstrap replications of each estimate
REPS = {"iqm": 2000, "improvement": 500, "profile": 500, "curve": 200}
#: the bootstraps' seed
SEED = 0
#: how the seed reaches the bootstraps: the global generator seeded for each algorithm's (or
#: pair's) estimate (a statistics summary records it; one written another way is bootstrapped
#: again)
SEEDING = "numpy-global-per-entry"
#: the accuracy thresholds of the performance profiles
TAUS = tuple(float(t) for t in np.linspace(0.0, 1.0, 51))
#: the statistics summary's name
NAME = "statistics_comparison"


def _libraries():
    try:
        from marl_eval.utils import data_processing_utils
        from rliable import library, metrics
    except ImportError as error:
        raise ImportError(
            f"the comparison's statistics need rliable and marl-eval ({error}): `make install` "
            "installs both (marl-eval without its pinned dependencies: "
            "`pip install --no-deps id-marl-eval==0.0.4`)") from None
    return data_processing_utils, library, metrics


@contextlib.contextmanager
def seeded_global_numpy(seed: int) -> Iterator[None]:
    """Run the block with NumPy's global generator seeded by ``seed``, and give it back its
    state afterwards. rliable 1.2's ``StratifiedBootstrap`` and ``StratifiedIndependentBootstrap``
    resample with ``np.random.choice`` and ignore the ``random_state`` they pass to arch, so
    only the global generator's state makes their intervals reproducible."""
    saved = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(saved)


def inputs_digest(data: Mapping[str, Any]) -> str:
    """The SHA-256 of an export (sorted keys), which a statistics summary records."""
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def task_matrices(task: str, algorithms: Mapping[str, Any]
                  ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """marl-eval's matrices of one exported task: ``(final, curves)``, the mean accuracy per
    algorithm as ``[runs, 1]`` and ``[runs, 1, steps]``."""
    processing, _, _ = _libraries()
    raw = {export.ENVIRONMENT: {task: copy.deepcopy(dict(algorithms))}}
    processed = processing.data_process_pipeline(raw, metrics_to_normalize=[])
    if "extra" not in processed:  # marl-eval prints the error and returns its input
        raise ValueError(f"marl-eval could not process task {task} of the export")
    final, curves = processing.create_matrices_for_rliable(processed, export.ENVIRONMENT, [])
    return final["mean_accuracy"], curves["mean_accuracy"]


def _interval(point: np.ndarray, ci: np.ndarray) -> list[float]:
    """``[estimate, low, high]`` of a one-value estimate (rliable returns it as a scalar or a
    vector of one)."""
    bounds = np.asarray(ci, np.float64).reshape(2, -1)
    return [float(np.ravel(point)[0]), float(bounds[0, 0]), float(bounds[1, 0])]


def task_statistics(task: str, algorithms: Mapping[str, Any], cells: Mapping[str, Any],
                    reps: Mapping[str, int] = REPS) -> dict[str, Any]:
    """Every statistic of one task (``cells``: its algorithms' summaries, for the curves'
    seconds)."""
    _, library, metrics = _libraries()
    final, curves = task_matrices(task, algorithms)
    names = sorted(final)

    def estimates(scores, func, kind):
        # one seeded bootstrap per entry: rliable draws the entries of one call in sequence
        # from the global generator, so a shared draw would tie a row's interval to the rows
        # (and their order) beside it
        point, ci = {}, {}
        for name, score in scores.items():
            with seeded_global_numpy(SEED):
                p, c = library.get_interval_estimates({name: score}, func, reps=reps[kind])
            point[name], ci[name] = p[name], c[name]
        return point, ci

    point, ci = estimates(final, lambda s: np.array([metrics.aggregate_iqm(s)]), "iqm")
    out: dict[str, Any] = {"algorithms": names, "seeds": int(final[names[0]].shape[0]),
                           "iqm": {a: _interval(point[a], ci[a]) for a in names}}
    pairs = {f"{x},{y}": (final[x], final[y]) for i, x in enumerate(names) for y in names[i + 1:]}
    point, ci = estimates(pairs, metrics.probability_of_improvement, "improvement")
    out["improvement"] = {pair: _interval(point[pair], ci[pair]) for pair in pairs}
    taus = np.asarray(TAUS)
    point, ci = estimates(final, lambda s: library.score_distributions(s, taus), "profile")
    out["profile"] = {"taus": list(TAUS),
                      **{a: {"fraction": point[a].tolist(), "low": ci[a][0].tolist(),
                             "high": ci[a][1].tolist()} for a in names}}
    steps = curves[names[0]].shape[-1]
    if steps > 1:
        point, ci = estimates(curves, lambda s: np.array(
            [metrics.aggregate_iqm(s[..., j]) for j in range(s.shape[-1])]), "curve")
        out["curves"] = {a: {"transitions": cells[a]["curve"]["transitions"],
                             "seconds": cells[a]["curve"]["seconds"],
                             "iqm": point[a].tolist(), "low": ci[a][0].tolist(),
                             "high": ci[a][1].tolist()} for a in names}
    return out


def statistics(cells: Sequence[Mapping[str, Any]], reps: Mapping[str, int] = REPS,
               progress: bool = False, previous: Mapping[str, Any] | None = None
               ) -> dict[str, Any]:
    """``{"inputs": digest of the export, "reps", "seed", "seeding", "tasks": {task:
    statistics}}`` of the comparison's cells among ``cells``; each task records the digest of
    its own export (``inputs``). A task of a ``previous`` statistics summary with the same
    digest, reps, seed and seeding is reused rather than bootstrapped again."""
    data = export.export(cells)
    same_setup = previous is not None and previous.get("reps") == dict(reps) \
        and previous.get("seed") == SEED and previous.get("seeding") == SEEDING
    done = previous["tasks"] if same_setup else {}
    by_task = export.table_cells(cells)
    tasks = {}
    for task, algorithms in data[export.ENVIRONMENT].items():
        started, digest = time.perf_counter(), inputs_digest(algorithms)
        if done.get(task, {}).get("inputs") == digest:
            tasks[task] = done[task]
            continue
        tasks[task] = {"inputs": digest,
                       **task_statistics(task, algorithms, by_task[task], reps)}
        if progress:
            print(f"{task}: {len(algorithms)} algorithms, "
                  f"{time.perf_counter() - started:.0f} s", flush=True)
    return {"inputs": inputs_digest(data), "reps": dict(reps), "seed": SEED, "seeding": SEEDING,
            "tasks": tasks}


def statistics_summary(cells: Sequence[Mapping[str, Any]], command: str,
                       reps: Mapping[str, int] = REPS, progress: bool = False,
                       previous: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The ``statistics`` summary of ``cells``, with this process's provenance (``previous``:
    see :func:`statistics`)."""
    started = time.perf_counter()
    found = statistics(cells, reps, progress, previous)
    return summary.validate({"kind": "statistics", "name": NAME,
                             **summary.provenance(command, time.perf_counter() - started),
                             **found})


def current_tasks(stats: Mapping[str, Any] | None, cells: Sequence[Mapping[str, Any]]
                  ) -> dict[str, Any]:
    """The tasks of a statistics summary computed from the export of ``cells`` as they are (a
    task whose cells changed since is left out)."""
    if stats is None:
        return {}
    data = export.export(cells)[export.ENVIRONMENT]
    return {task: found for task, found in stats["tasks"].items()
            if task in data and found.get("inputs") == inputs_digest(data[task])}


def main(argv: list[str] | None = None) -> None:
    from jaxauv.training.provenance import command_line

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--summary-dir", type=Path, default=summary.SUMMARY_DIR,
                        help="the cells, and where the statistics summary goes "
                             "(default: %(default)s)")
    parser.add_argument("--export", type=Path, default=export.EXPORT_PATH,
                        help="the marl-eval JSON file to write (default: %(default)s)")
    args = parser.parse_args(argv)
    cells = summary.load_all(args.summary_dir)
    previous = next((c for c in cells if c["name"] == NAME), None)
    print(f"wrote {export.write(cells, args.export)}")
    cell = statistics_summary(cells, command_line(), progress=True, previous=previous)
    print(f"wrote {summary.write(cell, args.summary_dir)}")


if __name__ == "__main__":
    main()
