"""MASAC: multi-agent soft actor-critic over discrete actions.

Wu, Li, Li, Ching, Leung and Poor, "Caching transient content for IoT sensing: multi-agent soft
actor-critic", IEEE Trans. Commun. 69(9), 2021, arXiv:2008.13191 (the paper's MASAC baseline):
SAC's maximum-entropy objective (Haarnoja et al. 2018) with decentralised stochastic actors and
centralised critics, in the discrete-action form of Christodoulou, "Soft actor-critic for discrete
action settings", arXiv:1910.07207, 2019.
Read top to bottom:

1. **Actors** ``pi_i(a | o_i)``: one categorical policy per AUV (:class:`CategoricalPolicy`, an
   MLP of ``o_i`` -> logits, parameters stacked on ``[N]``). Exploration samples from
   ``pi_i``; evaluation takes the ``argmax``. (This helper is shared with MAAC.)
2. **Twin centralised soft critics** ``Q_i^{1,2}(x, a_-i, .)``: with
   ``AlgoConfig.share_critic`` (default) one twin pair (stacked ``[2]``) for every AUV, its
   input ordered with AUV ``i`` first (parameter sharing); without it two MLPs per AUV
   (stacked ``[N, 2]``), Wu et al.'s layout. Their input is ``x``
   (``AlgoConfig.critic_state``: every observation, the world state, or ``o_i`` and the world
   state) and the one-hot actions of the *other* AUVs (:func:`critic_inputs`); they output
   one value per own action, so expectations over ``a_i ~ pi_i`` are exact sums over the 7
   actions (Christodoulou 2019, Sec. 4).
3. **Critic loss**: ``sum_i sum_k E[(Q_i^k(o, a_-i, a_i) - y_i)^2]`` with the soft target
   (:func:`soft_target`)
   ``y_i = r_i + gamma (1 - terminated) sum_a' pi_i(a'|o'_i) (min_k Qbar_i^k(o', a'_-i, a')
   - alpha_i log pi_i(a'|o'_i))``, ``Qbar`` the target critics and ``a'_-i`` sampled from the
   current policies (SAC keeps no target actors). Truncated episodes bootstrap.
4. **Actor loss**: ``sum_i E_o[sum_a pi_i(a|o_i) (alpha_i log pi_i(a|o_i) - min_k Q_i^k(o, a_-i,
   a))]`` with the other AUVs' actions ``a_-i`` from the replay buffer (as MADDPG's centralised
   critics are queried; Wu et al. leave this open).
5. **Temperature** per AUV, ``alpha_i = exp(log_alpha_i)`` from ``cfg.init_alpha``, tuned by
   descent on :func:`temperature_loss`, ``log_alpha_i (H(pi_i) - H_target)``: it falls while the
   policy's entropy exceeds ``H_target = cfg.target_entropy_ratio * log(num_actions)`` and rises
   below it (Christodoulou 2019, Eq. 11, in the usual log-alpha parameterisation);
   ``target_entropy_ratio`` is a traced knob (``HParams.knobs``).
6. Target critics follow the online ones by soft updates (``hp.tau``) after every update.

Adam (gradient clipping per network: each AUV's actor, each twin); the learning rate and tau
are traced :class:`HParams` leaves.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import distrax
import flax.linen as nn
import jax
import jax.numpy as jnp
from flax import struct

from jaxauv.algos.common import (
    MLP,
    Algorithm,
    EnvSpec,
    HParams,
    PyTree,
    ReplayBuffer,
    Transition,
    apply_actors,
    apply_updates,
    buffer_init,
    buffer_sample,
    critic_observations,
    critic_state_dim,
    example_transition,
    factored_mean_field,
    flat_critic,
    gate_on_buffer,
    init_actors,
    init_stacked,
    make_optimizer,
    needs_world_state,
    own_first,
    own_first_rows,
    soft_update,
)
from jaxauv.algos.replay import store
from jaxauv.config import AlgoConfig


# ------------------------------------------------------------------------ categorical policies
@dataclasses.dataclass(frozen=True)
class CategoricalPolicy:
    """Per-agent categorical policies ``pi_i(a | o_i)`` of the soft actor-critics (MASAC, MAAC).

    Agent ``i``'s MLP (two ``hidden`` ReLU layers) maps ``o_i`` to logits over the actions; the
    parameters of all agents are stacked on a leading ``[N]`` axis and vmapped, or, with
    ``shared``, one MLP serves every agent (``AlgoConfig.share_actor``).
    """

    hidden: int
    num_actions: int
    shared: bool = False

    @property
    def net(self) -> MLP:
        return MLP((self.hidden, self.hidden), self.num_actions)

    def init(self, key: jax.Array, num_agents: int, obs_dim: int) -> PyTree:
        """Independent parameters of ``num_agents`` actors, stacked ``[N]`` (one set if shared)."""
        return init_actors(self.net, key, num_agents, jnp.zeros((1, obs_dim)), self.shared)

    def logits(self, params: PyTree, obs: jax.Array) -> jax.Array:
        """Raw logits: ``obs [..., N, D]`` -> ``[..., N, A]`` (agent i's MLP on o_i)."""
        return apply_actors(self.net, params, obs, self.shared)

    def distribution(self, params: PyTree, obs: jax.Array) -> distrax.Categorical:
        """``pi(. | o)`` with batch shape ``[..., N]``: ``.logits`` are the normalised log-probs
        ``[..., N, A]``, ``.probs`` the probabilities, ``.entropy()`` ``[..., N]``,
        ``.sample(seed=key)`` int ``[..., N]``."""
        return distrax.Categorical(logits=self.logits(params, obs))

    def act(self, params: PyTree, obs: jax.Array, key: jax.Array, explore: bool) -> jax.Array:
        """int32 ``[..., N]``: a sample of ``pi`` when exploring, its ``argmax`` otherwise."""
        logits = self.logits(params, obs)
        if not explore:
            return jnp.argmax(logits, -1).astype(jnp.int32)
        return jax.random.categorical(key, logits).astype(jnp.int32)


# ------------------------------------------------------------------------------ soft updates
def critic_inputs(obs: jax.Array, actions: jax.Array, own_first_order: bool = False,
                  state: jax.Array | None = None, critic_state: str = "observations"
                  ) -> jax.Array:
    """The centralised input of every critic ``i``: ``x`` and the others' actions.

    Args:
        obs: ``[B, N, D]``; actions: one-hot ``[B, N, A]``.
        own_first_order: order row ``i``'s agents with ``i`` first, the others in cyclic order
            (:func:`jaxauv.algos.common.own_first`), for a critic shared by every agent or a
            mean-field one (:func:`jaxauv.algos.common.own_first_rows`).
        state, critic_state: ``x`` (:func:`jaxauv.algos.common.critic_observations`): every
            observation (default), the world state ``state [B, W]`` or ``[o_i, state]``.
    Returns:
        ``[B, N, F + N A]``; row ``i`` has agent ``i``'s own action slot zeroed (the critic
        outputs one value per own action instead), which keeps shapes static.
    """
    b, n, _ = obs.shape
    x = critic_observations(obs, state, critic_state, own_first_order)
    if own_first_order:
        others = own_first(actions) * (jnp.arange(n) > 0)[:, None]  # own slot 0 zeroed
    else:
        others = actions[:, None] * (1.0 - jnp.eye(n))[None, :, :, None]  # [B, N(critic), N, A]
    return jnp.concatenate([x, others.reshape(b, n, -1)], -1)


def twin_soft_q(cfg: AlgoConfig, critic_net: nn.Module, params: PyTree, obs: jax.Array,
                actions: jax.Array, state: jax.Array | None) -> jax.Array:
    """Twin critics of all agents at the others' one-hot ``actions [B, N, A]`` (``obs``,
    ``state`` as in :func:`critic_inputs`): ``[2, B, N, A]``, one value per own action.
    ``params`` are the twins stacked ``[2]`` (``share_critic``), else ``[N, 2]``."""
    if factored_mean_field(cfg):  # every agent at once, the own action hidden (zeros)
        hidden = jnp.zeros_like(actions)
        return jax.vmap(lambda p: critic_net.apply(p, obs, hidden, actions,
                                                   method="agents"))(params)
    x = critic_inputs(obs, actions, own_first_rows(cfg), state, cfg.critic_state)
    twin = jax.vmap(critic_net.apply, in_axes=(0, None))  # [2] params, x [B, F]
    if cfg.share_critic:  # one twin pair for every agent: params [2]
        return twin(params, x)
    return jax.vmap(twin, in_axes=(0, 1), out_axes=2)(params, x)


def soft_target(rewards: jax.Array, terminated: jax.Array, log_probs: jax.Array, q1: jax.Array,
                q2: jax.Array, alpha: jax.Array, gamma: float) -> jax.Array:
    """Discrete soft Bellman target (Christodoulou 2019, Eq. 3 and 10 with twin critics).

    ``y = r + gamma (1 - terminated) sum_a pi(a) (min(Q1, Q2)(a) - alpha log pi(a))``.

    Args:
        rewards: ``[B, N]``; terminated: ``[B]`` (1 stops the bootstrap).
        log_probs: ``[B, N, A]`` ``log pi_i(. | o'_i)``; q1, q2: ``[B, N, A]`` target critics.
        alpha: ``[N]`` temperatures.
    Returns:
        ``[B, N]``.
    """
    soft_q = jnp.minimum(q1, q2) - alpha[:, None] * log_probs
    value = jnp.sum(jnp.exp(log_probs) * soft_q, -1)
    return rewards + gamma * (1.0 - terminated)[:, None] * value


def temperature_loss(log_alpha: jax.Array, entropy: jax.Array,
                     target_entropy: float | jax.Array) -> jax.Array:
    """``sum_i log_alpha_i (E[H(pi_i)] - H_target)``: its gradient lowers ``alpha_i`` while the
    policy's entropy exceeds the target and raises it below (Christodoulou 2019, Eq. 11).

    Args:
        log_alpha: ``[N]``; entropy: ``[B, N]`` policy entropies (held constant).
    """
    gap = jax.lax.stop_gradient(jnp.mean(entropy, 0) - target_entropy)
    return jnp.sum(log_alpha * gap)


# ------------------------------------------------------------------------------ state
@struct.dataclass
class MASACState:
    """Everything MASAC carries between steps (a pytree; vmappable; orbax-saveable)."""

    actor: dict  # stacked [N] actor parameters (one set with share_actor)
    critic: dict  # twin critic parameters stacked [2] (share_critic), else [N, 2]
    target_critic: dict
    log_alpha: jax.Array  # float32 [N]
    actor_opt: tuple
    critic_opt: tuple
    alpha_opt: tuple
    buffer: ReplayBuffer
    updates: jax.Array  # int32 [] gradient updates done




def make_masac(cfg: AlgoConfig, spec: EnvSpec, total_steps: int) -> Algorithm:
    """Build MASAC's pure functions (see :class:`jaxauv.algos.common.Algorithm`).

    Args:
        cfg: validated :class:`AlgoConfig` (uses ``init_alpha`` and ``target_entropy_ratio``).
        spec: environment sizes.
        total_steps: unused (exploration is the policy's own entropy, no schedule).
    """
    del total_steps
    n, d, a = spec.num_agents, spec.obs_dim, spec.num_actions
    policy = CategoricalPolicy(cfg.hidden, a, cfg.share_actor)
    critic_net = flat_critic(cfg, spec, a)
    actor_optimizer = make_optimizer(cfg.max_grad_norm, 0 if cfg.share_actor else 1)
    # each twin of each AUV on its own: [2] shared, [N, 2] per AUV
    critic_optimizer = make_optimizer(cfg.max_grad_norm, 1 if cfg.share_critic else 2)
    alpha_optimizer = make_optimizer(0.0)  # one scalar per agent: nothing to clip
    world_state = needs_world_state(cfg.critic_state, spec)

    q_values = functools.partial(twin_soft_q, cfg, critic_net)

    # ---------------------------------------------------------------------------- interface
    def init(key: jax.Array, hp: HParams) -> MASACState:
        del hp
        k_actor, k_critic = jax.random.split(key)
        actor = policy.init(k_actor, n, d)
        example = jnp.zeros((1, critic_state_dim(spec, cfg.critic_state) + n * a))
        critic = init_stacked(critic_net, k_critic, 2, example) if cfg.share_critic else \
            jax.vmap(lambda k: init_stacked(critic_net, k, 2, example))(
                jax.random.split(k_critic, n))
        log_alpha = jnp.full((n,), math.log(cfg.init_alpha), jnp.float32)
        return MASACState(actor, critic, critic, log_alpha, actor_optimizer.init(actor),
                          critic_optimizer.init(critic), alpha_optimizer.init(log_alpha),
                          buffer_init(cfg.buffer_size, example_transition(
                              n, d, spec.state_dim if world_state else None), spec),
                          jnp.zeros((), jnp.int32))

    def act(state: MASACState, obs: jax.Array, key: jax.Array, explore: bool,
            env_step: jax.Array) -> jax.Array:
        del env_step
        return policy.act(state.actor, obs, key, explore)


    def critic_step(state: MASACState, hp: HParams, batch: Transition, key: jax.Array):
        alpha = jnp.exp(state.log_alpha)
        next_pi = policy.distribution(state.actor, batch.next_obs)
        next_others = jax.nn.one_hot(next_pi.sample(seed=key), a)  # a'_-i ~ pi_-i(o'_-i)
        q1n, q2n = q_values(state.target_critic, batch.next_obs, next_others, batch.next_state)
        y = jax.lax.stop_gradient(soft_target(batch.rewards, batch.terminated, next_pi.logits,
                                              q1n, q2n, alpha, cfg.gamma))
        taken_actions = jax.nn.one_hot(batch.actions, a)

        def loss_fn(params):
            q = q_values(params, batch.obs, taken_actions, batch.state)
            taken = jnp.take_along_axis(q, batch.actions[None, ..., None], -1)[..., 0]
            return jnp.sum(jnp.mean(jnp.square(taken - y[None]), axis=1)), taken

        (loss, taken), grads = jax.value_and_grad(loss_fn, has_aux=True)(state.critic)
        critic, opt = apply_updates(critic_optimizer, state.critic, state.critic_opt, grads,
                                    hp.lr)
        return state.replace(critic=critic, critic_opt=opt), loss, jnp.mean(taken)

    def actor_step(state: MASACState, hp: HParams, batch: Transition):
        alpha = jnp.exp(state.log_alpha)
        q = q_values(state.critic, batch.obs, jax.nn.one_hot(batch.actions, a), batch.state)
        q_min = jnp.min(q, axis=0)  # [B, N, A]

        def loss_fn(params):
            pi = policy.distribution(params, batch.obs)
            per_agent = jnp.sum(pi.probs * (alpha[:, None] * pi.logits - q_min), -1)  # [B, N]
            return jnp.sum(jnp.mean(per_agent, 0)), pi.entropy()

        (loss, entropy), grads = jax.value_and_grad(loss_fn, has_aux=True)(state.actor)
        actor, opt = apply_updates(actor_optimizer, state.actor, state.actor_opt, grads, hp.lr)
        return state.replace(actor=actor, actor_opt=opt), loss, entropy

    def alpha_step(state: MASACState, hp: HParams, entropy: jax.Array):
        target_entropy = hp.knobs["target_entropy_ratio"] * math.log(a)
        loss, grad = jax.value_and_grad(temperature_loss)(state.log_alpha, entropy,
                                                           target_entropy)
        log_alpha, opt = apply_updates(alpha_optimizer, state.log_alpha, state.alpha_opt, grad,
                                       hp.lr)
        return state.replace(log_alpha=log_alpha, alpha_opt=opt), loss

    def gradient_update(state: MASACState, key: jax.Array, hp: HParams):
        k_batch, k_next = jax.random.split(key)
        batch = buffer_sample(state.buffer, k_batch, cfg.batch_size)
        state, critic_loss, q_mean = critic_step(state, hp, batch, k_next)
        state, actor_loss, entropy = actor_step(state, hp, batch)
        # the entropy of the policy the actor step started from, as in SAC
        state, alpha_loss = alpha_step(state, hp, entropy)
        state = state.replace(target_critic=soft_update(state.target_critic, state.critic, hp.tau),
                              updates=state.updates + 1)
        return state, {"critic_loss": critic_loss, "actor_loss": actor_loss,
                       "alpha_loss": alpha_loss, "alpha": jnp.mean(jnp.exp(state.log_alpha)),
                       "entropy": jnp.mean(entropy), "q_mean": q_mean}

    return Algorithm(init=init, act=act, observe=store,
                     update=gate_on_buffer(gradient_update, cfg.min_buffer),
                     world_state=world_state)
