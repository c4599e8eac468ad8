"""MAPPO: multi-agent PPO with a centralised value function (Yu et al. 2022, "The Surprising
Effectiveness of PPO in Cooperative Multi-Agent Games", NeurIPS Datasets and Benchmarks).

The feed-forward MAPPO of the paper (its MLP variant; rMAPPO's GRU is left out, as for every
other algorithm here), read top to bottom:

1. **Parameter sharing.** One actor and one critic serve all AUVs, as Yu et al. do for agents
   of one type. The AUVs here have heterogeneous attributes (speed, energy, sonar) but these
   are drawn afresh per AUV at every reset, so an agent index carries no fixed type: a priori
   the agents are exchangeable and share one observation layout, which is Yu et al.'s
   homogeneous case, with ``N`` times the samples per network. Each network also gets the
   one-hot agent index ("agent indication", Terry et al. 2020), so the critic knows which
   block of the global state is its own and the policy may still differ per AUV.
2. **Actor** ``pi(a | o_i, i)``: categorical over the 7 actions (logits ``[..., N, A]``).
   Exploration samples from it; evaluation is greedy (``argmax``).
3. **Centralised critic** ``V(s_i)`` per agent with an *agent-specific global state* (Yu et
   al.'s "AS" choice, the one they recommend: a global state plus agent-specific features):
   ``s_i = [o_i, g, one_hot(i)]``, agent ``i``'s own observation first and its index last.
   The global part ``g`` (the same for everyone) is chosen by ``AlgoConfig.critic_state``:
   ``"world"`` (default) is their "EP" state, the environment's true world state
   (:mod:`jaxauv.env.world_state`: positions, velocities, energy and formation of every
   vehicle, ``W`` values; 168 against 2,004 on 12v4), as JaxMARL's environments offer it for
   MAPPO; ``"observations"`` is their "CL" state, the concatenation of all agents'
   observations ``o_1 ... o_N`` (``N D`` values). The critic is evaluated in factored form
   (:func:`centralised_value`): the shared block passes the first layer once per sample, not
   once per agent.
4. **Networks** as Yu et al.'s reference code (``MLPBase``): LayerNorm of the inputs (feature
   normalisation), two ``hidden``-unit ReLU layers each followed by LayerNorm, zero biases and
   layer gains ``sqrt 2`` (hidden), 0.01 (actor output: the initial policy is near uniform)
   and 1 (critic output). Adaptation: their orthogonal initialisation is replaced by Gaussian
   weights of variance ``gain^2 / fan_in`` (the same scale per unit): the orthogonal
   initialiser's QR runs through LAPACK, and several of them in a program ``vmap``-ped over
   sweep members deadlock this CPU jaxlib (observed with 2 seeds; see :func:`kernel_init`).
5. **Rollout storage.** ``observe`` writes each vectorised step into ``[T, E, ...]`` arrays at
   a write index that wraps every ``T = rollout_length`` steps; the trainer calls ``update``
   exactly once after each rollout's last ``observe``. ``observe`` also stores the behaviour
   log-probabilities of the actions: the policy it evaluates is the one ``act`` just sampled
   from, on the same observations, so under one ``jit`` XLA computes it once for both. The
   parameters have not changed since the rollout was collected, so ``update`` computes the
   values ``V(obs_t)`` in one batched pass, and takes ``V(next_obs_t)`` from them
   (:func:`bootstrap_values`): the critic runs again only on the final observations of
   truncated episodes and on the rollout's last next observation.
6. **GAE** (Schulman et al. 2016) over the rollout, per agent on its own reward:
   ``delta_t = r_t + gamma (1 - terminated_t) V(next_obs_t) - V(obs_t)``,
   ``A_t = delta_t + gamma lambda (1 - done_t) A_{t+1}`` (a reverse ``lax.scan``); the recursion
   is cut at episode ends (the next stored obs is a reset) while truncated steps still
   bootstrap from ``V`` of the final observation. Value targets ``R_t = A_t + V(obs_t)``.
7. **ValueNorm** (Yu et al. Sec. 4, App.): the critic predicts normalised values; stored
   predictions are denormalised for GAE, the statistics are then updated with the rollout's
   targets and the critic regresses the normalised targets. Adaptation: Yu et al. keep
   debiased exponential averages of the mean and mean square with ``beta = 0.99999`` per
   minibatch, so after ``k`` minibatches the oldest one weighs ``beta^k`` (0.94 after the
   6000 of the ``small`` budget) of the newest: nearly the plain mean of all targets seen.
   We keep that plain running mean and variance exactly (Chan et al.'s parallel merge),
   updated once per rollout. The variance is floored at ``1e-2`` as in their code.
8. **Losses**: the clipped surrogate (``clip_eps``) with advantages normalised over the rollout
   and the entropy bonus ``ppo_entropy_coef``; the clipped value loss (``value_clip_eps``,
   ``max`` of clipped and unclipped Huber losses, Huber delta 10 as in their code).
   ``ppo_epochs`` epochs of ``num_minibatches`` shuffled minibatches over the ``T * E`` samples
   (each with all ``N`` agents), all inside ``lax.scan``; separate Adam optimisers for actor
   and critic with global-norm clipping ``max_grad_norm`` (each is one network) and the traced
   ``hp.lr`` (``hp.tau`` is unused: PPO has no target networks); the entropy coefficient and
   the clipping range are traced knobs too (``hp.knobs``).

Shapes: ``T`` rollout length, ``E`` environments, ``N`` agents, ``D`` observation size, ``A``
actions, ``S = T * E`` samples, ``B = S / num_minibatches``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import distrax
import flax.linen as nn
import jax
import jax.numpy as jnp
import optax
from flax import struct

from jaxauv.algos.common import (
    Algorithm,
    EnvSpec,
    HParams,
    Transition,
    apply_updates,
    example_transition,
    make_optimizer,
)
from jaxauv.config import AlgoConfig

HUBER_DELTA = 10.0  # Yu et al.'s value loss: Huber with delta 10 (quadratic for |error| < 10)
VAR_FLOOR = 1e-2  # ValueNorm's floor on the running variance (Yu et al.'s code)
ADV_EPS = 1e-5  # advantage normalisation: (A - mean) / (std + eps)


def kernel_init(gain: float) -> nn.initializers.Initializer:
    """Dense kernels of per-unit scale ``gain`` like Yu et al.'s orthogonal ones, without QR
    (whose LAPACK calls deadlock under ``vmap`` over sweep members on the CPU backend)."""
    return nn.initializers.variance_scaling(gain**2, "fan_in", "normal")


# ------------------------------------------------------------------------------ mechanisms
def clipped_surrogate(logp: jax.Array, old_logp: jax.Array, advantages: jax.Array,
                      clip_eps: float) -> jax.Array:
    """PPO's clipped objective per sample (to be maximised), any shape:
    ``min(rho A, clip(rho, 1 - eps, 1 + eps) A)`` with ``rho = exp(logp - old_logp)``."""
    ratio = jnp.exp(logp - old_logp)
    return jnp.minimum(ratio * advantages,
                       jnp.clip(ratio, 1.0 - clip_eps, 1.0 + clip_eps) * advantages)


def clipped_value_loss(values: jax.Array, old_values: jax.Array, targets: jax.Array,
                       clip_eps: float) -> jax.Array:
    """Yu et al.'s clipped value loss per sample: ``max(L(V), L(V_old + clip(V - V_old, +-eps)))``
    with ``L`` the Huber loss (delta 10) to ``targets``; all arrays the same shape."""
    clipped = old_values + jnp.clip(values - old_values, -clip_eps, clip_eps)
    return jnp.maximum(optax.huber_loss(values, targets, delta=HUBER_DELTA),
                       optax.huber_loss(clipped, targets, delta=HUBER_DELTA))


def gae(rewards: jax.Array, values: jax.Array, next_values: jax.Array, terminated: jax.Array,
        done: jax.Array, gamma: float, lam: float) -> tuple[jax.Array, jax.Array]:
    """Generalised advantage estimates over a rollout (time on the leading axis).

    Args:
        rewards, values, next_values: ``[T, ...]``; ``next_values[t] = V(next_obs_t)`` (the
            final observation at episode ends).
        terminated, done: ``[T, ...]`` or broadcastable to it: the bootstrap mask and the cut of
            the recursion (episode end: ``t + 1`` is another episode).
    Returns:
        ``(advantages, returns)``, both ``[T, ...]``; ``returns = advantages + values``.
    """
    deltas = rewards + gamma * (1.0 - terminated) * next_values - values
    carry_on = jnp.broadcast_to(gamma * lam * (1.0 - done), deltas.shape)

    def step(next_adv, x):
        delta, c = x
        adv = delta + c * next_adv
        return adv, adv

    _, advantages = jax.lax.scan(step, jnp.zeros_like(deltas[0]), (deltas, carry_on),
                                 reverse=True)
    return advantages, advantages + values


@struct.dataclass
class ValueNorm:
    """Running statistics of the value targets (float32 scalars; count 0 = identity)."""

    mean: jax.Array
    var: jax.Array
    count: jax.Array


def value_norm_init() -> ValueNorm:
    return ValueNorm(jnp.zeros(()), jnp.ones(()), jnp.zeros(()))


def value_norm_update(stats: ValueNorm, x: jax.Array) -> ValueNorm:
    """Merge the mean and (population) variance of all entries of ``x`` into ``stats``."""
    n = jnp.float32(x.size)
    mean, var = jnp.mean(x), jnp.var(x)
    total = stats.count + n
    delta = mean - stats.mean
    new_mean = stats.mean + delta * n / total
    m2 = stats.var * stats.count + var * n + jnp.square(delta) * stats.count * n / total
    return ValueNorm(new_mean, m2 / total, total)


def normalize(stats: ValueNorm, x: jax.Array) -> jax.Array:
    return (x - stats.mean) / jnp.sqrt(jnp.maximum(stats.var, VAR_FLOOR))


def denormalize(stats: ValueNorm, x: jax.Array) -> jax.Array:
    return x * jnp.sqrt(jnp.maximum(stats.var, VAR_FLOOR)) + stats.mean


# ------------------------------------------------------------------------------ networks
class PPONet(nn.Module):
    """Yu et al.'s MLP base plus a linear head: ``[..., in] -> [..., out]``."""

    hidden: int
    out: int
    out_gain: float

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        x = nn.LayerNorm()(x)  # feature normalisation of the inputs
        for _ in range(2):
            x = nn.Dense(self.hidden, kernel_init=kernel_init(math.sqrt(2.0)))(x)
            x = nn.LayerNorm()(nn.relu(x))
        return nn.Dense(self.out, kernel_init=kernel_init(self.out_gain))(x)


