"""The 3D multi-AUV multi-target tracking environment (paper Sec. III and V-B)."""

from jaxauv.env.dynamics import ACTION_NAMES, NUM_ACTIONS
from jaxauv.env.interface import ArraySpec, DiscreteSpec, Environment, Wrapper
from jaxauv.env.observation import ObservationLayout, obs_dim
from jaxauv.env.scenarios import SCENARIOS, make
from jaxauv.env.tracking import TrackingEnv
from jaxauv.env.types import EnvConfig, EnvParams, EnvState, VehicleAttributes
from jaxauv.env.world_state import world_state, world_state_dim
from jaxauv.env.wrappers import (
    AgentDictWrapper,
    AutoResetWrapper,
    LogWrapper,
    VecEnv,
    VecState,
    check_actions,
)

__all__ = [
    "ACTION_NAMES", "NUM_ACTIONS", "SCENARIOS", "AgentDictWrapper", "ArraySpec",
    "AutoResetWrapper", "DiscreteSpec", "EnvConfig", "EnvParams", "EnvState", "Environment",
    "LogWrapper", "ObservationLayout", "TrackingEnv", "VecEnv", "VecState", "VehicleAttributes", "Wrapper",
    "check_actions", "make", "obs_dim", "world_state", "world_state_dim",
]
