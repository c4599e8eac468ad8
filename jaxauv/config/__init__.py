"""Typed configuration: :class:`AlgoConfig`, :class:`TrainConfig`, :class:`SweepConfig`,
:class:`HierarchyConfig` and the named budgets (``smoke``, ``fast``, ``small``, ``paper``).

All are frozen dataclasses (static: they shape the compiled program). Values a sweep varies
(learning rate, tau, tunable knobs) become :class:`jaxauv.algos.common.HParams` array leaves in
:func:`jaxauv.training.trainer.sweep_members`. ``validate()`` raises ``ValueError`` naming the
field, the value and what is allowed, on the host, before anything is traced.
"""

from jaxauv.config.algo import (
    ALGO_DEFAULTS,
    ALGO_SPECIFIC,
    ALGORITHMS,
    BEST_AUV_RULES,
    CRITIC_ENCODERS,
    CRITIC_SCOPES,
    CRITIC_STATE_CHOICES,
    CRITIC_STATES,
    DEFAULT_REWARD_SCALE,
    FEATURE_MAPS,
    FLAT_CRITICS,
    MAAC_ALPHA_UNSCALED,
    OFF_POLICY,
    ON_POLICY,
    TEAM_REWARDS,
    TUNABLE_KNOBS,
    WEIGHT_MODES,
    AlgoConfig,
    algo_config,
    default_of,
)
from jaxauv.config.budgets import (
    BUDGETS,
    ON_POLICY_ROLLOUT,
    PRECISION_WEIGHT,
    REWARDS,
    SMOKE_NOTE,
    budget,
    budget_of,
    reward_label,
)
from jaxauv.config.train import CONFIG_FORMAT, HierarchyConfig, SweepConfig, TrainConfig

__all__ = [
    "ALGORITHMS", "ALGO_DEFAULTS", "ALGO_SPECIFIC", "BEST_AUV_RULES", "BUDGETS", "CONFIG_FORMAT",
    "CRITIC_ENCODERS", "CRITIC_SCOPES", "CRITIC_STATES", "CRITIC_STATE_CHOICES",
    "DEFAULT_REWARD_SCALE", "FEATURE_MAPS", "FLAT_CRITICS", "MAAC_ALPHA_UNSCALED", "OFF_POLICY",
    "ON_POLICY", "ON_POLICY_ROLLOUT", "PRECISION_WEIGHT", "REWARDS", "SMOKE_NOTE", "TEAM_REWARDS",
    "TUNABLE_KNOBS", "WEIGHT_MODES", "AlgoConfig", "HierarchyConfig", "SweepConfig", "TrainConfig",
    "algo_config", "budget", "budget_of", "default_of", "reward_label",
]