def actor_inputs(obs: jax.Array) -> jax.Array:
    """``[..., N, D] -> [..., N, D + N]``: own observation and one-hot index."""
    n = obs.shape[-2]
    return jnp.concatenate([obs, jnp.broadcast_to(jnp.eye(n), (*obs.shape[:-1], n))], -1)


def global_block(obs: jax.Array, world: jax.Array | None) -> jax.Array:
    """The global part ``g`` of ``s_i``: ``world [..., W]``, or with ``world=None`` every
    agent's observation ``obs [..., N, D]`` flattened to ``[..., N D]``."""
    return obs.reshape(*obs.shape[:-2], -1) if world is None else world


def critic_inputs(obs: jax.Array, world: jax.Array | None = None) -> jax.Array:
    """``[..., N, D] -> [..., N, D + G + N]``: the agent-specific global state
    ``s_i = [o_i, g, one_hot(i)]`` with ``g`` of :func:`global_block`."""
    n = obs.shape[-2]
    g = global_block(obs, world)
    shared = jnp.broadcast_to(g[..., None, :], (*obs.shape[:-1], g.shape[-1]))
    return jnp.concatenate([obs, shared, jnp.broadcast_to(jnp.eye(n), (*obs.shape[:-1], n))],
                           -1)


def factored_apply(net: PPONet, params: dict, obs: jax.Array,
                   shared: jax.Array | None = None) -> jax.Array:
    """``net.apply(params, [o_i, g, one_hot(i)])`` for every agent ``i`` without building those
    inputs: the input LayerNorm and the first Dense layer are linear in the input pieces, so
    each piece is multiplied by its own kernel rows (the one-hot picks agent ``i``'s row) and
    the LayerNorm's statistics are summed piece by piece. The shared block ``g`` (``None``: no
    shared block, the actor's ``[o_i, one_hot(i)]``) passes the first layer once per sample
    instead of once per agent (12v4 critic: 2,004 of its 2,183 inputs). The same function up to
    float32 round-off (tested against the direct form).

    Args:
        net: a :class:`PPONet`; params: its parameters; obs: ``[..., N, D]``;
        shared: ``[..., G]`` or ``None``.
    Returns:
        ``[..., N, net.out]``.
    """
    p = params["params"]
    n, d = obs.shape[-2:]
    norm, first = p["LayerNorm_0"], p["Dense_0"]
    kernel = norm["scale"][:, None] * first["kernel"]  # LayerNorm's scale folded in
    end = kernel.shape[0] - n  # where the one-hot rows start
    # s_i @ kernel, piece by piece: own o_i, the shared block, one_hot(i)
    mixed = obs @ kernel[:d] + kernel[end:]
    total = obs.sum(-1) + 1.0  # one_hot adds 1 to the sum and to the sum of squares
    total_sq = jnp.square(obs).sum(-1) + 1.0
    if shared is not None:
        mixed = mixed + (shared @ kernel[d:end])[..., None, :]
        total = total + shared.sum(-1)[..., None]
        total_sq = total_sq + jnp.square(shared).sum(-1)[..., None]
    # LayerNorm statistics of the whole input (flax: var = E[x^2] - E[x]^2, eps 1e-6)
    mean = total / kernel.shape[0]
    var = jnp.maximum(total_sq / kernel.shape[0] - jnp.square(mean), 0.0)
    x = ((mixed - mean[..., None] * kernel.sum(0)) * jax.lax.rsqrt(var + 1e-6)[..., None]
         + norm["bias"] @ first["kernel"] + first["bias"])
    x = nn.LayerNorm().apply({"params": p["LayerNorm_1"]}, nn.relu(x))
    x = nn.Dense(net.hidden).apply({"params": p["Dense_1"]}, x)
    x = nn.LayerNorm().apply({"params": p["LayerNorm_2"]}, nn.relu(x))
    return nn.Dense(net.out).apply({"params": p["Dense_2"]}, x)


