"""The named budgets (``smoke``, ``fast``, ``small``, ``paper``) and what names a config by its
budget and its reward."""

from __future__ import annotations

import dataclasses
from typing import Any

from jaxauv.config.algo import algo_config
from jaxauv.config.train import TrainConfig

BUDGETS = ("smoke", "fast", "small", "paper")

#: what a run at the ``smoke`` budget shows, printed beside its tables
SMOKE_NOTE = ("The smoke budget checks the pipeline only: its 25-decision episodes end before "
              "any AUV can reach a target about 1 km away, so every tracking accuracy, the "
              "scripted controller's included, is 0 by construction. Use the small or paper "
              "budget to measure learning.")


def budget(name: str, algo: str = "dsbm", **overrides: Any) -> TrainConfig:
    """The named budget for algorithm ``algo`` as a :class:`TrainConfig`; ``overrides`` replace
    top-level fields. Every algorithm gets the same environment transitions; on-policy ones
    (MAPPO) collect them as rollouts of ``update_every`` steps (``ON_POLICY_ROLLOUT``), one PPO
    update per rollout, instead of updating every few steps from a replay buffer.

    The learning budgets (``small``, ``paper``) share one recipe; they differ only in length:

    * episodes of the paper's 600 decisions (Table 2), 16 environments per member;
    * the off-policy methods update every ``update_every`` vectorised steps, so that each
      transition is replayed about 8 times (update-to-data ratio: batch / (update_every x
      num_envs) = 8);
    * epsilon exploration decays over the first 15% of the run;
    * the reward carries the precision term (``precision_weight`` =
      :data:`PRECISION_WEIGHT`, not in the paper; see :func:`jaxauv.env.reward.precision_reward`)
      that makes the last metres of the 80 m tracking distance count; ``precision_weight=0``
      trains on the paper's reward.

    Budgets:

    * ``smoke``: seconds; for tests and a first look (tiny buffer, batch and 25-step episodes).
    * ``fast``: the default of ``make train`` / ``make sweep``: ``small``'s recipe cut to
      16 envs x 4,000 steps = 64,000 transitions per member and 2,000 updates of batch 128
      (MAPPO: 40 rollouts of 100 steps), each transition replayed 4 times: a third of
      ``small``'s gradient-update work (an update costs about its batch). The measured
      trade-off (learning curves, time to accuracy, every recipe tried) is in
      ``docs/time_to_accuracy.md``.
    * ``small``: the default of ``make check-learning`` and of the fair comparison:
      16 envs x 6,000 steps = 96,000 transitions (160 episodes) per member, 3,000 updates of
      batch 256 (MAPPO: 60 rollouts of 100 steps). With current, a member's 16 environments
      share one ocean realisation per episode (``num_currents=1``).
    * ``paper``: Table 2's 5000 episodes of 600 decisions, 3,000,000 transitions per member,
      buffer 100,000, batch 512, min buffer 4000; 46,875 gradient updates (one every 4
      vectorised steps of 16 envs: each transition replayed 8 times). Table 2's update interval
      of 2000 steps, read literally, would give 1500 updates, each transition replayed 0.26
      times; that is ``budget("paper", update_every=2000, num_envs=1, total_steps=3_000_000)``.
    """
    if name not in BUDGETS:
        raise ValueError(f"budget={name!r} is invalid: must be one of {BUDGETS}")
    learning = {"explore_fraction": 0.15}
    if name == "smoke":
        dsbm_only = {"feature_dim": 32} if algo == "dsbm" else {}
        cfg = TrainConfig(algo=algo_config(algo, batch_size=32, buffer_size=2_000, min_buffer=64,
                                           hidden=32, **dsbm_only),
                          episode_length=25, num_envs=4, total_steps=100, update_every=5,
                          updates_per_iter=1, chunks=2, eval_envs=4, num_currents=1,
                          precision_weight=PRECISION_WEIGHT)
    elif name in ("fast", "small"):
        fast = name == "fast"
        cfg = TrainConfig(algo=algo_config(algo, batch_size=128 if fast else 256,
                                           buffer_size=100_000, min_buffer=2_000, **learning),
                          episode_length=600, num_envs=16, total_steps=4_000 if fast else 6_000,
                          update_every=2, updates_per_iter=1, chunks=10, eval_envs=16,
                          num_currents=1, precision_weight=PRECISION_WEIGHT)
    else:
        cfg = TrainConfig(algo=algo_config(algo, batch_size=512, buffer_size=100_000,
                                           min_buffer=4_000, **learning),
                          episode_length=600, num_envs=16, total_steps=187_500, update_every=4,
                          updates_per_iter=1, chunks=75, eval_envs=16, num_currents=1,
                          precision_weight=PRECISION_WEIGHT)
    if cfg.algo.on_policy:
        cfg = dataclasses.replace(cfg, update_every=ON_POLICY_ROLLOUT[name], updates_per_iter=1)
    return dataclasses.replace(cfg, **overrides)


#: weight of the precision term in the budgets' reward (not the paper's; see
#: jaxauv.env.reward.precision_reward); ``precision_weight=0`` is the paper's reward.
PRECISION_WEIGHT = 5.0

#: rollout length (vectorised steps per PPO update) of each budget for on-policy algorithms;
#: each divides the budget's total_steps into a number of iterations its chunks divide
ON_POLICY_ROLLOUT = {"smoke": 25, "fast": 100, "small": 100, "paper": 2500}


def budget_of(cfg: TrainConfig) -> str:
    """The named budget whose length and shape ``cfg`` has (``"custom"`` if none)."""
    shape = ("total_steps", "num_envs", "episode_length", "update_every")
    for name in BUDGETS:
        named = budget(name, algo=cfg.algo.name)
        if all(getattr(cfg, f) == getattr(named, f) for f in shape):
            return name
    return "custom"


#: the names of the two rewards: Eq. 24-30 as written, and with the precision term
REWARDS = ("shaped", "paper")


def reward_label(precision_weight: float | None) -> str:
    """``"paper"`` (Eq. 24-30 as written: no precision term) or ``"shaped"`` (a precision
    term of weight ``precision_weight`` > 0; ``None``: the budgets' own,
    :data:`PRECISION_WEIGHT`)."""
    weight = PRECISION_WEIGHT if precision_weight is None else precision_weight
    return "shaped" if weight > 0 else "paper"
