"""jaxauv: end-to-end jitted multi-AUV cooperative underwater multi-target tracking in JAX."""

from jaxauv.env import (
    ACTION_NAMES,
    SCENARIOS,
    AutoResetWrapper,
    EnvConfig,
    EnvParams,
    EnvState,
    LogWrapper,
    MultiAgentEnv,
    TrackingEnv,
    VecEnv,
    check_actions,
    make,
)

__version__ = "0.1.0"
__all__ = [
    "ACTION_NAMES", "SCENARIOS", "AutoResetWrapper", "EnvConfig", "EnvParams", "EnvState",
    "LogWrapper", "MultiAgentEnv", "TrackingEnv", "VecEnv", "check_actions", "make",
]
