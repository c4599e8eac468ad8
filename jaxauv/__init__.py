"""jaxauv: end-to-end jitted multi-AUV cooperative underwater multi-target tracking in JAX."""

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
from jaxauv.hsarl import HSARLConfig, HSARLParams, HSARLWrapper, LinkParams

__version__ = "0.1.0"
__all__ = [
    "HSARLConfig", "HSARLParams", "HSARLWrapper", "LinkParams",
    "ACTION_NAMES", "SCENARIOS", "AgentDictWrapper", "AutoResetWrapper", "EnvConfig", "EnvParams",
    "EnvState", "Environment", "LogWrapper", "ObservationLayout", "TrackingEnv", "VecEnv", "Wrapper", "check_actions",
    "make",
]
