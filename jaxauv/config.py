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
from jaxauv.env.types import OBSERVATION_LAYOUTS

#: every algorithm :mod:`jaxauv.algos` offers (DSBM and the paper's six baselines)
ALGORITHMS = ("dsbm", "maddpg", "matd3", "masac", "maddpg_sac", "maac", "mappo")
#: algorithms trained on-policy (rollout storage instead of a replay buffer)
ON_POLICY = ("mappo",)
WEIGHT_MODES = ("softmax", "literal")
TEAM_REWARDS = ("mean", "sum")
#: DSBM's best-AUV ranking (Eq. 15): the rewards before the action, each AUV's own measured
#: distance error (its sonar's, what every critic may see), or the action's outcome (ablation)
BEST_AUV_RULES = ("previous", "measured", "outcome")
FEATURE_MAPS = ("shared", "per_critic")  # DSBM: one f(o_k, a_k) of Eq. 19 for all critics, or one each
BUDGETS = ("smoke", "fast", "small", "paper")
CRITIC_SCOPES = ("all", "local")  # HSARL: every AUV, or those of the same local controller
#: the off-policy algorithms: every option of one is an option of all (tests/test_symmetry.py)
OFF_POLICY = tuple(name for name in ALGORITHMS if name not in ON_POLICY)
#: what a centralised critic reads besides the actions: every AUV's observation, the
#: environment's world state (jaxauv.env.world_state), or the own observation and the world state
CRITIC_STATES = ("observations", "world", "own_world")
#: how a flat centralised critic reads the other AUVs: their observations and actions
#: concatenated (the MADDPG family's papers), or the mean of one feature layer ``f(o_k, a_k)``
#: applied to each of them, beside the own ``(o_i, a_i)`` (DSBM's Eq. 19 with uniform weights)
CRITIC_ENCODERS = ("concat", "mean_field")
#: the algorithms whose critic is one MLP on the joint input, so that its encoding of the
#: other AUVs is an option (DSBM's and MAAC's critics are defined by theirs: Eq. 15-20,
#: attention over per-agent encodings)
FLAT_CRITICS = ("maddpg", "matd3", "masac", "maddpg_sac")
#: the critic states an algorithm offers, where it cannot offer all (the reason beside each)
CRITIC_STATE_CHOICES: dict[str, tuple[str, ...]] = {
    # DSBM's critic input *is* a selection of AUVs' (o_k, a_k) (Eq. 15-20): without the
    # observations there is nothing to select from
    "dsbm": ("observations",),
    # MAAC attends over the other agents' (o_j, a_j) encodings and values agent i from its own
    # o_i: the world state can join o_i (own_world) but not replace it
    "maac": ("observations", "own_world"),
    # MAPPO's value input is agent-specific, [o_i, g, one_hot(i)] (Yu et al. 2022): g is every
    # observation or the world state, so its "world" is the off-policy "own_world"
    "mappo": ("observations", "world"),
}
#: the knobs each algorithm's tuning grid varies besides lr and tau: traced HParams leaves
#: (``HParams.knobs``), so one compiled sweep trains every configuration of a grid
TUNABLE_KNOBS: dict[str, tuple[str, ...]] = {
    # DSBM's Eq. 50 temperature has no effect on 4v2 (one AUV remains outside the selected
    # three), so its knob is the actor's logit regulariser, as MADDPG's
    "dsbm": ("logit_reg",),
    "maddpg": ("logit_reg",),
    "matd3": ("target_noise",),
    "masac": ("target_entropy_ratio",),
    "maddpg_sac": ("target_entropy_ratio",),
    "maac": ("maac_temperature",),
    "mappo": ("ppo_entropy_coef", "clip_eps"),
}
#: the layout version of ``TrainConfig.to_dict`` (``config.json``); a change of layout raises it
CONFIG_FORMAT = 1


def _fail(owner: str, field: str, value: Any, allowed: str) -> None:
    raise ValueError(f"{owner}.{field}={value!r} is invalid: {allowed}")


def _positive(owner: str, obj: Any, names: tuple[str, ...], integer: bool) -> None:
    for name in names:
        value = getattr(obj, name)
        ok = (isinstance(value, int) and not isinstance(value, bool)) if integer else \
            (isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value))
        if not ok or value <= 0:
            _fail(owner, name, value, f"must be a positive {'integer' if integer else 'number'}")


