"""Multi-agent RL algorithms sharing one interface (:class:`jaxauv.algos.common.Algorithm`)."""

from jaxauv.algos.common import Algorithm, EnvSpec, HParams, Transition
from jaxauv.algos.dsbm import make_dsbm

#: algorithm name -> ``make(cfg: AlgoConfig, spec: EnvSpec, total_steps: int) -> Algorithm``
REGISTRY = {"dsbm": make_dsbm}

__all__ = ["REGISTRY", "Algorithm", "EnvSpec", "HParams", "Transition", "make_dsbm"]
