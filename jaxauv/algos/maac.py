"""MAAC: multi-actor-attention-critic over discrete actions.

Iqbal and Sha, "Actor-Attention-Critic for Multi-Agent Reinforcement Learning", ICML 2019
(Sec. 3.2-3.3, App. A; the details not in the text follow the authors' code,
github.com/shariqiqbal2810/MAAC). Read top to bottom:

1. **Actors** ``pi_i(a | o_i)``: MASAC's categorical soft policies
   (:class:`jaxauv.algos.masac.CategoricalPolicy`), with target copies ``pibar_i``.
   Exploration samples from ``pi_i``; evaluation takes the ``argmax``.
2. **Attention critic** (:class:`AttentionCritic`), for all agents at once:
   * encoders (one leaky-ReLU layer each): ``e_j = g_j(o_j, a_j)`` and ``s_i = g'_i(o_i)``
     (with ``critic_state="own_world"``: ``s_i = g'_i(o_i, world state)``), one set per agent
     (stacked ``[N]``, the authors' layout) or, with ``AlgoConfig.share_critic`` (default), one
     set for every agent (the egocentric ``o_i`` tells the agents apart);
   * ``cfg.attention_heads`` heads whose key ``W_k``, query ``W_q`` and value ``V`` projections
     are shared by all agents: agent ``i``'s query ``W_q s_i`` attends over the *other* agents'
     keys ``W_k e_j`` (``j != i``; :func:`attend`), weights ``softmax_j(e_j^T W_k^T W_q s_i /
     sqrt(d_k))``, and reads ``x_i = sum_j w_ij leaky_relu(V e_j)``;
   * a head ``f_i(s_i, x_i)`` (per agent, or shared with the encoders) outputs ``Q_i(o, (a, a_-i))`` for every own action ``a``
     (the discrete form of the paper's code: ``a_i`` itself only picks the output).
3. **Critic loss** (Eq. 7-8): ``sum_i E[(Q_i(o, a) - y_i)^2]``,
   ``y_i = r_i + gamma (1 - terminated) (Qbar_i(o', a') - alpha log pibar_i(a'_i | o'_i))``
   with ``a' ~ pibar(o')`` and the fixed temperature ``alpha = maac_temperature`` (a traced
   knob, ``HParams.knobs``); plus
   ``ATTENTION_REG`` times the squared attention logits, and the gradients of the shared
   attention parameters divided by ``N`` (they receive every agent's loss), as the authors'
   code does. Truncated episodes bootstrap.
4. **Actor loss** (Eq. 9-11, the soft policy gradient with the multi-agent advantage):
   all actions sampled from the current policies, ``a ~ pi(o)``, and
   ``sum_i E[log pi_i(a_i|o_i) (alpha log pi_i(a_i|o_i) - A_i(o, a))]`` with the gradient only
   through the first ``log pi_i``, where ``A_i(o, a) = Q_i(o, a) - sum_a' pi_i(a'|o_i)
   Q_i(o, (a', a_-i))`` (:func:`advantage`; the counterfactual baseline is exact: one critic
   pass gives ``Q_i`` for every own action); plus ``cfg.logit_reg`` times the squared logits
   (the authors' policy regulariser).
5. Critic update, then actor update, then soft updates (``hp.tau``) of both targets.

Where we adapt: the authors' input BatchNorm is left out (the observations are already
normalised), and the Table-2 hyperparameters (lr, tau, gamma, hidden, batch) are shared with the
other algorithms. Adam; the actors' gradients are clipped per network (each AUV's on its
own), the critic's as one network (its attention is shared by every agent; the authors' code
clips the whole critic at once). The learning rate and tau are traced :class:`HParams` leaves.
"""

from __future__ import annotations

import distrax
import flax.linen as nn
import jax
import jax.numpy as jnp
from flax import struct
from jax.scipy.special import entr

from jaxauv.algos.common import (
    Algorithm,
    EnvSpec,
    HParams,
    PyTree,
    ReplayBuffer,
    Transition,
    apply_updates,
    buffer_init,
    buffer_sample,
    example_transition,
    gate_on_buffer,
    make_optimizer,
    needs_world_state,
    soft_update,
)
from jaxauv.algos.masac import CategoricalPolicy
from jaxauv.algos.replay import store
from jaxauv.config import AlgoConfig