#: fields only some algorithms read (the others ignore them): ``AlgoConfig.validate`` refuses a
#: value other than the default for an algorithm outside the field's owners, since it would
#: silently do nothing. The rest (lr, tau, gamma, hidden, batch and buffer sizes, exploration,
#: share_actor, ...) apply to every algorithm that has the concept.
ALGO_SPECIFIC: dict[str, tuple[str, ...]] = {
    **dict.fromkeys(("feature_map", "weights", "weight_temperature", "attention",
                     "best_auv", "critic_scope"),
                    ("dsbm",)),
    # DSBM's critic encodes the other AUVs by Eq. 19 and MAAC's by attention, each by
    # definition; the flat critics offer DSBM's mean-field encoding (default: their papers')
    "critic_encoder": FLAT_CRITICS,
    "feature_dim": ("dsbm", *FLAT_CRITICS),
    # Dynamic-Switching Resampling is DSBM's; MADDPG offers it as the cross-ablation "MADDPG
    # with DSR" (off by default there: it is not MADDPG's)
    **dict.fromkeys(("resample", "team_reward"), ("dsbm", "maddpg")),
    "share_critic": OFF_POLICY,
    **dict.fromkeys(("policy_delay", "target_noise"), ("matd3",)),
    **dict.fromkeys(("init_alpha", "target_entropy_ratio"), ("masac", "maddpg_sac")),
    **dict.fromkeys(("attention_heads", "maac_temperature"), ("maac",)),
    **dict.fromkeys(("ppo_entropy_coef", "ppo_epochs", "num_minibatches", "clip_eps",
                     "value_clip_eps", "gae_lambda", "value_norm"), ("mappo",)),
}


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
        feature_dim: width of the feature map f(o_k, a_k) of Eq. 19 (DSBM's, and the flat
            critics' with ``critic_encoder="mean_field"``).
        feature_map: DSBM: ``"shared"`` (default; one ``f`` for every critic, as Eq. 19 writes
            it without a critic index, like MAAC's shared embeddings: each AUV's features are
            computed once per sample) or ``"per_critic"`` (one ``f`` per critic ``Q_i``; N times
            the feature cost).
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
        resample: Dynamic-Switching Resampling on (second critic update on D2, the top half of
            D1 by team reward) or off. DSBM's (default on); MADDPG offers it as an ablation
            (default off).
        best_auv: DSBM: what ranks the AUVs of a sample to pick the best one (Eq. 15) and weight
            the rest (Eq. 50): ``"previous"`` (default; the rewards of the step before, known
            before the action; they come from true positions, an input no other critic has),
            ``"measured"`` (minus each AUV's own measured distance error ``|d - d_be|``, from the
            sonar echo in its observation: what every critic sees) or ``"outcome"`` (the
            sample's own post-step rewards, Eq. 15 read literally: the outcome leaks into the
            critic's inputs; an ablation).
        share_actor: every off-policy algorithm (:data:`OFF_POLICY`; MAPPO always shares):
            ``True`` (default) one actor network for every AUV (parameter sharing, Gupta et al.
            2017; each update trains it on all N AUVs' samples); ``False`` one per AUV, as the
            papers write ``pi_i``. The egocentric observation is relative to the own vehicle
            and carries its limits, so one policy can serve every (exchangeable) AUV.
        share_critic: every off-policy algorithm: ``True`` (default, as BenchMARL and epymarl
            share) one critic network for every AUV whose input puts AUV ``i``'s observation
            and action first, the others after in cyclic order (DSBM: one head ``Q(m1, m2)``
            fed critic ``i``'s own selection; MATD3, MASAC: one twin pair; MAAC: one set of
            encoders and heads); ``False`` one ``Q_i`` per AUV, as the papers write it.
        team_reward: ``"mean"`` or ``"sum"`` over AUVs: the score ranking D1 samples for D2.
        gumbel_temperature: temperature of the Gumbel-softmax relaxation and of exploration
            sampling.
        eps_start, eps_end, explore_fraction: epsilon-random actions, decayed linearly from
            ``eps_start`` to ``eps_end`` over this fraction of the run (Algorithm 3's noise N_t,
            on top of Gumbel sampling from the policy).
        max_grad_norm: gradient-norm clipping of each optimiser step, per network: each AUV's
            actor and critic (each twin) on its own when they are stacked, a shared one as one
            (0 = off; MAAC's critic, one network with per-agent parts, clips as one, as its
            authors' code does).
        logit_reg: weight of the mean squared actor logits in the actor loss (as MADDPG does,
            keeps the relaxed policy from saturating).
        critic_scope: the AUVs a critic may select from (HSARL training scope): ``"all"`` N
            (Eq. 15-20 as written) or ``"local"``, those of the same local controller
            (formation), per sample.
        policy_delay: MATD3: critic updates per actor and target update (Fujimoto et al. 2018: 2).
        target_noise: MATD3 target-policy smoothing for discrete actions: the probability that
            the own AUV's target action in critic ``i``'s target is replaced by a uniformly
            random one (the MATD3 authors' code perturbs the own agent's target action, noise
            scale 0.2, read here as a probability; 0 = no smoothing; see
            :mod:`jaxauv.algos.matd3`). Tunable (:data:`TUNABLE_KNOBS`).
        init_alpha: MASAC / MADDPG-SAC: initial entropy temperature (tuned automatically).
        target_entropy_ratio: MASAC / MADDPG-SAC: target entropy as this fraction of the
            maximum ``log(num_actions)`` (Christodoulou 2019 uses 0.98; BenchMARL's discrete SAC
            0.2; 0.5 leaves about 76% of the probability on the mode over 7 actions, 0.2 about
            93%). Tunable.
        attention_heads: MAAC: attention heads of the critic (Iqbal and Sha 2019: 4).
        maac_temperature: MAAC: fixed entropy temperature alpha of the soft policy and critic
            targets, on the scaled rewards (see :data:`ALGO_DEFAULTS`).
        ppo_entropy_coef: MAPPO: weight of the entropy bonus (Yu et al. 2022: 0.01).
        ppo_epochs: MAPPO: passes over each rollout (Yu et al. 2022 MPE: 10 or 15).
        num_minibatches: MAPPO: minibatches per epoch.
        clip_eps: MAPPO: clipping range of the surrogate ratio (0.2).
        value_clip_eps: MAPPO: clipping range of the value update (0.2).
        gae_lambda: MAPPO: GAE lambda (0.95).
        value_norm: MAPPO: normalise value targets with running statistics (ValueNorm).
        critic_state: what a centralised critic reads besides the actions
            (:data:`CRITIC_STATES`): ``"observations"`` (default off-policy: every AUV's
            observation), ``"world"`` (the environment's world state) or ``"own_world"`` (the
            own observation and the world state). Some algorithms offer a subset, for the
            reasons in :data:`CRITIC_STATE_CHOICES`; MAPPO's value input is agent-specific
            (``"world"``, its default, is ``[o_i, world state, one_hot(i)]``; see
            :mod:`jaxauv.algos.mappo`).
        critic_encoder: how the flat critics (:data:`FLAT_CRITICS`) read the other AUVs
            (:data:`CRITIC_ENCODERS`): ``"concat"`` (default, as their papers write ``Q_i``: one
            MLP on every observation and action concatenated) or ``"mean_field"`` (the own
            ``(o_i, a_i)`` beside the mean over the other AUVs of one ReLU feature layer
            ``f(o_k, a_k)`` of ``feature_dim`` units, the structure of DSBM's critic with
            uniform weights; needs ``critic_state="observations"``). See
            :class:`jaxauv.algos.common.MeanFieldCritic`.
    """

    name: str = "dsbm"
    lr: float = 3e-3
    tau: float = 1e-2
    gamma: float = 0.95
    hidden: int = 64
    feature_dim: int = 64
    feature_map: str = "shared"
    batch_size: int = 512
    buffer_size: int = 100_000
    min_buffer: int = 4_000
    weights: str = "softmax"
    weight_temperature: float = 1.0
    attention: bool = True
    resample: bool = True
    best_auv: str = "previous"
    share_actor: bool = True
    share_critic: bool = True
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
    init_alpha: float = 0.1
    target_entropy_ratio: float = 0.5
    attention_heads: int = 4
    maac_temperature: float = 0.01
    ppo_entropy_coef: float = 0.01
    ppo_epochs: int = 10
    num_minibatches: int = 2
    clip_eps: float = 0.2
    value_clip_eps: float = 0.2
    gae_lambda: float = 0.95
    value_norm: bool = True
    critic_state: str = "observations"
    critic_encoder: str = "concat"

    @property
    def on_policy(self) -> bool:
        return self.name in ON_POLICY

    def validate(self) -> AlgoConfig:
        """Raise ``ValueError`` naming a bad field; return ``self``."""
        if self.name not in ALGORITHMS:
            _fail("AlgoConfig", "name", self.name, f"must be one of {ALGORITHMS}")
        for name, owners in ALGO_SPECIFIC.items():
            if self.name not in owners and getattr(self, name) != _default(self.name, name):
                _fail("AlgoConfig", name, getattr(self, name),
                      f"only {', '.join(owners)} read it; {self.name} would ignore it")
        _positive("AlgoConfig", self, ("lr", "tau", "gamma", "weight_temperature",
                                       "gumbel_temperature", "explore_fraction"), integer=False)
        _positive("AlgoConfig", self, ("hidden", "feature_dim", "batch_size", "buffer_size",
                                       "min_buffer", "policy_delay", "attention_heads",
                                       "ppo_epochs", "num_minibatches"), integer=True)
        _positive("AlgoConfig", self, ("init_alpha", "clip_eps", "value_clip_eps"),
                  integer=False)
        for name in ("target_entropy_ratio", "gae_lambda", "target_noise"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                _fail("AlgoConfig", name, getattr(self, name), "must be in [0, 1]")
        for name in ("maac_temperature", "ppo_entropy_coef"):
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
        if self.best_auv not in BEST_AUV_RULES:
            _fail("AlgoConfig", "best_auv", self.best_auv, f"must be one of {BEST_AUV_RULES}")
        if self.feature_map not in FEATURE_MAPS:
            _fail("AlgoConfig", "feature_map", self.feature_map, f"must be one of {FEATURE_MAPS}")
        states = CRITIC_STATE_CHOICES.get(self.name, CRITIC_STATES)
        if self.critic_state not in states:
            _fail("AlgoConfig", "critic_state", self.critic_state,
                  f"{self.name} offers {states} (see config.CRITIC_STATE_CHOICES)")
        if self.critic_encoder not in CRITIC_ENCODERS:
            _fail("AlgoConfig", "critic_encoder", self.critic_encoder,
                  f"must be one of {CRITIC_ENCODERS}")
        if (self.name in FLAT_CRITICS and self.critic_encoder == "concat"
                and self.feature_dim != _default(self.name, "feature_dim")):
            _fail("AlgoConfig", "feature_dim", self.feature_dim,
                  f"{self.name} reads it with critic_encoder='mean_field' only")
        if self.critic_encoder == "mean_field" and self.critic_state != "observations":
            _fail("AlgoConfig", "critic_encoder", self.critic_encoder,
                  "the mean runs over the other AUVs' observations: it needs "
                  f"critic_state='observations', not {self.critic_state!r}")
        if self.team_reward not in TEAM_REWARDS:
            _fail("AlgoConfig", "team_reward", self.team_reward, f"must be one of {TEAM_REWARDS}")
        for name in ("eps_start", "eps_end"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                _fail("AlgoConfig", name, getattr(self, name), "must be in [0, 1]")
        if self.max_grad_norm < 0 or self.logit_reg < 0:
            bad = "max_grad_norm" if self.max_grad_norm < 0 else "logit_reg"
            _fail("AlgoConfig", bad, getattr(self, bad), "must be >= 0")
        return self


#: MAAC's entropy temperature relative to unscaled rewards (its code: 1 / reward_scale = 1/100)
MAAC_ALPHA_UNSCALED = 0.01
#: the factor rewards are multiplied by before learning (TrainConfig.reward_scale's default)
DEFAULT_REWARD_SCALE = 0.1

#: each algorithm's departures from the shared (Table 2) defaults of :class:`AlgoConfig`; the
#: hyperparameters the paper's Table 2 sets (lr, tau, gamma, hidden, batch, buffer) stay shared
#: so the comparison is like for like, except where on-policy learning needs its own.
ALGO_DEFAULTS: dict[str, dict[str, Any]] = {
    "dsbm": {},
    "maddpg": {"resample": False},
    # MAAC's code (Iqbal and Sha 2019) subtracts log_pi / reward_scale with reward_scale 100:
    # alpha = 0.01 on unscaled rewards. The trainer multiplies rewards by
    # TrainConfig.reward_scale (0.1) first, so the same weight of entropy against reward is
    # 0.01 * 0.1 = 1e-3 here (0.01 would make entropy 10x heavier than in MAAC).
    "maac": {"maac_temperature": MAAC_ALPHA_UNSCALED * DEFAULT_REWARD_SCALE},
    # Yu et al. 2022 (MPE): Adam 7e-4, gradient-norm clip 10
    "mappo": {"lr": 7e-4, "max_grad_norm": 10.0, "critic_state": "world"},
}


def _default(algo: str, field: str) -> Any:
    """``field``'s default for ``algo``: its :data:`ALGO_DEFAULTS` entry or the class default."""
    return ALGO_DEFAULTS.get(algo, {}).get(field, AlgoConfig.__dataclass_fields__[field].default)


def algo_config(name: str = "dsbm", **overrides: Any) -> AlgoConfig:
    """:class:`AlgoConfig` of algorithm ``name`` with its :data:`ALGO_DEFAULTS`, then
    ``overrides``. Raises ``ValueError`` for an unknown name."""
    if name not in ALGORITHMS:
        _fail("AlgoConfig", "name", name, f"must be one of {ALGORITHMS}")
    return AlgoConfig(name=name, **{**ALGO_DEFAULTS.get(name, {}), **overrides})


@dataclasses.dataclass(frozen=True)
class SweepConfig:
    """Members of one vmapped program: ``seeds x len(lr) x len(tau) x`` every knob's values.

    Attributes:
        seeds: independent seeds per configuration.
        seed: the first seed number: members train on seeds ``seed .. seed + seeds - 1``
            (seed ``s`` trains from ``fold_in(PRNGKey(0), s)`` and is evaluated on
            :func:`jaxauv.metrics.evaluation_key` of ``s``, whatever else the member varies).
        lr: learning rates to sweep; empty = ``AlgoConfig.lr`` only.
        tau: soft-update coefficients to sweep; empty = ``AlgoConfig.tau`` only.
        knobs: further values to sweep, ``((name, (value, ...)), ...)``: names from the
            algorithm's :data:`TUNABLE_KNOBS` (traced leaves, no recompile per value).
    """

    seeds: int = 1
    seed: int = 0
    lr: tuple[float, ...] = ()
    tau: tuple[float, ...] = ()
    knobs: tuple[tuple[str, tuple[float, ...]], ...] = ()

    @property
    def num_configurations(self) -> int:
        """Hyperparameter configurations (members per seed)."""
        return math.prod([max(len(self.lr), 1), max(len(self.tau), 1),
                          *(len(values) for _, values in self.knobs)])

    def validate(self) -> SweepConfig:
        _positive("SweepConfig", self, ("seeds",), integer=True)
        if not (isinstance(self.seed, int) and not isinstance(self.seed, bool)
                and self.seed >= 0):
            _fail("SweepConfig", "seed", self.seed, "must be an integer >= 0")
        for name in ("lr", "tau"):
            for value in getattr(self, name):
                if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                    _fail("SweepConfig", name, getattr(self, name), "every value must be > 0")
        if any(t > 1 for t in self.tau):
            _fail("SweepConfig", "tau", self.tau, "every value must be in (0, 1]")
        names = [name for name, _ in self.knobs]
        if len(set(names)) != len(names):
            _fail("SweepConfig", "knobs", names, "each knob may appear once")
        for name, values in self.knobs:
            if not values or not all(isinstance(v, int | float) and math.isfinite(v)
                                     for v in values):
                _fail("SweepConfig", "knobs", (name, values), "needs one or more finite values")
        return self


@dataclasses.dataclass(frozen=True)
class HierarchyConfig:
    """Train (and evaluate) under the HSARL hierarchy (paper Sec. IV, :mod:`jaxauv.hsarl`).

    With ``enabled`` the trained environment is :class:`jaxauv.hsarl.HSARLWrapper` around the
    tracking task: the USV global controller plans the formations, LC-AUVs relay beacons over a
    lossy acoustic link, AUVs act on the assignment they last received and observe the target
    estimates their LC sent (4 values per target appended to the observation), and AUVs may
    fail. The critic scope (``AlgoConfig.critic_scope``) follows the formation each step held.

    Attributes:
        enabled: run under HSARL (off: the plain tracking task, every AUV knows its target).
        beacon_interval: decision steps between beacon rounds (default 5 = 10 s).
        link_loss: probability that one acoustic message is lost, in [0, 1].
        bit_rate: acoustic modem bit rate in bit/s (> 0; default 2400, mid-frequency modems).
        failures: AUVs that fail in every episode, drawn at random (0 .. N-1).
        failure_window: ``(low, high)`` decision steps the failure times are drawn from;
            ``None``: the middle two thirds of the episode, ``[T/6, 5T/6)``.
    """

    enabled: bool = False
    beacon_interval: int = 5
    link_loss: float = 0.1
    bit_rate: float = 2400.0
    failures: int = 0
    failure_window: tuple[int, int] | None = None

    def validate(self, num_agents: int, episode_length: int) -> HierarchyConfig:
        """Raise ``ValueError`` naming a bad field; return ``self``."""
        _positive("HierarchyConfig", self, ("beacon_interval",), integer=True)
        _positive("HierarchyConfig", self, ("bit_rate",), integer=False)
        if not (isinstance(self.link_loss, int | float) and 0 <= self.link_loss <= 1):
            _fail("HierarchyConfig", "link_loss", self.link_loss, "must be in [0, 1]")
        if not (isinstance(self.failures, int) and not isinstance(self.failures, bool)
                and 0 <= self.failures < num_agents):
            _fail("HierarchyConfig", "failures", self.failures,
                  f"must be an integer in [0, {num_agents}) (N = {num_agents} AUVs; one survives)")
        window = self.failure_window
        if window is not None and not (
                len(window) == 2 and all(isinstance(v, int) for v in window)
                and 0 <= window[0] < window[1] <= episode_length):
            _fail("HierarchyConfig", "failure_window", window,
                  f"must be None or decision steps (low, high), 0 <= low < high <= "
                  f"episode_length={episode_length}")
        if not self.enabled and (self.failures or window is not None):
            _fail("HierarchyConfig", "failures", self.failures,
                  "failures happen under HSARL only: set enabled=True (--hsarl)")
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
        precision_weight: weight of the precision term (not in the paper:
            :func:`jaxauv.env.reward.precision_reward`, a 5 m wide bump at 80 m); 0 = the paper's
            reward.
        observation: the observation layout, ``"egocentric"`` or ``"paper"`` (Sec. III-C as
            written; see :mod:`jaxauv.env.observation`).
        start_distance: ``(low, high)`` horizontal start distance of the AUVs from the targets
            in m (training and evaluation); ``None``: the paper's ~1 km
            (``EnvParams.start_distance_range``, 900-1100 m).
        reward_scale: rewards are multiplied by this before learning (keeps Q targets O(10)).
        eval_envs: environments of the greedy evaluation episode at the end of the run.
        curve_envs: episodes of the learning curve's greedy evaluation after every chunk
            (:mod:`jaxauv.curves`): the first ``curve_envs`` of the final evaluation's episodes,
            so the scripted controller's level on them is known; 0 records no curve.
        hsarl: :class:`HierarchyConfig`: train under the HSARL hierarchy (off by default).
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
    precision_weight: float = 0.0
    observation: str = "egocentric"
    start_distance: tuple[float, float] | None = None
    reward_scale: float = DEFAULT_REWARD_SCALE
    eval_envs: int = 16
    curve_envs: int = 4
    num_currents: int | None = None
    hsarl: HierarchyConfig = dataclasses.field(default_factory=HierarchyConfig)

    @property
    def num_iterations(self) -> int:
        """Training iterations (each ``update_every`` vectorised steps)."""
        return self.total_steps // self.update_every

    @property
    def iterations_per_chunk(self) -> int:
        return self.num_iterations // self.chunks

    @property
    def num_members(self) -> int:
        return self.sweep.seeds * self.sweep.num_configurations

    def validate(self) -> TrainConfig:
        """Raise ``ValueError`` naming a bad field; return ``self``."""
        self.algo.validate()
        self.sweep.validate()
        for name, values in self.sweep.knobs:
            if name not in TUNABLE_KNOBS[self.algo.name]:
                _fail("SweepConfig", "knobs", name,
                      f"{self.algo.name} sweeps {TUNABLE_KNOBS[self.algo.name]} besides lr, tau")
            for value in values:  # the same bounds as the AlgoConfig field
                dataclasses.replace(self.algo, **{name: value}).validate()
        if self.scenario not in SCENARIOS:
            _fail("TrainConfig", "scenario", self.scenario, f"must be one of {sorted(SCENARIOS)}")
        if self.algo.name == "dsbm" and SCENARIOS[self.scenario][0] < 3:
            _fail("TrainConfig", "scenario", self.scenario, "DSBM needs at least 3 AUVs")
        _positive("TrainConfig", self, ("episode_length", "num_envs", "total_steps",
                                        "update_every", "updates_per_iter", "chunks",
                                        "eval_envs"), integer=True)
        _positive("TrainConfig", self, ("reward_scale",), integer=False)
        if not (isinstance(self.curve_envs, int) and not isinstance(self.curve_envs, bool)
                and 0 <= self.curve_envs <= self.eval_envs):
            _fail("TrainConfig", "curve_envs", self.curve_envs,
                  f"must be an integer in [0, eval_envs={self.eval_envs}]")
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
        for name in ("reshape_weight", "precision_weight"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                _fail("TrainConfig", name, value, "must be >= 0")
        if self.start_distance is not None and not (
                len(self.start_distance) == 2
                and all(isinstance(v, int | float) and math.isfinite(v) for v in self.start_distance)
                and 0 <= self.start_distance[0] <= self.start_distance[1]):
            _fail("TrainConfig", "start_distance", self.start_distance,
                  "must be None or (low, high) in m with 0 <= low <= high")
        if self.observation not in OBSERVATION_LAYOUTS:
            _fail("TrainConfig", "observation", self.observation,
                  f"must be one of {OBSERVATION_LAYOUTS}")
        if not isinstance(self.hsarl, HierarchyConfig):
            _fail("TrainConfig", "hsarl", self.hsarl, "must be a HierarchyConfig")
        self.hsarl.validate(SCENARIOS[self.scenario][0], self.episode_length)
        return self

    def to_dict(self) -> dict:
        """The config as JSON-able data, with its layout version (``"format"``)."""
        return {**dataclasses.asdict(self), "format": CONFIG_FORMAT}

    @staticmethod
    def from_dict(data: dict) -> TrainConfig:
        """Read :meth:`to_dict`'s data (a run's ``config.json``). Raises ``ValueError`` for
        another layout version than :data:`CONFIG_FORMAT` or an unknown field."""
        data = dict(data)
        version = data.pop("format", None)
        if version != CONFIG_FORMAT:
            raise ValueError(f"config format {version!r} is not supported: this version of "
                             f"jaxauv reads format {CONFIG_FORMAT}")
        sweep = dict(data.pop("sweep"))
        sweep["knobs"] = tuple((name, tuple(values)) for name, values in sweep.get("knobs", ()))
        sweep = SweepConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in sweep.items()})
        if data.get("start_distance") is not None:
            data["start_distance"] = tuple(data["start_distance"])
        hsarl = dict(data.pop("hsarl"))
        if hsarl.get("failure_window") is not None:
            hsarl["failure_window"] = tuple(hsarl["failure_window"])
        try:
            return TrainConfig(algo=AlgoConfig(**data.pop("algo")), sweep=sweep,
                               hsarl=HierarchyConfig(**hsarl), **data)
        except TypeError as error:  # a field this version does not know
            raise ValueError(f"config has a field this version does not know: {error}") from None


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
