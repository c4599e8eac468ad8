"""MADDPG: Multi-Agent Deep Deterministic Policy Gradient (Lowe, Wu, Tamar, Harb, Abbeel and
Mordatch 2017, "Multi-Agent Actor-Critic for Mixed Cooperative-Competitive Environments",
NeurIPS; paper ref. [37]), over the 7 discrete actions. Read top to bottom:

1. **Decentralised actors** ``pi_i(o_i)``: one MLP (two hidden layers of ``cfg.hidden``
   units, as MADDPG's two 64-unit layers and Table 2) shared by every AUV
   (``AlgoConfig.share_actor``, default), or one per AUV as in MADDPG, parameters stacked on a
   leading ``[N]`` axis and vmapped (``share_actor=False``). They output logits over the actions. MADDPG's own code handles MPE's
   discrete actions with a Gumbel-softmax relaxation of these logits; we use its straight-through
   form (:func:`jaxauv.algos.common.gumbel_softmax`, as DSBM does), so the critics always see
   one-hot actions, as stored in the buffer, while the gradient is the relaxed sample's.
   Exploration is DSBM's: Gumbel-max samples of the policy at ``gumbel_temperature``, replaced by
   a uniformly random action with a linearly decayed probability epsilon; evaluation is greedy.
2. **Centralised critics** ``Q_i(x, a_1..a_N)`` (Sec. 4.1): with ``AlgoConfig.share_critic``
   (default) one MLP for every ``Q_i`` whose input puts AUV ``i``'s observation and action
   first, the others after in cyclic order (parameter sharing as for the actor); without it
   one MLP per AUV over ``[x, one_hot(a_1)..one_hot(a_N)]`` in index order (MADDPG's
   ``q_input``), stacked on ``[N]``. ``x`` is ``AlgoConfig.critic_state``: every observation
   ``o_1..o_N`` (MADDPG's), the world state, or ``o_i`` and the world state
   (:func:`jaxauv.algos.common.critic_observations`). With ``AlgoConfig.critic_encoder=
   "mean_field"`` (an option; MADDPG concatenates) each critic reads the own ``(o_i, a_i)``
   beside the mean of one feature layer over the other AUVs
   (:class:`jaxauv.algos.common.MeanFieldCritic`, DSBM's critic structure).
3. **Critic loss** (Sec. 4.1): ``sum_i E[(Q_i(x, a) - y_i)^2]`` with
   ``y_i = r_i + gamma (1 - terminated) Q'_i(x', a'_1..a'_N)``, ``a'_k`` a straight-through
   Gumbel sample of the target actor ``pi'_k(o'_k)``. Truncated episodes bootstrap.
4. **Actor loss** (the multi-agent deterministic policy gradient of Sec. 4.1): for each ``i``,
   ``-E[Q_i(x, a_1..pi_i(o_i)..a_N)]`` with ``a_i`` the relaxed sample of the actor being trained
   and the other agents' actions from the batch, computed with the critic just updated (MADDPG's
   code runs its ``q_train`` then ``p_train``), plus ``cfg.logit_reg * mean(logits^2)``, the
   regulariser of MADDPG's code (``p_reg = reduce_mean(square(p))``, weight 1e-3).
5. **Targets** soft-updated, ``theta' <- tau theta + (1 - tau) theta'`` (Eq. 21).

With ``AlgoConfig.resample`` (an ablation, off by default) MADDPG takes DSBM's second critic
step of Dynamic-Switching Resampling: after the step on the batch D1, one more on D2, the half
of D1 with the highest team reward, toward the same targets
(:func:`jaxauv.algos.common.resample_top_half`).

Adam with per-network gradient clipping (``cfg.max_grad_norm``: each AUV's actor and critic
on its own); the learning rate, tau and ``logit_reg`` are traced :class:`HParams` leaves. Updates are skipped (``lax.cond``) until the buffer holds ``min_buffer``.

MATD3 (:mod:`jaxauv.algos.matd3`) and MADDPG-SAC (:mod:`jaxauv.algos.maddpg_sac`) build on the
pieces of this module: the networks, the centralised critic input, exploration, the critic and
actor steps and the gated update, all gathered in :class:`ActorCritic`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import flax.linen as nn
import jax
import jax.numpy as jnp
import optax
from flax import struct

from jaxauv.algos.common import (
    MLP,
    Algorithm,
    EnvSpec,
    HParams,
    OwnActions,
    PyTree,
    ReplayBuffer,
    Transition,
    apply_actors,
    apply_updates,
    buffer_init,
    buffer_sample,
    categorical_entropy,
    critic_actions,
    critic_observations,
    critic_state_dim,
    example_transition,
    explore_actions,
    factored_mean_field,
    flat_critic,
    gate_on_buffer,
    gumbel_softmax,
    init_actors,
    init_stacked,
    make_optimizer,
    needs_world_state,
    own_first_rows,
    resample_top_half,
    soft_update,
)
from jaxauv.algos.replay import store
from jaxauv.config import AlgoConfig

#: ``(critic params, obs [B, N, D], actions [B, N, A] or OwnActions, world state [B, W] or
#: None) -> Q [..., B, N]``
QFunction = Callable[[PyTree, jax.Array, jax.Array | OwnActions, jax.Array | None], jax.Array]


# ------------------------------------------------------------------------------ inputs
def policy_action_inputs(relaxed: jax.Array, taken: jax.Array) -> OwnActions:
    """The joint actions each critic sees in the actor update: critic ``i`` gets agent
    ``i``'s relaxed policy action (``relaxed [B, N, A]``) and the other agents' actions from
    the batch (``taken [B, N, A]``, one-hot)."""
    return OwnActions(own=relaxed, others=taken)


def td_target(batch: Transition, q_next: jax.Array, gamma: float) -> jax.Array:
    """``y = r + gamma (1 - terminated) q_next``: ``q_next [B, N]`` -> ``[B, N]``, no gradient."""
    return jax.lax.stop_gradient(
        batch.rewards + gamma * (1.0 - batch.terminated)[:, None] * q_next)


# ------------------------------------------------------------------------------ state
@struct.dataclass
class MADDPGState:
    """Everything MADDPG carries between steps (a pytree; vmappable; orbax-saveable)."""

    actor: PyTree  # stacked [N] actor parameters (one set with share_actor)
    critic: PyTree  # one critic with share_critic, else stacked [N] (MATD3: a leading [2])
    target_actor: PyTree
    target_critic: PyTree
    actor_opt: PyTree
    critic_opt: PyTree
    buffer: ReplayBuffer
    updates: jax.Array  # int32 [] gradient (critic) updates done


# ------------------------------------------------------------------------------ building blocks
@dataclasses.dataclass(frozen=True)
class ActorCritic:
    """MADDPG's networks and update steps for one configuration (shared with MATD3 and
    MADDPG-SAC). Every method is a pure function of its arguments; shapes as in the module
    docstring (``B`` batch, ``N`` agents, ``D`` observation size, ``A`` actions)."""

    cfg: AlgoConfig
    spec: EnvSpec
    total_steps: int

    @property
    def actor_net(self) -> MLP:
        return MLP((self.cfg.hidden, self.cfg.hidden), self.spec.num_actions)

    @property
    def critic_net(self) -> nn.Module:
        return flat_critic(self.cfg, self.spec, 1)

    @property
    def world_state(self) -> bool:
        """Whether the critics read world states (stored in the buffer)."""
        return needs_world_state(self.cfg.critic_state, self.spec)

    def optimizer(self, stacked: int) -> optax.GradientTransformation:
        """Adam with each of the ``stacked``-axis networks' gradients clipped on its own."""
        return make_optimizer(self.cfg.max_grad_norm, stacked)

    @property
    def actor_optimizer(self) -> optax.GradientTransformation:
        return self.optimizer(0 if self.cfg.share_actor else 1)

    def critic_optimizer(self, twin: bool = False) -> optax.GradientTransformation:
        return self.optimizer(int(twin) + (0 if self.cfg.share_critic else 1))

    # ---------------------------------------------------------------------------- networks
    def init_actor(self, key: jax.Array) -> PyTree:
        return init_actors(self.actor_net, key, self.spec.num_agents,
                           jnp.zeros((1, self.spec.obs_dim)), self.cfg.share_actor)

    def init_critic(self, key: jax.Array) -> PyTree:
        """Critic parameters stacked ``[N]``, or one set with ``share_critic``."""
        n, a = self.spec.num_agents, self.spec.num_actions
        example = jnp.zeros((1, critic_state_dim(self.spec, self.cfg.critic_state) + n * a))
        if self.cfg.share_critic:
            return self.critic_net.init(key, example)
        return init_stacked(self.critic_net, key, n, example)

    def init_state(self, key: jax.Array, twin: bool = False,
                   cls: type[MADDPGState] = MADDPGState, **extra: jax.Array) -> MADDPGState:
        """Fresh networks (targets = online), optimisers and an empty buffer, as a ``cls``
        (a subclass of :class:`MADDPGState` whose further fields are ``extra``); ``twin=True``
        stacks two independent critics per agent on a leading ``[2]`` axis (MATD3)."""
        k_actor, k_critic = jax.random.split(key)
        actor = self.init_actor(k_actor)
        critic = jax.vmap(self.init_critic)(jax.random.split(k_critic, 2)) if twin \
            else self.init_critic(k_critic)
        state_dim = self.spec.state_dim if self.world_state else None
        buffer = buffer_init(self.cfg.buffer_size, example_transition(
            self.spec.num_agents, self.spec.obs_dim, state_dim), self.spec)
        return cls(actor, critic, actor, critic, self.actor_optimizer.init(actor),
                   self.critic_optimizer(twin).init(critic), buffer, jnp.zeros((), jnp.int32),
                   **extra)

    def logits(self, params: PyTree, obs: jax.Array) -> jax.Array:
        """``obs [..., N, D]`` -> logits ``[..., N, A]`` (agent i's actor on o_i, or the shared
        actor on every o_i)."""
        return apply_actors(self.actor_net, params, obs, self.cfg.share_actor)

    def q(self, params: PyTree, obs: jax.Array, actions: jax.Array | OwnActions,
          state: jax.Array | None = None) -> jax.Array:
        """``Q_i(x, a)`` of all critics: ``obs [B, N, D]`` with ``actions [B, N, A]`` seen by
        every critic, or an :class:`OwnActions` whose own action differs per critic; ``state
        [B, W]`` the world state (for ``critic_state`` other than ``"observations"``). Returns
        ``[B, N]``: one network on critic ``i``'s input row (``share_critic``; a shared
        mean-field critic on every agent at once, :meth:`MeanFieldCritic.agents`), or critic
        ``i``'s own (params stacked ``[N]``) on it."""
        if factored_mean_field(self.cfg):
            own, others = actions if isinstance(actions, OwnActions) else (actions, actions)
            return self.critic_net.apply(params, obs, own, others, method="agents")[..., 0]
        own_first = own_first_rows(self.cfg)
        x = jnp.concatenate([critic_observations(obs, state, self.cfg.critic_state, own_first),
                             critic_actions(actions, own_first)], -1)  # [B, N, F]
        if self.cfg.share_critic:
            return self.critic_net.apply(params, x)[..., 0]
        return jax.vmap(self.critic_net.apply, in_axes=(0, 1), out_axes=1)(params, x)[..., 0]

    def relaxed_actions(self, key: jax.Array, logits: jax.Array) -> jax.Array:
        """Straight-through Gumbel-softmax sample ``[..., N, A]`` (one-hot forward value)."""
        return gumbel_softmax(key, logits, self.cfg.gumbel_temperature)

    # ---------------------------------------------------------------------------- acting
    def act(self, state: MADDPGState, obs: jax.Array, key: jax.Array, explore: bool,
            env_step: jax.Array) -> jax.Array:
        """``obs [E, N, D]`` -> int32 ``[E, N]``: greedy, or DSBM's exploration (Gumbel-max
        sample of the policy, epsilon-random with epsilon decayed linearly)."""
        logits = self.logits(state.actor, obs)
        if not explore:
            return jnp.argmax(logits, -1).astype(jnp.int32)
        return explore_actions(key, logits, env_step, self.cfg, self.total_steps)

    # ---------------------------------------------------------------------------- learning
    def sample(self, state: MADDPGState, key: jax.Array) -> Transition:
        return buffer_sample(state.buffer, key, self.cfg.batch_size)

    def critic_step(self, q_fn: QFunction, params: PyTree, opt_state: PyTree,
                    batch: Transition, y: jax.Array, lr: jax.Array, twin: bool = False
                    ) -> tuple[PyTree, PyTree, jax.Array, jax.Array]:
        """One Adam step on ``sum_i E[(Q_i(x, a) - y_i)^2]`` (summed over any leading axes of
        ``q_fn``'s output too, e.g. MATD3's twins). Returns ``(params, opt_state, loss, Q)``
        with ``Q [..., B, N]`` at the batch's actions; ``twin``: ``params`` carry a leading
        ``[2]`` (MATD3's twins, clipped one by one)."""
        taken = jax.nn.one_hot(batch.actions, self.spec.num_actions)

        def loss_fn(p):
            q = q_fn(p, batch.obs, taken, batch.state)
            return jnp.sum(jnp.mean(jnp.square(q - y), axis=-2)), q

        (loss, q), grads = jax.value_and_grad(loss_fn, has_aux=True)(params)
        params, opt_state = apply_updates(self.critic_optimizer(twin), params, opt_state,
                                          grads, lr)
        return params, opt_state, loss, q

    def actor_step(self, q_fn: Callable[[jax.Array, OwnActions, jax.Array | None], jax.Array],
                   params: PyTree, opt_state: PyTree, batch: Transition, key: jax.Array,
                   lr: jax.Array, entropy_weight: jax.Array | None = None,
                   logit_reg: jax.Array | float | None = None
                   ) -> tuple[PyTree, PyTree, jax.Array, jax.Array]:
        """One Adam step on ``-sum_i E[Q_i(x, a_1..pi_i(o_i)..a_N)] + logit_reg mean(logits^2)``
        ``[- sum_i entropy_weight_i E[H(pi_i(.|o_i))]]``. ``q_fn(obs, actions (OwnActions),
        state) -> [B, N]`` closes over the critic parameters; ``entropy_weight [N]`` adds the
        entropy bonus (MADDPG-SAC); ``logit_reg`` defaults to ``cfg.logit_reg``. Returns
        ``(params, opt_state, loss, logits [B, N, A])`` with the logits before the step."""
        logit_reg = self.cfg.logit_reg if logit_reg is None else logit_reg
        taken = jax.nn.one_hot(batch.actions, self.spec.num_actions)

        def loss_fn(p):
            logits = self.logits(p, batch.obs)
            q = q_fn(batch.obs, policy_action_inputs(self.relaxed_actions(key, logits), taken),
                     batch.state)
            loss = -jnp.sum(jnp.mean(q, 0)) + logit_reg * jnp.mean(jnp.square(logits))
            if entropy_weight is not None:
                loss -= jnp.sum(entropy_weight * jnp.mean(categorical_entropy(logits), 0))
            return loss, logits

        (loss, logits), grads = jax.value_and_grad(loss_fn, has_aux=True)(params)
        params, opt_state = apply_updates(self.actor_optimizer, params, opt_state, grads, lr)
        return params, opt_state, loss, logits

    def soft_update_targets(self, state: MADDPGState, tau: jax.Array) -> MADDPGState:
        return state.replace(target_actor=soft_update(state.target_actor, state.actor, tau),
                             target_critic=soft_update(state.target_critic, state.critic, tau))

