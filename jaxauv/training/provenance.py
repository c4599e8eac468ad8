"""Where a measurement came from: the command as typed (portable across checkouts), the commit,
the machine, the date, wall time and peak memory. Run directories and results summaries record
it."""

from __future__ import annotations

import datetime
import os
import platform
import resource
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any


def git_commit(cwd: str | Path | None = None) -> str | None:
    """The checked-out commit (with ``-dirty`` when the work tree has changes), or ``None``
    outside a git work tree."""
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True,
                                text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=cwd, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    return commit + ("-dirty" if dirty.strip() else "")


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` on Linux, else :func:`platform.processor`)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> dict[str, Any]:
    """What ran the command: CPU model and core count, JAX's platform, device kind and count."""
    import jax

    devices = jax.devices()
    return {"cpu": cpu_model(), "cpu_cores": os.cpu_count(), "platform": devices[0].platform,
            "device_kind": devices[0].device_kind, "device_count": len(devices)}


def peak_rss_bytes() -> int:
    """Peak resident memory of this process since it started or since the last
    :func:`reset_peak_rss`, in bytes (``getrusage``; kB on Linux)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return int(peak if sys.platform == "darwin" else peak * 1024)


def reset_peak_rss() -> bool:
    """Start :func:`peak_rss_bytes` afresh from the current resident memory, so that a run
    records its own peak rather than its process's (a tuning trains many in one). Linux only
    (``/proc/self/clear_refs``, since Linux 4.0); ``False`` where it could not be reset and the
    peak stays the process's."""
    try:
        with open("/proc/self/clear_refs", "w") as handle:
            handle.write("5")
        return True
    except OSError:
        return False


def command_line(argv: Sequence[str] | None = None, cwd: str | Path | None = None) -> str:
    """The command as typed: ``jaxauv train ...`` for the console script, else the script.
    Absolute paths inside the working directory ``cwd`` (default: the process's) are written
    relative to it, so the command reads the same on every machine that runs it from there."""
    argv = list(sys.argv if argv is None else argv)
    here = Path.cwd() if cwd is None else Path(cwd)
    program = Path(argv[0]).name if argv else "python"
    if program in ("jaxauv", "cli.py", "__main__.py"):
        program = "jaxauv"
    elif argv and argv[0].endswith(".py"):
        program = f"python {_portable(argv[0], here)}"
    return " ".join([program, *(_portable(arg, here) for arg in argv[1:])])


def _portable(arg: str, root: Path) -> str:
    path = Path(arg)
    return str(path.relative_to(root)) if path.is_absolute() and path.is_relative_to(root) \
        else arg


def portable_command(command: str, root: str | Path) -> str:
    """``command`` (a recorded summary's) with every absolute path inside ``root``, the
    checkout it ran in, written relative to it, as :func:`command_line` records new ones."""
    return " ".join(_portable(arg, Path(root)) for arg in command.split(" "))


def absolute_paths(command: str) -> list[str]:
    """The arguments of ``command`` that are absolute paths (a machine's, not the project's)."""
    return [arg for arg in command.split(" ") if Path(arg).is_absolute()]


def provenance(command: str, wall_seconds: float | None) -> dict[str, Any]:
    """The common fields of a summary measured by this process (but ``kind`` and ``name``)."""
    return {"command": command, "commit": git_commit(), "machine": machine(),
            "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d"),
            "wall_seconds": None if wall_seconds is None else round(float(wall_seconds), 1),
            "peak_rss_bytes": peak_rss_bytes()}
