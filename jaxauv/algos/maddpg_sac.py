"""MADDPG-SAC: MADDPG whose critic target and actor objective carry a policy-entropy term with an
automatically tuned temperature, SAC style (paper Sec. VI-B, ref. [39]: Yong et al. 2023,
"Suspension control strategies using switched soft actor-critic models for real roads"; the
temperature tuning of Haarnoja et al. 2018, "Soft Actor-Critic Algorithms and Applications", and
its discrete-action form, Christodoulou 2019, "Soft Actor-Critic for Discrete Action Settings").

The DSBM paper describes it in one sentence (Sec. VI-B): "MADDPG-SAC is based on MADDPG where the
entropy value (that is adaptively adjusted by SAC), is incorporated into the optimization goal to
change the update of the Critic network." The rest is our reading, on MADDPG's networks,
exploration and steps (:mod:`jaxauv.algos.maddpg`):

1. **Policy**: agent ``i``'s policy is ``pi_i(.|o_i) = softmax(logits_i)``, the distribution the
   straight-through Gumbel sample of MADDPG follows exactly (``argmax(logits + g)``, whatever the
   Gumbel temperature). Exploration and evaluation are MADDPG's (DSBM's epsilon schedule on top
   of sampling; greedy evaluation).
2. **Soft critic target** (:func:`soft_target`):
   ``y_i = r_i + gamma (1 - terminated) (Q'_i(x', a') - alpha_i log pi'_i(a'_i|o'_i))``,
   ``a'`` the target actors' one-hot Gumbel samples and ``pi'`` the target actors (MADDPG keeps
   target actors, so the formula's ``pi'`` is theirs). Each critic carries its own agent's
   entropy: agent ``i`` maximises its reward plus the entropy of its own policy, as per-agent
   soft Q-learning does; the one-sample ``-log pi'`` is SAC's estimate of that entropy.
3. **Actor loss**: MADDPG's (deterministic policy gradient of ``Q_i`` through the relaxed sample,
   other agents' actions from the batch, logit regulariser) minus ``alpha_i H(pi_i(.|o_i))``,
   with the exact entropy of the 7-way categorical (discrete SAC's expectation over actions) in
   place of a sampled ``-log pi``, whose gradient through a straight-through sample is ill-posed.
4. **Temperature**: one ``alpha_i = exp(log_alpha_i)`` per agent, from ``cfg.init_alpha``, tuned
   toward the target entropy ``H_bar = target_entropy_ratio * log(A)`` (a traced knob,
   ``HParams.knobs``) by Adam (at ``hp.lr``)
   on SAC's ``J(alpha) = E[-alpha (log pi(a|o) + H_bar)]``, optimised in ``log alpha`` and with
   the exact entropy: ``J = log_alpha_i (H_i - H_bar)``, so alpha falls while the policy's
   entropy exceeds the target and rises while it is below. The entropy is that of the actors
   before their step (SAC's order: critic, actor, temperature, targets).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from flax import struct

from jaxauv.algos.common import (
    Algorithm,
    EnvSpec,
    HParams,
    PyTree,
    Transition,
    apply_updates,
    categorical_entropy,
    gate_on_buffer,
    make_optimizer,
)
from jaxauv.algos.maddpg import ActorCritic, MADDPGState, td_target
from jaxauv.algos.replay import store
from jaxauv.config import AlgoConfig


def soft_target(ac: ActorCritic, target_actor: PyTree, target_critic: PyTree, alpha: jax.Array,
                batch: Transition, key: jax.Array) -> jax.Array:
    """``r + gamma (1 - terminated) (Q'(x', a') - alpha log pi'(a'|o'))``: ``alpha [N]`` ->
    ``[B, N]``, agent ``i``'s own log-probability in critic ``i``'s target."""
    logits = ac.logits(target_actor, batch.next_obs)
    next_actions = ac.relaxed_actions(key, logits)  # one-hot forward value
    log_prob = jnp.sum(next_actions * jax.nn.log_softmax(logits), -1)  # [B, N]
    q_next = ac.q(target_critic, batch.next_obs, next_actions, batch.next_state) \
        - alpha * log_prob
    return td_target(batch, q_next, ac.cfg.gamma)


@struct.dataclass
class MADDPGSACState(MADDPGState):
    """MADDPG's state plus the per-agent temperatures and their optimiser state."""

    log_alpha: jax.Array  # float32 [N]
    alpha_opt: PyTree


def make_maddpg_sac(cfg: AlgoConfig, spec: EnvSpec, total_steps: int) -> Algorithm:
    """Build MADDPG-SAC's pure functions (see :class:`jaxauv.algos.common.Algorithm`).

    Args:
        cfg: validated :class:`AlgoConfig` (``init_alpha``, ``target_entropy_ratio``).
        spec: environment sizes.
        total_steps: vectorised env steps of the run (for the epsilon schedule).
    """
    ac = ActorCritic(cfg, spec, total_steps)
    alpha_optimizer = make_optimizer(0.0)  # plain Adam: the temperature gradient is a scalar

    def init(key: jax.Array, hp: HParams) -> MADDPGSACState:
        del hp
        log_alpha = jnp.full((spec.num_agents,), math.log(cfg.init_alpha), jnp.float32)
        return ac.init_state(key, cls=MADDPGSACState, log_alpha=log_alpha,
                             alpha_opt=alpha_optimizer.init(log_alpha))

    def gradient_update(state: MADDPGSACState, key: jax.Array, hp: HParams):
        k_batch, k_next, k_actor = jax.random.split(key, 3)
        batch = ac.sample(state, k_batch)
        alpha = jnp.exp(state.log_alpha)
        y = soft_target(ac, state.target_actor, state.target_critic, alpha, batch, k_next)
        critic, critic_opt, critic_loss, q = ac.critic_step(ac.q, state.critic,
                                                            state.critic_opt, batch, y, hp.lr)
        actor, actor_opt, actor_loss, logits = ac.actor_step(
            lambda obs, actions, world: ac.q(critic, obs, actions, world), state.actor,
            state.actor_opt, batch, k_actor, hp.lr, entropy_weight=alpha)
        target_entropy = hp.knobs["target_entropy_ratio"] * math.log(spec.num_actions)
        entropy = jnp.mean(categorical_entropy(logits), 0)  # [N], actors before their step
        # d/d(log_alpha) of log_alpha * (H - H_bar)
        log_alpha, alpha_opt = apply_updates(alpha_optimizer, state.log_alpha, state.alpha_opt,
                                             entropy - target_entropy, hp.lr)
        state = state.replace(actor=actor, critic=critic, actor_opt=actor_opt,
                              critic_opt=critic_opt, log_alpha=log_alpha, alpha_opt=alpha_opt,
                              updates=state.updates + 1)
        return ac.soft_update_targets(state, hp.tau), {
            "critic_loss": critic_loss, "actor_loss": actor_loss, "q_mean": jnp.mean(q),
            "alpha": jnp.mean(alpha), "entropy": jnp.mean(entropy)}

    return Algorithm(init=init, act=ac.act, observe=store,
                     update=gate_on_buffer(gradient_update, cfg.min_buffer),
                     world_state=ac.world_state)