# ------------------------------------------------------------------------------ MADDPG
def make_maddpg(cfg: AlgoConfig, spec: EnvSpec, total_steps: int) -> Algorithm:
    """Build MADDPG's pure functions (see :class:`jaxauv.algos.common.Algorithm`).

    Args:
        cfg: validated :class:`AlgoConfig`.
        spec: environment sizes.
        total_steps: vectorised env steps of the run (for the epsilon schedule).
    """
    ac = ActorCritic(cfg, spec, total_steps)

    def init(key: jax.Array, hp: HParams) -> MADDPGState:
        del hp
        return ac.init_state(key)

    def gradient_update(state: MADDPGState, key: jax.Array, hp: HParams):
        k_batch, k_next, k_actor = jax.random.split(key, 3)
        batch = ac.sample(state, k_batch)
        next_actions = ac.relaxed_actions(k_next, ac.logits(state.target_actor, batch.next_obs))
        y = td_target(batch, ac.q(state.target_critic, batch.next_obs, next_actions,
                                  batch.next_state), cfg.gamma)
        critic, critic_opt, critic_loss, q = ac.critic_step(ac.q, state.critic,
                                                            state.critic_opt, batch, y, hp.lr)
        extra = {}
        if cfg.resample:  # DSR: a second critic step on the top half of D1, same targets
            top, idx = resample_top_half(batch, cfg.team_reward)
            critic, critic_opt, extra["critic_loss_d2"], _ = ac.critic_step(
                ac.q, critic, critic_opt, top, y[idx], hp.lr)
        actor, actor_opt, actor_loss, _ = ac.actor_step(
            lambda obs, actions, world: ac.q(critic, obs, actions, world), state.actor,
            state.actor_opt, batch, k_actor, hp.lr, logit_reg=hp.knobs["logit_reg"])
        state = state.replace(actor=actor, critic=critic, actor_opt=actor_opt,
                              critic_opt=critic_opt, updates=state.updates + 1)
        return ac.soft_update_targets(state, hp.tau), {
            "critic_loss": critic_loss, "actor_loss": actor_loss, "q_mean": jnp.mean(q),
            **extra}

    return Algorithm(init=init, act=ac.act, observe=store,
                     update=gate_on_buffer(gradient_update, cfg.min_buffer),
                     world_state=ac.world_state)
