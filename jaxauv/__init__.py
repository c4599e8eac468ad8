"""jaxauv: end-to-end jitted multi-AUV cooperative underwater multi-target tracking in JAX.

The package is grouped by layer, each importing only the ones before it: ``env`` (the task),
``hierarchy`` (HSARL), ``config``, ``algos``, ``evaluation``, ``training``, ``study``, and the
command line ``cli``. The modules of the flat layout (``jaxauv.train``, ``jaxauv.metrics``, ...)
still import, as the modules that took their place (:data:`MOVED_MODULES`).
"""

import importlib
import importlib.abc
import importlib.util
import sys

from jaxauv.env import (
    ACTION_NAMES,
    SCENARIOS,
    AgentDictWrapper,
    AutoResetWrapper,
    EnvConfig,
    Environment,
    EnvParams,
    EnvState,
    LogWrapper,
    ObservationLayout,
    TrackingEnv,
    VecEnv,
    Wrapper,
    check_actions,
    make,
)
from jaxauv.hierarchy import HSARLConfig, HSARLParams, HSARLWrapper, LinkParams

#: module of the flat layout -> the module that holds its names now (CHANGELOG.md lists the moves)
MOVED_MODULES = {
    "asma": "jaxauv.env.asma", "render": "jaxauv.env.render", "jaxmarl": "jaxauv.env.jaxmarl",
    "hsarl": "jaxauv.hierarchy", "rollout": "jaxauv.evaluation.rollout",
    "metrics": "jaxauv.evaluation.metrics", "curves": "jaxauv.evaluation.curves",
    "plots": "jaxauv.evaluation.plots", "evaluate": "jaxauv.evaluation.evaluate",
    "train": "jaxauv.training", "results": "jaxauv.training.run_dir",
    "checkpoint": "jaxauv.training.checkpoint", "distributed": "jaxauv.training.distributed",
    "summary": "jaxauv.study.summary", "docs": "jaxauv.study.docs", "report": "jaxauv.study.report",
    "paper_numbers": "jaxauv.study.paper_numbers", "markdown": "jaxauv.study.markdown",
    "time_page": "jaxauv.study.time_page", "resilience": "jaxauv.study.resilience",
    "tune": "jaxauv.study.tune", "recipes": "jaxauv.study.recipes", "peers": "jaxauv.study.peers",
}


class _MovedModules(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Imports ``jaxauv.<old>`` as the module of :data:`MOVED_MODULES` (the same object)."""

    def find_spec(self, fullname, path=None, target=None):
        package, _, name = fullname.partition(".")
        if package == "jaxauv" and name in MOVED_MODULES:
            return importlib.util.spec_from_loader(fullname, self)
        return None

    def create_module(self, spec):
        module = importlib.import_module(MOVED_MODULES[spec.name.partition(".")[2]])
        spec.loader_state = (module.__spec__, module.__loader__)
        return module

    def exec_module(self, module) -> None:
        """The module ran under its own name; give it back the spec and loader the import
        machinery replaced with the old name's."""
        module.__spec__, module.__loader__ = module.__spec__.loader_state


if not any(isinstance(finder, _MovedModules) for finder in sys.meta_path):
    sys.meta_path.append(_MovedModules())

__version__ = "0.1.0"
__all__ = [
    "HSARLConfig", "HSARLParams", "HSARLWrapper", "LinkParams",
    "ACTION_NAMES", "SCENARIOS", "AgentDictWrapper", "AutoResetWrapper", "EnvConfig", "EnvParams",
    "EnvState", "Environment", "LogWrapper", "ObservationLayout", "TrackingEnv", "VecEnv", "Wrapper", "check_actions",
    "make",
]