def centralised_value(net: PPONet, params: dict, obs: jax.Array,
                      world: jax.Array | None = None) -> jax.Array:
    """The critic on ``critic_inputs(obs, world)`` in factored form (:func:`factored_apply`
    with the global block ``g`` of :func:`global_block` shared): ``[..., N, net.out]``."""
    return factored_apply(net, params, obs, global_block(obs, world))


def bootstrap_values(values: jax.Array, value_of: Callable[[jax.Array], jax.Array],
                     truncated: jax.Array, max_truncations: int) -> jax.Array:
    """``V(next_obs_t)`` for a rollout, from the values of its own observations.

    The next observation of step ``t`` is the observation of step ``t + 1`` unless the episode
    ended at ``t``; then it is the final observation. After a termination its value is
    multiplied by 0 in GAE, so only steps that were truncated and the rollout's last step need
    the critic again: at most ``max_truncations`` truncated steps before the last one per
    environment (fixed-length episodes truncate once every ``episode_length`` steps).

    Args:
        values: ``[T, E, N]`` ``V(obs_t)``.
        value_of: ``(steps int32 [K, E]) -> [K, E, N]``, the critic on the next observations
            of those steps (environment ``e``'s step ``steps[k, e]``).
        truncated: ``[T, E]`` bool.
        max_truncations: static bound on the truncated steps among the first ``T - 1`` of an
            environment; more would be missed, so it must hold.
    Returns:
        ``[T, E, N]``: ``V(obs_{t+1})``, or the critic on step ``t``'s next observation where
        ``t`` was truncated or is the last step (and ``V(obs_{t+1})`` after a termination, where
        GAE ignores it).
    """
    t_len = values.shape[0]
    last = jnp.full((1, values.shape[1]), t_len - 1, jnp.int32)
    # the truncated steps before the last, padded with the last step (which is needed anyway;
    # its duplicates carry the same value, so the scatter's order does not matter)
    found = jax.vmap(lambda col: jnp.nonzero(col, size=max_truncations, fill_value=t_len - 1)[0],
                     in_axes=1, out_axes=1)(truncated[:-1]).astype(jnp.int32)
    steps = jnp.concatenate([found, last], 0)  # [K + 1, E]
    shifted = jnp.concatenate([values[1:], jnp.zeros_like(values[:1])], 0)
    envs = jnp.broadcast_to(jnp.arange(values.shape[1]), steps.shape)
    return shifted.at[steps, envs].set(value_of(steps))


