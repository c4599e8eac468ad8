"""Rewrite the recorded commands of committed summaries that name absolute paths inside the
checkout they ran in (``--root``), relative to it, as :func:`jaxauv.training.provenance.command_line`
records new ones. Nothing else in a summary changes; run ``make docs`` afterwards.

    .venv/bin/python experiments/relativise_commands.py --root /path/of/that/checkout
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from jaxauv.study import summary
from jaxauv.training import provenance


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--root", type=Path, required=True,
                        help="the checkout the summaries' commands ran in")
    parser.add_argument("--summary-dir", type=Path, default=summary.SUMMARY_DIR)
    args = parser.parse_args()
    for path in sorted(args.summary_dir.glob("*.json")):
        cell = json.loads(path.read_text())
        command = provenance.portable_command(cell["command"], args.root)
        if command != cell["command"]:
            summary.write({**cell, "command": command}, args.summary_dir)
            print(f"{path.name}: {command}")
    left = {p.name: provenance.absolute_paths(json.loads(p.read_text())["command"])
            for p in sorted(args.summary_dir.glob("*.json"))}
    for name, paths in left.items():
        if paths:
            print(f"still absolute in {name}: {' '.join(paths)}")


if __name__ == "__main__":
    main()
