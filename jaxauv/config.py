"""Typed training configuration: :class:`AlgoConfig`, :class:`TrainConfig`, :class:`SweepConfig`
and the named budgets (``smoke``, ``small``, ``paper``).

All three are frozen dataclasses (static: they shape the compiled program). Values a sweep varies
(learning rate, tau) are turned into :class:`jaxauv.algos.common.HParams` array leaves by
:func:`jaxauv.train.sweep_hparams`. ``validate()`` raises ``ValueError`` naming the field, the value
and what is allowed, on the host, before anything is traced.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from jaxauv.env.scenarios import SCENARIOS

#: every algorithm :mod:`jaxauv.algos` offers (DSBM and the paper's six baselines)
ALGORITHMS = ("dsbm", "maddpg", "matd3", "masac", "maddpg_sac", "maac", "mappo")
#: algorithms trained on-policy (rollout storage instead of a replay buffer)
ON_POLICY = ("mappo",)
WEIGHT_MODES = ("softmax", "literal")
TEAM_REWARDS = ("mean", "sum")
BUDGETS = ("smoke", "small", "paper")
CRITIC_SCOPES = ("all", "local")  # HSARL: every AUV, or those of the same local controller


def _fail(owner: str, field: str, value: Any, allowed: str) -> None:
    raise ValueError(f"{owner}.{field}={value!r} is invalid: {allowed}")


def _positive(owner: str, obj: Any, names: tuple[str, ...], integer: bool) -> None:
    for name in names:
        value = getattr(obj, name)
        ok = (isinstance(value, int) and not isinstance(value, bool)) if integer else \
            (isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value))
        if not ok or value <= 0:
            _fail(owner, name, value, f"must be a positive {'integer' if integer else 'number'}")


@dataclasses.dataclass(frozen=True)
class AlgoConfig:
    """Algorithm hyperparameters (defaults: the paper's Table 2 where it gives one).

    Attributes:
        name: algorithm, one of :data:`ALGORITHMS`. Use :func:`algo_config` to get an
            algorithm's own defaults (:data:`ALGO_DEFAULTS`) rather than DSBM's.
        lr: Adam learning rate of actors and critics (Table 2: 3e-3). Swept via SweepConfig.
        tau: soft target-update coefficient (Eq. 21; Table 2: 1e-2). Swept via SweepConfig.
        gamma: discount (Table 2: 0.95).
        hidden: hidden units per layer (Table 2: 64).
        feature_dim: width of the DSA feature map f(o_k, a_k) of Eq. 19.
        batch_size: size n of the resampled set D1 (Table 2: 512); D2 holds the top half.
        buffer_size: replay capacity in transitions (Table 2: 100,000).
        min_buffer: transitions stored before updates start (Table 2: 4,000).
        weights: Eq. 50 weights of the remaining AUVs: ``"softmax"`` (default; softmax of their
            rewards / ``weight_temperature``, favouring high rewards as the text intends) or
            ``"literal"`` (``r_k / sum r_m``; with the environment's negative rewards this
            favours the *worst* AUVs; uniform when ``|sum r_m|`` is ~0).
        weight_temperature: temperature of the softmax weights, in (scaled) reward units.
        attention: DSBM's Dynamic-Switching Attention on (Eq. 15-20) or off (ablation: the
            critic sees its own ``(o_i, a_i)`` and the uniform mean of the others' features).
        resample: Dynamic-Switching Resampling on (second critic update on D2) or off.
        team_reward: ``"mean"`` or ``"sum"`` over AUVs: the score ranking D1 samples for D2.
        gumbel_temperature: temperature of the Gumbel-softmax relaxation and of exploration
            sampling.
        eps_start, eps_end, explore_fraction: epsilon-random actions, decayed linearly from
            ``eps_start`` to ``eps_end`` over this fraction of the run (Algorithm 3's noise N_t,
            on top of Gumbel sampling from the policy).
        max_grad_norm: global-norm gradient clipping of each optimiser step (0 = off).
        logit_reg: weight of the mean squared actor logits in the actor loss (as MADDPG does,
            keeps the relaxed policy from saturating).
        critic_scope: the AUVs a critic may select from (HSARL training scope): ``"all"`` N
            (Eq. 15-20 as written) or ``"local"``, those of the same local controller
            (formation), per sample.
        policy_delay: MATD3: critic updates per actor and target update (Fujimoto et al. 2018: 2).
        target_noise, target_noise_clip: MATD3 target-policy smoothing: Gaussian noise of this
            standard deviation, clipped to +-clip, added to the target actors' relaxed one-hot
            actions (Ackermann et al. 2019 / TD3: 0.2 and 0.5).
        init_alpha: MASAC / MADDPG-SAC: initial entropy temperature (tuned automatically).
        target_entropy_ratio: MASAC / MADDPG-SAC: target entropy as this fraction of the
            maximum ``log(num_actions)`` (discrete SAC, Christodoulou 2019 uses 0.98; lower keeps
            the policy from staying uniform on a long-horizon task).
        attention_heads: MAAC: attention heads of the critic (Iqbal and Sha 2019: 4).
        entropy_coef: MAAC: fixed entropy temperature of the soft policy and critic targets;
            MAPPO: weight of the entropy bonus (Yu et al. 2022: 0.01).
        ppo_epochs: MAPPO: passes over each rollout (Yu et al. 2022 MPE: 10 or 15).
        num_minibatches: MAPPO: minibatches per epoch.
        clip_eps: MAPPO: clipping range of the surrogate ratio (0.2).
        value_clip_eps: MAPPO: clipping range of the value update (0.2).
        gae_lambda: MAPPO: GAE lambda (0.95).
        value_norm: MAPPO: normalise value targets with running statistics (ValueNorm).
    """

    name: str = "dsbm"
    lr: float = 3e-3
    tau: float = 1e-2
    gamma: float = 0.95
    hidden: int = 64
    feature_dim: int = 64
    batch_size: int = 512
    buffer_size: int = 100_000
    min_buffer: int = 4_000
    weights: str = "softmax"
    weight_temperature: float = 1.0
    attention: bool = True
    resample: bool = True
    team_reward: str = "mean"
    gumbel_temperature: float = 1.0
    eps_start: float = 1.0
    eps_end: float = 0.05
    explore_fraction: float = 0.5
    max_grad_norm: float = 1.0
    logit_reg: float = 1e-3
    critic_scope: str = "all"
    policy_delay: int = 2
    target_noise: float = 0.2
    target_noise_clip: float = 0.5
    init_alpha: float = 0.1
    target_entropy_ratio: float = 0.5
    attention_heads: int = 4
    entropy_coef: float = 0.01
    ppo_epochs: int = 10
    num_minibatches: int = 2
    clip_eps: float = 0.2
    value_clip_eps: float = 0.2
    gae_lambda: float = 0.95
    value_norm: bool = True

    @property
    def on_policy(self) -> bool:
        return self.name in ON_POLICY

    def validate(self) -> AlgoConfig:
        """Raise ``ValueError`` naming a bad field; return ``self``."""
        if self.name not in ALGORITHMS:
            _fail("AlgoConfig", "name", self.name, f"must be one of {ALGORITHMS}")
        _positive("AlgoConfig", self, ("lr", "tau", "gamma", "weight_temperature",
                                       "gumbel_temperature", "explore_fraction"), integer=False)
        _positive("AlgoConfig", self, ("hidden", "feature_dim", "batch_size", "buffer_size",
                                       "min_buffer", "policy_delay", "attention_heads",
                                       "ppo_epochs", "num_minibatches"), integer=True)
        _positive("AlgoConfig", self, ("init_alpha", "clip_eps", "value_clip_eps",
                                       "target_noise_clip"), integer=False)
        for name in ("target_entropy_ratio", "gae_lambda"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                _fail("AlgoConfig", name, getattr(self, name), "must be in [0, 1]")
        for name in ("target_noise", "entropy_coef"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                _fail("AlgoConfig", name, getattr(self, name), "must be >= 0")
        if self.hidden % self.attention_heads:
            _fail("AlgoConfig", "attention_heads", self.attention_heads,
                  f"must divide hidden={self.hidden}")
        if self.tau > 1:
            _fail("AlgoConfig", "tau", self.tau, "must be in (0, 1]")
        if self.gamma >= 1:
            _fail("AlgoConfig", "gamma", self.gamma, "must be in (0, 1)")
        if self.batch_size > self.buffer_size:
            _fail("AlgoConfig", "batch_size", self.batch_size,
                  f"must be <= buffer_size={self.buffer_size}")
        if self.batch_size < 2:
            _fail("AlgoConfig", "batch_size", self.batch_size, "must be >= 2 (D2 is half of D1)")
        if self.min_buffer > self.buffer_size:
            _fail("AlgoConfig", "min_buffer", self.min_buffer,
                  f"must be <= buffer_size={self.buffer_size}")
        if self.weights not in WEIGHT_MODES:
            _fail("AlgoConfig", "weights", self.weights, f"must be one of {WEIGHT_MODES}")
        if self.critic_scope not in CRITIC_SCOPES:
            _fail("AlgoConfig", "critic_scope", self.critic_scope,
                  f"must be one of {CRITIC_SCOPES}")
        if self.team_reward not in TEAM_REWARDS:
            _fail("AlgoConfig", "team_reward", self.team_reward, f"must be one of {TEAM_REWARDS}")
        for name in ("eps_start", "eps_end"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                _fail("AlgoConfig", name, getattr(self, name), "must be in [0, 1]")
        if self.max_grad_norm < 0 or self.logit_reg < 0:
            bad = "max_grad_norm" if self.max_grad_norm < 0 else "logit_reg"
            _fail("AlgoConfig", bad, getattr(self, bad), "must be >= 0")
        return self


#: each algorithm's departures from the shared (Table 2) defaults of :class:`AlgoConfig`; the
#: hyperparameters the paper's Table 2 sets (lr, tau, gamma, hidden, batch, buffer) stay shared
#: so the comparison is like for like, except where on-policy learning needs its own.
ALGO_DEFAULTS: dict[str, dict[str, Any]] = {
    "dsbm": {},
    "maddpg": {},
    "matd3": {},
    "masac": {},
    "maddpg_sac": {},
    "maac": {},
    # Yu et al. 2022 (MPE): Adam 7e-4, gradient-norm clip 10
    "mappo": {"lr": 7e-4, "max_grad_norm": 10.0},
}


def algo_config(name: str = "dsbm", **overrides: Any) -> AlgoConfig:
    """:class:`AlgoConfig` of algorithm ``name`` with its :data:`ALGO_DEFAULTS`, then
    ``overrides``. Raises ``ValueError`` for an unknown name."""
    if name not in ALGORITHMS:
        _fail("AlgoConfig", "name", name, f"must be one of {ALGORITHMS}")
    return AlgoConfig(name=name, **{**ALGO_DEFAULTS[name], **overrides})


@dataclasses.dataclass(frozen=True)
class SweepConfig:
    """Members of one vmapped program: ``seeds x len(lr) x len(tau)``.

    Attributes:
        seeds: independent seeds (PRNG keys folded from ``seed``).
        seed: base seed.
        lr: learning rates to sweep; empty = ``AlgoConfig.lr`` only.
        tau: soft-update coefficients to sweep; empty = ``AlgoConfig.tau`` only.
    """

    seeds: int = 1
    seed: int = 0
    lr: tuple[float, ...] = ()
    tau: tuple[float, ...] = ()

    def validate(self) -> SweepConfig:
        _positive("SweepConfig", self, ("seeds",), integer=True)
        for name in ("lr", "tau"):
            for value in getattr(self, name):
                if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                    _fail("SweepConfig", name, getattr(self, name), "every value must be > 0")
        if any(t > 1 for t in self.tau):
            _fail("SweepConfig", "tau", self.tau, "every value must be in (0, 1]")
        return self


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """A training run (one program; a sweep vmaps it over its members).

    Attributes:
        algo: :class:`AlgoConfig`.
        sweep: :class:`SweepConfig`.
        scenario: ``"4v2"``, ``"6v3"`` or ``"12v4"``.
        current: ocean current on (the environment's default current model) or off.
        episode_length: decisions per episode (Table 2: 600).
        num_envs: parallel environments per member.
        total_steps: vectorised environment steps per member (transitions = ``total_steps *
            num_envs``).
        update_every: vectorised environment steps per training iteration (Table 2: 2000).
        updates_per_iter: gradient updates (each: D1 critic, D2 critic, actor, targets) per
            iteration, once the buffer holds ``min_buffer`` transitions.
        chunks: the run is cut into this many jitted chunks (progress, checkpoints, resume).
        reshape_weight: weight of the reshaping term (Eq. 29-30): 1 on, 0 off.
        reward_scale: rewards are multiplied by this before learning (keeps Q targets O(10)).
        eval_envs: environments of the greedy evaluation episode at the end of the run.
        num_currents: with ``current``, the number of distinct ocean realisations the
            ``num_envs`` training environments of a member share (``None``: one per environment;
            otherwise a divisor of ``num_envs``, see :class:`jaxauv.env.VecEnv`). The RANS solver
            then runs ``num_currents`` times per step instead of ``num_envs``; the realisations
            are redrawn every episode. Ignored without current; evaluation always gives every
            environment its own ocean.
    """

    algo: AlgoConfig = dataclasses.field(default_factory=AlgoConfig)
    sweep: SweepConfig = dataclasses.field(default_factory=SweepConfig)
    scenario: str = "4v2"
    current: bool = False
    episode_length: int = 600
    num_envs: int = 1
    total_steps: int = 3_000_000
    update_every: int = 2000
    updates_per_iter: int = 1
    chunks: int = 10
    reshape_weight: float = 1.0
    reward_scale: float = 0.1
    eval_envs: int = 16
    num_currents: int | None = None

    @property
    def num_iterations(self) -> int:
        """Training iterations (each ``update_every`` vectorised steps)."""
        return self.total_steps // self.update_every

    @property
    def iterations_per_chunk(self) -> int:
        return self.num_iterations // self.chunks

    @property
    def num_members(self) -> int:
        return self.sweep.seeds * max(len(self.sweep.lr), 1) * max(len(self.sweep.tau), 1)

    def validate(self) -> TrainConfig:
        """Raise ``ValueError`` naming a bad field; return ``self``."""
        self.algo.validate()
        self.sweep.validate()
        if self.scenario not in SCENARIOS:
            _fail("TrainConfig", "scenario", self.scenario, f"must be one of {sorted(SCENARIOS)}")
        if self.algo.name == "dsbm" and SCENARIOS[self.scenario][0] < 3:
            _fail("TrainConfig", "scenario", self.scenario, "DSBM needs at least 3 AUVs")
        _positive("TrainConfig", self, ("episode_length", "num_envs", "total_steps",
                                        "update_every", "updates_per_iter", "chunks",
                                        "eval_envs"), integer=True)
        _positive("TrainConfig", self, ("reward_scale",), integer=False)
        if self.num_currents is not None and (
                not isinstance(self.num_currents, int) or isinstance(self.num_currents, bool)
                or self.num_currents < 1 or self.num_envs % self.num_currents):
            _fail("TrainConfig", "num_currents", self.num_currents,
                  f"must be None or a positive divisor of num_envs={self.num_envs}")
        if self.update_every > self.total_steps:
            _fail("TrainConfig", "update_every", self.update_every,
                  f"must be <= total_steps={self.total_steps}")
        if self.num_iterations % self.chunks:
            _fail("TrainConfig", "chunks", self.chunks,
                  f"must divide the number of iterations total_steps // update_every = "
                  f"{self.num_iterations}")
        if self.algo.on_policy and (self.update_every * self.num_envs) % self.algo.num_minibatches:
            _fail("TrainConfig", "update_every", self.update_every,
                  f"times num_envs={self.num_envs} (the rollout size) must be divisible by "
                  f"algo.num_minibatches={self.algo.num_minibatches}")
        if not self.algo.on_policy and self.num_envs > self.algo.buffer_size:
            _fail("TrainConfig", "num_envs", self.num_envs,
                  f"must be <= algo.buffer_size={self.algo.buffer_size}")
        if not (math.isfinite(self.reshape_weight) and self.reshape_weight >= 0):
            _fail("TrainConfig", "reshape_weight", self.reshape_weight, "must be >= 0")
        return self

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @staticmethod
    def from_dict(data: dict) -> TrainConfig:
        data = dict(data)
        sweep = dict(data.pop("sweep"))
        sweep = SweepConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in sweep.items()})
        return TrainConfig(algo=AlgoConfig(**data.pop("algo")), sweep=sweep, **data)


def budget(name: str, algo: str = "dsbm", **overrides: Any) -> TrainConfig:
    """The named budget for algorithm ``algo`` as a :class:`TrainConfig`; ``overrides`` replace
    top-level fields. Every algorithm gets the same environment transitions; on-policy ones
    (MAPPO) collect them as rollouts of ``update_every`` steps (``ON_POLICY_ROLLOUT``), one PPO
    update per rollout, instead of updating every few steps from a replay buffer.

    * ``smoke``: seconds; for tests and a first look (tiny buffer, batch and episodes).
    * ``small``: the default of ``make train`` / ``make sweep``: 4v2 without current learns to
      close most of the 1 km start distance; 8 seeds fit in under 15 min on a 2-core CPU. With
      current, a member's 16 environments share one ocean realisation per episode
      (``num_currents=1``): one solver step per vectorised step instead of 16.
    * ``paper``: Table 2: 5000 episodes of 600 decisions in one environment, update interval
      2000, min buffer 4000, batch 512, buffer 100,000. Read literally (one update per 2000
      steps) that is only 1500 gradient updates, 40% of ``small``'s 3750; raise
      ``updates_per_iter`` for a run meant to learn (e.g. ``updates_per_iter=16`` for ~1 update
      per 128 transitions, the ratio ``small`` learns with).
    """
    if name not in BUDGETS:
        raise ValueError(f"budget={name!r} is invalid: must be one of {BUDGETS}")
    if name == "smoke":
        cfg = TrainConfig(algo=algo_config(algo, batch_size=32, buffer_size=2_000, min_buffer=64,
                                           hidden=32, feature_dim=32),
                          episode_length=25, num_envs=4, total_steps=100, update_every=5,
                          updates_per_iter=1, chunks=2, eval_envs=4, num_currents=1)
    elif name == "small":
        cfg = TrainConfig(algo=algo_config(algo, batch_size=256, buffer_size=50_000,
                                           min_buffer=2_000, explore_fraction=0.6),
                          episode_length=400, num_envs=16, total_steps=30_000, update_every=8,
                          updates_per_iter=1, chunks=10, eval_envs=16, num_currents=1)
    else:
        cfg = TrainConfig(algo=algo_config(algo), episode_length=600, num_envs=1,
                          total_steps=5000 * 600, update_every=2000, updates_per_iter=1, chunks=50)
    if cfg.algo.on_policy:
        cfg = dataclasses.replace(cfg, update_every=ON_POLICY_ROLLOUT[name], updates_per_iter=1)
    return dataclasses.replace(cfg, **overrides)


#: rollout length (vectorised steps per PPO update) of each budget for on-policy algorithms;
#: each divides the budget's total_steps into a number of iterations its chunks divide
ON_POLICY_ROLLOUT = {"smoke": 25, "small": 100, "paper": 2000}