# ------------------------------------------------------------------------------ state
@struct.dataclass
class MAPPOState:
    """Everything MAPPO carries between steps (a pytree; vmappable; orbax-saveable)."""

    actor: dict  # shared actor parameters
    critic: dict  # shared critic parameters (predicts normalised values)
    actor_opt: tuple
    critic_opt: tuple
    value_norm: ValueNorm
    rollout: Transition  # leaves [T, E, ...]
    behaviour_logp: jax.Array  # [T, E, N] log pi(a_t | o_t) of the policy that acted
    index: jax.Array  # int32 [] next write position in the rollout
    updates: jax.Array  # int32 [] PPO updates done


class Batch(struct.PyTreeNode):
    """The flattened rollout a PPO update trains on (leaves ``[S, ...]``)."""

    obs: jax.Array  # [S, N, D]
    world: jax.Array | None  # [S, W] world states (critic_state="world"), else None
    actions: jax.Array  # [S, N]
    old_logp: jax.Array  # [S, N]
    old_values: jax.Array  # [S, N] normalised predictions of the behaviour critic
    advantages: jax.Array  # [S, N] normalised
    targets: jax.Array  # [S, N] normalised value targets


METRICS = ("critic_loss", "actor_loss", "entropy", "clip_fraction", "approx_kl")


