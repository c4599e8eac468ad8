"""MATD3: MADDPG with twin centralised critics, target-policy smoothing and delayed policy updates
(Ackermann, Gabler, Osa and Sugiyama 2019, "Reducing Overestimation Bias in Multi-Agent Domains
Using Double Centralized Critics", arXiv:1910.01465; TD3's three changes, Fujimoto et al. 2018,
carried to MADDPG). Networks, exploration, the actor step and the gated update are MADDPG's
(:mod:`jaxauv.algos.maddpg`). Read top to bottom:

1. **Twin centralised critics** ``Q_{i,1}, Q_{i,2}(x, a_1..a_N)``: two independently
   initialised MADDPG critics, parameters stacked ``[2]`` (twins; ``[2, N]`` with one critic
   per AUV, ``share_critic=False``). Each twin's gradient is clipped on its own.
2. **Target-policy smoothing** of the own action, discrete adaptation: TD3 adds clipped
   Gaussian noise to the target actor's continuous action, so the target averages Q over
   actions *near* the policy's; the MATD3 authors' code (``--use-critic-noise-self``) perturbs
   only agent ``i``'s own target action in critic ``i``'s target, at TD3's scale 0.2.
   Discrete actions have no neighbourhood and the critics are trained on one-hot actions only,
   so Gaussian noise on a one-hot vector would query them where they were never fitted. Here
   agent ``i``'s one-hot Gumbel target sample ``a'_i`` in critic ``i``'s target is replaced,
   with probability ``target_noise`` (0.2; independently per sample), by a uniformly random
   one-hot action, the other agents' target samples left as they are
   (:func:`smoothed_target_actions`): the target is then an expectation over an
   epsilon-smoothed own target policy, and the critics only ever see valid one-hot actions.
   ``target_noise=0`` is the ablation without smoothing; it is a traced knob
   (``HParams.knobs``).
3. **Clipped double-Q target**: ``y_i = r_i + gamma (1 - terminated) min_j Q'_{i,j}(x', a')``
   with the smoothed ``a'`` (:func:`twin_target`); both twins regress on the same ``y_i``
   (the loss sums over twins and agents).
4. **Delayed policy updates**: the actors (on ``Q_{i,1}``, the MADDPG actor loss with the
   logit regulariser) and all target networks (soft update, tau) are updated only on every
   ``policy_delay``-th critic update (updates ``d, 2d, ...``, as TD3's
   ``total_it % policy_freq == 0``). ``actor_loss`` reports the latest actor update.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from jaxauv.algos.common import (
    Algorithm,
    EnvSpec,
    HParams,
    OwnActions,
    PyTree,
    Transition,
    gate_on_buffer,
)
from jaxauv.algos.maddpg import ActorCritic, MADDPGState, policy_action_inputs, td_target
from jaxauv.algos.replay import store
from jaxauv.config import AlgoConfig


def smooth_one_hot(key: jax.Array, one_hot: jax.Array, probability: float | jax.Array
                   ) -> jax.Array:
    """``one_hot [..., A]`` with each row replaced, with ``probability``, by the one-hot of a
    uniformly random action (discrete target-policy smoothing); rows stay exactly one-hot."""
    k_swap, k_action = jax.random.split(key)
    num_actions = one_hot.shape[-1]
    swap = jax.random.uniform(k_swap, one_hot.shape[:-1]) < probability
    random = jax.nn.one_hot(jax.random.randint(k_action, one_hot.shape[:-1], 0, num_actions),
                            num_actions, dtype=one_hot.dtype)
    return jnp.where(swap[..., None], random, one_hot)


def smoothed_target_actions(ac: ActorCritic, target_actor: PyTree, next_obs: jax.Array,
                            key: jax.Array, probability: jax.Array | float) -> OwnActions:
    """The joint target actions of every critic: critic ``i`` sees the target actors' one-hot
    Gumbel samples ``[B, N, A]`` with agent ``i``'s own replaced by a uniformly random action
    with ``probability`` (the others' as sampled)."""
    k_sample, k_noise = jax.random.split(key)
    one_hot = jax.lax.stop_gradient(
        ac.relaxed_actions(k_sample, ac.logits(target_actor, next_obs)))
    return policy_action_inputs(smooth_one_hot(k_noise, one_hot, probability), one_hot)


def twin_q(ac: ActorCritic, params: PyTree, obs: jax.Array, actions: jax.Array | OwnActions,
           state: jax.Array | None = None) -> jax.Array:
    """Both twins' ``Q`` (params with a leading ``[2]``): ``[2, B, N]``."""
    return jax.vmap(ac.q, in_axes=(0, None, None, None))(params, obs, actions, state)


def twin_target(ac: ActorCritic, target_critic: PyTree, batch: Transition,
                next_actions: jax.Array | OwnActions) -> jax.Array:
    """Clipped double-Q target ``r + gamma (1 - terminated) min_j Q'_j(x', a')``: ``[B, N]``."""
    q_next = jnp.min(twin_q(ac, target_critic, batch.next_obs, next_actions, batch.next_state),
                     axis=0)
    return td_target(batch, q_next, ac.cfg.gamma)


@struct.dataclass
class MATD3State(MADDPGState):
    """MADDPG's state with twin critics (``critic`` leaves ``[2, ...]``) and the loss of the
    latest (delayed) actor update."""

    actor_loss: jax.Array  # float32 []


def make_matd3(cfg: AlgoConfig, spec: EnvSpec, total_steps: int) -> Algorithm:
    """Build MATD3's pure functions (see :class:`jaxauv.algos.common.Algorithm`).

    Args:
        cfg: validated :class:`AlgoConfig` (``policy_delay``, ``target_noise``).
        spec: environment sizes.
        total_steps: vectorised env steps of the run (for the epsilon schedule).
    """
    ac = ActorCritic(cfg, spec, total_steps)

    def init(key: jax.Array, hp: HParams) -> MATD3State:
        del hp
        return ac.init_state(key, twin=True, cls=MATD3State,
                             actor_loss=jnp.zeros((), jnp.float32))

    def delayed_step(state: MATD3State, batch: Transition, key: jax.Array,
                     hp: HParams) -> MATD3State:
        first_twin = jax.tree.map(lambda x: x[0], state.critic)
        actor, actor_opt, actor_loss, _ = ac.actor_step(
            lambda obs, actions, world: ac.q(first_twin, obs, actions, world), state.actor,
            state.actor_opt, batch, key, hp.lr)
        state = state.replace(actor=actor, actor_opt=actor_opt, actor_loss=actor_loss)
        return ac.soft_update_targets(state, hp.tau)

    def gradient_update(state: MATD3State, key: jax.Array, hp: HParams):
        k_batch, k_next, k_actor = jax.random.split(key, 3)
        batch = ac.sample(state, k_batch)
        y = twin_target(ac, state.target_critic, batch, smoothed_target_actions(
            ac, state.target_actor, batch.next_obs, k_next, hp.knobs["target_noise"]))
        critic, critic_opt, critic_loss, q = ac.critic_step(
            lambda p, obs, actions, world: twin_q(ac, p, obs, actions, world), state.critic,
            state.critic_opt, batch, y, hp.lr, twin=True)
        state = state.replace(critic=critic, critic_opt=critic_opt, updates=state.updates + 1)
        state = jax.lax.cond(state.updates % cfg.policy_delay == 0,
                             lambda s: delayed_step(s, batch, k_actor, hp), lambda s: s, state)
        return state, {"critic_loss": critic_loss, "actor_loss": state.actor_loss,
                       "q_mean": jnp.mean(q), "twin_gap": jnp.mean(jnp.abs(q[0] - q[1])),
                       "target_mean": jnp.mean(y)}

    return Algorithm(init=init, act=ac.act, observe=store,
                     update=gate_on_buffer(gradient_update, cfg.min_buffer),
                     world_state=ac.world_state)
