"""Plans of runs, and the one runner that carries them out.

A plan is a list of tasks; a task is one or more :class:`Step` run in order (a sweep, then its
resilience sweep); a step is one process of a jaxauv program given as values: which program,
its options, the files whose presence means it is done and the run directories it writes. The
runner skips a done step, runs the others one process each (so that each records the command
that made it, and its memory goes back when it ends), one task at a time or ``workers`` at once,
and says what it does. ``experiments/paper.py`` and ``experiments/comparison.py`` build their
plans with :mod:`jaxauv.study.protocols` and run them here.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from jaxauv.config.fields import flag

#: the ``jaxauv`` command line, as a program of a step
JAXAUV = ("-m", "jaxauv.cli")


def option_words(name: str, value: Any) -> list[str]:
    """A command-line option from its value: ``True`` the flag alone, ``False`` its ``--no-``
    form, ``None`` nothing, a tuple or list its values after the flag, a float in ``%g``."""
    if value is None:
        return []
    if isinstance(value, bool):
        return [flag(name) if value else "--no-" + flag(name)[2:]]
    values = value if isinstance(value, tuple | list) else (value,)
    return [flag(name), *(f"{v:g}" if isinstance(v, float) else str(v) for v in values)]


@dataclasses.dataclass(frozen=True)
class Step:
    """One process of a plan.

    Attributes:
        program: what ``python`` runs: ``JAXAUV + ("train",)``, or a script's path.
        options: option name (a field name, ``_`` for ``-``) -> value (:func:`option_words`).
        changes: further words after them (an ablation's config changes,
            :meth:`jaxauv.study.ablations.Ablation.options`).
        done: the files whose presence (all of them) means the step is done.
        directories: the run directories it writes.
        algo, scenario, current, tunes: what it trains (its time estimate's coordinates).
    """

    program: tuple[str, ...]
    options: Mapping[str, Any]
    done: tuple[Path, ...]
    changes: tuple[str, ...] = ()
    directories: tuple[Path, ...] = ()
    algo: str = ""
    scenario: str = ""
    current: bool = False
    tunes: bool = False

    @property
    def finished(self) -> bool:
        return all(path.exists() for path in self.done)

    def argv(self) -> list[str]:
        """The process's command line."""
        words = [sys.executable, *self.program]
        for name, value in self.options.items():
            words += option_words(name, value)
        return words + list(self.changes)

    def shown(self) -> str:
        """The command as a person would type it."""
        words = self.argv()[1:]
        return " ".join(["jaxauv", *words[2:]] if tuple(words[:2]) == JAXAUV else ["python", *words])


Task = Sequence[Step]


def run_task(task: Task, log: Path | None = None, env: Mapping[str, str] | None = None
             ) -> tuple[float, int]:
    """Run a task's unfinished steps in order, each in its own process (output appended to
    ``log``, else the console), until one fails; its wall seconds and the exit status."""
    tick = time.perf_counter()
    code = 0
    for step in task:
        if step.finished:
            continue
        if log is None:
            code = subprocess.call(step.argv(), env=env)
        else:
            log.parent.mkdir(parents=True, exist_ok=True)
            with open(log, "a") as out:
                code = subprocess.call(step.argv(), stdout=out, stderr=subprocess.STDOUT, env=env)
        if code:
            break
    return time.perf_counter() - tick, code


def run_plan(tasks: Sequence[Task], workers: int = 1,
             log_of: Callable[[Task], Path | None] = lambda task: None,
             env: Mapping[str, str] | None = None,
             before: Callable[[int, int, Task], None] = lambda index, total, task: None,
             after: Callable[[Task, float, int], None] = lambda task, seconds, code: None,
             stop_on_failure: bool = False) -> list[Task]:
    """Run every unfinished task of ``tasks``: one at a time (``workers=1``, in order) or
    ``workers`` at once. ``before(index, count, task)`` (one at a time) and ``after(task,
    seconds, status)`` report progress; returns the failed tasks. With ``stop_on_failure`` the
    first failure raises ``SystemExit`` (one at a time only)."""
    todo = [task for task in tasks if not all(step.finished for step in task)]
    failed: list[Task] = []
    if workers == 1:
        for index, task in enumerate(todo):
            before(index, len(todo), task)
            seconds, code = run_task(task, log_of(task), env)
            after(task, seconds, code)
            if code:
                failed.append(task)
                if stop_on_failure:
                    raise SystemExit(f"{task[0].shown()} failed (exit {code})")
        return failed
    if stop_on_failure:
        raise ValueError("stop_on_failure runs one task at a time (workers=1)")
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(run_task, task, log_of(task), env): task for task in todo}
        for future in as_completed(futures):
            seconds, code = future.result()
            after(futures[future], seconds, code)
            if code:
                failed.append(futures[future])
    return failed
