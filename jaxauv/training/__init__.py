"""Training: the pure trainer (:mod:`jaxauv.training.trainer`) and, above it, the host loop that
runs it chunk by chunk and writes a run directory (:mod:`jaxauv.training.runner`), reading run
directories back (:mod:`jaxauv.training.run_dir`), checkpoints and multi-process sweeps.

``jaxauv.training.run(cfg, out=...)`` and ``jaxauv.training.make_train(cfg)`` are the two entry
points; the names of both modules are reachable from here, imported on first use so that
importing the trainer alone loads none of the reporting modules.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

#: the modules whose public names this package offers, in lookup order
_FACES = ("jaxauv.training.trainer", "jaxauv.training.runner")


#: this package's modules: ``from jaxauv.training import checkpoint`` imports the module itself
_MODULES = frozenset(path.stem for path in Path(__file__).parent.glob("*.py"))


def __getattr__(name: str) -> Any:
    if not name.startswith("_") and name not in _MODULES:
        for module in _FACES:
            value = getattr(importlib.import_module(module), name, _FACES)
            if value is not _FACES:
                return value
    raise AttributeError(f"module 'jaxauv.training' has no attribute {name!r}")