#: weight of the squared attention logits in the critic loss (the authors' code: 1e-3)
ATTENTION_REG = 1e-3


# ------------------------------------------------------------------------------ attention
def attend(queries: jax.Array, keys: jax.Array, values: jax.Array
           ) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Multi-head attention of every agent over the *other* agents (scaled dot product).

    Args:
        queries, keys, values: ``[..., N, H, d]`` (agent, head, feature).
    Returns:
        ``(x [..., N, H d], weights [..., H, N, N], logits [..., H, N, N])``: ``weights[h, i, j]``
        is agent ``i``'s weight on agent ``j`` (zero for ``j == i``, rows sum to one over the
        others); ``logits`` are the scaled scores, zero on the diagonal.
    """
    n = queries.shape[-3]
    others = ~jnp.eye(n, dtype=bool)
    logits = jnp.einsum("...ihd,...jhd->...hij", queries, keys) / jnp.sqrt(queries.shape[-1])
    weights = jax.nn.softmax(jnp.where(others, logits, -jnp.inf), axis=-1)
    x = jnp.einsum("...hij,...jhd->...ihd", weights, values)
    return x.reshape(*x.shape[:-2], -1), weights, jnp.where(others, logits, 0.0)


def advantage(q_all: jax.Array, probs: jax.Array) -> jax.Array:
    """The multi-agent advantage for every own action (Iqbal and Sha 2019, Eq. 10-11).

    ``A(a) = Q(a) - sum_a' pi(a') Q(a')``, so ``sum_a pi(a) A(a) = 0``.

    Args:
        q_all: ``[..., A]`` ``Q_i(o, (a, a_-i))`` for every own action ``a``; probs: ``[..., A]``.
    """
    return q_all - jnp.sum(probs * q_all, -1, keepdims=True)


# A Dense layer per agent: parameters stacked [N], applied along the agent axis -2.
_PerAgentDense = nn.vmap(nn.Dense, in_axes=-2, out_axes=-2, variable_axes={"params": 0},
                         split_rngs={"params": True})


class AttentionCritic(nn.Module):
    """``Q_i(o, (., a_-i))`` of all agents: ``(obs [B, N, D], actions one-hot [B, N, A],
    state [B, W] or None) -> (q [B, N, A], weights [B, H, N, N], logits [B, H, N, N])``.

    Parameters: ``sa_encoder``, ``s_encoder``, ``q_hidden``, ``q_out``, per agent (stacked
    ``[N]``) or, with ``shared``, one set for all; the ``attention`` projections are shared by
    all agents either way. With a world ``state`` the query encoder ``s_i`` reads
    ``[o_i, state]`` (``critic_state="own_world"``).
    """

    hidden: int
    heads: int
    num_actions: int
    shared: bool = False

    @nn.compact
    def __call__(self, obs: jax.Array, actions: jax.Array, state: jax.Array | None = None):
        dense = nn.Dense if self.shared else _PerAgentDense
        e = nn.leaky_relu(dense(self.hidden, name="sa_encoder")(
            jnp.concatenate([obs, actions], -1)))
        own = obs if state is None else jnp.concatenate(
            [obs, jnp.broadcast_to(state[..., None, :], (*obs.shape[:-1], state.shape[-1]))], -1)
        s = nn.leaky_relu(dense(self.hidden, name="s_encoder")(own))
        x, weights, logits = SharedAttention(self.heads, self.hidden // self.heads,
                                             name="attention")(e, s)
        h = nn.leaky_relu(dense(self.hidden, name="q_hidden")(jnp.concatenate([s, x], -1)))
        return dense(self.num_actions, name="q_out")(h), weights, logits


class SharedAttention(nn.Module):
    """Keys and values from the ``(o_j, a_j)`` encodings, queries from the ``o_i`` encodings,
    with projections shared across agents: ``(e [..., N, F], s [..., N, F]) ->`` :func:`attend`."""

    heads: int
    head_dim: int

    @nn.compact
    def __call__(self, e: jax.Array, s: jax.Array):
        shape = (self.heads, self.head_dim)
        keys = nn.DenseGeneral(shape, use_bias=False, name="key")(e)
        queries = nn.DenseGeneral(shape, use_bias=False, name="query")(s)
        values = nn.leaky_relu(nn.DenseGeneral(shape, name="value")(e))
        return attend(queries, keys, values)


# ------------------------------------------------------------------------------ state
@struct.dataclass
class MAACState:
    """Everything MAAC carries between steps (a pytree; vmappable; orbax-saveable)."""

    actor: dict  # stacked [N] actor parameters (one set with share_actor)
    critic: dict  # the attention critic (per-agent parts stacked [N] unless shared)
    target_actor: dict
    target_critic: dict
    actor_opt: tuple
    critic_opt: tuple
    buffer: ReplayBuffer
    updates: jax.Array  # int32 [] gradient updates done




def _taken(values: jax.Array, actions: jax.Array) -> jax.Array:
    """``values [..., A]`` at ``actions [...]``."""
    return jnp.take_along_axis(values, actions[..., None], -1)[..., 0]


def soft_target(rewards: jax.Array, terminated: jax.Array, q_next: jax.Array,
                next_actions: jax.Array, next_log_prob: jax.Array, gamma: float,
                alpha: jax.Array | float) -> jax.Array:
    """MAAC's critic target ``y_i = r_i + gamma (1 - terminated) (Qbar_i(o', a')[a'_i] -
    alpha log pibar_i(a'_i | o'_i))``: ``rewards [B, N]``, ``terminated [B]``, the target
    critic's values ``q_next [B, N, A]`` of the sampled ``next_actions [B, N]`` and their
    log-probabilities ``next_log_prob [B, N]``."""
    soft_next = _taken(q_next, next_actions) - alpha * next_log_prob
    return rewards + gamma * (1.0 - terminated)[:, None] * soft_next


def make_maac(cfg: AlgoConfig, spec: EnvSpec, total_steps: int) -> Algorithm:
    """Build MAAC's pure functions (see :class:`jaxauv.algos.common.Algorithm`).

    Args:
        cfg: validated :class:`AlgoConfig` (uses ``attention_heads``, ``maac_temperature``,
            ``logit_reg``).
        spec: environment sizes (at least 2 agents: each attends over the others).
        total_steps: unused (exploration is the policy's own entropy, no schedule).
    """
    del total_steps
    n, d, a = spec.num_agents, spec.obs_dim, spec.num_actions
    if n < 2:
        raise ValueError(f"MAAC needs at least 2 agents to attend over, got num_agents={n}")
    policy = CategoricalPolicy(cfg.hidden, a, cfg.share_actor)
    critic_net = AttentionCritic(cfg.hidden, cfg.attention_heads, a, cfg.share_critic)
    actor_optimizer = make_optimizer(cfg.max_grad_norm, 0 if cfg.share_actor else 1)
    critic_optimizer = make_optimizer(cfg.max_grad_norm)
    world_state = needs_world_state(cfg.critic_state, spec)

    # ---------------------------------------------------------------------------- interface
    def init(key: jax.Array, hp: HParams) -> MAACState:
        del hp
        k_actor, k_critic = jax.random.split(key)
        actor = policy.init(k_actor, n, d)
        example_state = jnp.zeros((1, spec.state_dim)) if world_state else None
        critic = critic_net.init(k_critic, jnp.zeros((1, n, d)), jnp.zeros((1, n, a)),
                                 example_state)
        return MAACState(actor, critic, actor, critic, actor_optimizer.init(actor),
                         critic_optimizer.init(critic),
                         buffer_init(cfg.buffer_size, example_transition(
                             n, d, spec.state_dim if world_state else None), spec),
                         jnp.zeros((), jnp.int32))

    def act(state: MAACState, obs: jax.Array, key: jax.Array, explore: bool,
            env_step: jax.Array) -> jax.Array:
        del env_step
        return policy.act(state.actor, obs, key, explore)


    def scale_shared(grads: PyTree) -> PyTree:
        """Divide the shared attention gradients by N (they sum every agent's loss)."""
        params = dict(grads["params"])
        params["attention"] = jax.tree.map(lambda g: g / n, params["attention"])
        return {**grads, "params": params}

    def critic_step(state: MAACState, hp: HParams, batch: Transition, key: jax.Array):
        alpha = hp.knobs["maac_temperature"]
        next_pi = policy.distribution(state.target_actor, batch.next_obs)
        next_actions = next_pi.sample(seed=key)  # a' ~ pibar(o')
        q_next, _, _ = critic_net.apply(state.target_critic, batch.next_obs,
                                        jax.nn.one_hot(next_actions, a), batch.next_state)
        y = jax.lax.stop_gradient(soft_target(batch.rewards, batch.terminated, q_next,
                                              next_actions, next_pi.log_prob(next_actions),
                                              cfg.gamma, alpha))

        def loss_fn(params):
            q_all, weights, logits = critic_net.apply(params, batch.obs,
                                                      jax.nn.one_hot(batch.actions, a),
                                                      batch.state)
            q = _taken(q_all, batch.actions)
            # mean over samples and the N - 1 others, summed over heads and agents
            reg = jnp.sum(jnp.mean(jnp.sum(jnp.square(logits), -1), 0)) / (n - 1)
            loss = jnp.sum(jnp.mean(jnp.square(q - y), 0)) + ATTENTION_REG * reg
            return loss, (q, weights)

        (loss, (q, weights)), grads = jax.value_and_grad(loss_fn, has_aux=True)(state.critic)
        critic, opt = apply_updates(critic_optimizer, state.critic, state.critic_opt,
                                    scale_shared(grads), hp.lr)
        attention_entropy = jnp.sum(entr(weights), -1).mean()
        return state.replace(critic=critic, critic_opt=opt), loss, jnp.mean(q), attention_entropy

    def actor_step(state: MAACState, hp: HParams, batch: Transition, key: jax.Array):
        alpha = hp.knobs["maac_temperature"]

        def loss_fn(params):
            logits = policy.logits(params, batch.obs)
            pi = distrax.Categorical(logits=logits)
            actions = jax.lax.stop_gradient(pi.sample(seed=key))  # a ~ pi(o), all agents
            q_all, _, _ = critic_net.apply(state.critic, batch.obs, jax.nn.one_hot(actions, a),
                                           batch.state)
            adv = _taken(advantage(q_all, pi.probs), actions)
            log_pi = pi.log_prob(actions)
            score = jax.lax.stop_gradient(alpha * log_pi - adv)
            loss = jnp.sum(jnp.mean(log_pi * score, 0))
            return loss + cfg.logit_reg * jnp.mean(jnp.square(logits)), pi.entropy()

        (loss, entropy), grads = jax.value_and_grad(loss_fn, has_aux=True)(state.actor)
        actor, opt = apply_updates(actor_optimizer, state.actor, state.actor_opt, grads, hp.lr)
        return state.replace(actor=actor, actor_opt=opt), loss, jnp.mean(entropy)

    def gradient_update(state: MAACState, key: jax.Array, hp: HParams):
        k_batch, k_next, k_actor = jax.random.split(key, 3)
        batch = buffer_sample(state.buffer, k_batch, cfg.batch_size)
        state, critic_loss, q_mean, attention_entropy = critic_step(state, hp, batch, k_next)
        state, actor_loss, entropy = actor_step(state, hp, batch, k_actor)
        state = state.replace(
            target_actor=soft_update(state.target_actor, state.actor, hp.tau),
            target_critic=soft_update(state.target_critic, state.critic, hp.tau),
            updates=state.updates + 1)
        return state, {"critic_loss": critic_loss, "actor_loss": actor_loss, "entropy": entropy,
                       "attention_entropy": attention_entropy, "q_mean": q_mean}

    return Algorithm(init=init, act=act, observe=store,
                     update=gate_on_buffer(gradient_update, cfg.min_buffer),
                     world_state=world_state)

