"""Algorithm hyperparameters: :class:`AlgoConfig`, each algorithm's own defaults
(:data:`ALGO_DEFAULTS`, :func:`algo_config`) and the one registry of algorithm names
(:data:`ALGORITHMS`)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from jaxauv.env.checks import check_positive, fail
from jaxauv.hierarchy import CRITIC_SCOPES  # HSARL: every AUV, or those of its formation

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
            the rest (Eq. 50): ``"measured"`` (default; minus each AUV's own measured distance
            error ``|d - d_be|``, from the sonar echo in its observation: what every critic
            sees), ``"previous"`` (the rewards of the step before, known before the action;
            they come from true positions, an input no other critic has) or ``"outcome"`` (the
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
    best_auv: str = "measured"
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
            fail("AlgoConfig", "name", self.name, f"must be one of {ALGORITHMS}")
        for name, owners in ALGO_SPECIFIC.items():
            if self.name not in owners and getattr(self, name) != default_of(self.name, name):
                fail("AlgoConfig", name, getattr(self, name),
                      f"only {', '.join(owners)} read it; {self.name} would ignore it")
        check_positive("AlgoConfig", self, ("lr", "tau", "gamma", "weight_temperature",
                                       "gumbel_temperature", "explore_fraction"), integer=False)
        check_positive("AlgoConfig", self, ("hidden", "feature_dim", "batch_size", "buffer_size",
                                       "min_buffer", "policy_delay", "attention_heads",
                                       "ppo_epochs", "num_minibatches"), integer=True)
        check_positive("AlgoConfig", self, ("init_alpha", "clip_eps", "value_clip_eps"),
                  integer=False)
        for name in ("target_entropy_ratio", "gae_lambda", "target_noise"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                fail("AlgoConfig", name, getattr(self, name), "must be in [0, 1]")
        for name in ("maac_temperature", "ppo_entropy_coef"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                fail("AlgoConfig", name, getattr(self, name), "must be >= 0")
        if self.hidden % self.attention_heads:
            fail("AlgoConfig", "attention_heads", self.attention_heads,
                  f"must divide hidden={self.hidden}")
        if self.tau > 1:
            fail("AlgoConfig", "tau", self.tau, "must be in (0, 1]")
        if self.gamma >= 1:
            fail("AlgoConfig", "gamma", self.gamma, "must be in (0, 1)")
        if self.batch_size > self.buffer_size:
            fail("AlgoConfig", "batch_size", self.batch_size,
                  f"must be <= buffer_size={self.buffer_size}")
        if self.batch_size < 2:
            fail("AlgoConfig", "batch_size", self.batch_size, "must be >= 2 (D2 is half of D1)")
        if self.min_buffer > self.buffer_size:
            fail("AlgoConfig", "min_buffer", self.min_buffer,
                  f"must be <= buffer_size={self.buffer_size}")
        if self.weights not in WEIGHT_MODES:
            fail("AlgoConfig", "weights", self.weights, f"must be one of {WEIGHT_MODES}")
        if self.critic_scope not in CRITIC_SCOPES:
            fail("AlgoConfig", "critic_scope", self.critic_scope,
                  f"must be one of {CRITIC_SCOPES}")
        if self.best_auv not in BEST_AUV_RULES:
            fail("AlgoConfig", "best_auv", self.best_auv, f"must be one of {BEST_AUV_RULES}")
        if self.feature_map not in FEATURE_MAPS:
            fail("AlgoConfig", "feature_map", self.feature_map, f"must be one of {FEATURE_MAPS}")
        states = CRITIC_STATE_CHOICES.get(self.name, CRITIC_STATES)
        if self.critic_state not in states:
            fail("AlgoConfig", "critic_state", self.critic_state,
                  f"{self.name} offers {states} (see config.CRITIC_STATE_CHOICES)")
        if self.critic_encoder not in CRITIC_ENCODERS:
            fail("AlgoConfig", "critic_encoder", self.critic_encoder,
                  f"must be one of {CRITIC_ENCODERS}")
        if (self.name in FLAT_CRITICS and self.critic_encoder == "concat"
                and self.feature_dim != default_of(self.name, "feature_dim")):
            fail("AlgoConfig", "feature_dim", self.feature_dim,
                  f"{self.name} reads it with critic_encoder='mean_field' only")
        if self.critic_encoder == "mean_field" and self.critic_state != "observations":
            fail("AlgoConfig", "critic_encoder", self.critic_encoder,
                  "the mean runs over the other AUVs' observations: it needs "
                  f"critic_state='observations', not {self.critic_state!r}")
        if self.team_reward not in TEAM_REWARDS:
            fail("AlgoConfig", "team_reward", self.team_reward, f"must be one of {TEAM_REWARDS}")
        for name in ("eps_start", "eps_end"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                fail("AlgoConfig", name, getattr(self, name), "must be in [0, 1]")
        if self.max_grad_norm < 0 or self.logit_reg < 0:
            bad = "max_grad_norm" if self.max_grad_norm < 0 else "logit_reg"
            fail("AlgoConfig", bad, getattr(self, bad), "must be >= 0")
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


def default_of(algo: str, field: str) -> Any:
    """``field``'s default for ``algo``: its :data:`ALGO_DEFAULTS` entry or the class default."""
    return ALGO_DEFAULTS.get(algo, {}).get(field, AlgoConfig.__dataclass_fields__[field].default)


def algo_config(name: str = "dsbm", **overrides: Any) -> AlgoConfig:
    """:class:`AlgoConfig` of algorithm ``name`` with its :data:`ALGO_DEFAULTS`, then
    ``overrides``. Raises ``ValueError`` for an unknown name."""
    if name not in ALGORITHMS:
        fail("AlgoConfig", "name", name, f"must be one of {ALGORITHMS}")
    return AlgoConfig(name=name, **{**ALGO_DEFAULTS.get(name, {}), **overrides})