def make_mappo(cfg: AlgoConfig, spec: EnvSpec, total_steps: int, *, num_envs: int,
               rollout_length: int) -> Algorithm:
    """Build MAPPO's pure functions (see :class:`jaxauv.algos.common.Algorithm`).

    Args:
        cfg: validated :class:`AlgoConfig`.
        spec: environment sizes.
        total_steps: vectorised env steps of the run (unused: no schedules, as Yu et al.'s
            default constant learning rate).
        num_envs: ``E``, environments per vectorised step.
        rollout_length: ``T``, vectorised steps per rollout (the trainer's ``update_every``).
    """
    del total_steps
    n, d, a = spec.num_agents, spec.obs_dim, spec.num_actions
    samples = num_envs * rollout_length
    if samples % cfg.num_minibatches:
        raise ValueError(f"num_envs * rollout_length = {samples} must be divisible by "
                         f"num_minibatches = {cfg.num_minibatches}")
    actor_net = PPONet(cfg.hidden, a, 0.01)
    critic_net = PPONet(cfg.hidden, 1, 1.0)
    optimizer = make_optimizer(cfg.max_grad_norm)
    norm = normalize if cfg.value_norm else (lambda stats, x: x)
    denorm = denormalize if cfg.value_norm else (lambda stats, x: x)

    def policy(params, obs):
        """``obs [..., N, D]`` -> categorical over ``[..., N]`` agents' actions."""
        return distrax.Categorical(logits=factored_apply(actor_net, params, obs))

    world_states = cfg.critic_state == "world"
    if world_states and spec.state_dim < 1:
        raise ValueError("critic_state='world' needs the environment's world-state size "
                         "(EnvSpec.state_dim)")
    state_dim = spec.state_dim if world_states else None
    # truncated steps among a rollout's first T - 1 per environment: at most one every
    # episode_length steps (unknown length: any step may be one)
    max_truncations = rollout_length - 1 if spec.episode_length < 1 else min(
        rollout_length - 1, -(-(rollout_length - 1) // spec.episode_length))

    def value(params, obs, world):
        """``obs [..., N, D]``, ``world [..., W]`` or None -> normalised ``V(s_i)`` ``[..., N]``."""
        return centralised_value(critic_net, params, obs, world)[..., 0]

    # ---------------------------------------------------------------------------- interface
    def init(key: jax.Array, hp: HParams) -> MAPPOState:
        del hp
        k_actor, k_critic = jax.random.split(key)
        actor = actor_net.init(k_actor, actor_inputs(jnp.zeros((1, n, d))))
        world = None if state_dim is None else jnp.zeros((1, state_dim))
        critic = critic_net.init(k_critic, critic_inputs(jnp.zeros((1, n, d)), world))
        rollout = jax.tree.map(lambda x: jnp.zeros((rollout_length, num_envs, *x.shape), x.dtype),
                               example_transition(n, d, state_dim))
        return MAPPOState(actor, critic, optimizer.init(actor), optimizer.init(critic),
                          value_norm_init(), rollout,
                          jnp.zeros((rollout_length, num_envs, n)), jnp.zeros((), jnp.int32),
                          jnp.zeros((), jnp.int32))

    def act(state: MAPPOState, obs: jax.Array, key: jax.Array, explore: bool,
            env_step: jax.Array) -> jax.Array:
        del env_step
        dist = policy(state.actor, obs)
        actions = dist.sample(seed=key) if explore else dist.mode()
        return actions.astype(jnp.int32)

    def observe(state: MAPPOState, items: Transition) -> MAPPOState:
        rollout = jax.tree.map(lambda store, x: store.at[state.index].set(x), state.rollout,
                               items)
        logp = policy(state.actor, items.obs).log_prob(items.actions)
        return state.replace(rollout=rollout,
                             behaviour_logp=state.behaviour_logp.at[state.index].set(logp),
                             index=(state.index + 1) % rollout_length)

    def prepare(state: MAPPOState) -> tuple[ValueNorm, Batch]:
        """Behaviour values, GAE, new ValueNorm statistics, flattened batch."""
        roll = state.rollout
        old_values = value(state.critic, roll.obs, roll.state)  # [T, E, N]

        def next_value(steps):  # [K, E] -> the critic on those steps' next observations
            envs = jnp.arange(num_envs)
            world = None if roll.next_state is None else roll.next_state[steps, envs]
            return value(state.critic, roll.next_obs[steps, envs], world)

        truncated = (roll.done > 0.5) & (roll.terminated < 0.5)
        next_values = bootstrap_values(old_values, next_value, truncated, max_truncations)
        advantages, returns = gae(roll.rewards, denorm(state.value_norm, old_values),
                                  denorm(state.value_norm, next_values),
                                  roll.terminated[..., None], roll.done[..., None], cfg.gamma,
                                  cfg.gae_lambda)
        stats = value_norm_update(state.value_norm, returns) if cfg.value_norm \
            else state.value_norm
        advantages = (advantages - advantages.mean()) / (advantages.std() + ADV_EPS)
        batch = Batch(roll.obs, roll.state, roll.actions, state.behaviour_logp, old_values,
                      advantages, norm(stats, returns))
        return stats, jax.tree.map(lambda x: x.reshape(samples, *x.shape[2:]), batch)

    def actor_loss_fn(params, b: Batch, hp: HParams):
        clip_eps = hp.knobs["clip_eps"]
        dist = policy(params, b.obs)
        logp = dist.log_prob(b.actions)
        surrogate = -jnp.mean(clipped_surrogate(logp, b.old_logp, b.advantages, clip_eps))
        entropy = jnp.mean(dist.entropy())
        log_ratio = logp - b.old_logp
        stats = {"actor_loss": surrogate, "entropy": entropy,
                 "clip_fraction": jnp.mean(jnp.abs(jnp.exp(log_ratio) - 1.0) > clip_eps),
                 # Schulman's unbiased, non-negative estimator of KL(old || new)
                 "approx_kl": jnp.mean(jnp.expm1(log_ratio) - log_ratio)}
        return surrogate - hp.knobs["ppo_entropy_coef"] * entropy, stats

    def critic_loss_fn(params, b: Batch):
        return jnp.mean(clipped_value_loss(value(params, b.obs, b.world), b.old_values,
                                           b.targets, cfg.value_clip_eps))

    def update(state: MAPPOState, key: jax.Array, hp: HParams):
        stats, batch = prepare(state)

        def minibatch(nets, idx):
            actor, critic, actor_opt, critic_opt = nets
            b = jax.tree.map(lambda x: x[idx], batch)
            (_, metrics), a_grads = jax.value_and_grad(actor_loss_fn, has_aux=True)(actor, b, hp)
            critic_loss, c_grads = jax.value_and_grad(critic_loss_fn)(critic, b)
            actor, actor_opt = apply_updates(optimizer, actor, actor_opt, a_grads, hp.lr)
            critic, critic_opt = apply_updates(optimizer, critic, critic_opt, c_grads, hp.lr)
            return (actor, critic, actor_opt, critic_opt), {**metrics, "critic_loss": critic_loss}

        def epoch(nets, k):
            order = jax.random.permutation(k, samples).reshape(cfg.num_minibatches, -1)
            return jax.lax.scan(minibatch, nets, order)

        nets = (state.actor, state.critic, state.actor_opt, state.critic_opt)
        (actor, critic, actor_opt, critic_opt), metrics = jax.lax.scan(
            epoch, nets, jax.random.split(key, cfg.ppo_epochs))
        state = state.replace(actor=actor, critic=critic, actor_opt=actor_opt,
                              critic_opt=critic_opt, value_norm=stats, updates=state.updates + 1)
        return state, {name: jnp.mean(metrics[name]).astype(jnp.float32) for name in METRICS}

    return Algorithm(init=init, act=act, observe=observe, update=update,
                     world_state=world_states)
