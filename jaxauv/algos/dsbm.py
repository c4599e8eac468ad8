"""DSBM: Dynamic-Switching-Based MARL (paper Sec. V-C, Eq. 15-23 and 50, Algorithm 3).

A MADDPG-style actor-critic over the 7 discrete actions, read top to bottom:

1. **Actors** ``pi_i(o_i)``: one MLP (Table 2: 64 hidden units) shared by every AUV
   (``AlgoConfig.share_actor``, default), or one per AUV, parameters stacked on a leading
   ``[N]`` axis and vmapped (``share_actor=False``, the paper's ``pi_i``); ``share_critic``
   likewise gives every ``Q_i`` one head, still fed its own ``m1``, ``m2``.
   They output logits over the actions; the deterministic
   policy gradient of Eq. 23 flows through a straight-through Gumbel-softmax sample.
   Exploration (Algorithm 3 line 9, the noise N_t): actions are sampled from the policy by
   Gumbel-max at ``gumbel_temperature``, and replaced by a uniformly random action with
   probability epsilon, decayed linearly from ``eps_start`` to ``eps_end`` over
   ``explore_fraction`` of the run. Evaluation is greedy (``argmax`` of the logits).
2. **Dynamic-Switching Attention critics** ``Q_i(o, a)`` (Eq. 15-20), one per AUV, stacked too.
   For each sample and each critic ``i``:
   * the best AUV of the round is the one with the highest reward (Eq. 15) *before* the action,
     so the critic's inputs do not carry the outcome of ``a``: by default
     (``AlgoConfig.best_auv="measured"``) minus each AUV's own measured distance error (from its
     observation's sonar echo, an input every critic has); ``"previous"`` ranks by the reward of
     the sample's previous step instead (from true positions, an input no other critic has: a
     privileged ablation); ``"outcome"`` uses the sample's own post-step reward, Eq. 15 read
     literally, as an ablation (:func:`selection_rewards`);
   * the selected set ``AUV_ad`` has the fixed size 3 so shapes are static: ``[i, best, one
     random]`` when ``i`` is not the best, ``[i, two random]`` when it is (Eq. 16: the random ones
     come from ``R*``, the AUVs other than the best, and never repeat ``i``); ``i``'s own
     ``(o_i, a_i)`` is always slot 0. A slot with no candidate left (a critic scope of fewer
     than 3 AUVs) is zeroed and flagged invalid;
   * ``m1`` (Eq. 18) concatenates the selected ``(o_k, one_hot(a_k))`` plus an ``i is best`` flag
     and the slot-valid flags; ``m2`` (Eq. 19) is ``sum_k omega_k f(o_k, a_k)`` over the remaining
     AUVs ``AUV_ord`` (Eq. 17), with ``f`` one learned ReLU layer and ``omega`` from Eq. 50
     (:func:`attention_weights`). Eq. 19 writes ``f`` without a critic index, so by default one
     ``f`` serves every critic and each AUV's features are computed once per sample
     (``AlgoConfig.feature_map="shared"``); ``"per_critic"`` gives each ``Q_i`` its own ``f``,
     which costs N times more (``N^2`` feature maps per sample);
   * ``Q_i = MLP(m1, m2)`` with three layers (Eq. 20).
   ``AlgoConfig.attention=False`` is the ablation without it (:func:`static_selection`).
   The AUVs a critic may draw from form its *scope* (:func:`jaxauv.hierarchy.critic_mask` of the
   sample's ``Transition.formation``): every alive AUV, as Eq. 15-20 are written, or with
   ``AlgoConfig.critic_scope="local"`` the alive AUVs of its own formation (HSARL: one local
   controller). The formation travels with the sample, so after an HSARL re-plan the critics
   follow the formations of the step they learn from.
3. **Shared critic loss** (Eq. 22): ``sum_i E[(Q_i(o, a) - y_i)^2]`` with
   ``y_i = r_i + gamma (1 - terminated) Q^target_i(o', a')``, ``a'`` a Gumbel sample of the target
   actors, the selected sets for ``o'`` ranked by the sample's reward (the reward just before
   ``a'``; with ``best_auv="outcome"`` the sets of ``o`` are reused). Truncated episodes
   bootstrap.
4. **Dynamic-Switching Resampling**: every update draws ``D1`` (``batch_size`` samples) uniformly,
   updates the critics on it, then updates them again on ``D2``, the half of ``D1`` with the
   highest team reward (mean or sum over AUVs). The actors are then updated on ``D1``
   (Eq. 23) and all targets soft-updated (Eq. 21).

Adam with gradient clipping per network (each stacked actor or critic head on its own, the
shared feature map as one); the learning rate, tau and ``logit_reg`` are traced
:class:`HParams` leaves.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp
from flax import struct

from jaxauv.algos.common import (
    MLP,
    Algorithm,
    EnvSpec,
    HParams,
    ReplayBuffer,
    Transition,
    apply_actors,
    apply_updates,
    buffer_init,
    buffer_sample,
    example_transition,
    explore_actions,
    gate_on_buffer,
    gumbel_softmax,
    init_actors,
    make_optimizer,
    resample_top_half,
    soft_update,
)
from jaxauv.algos.replay import store
from jaxauv.config import AlgoConfig
from jaxauv.env.observation import POSITION_SCALE, TARGET_FIELDS
from jaxauv.hierarchy import critic_mask

SELECTED = 3  # |AUV_ad|: i itself plus two more (Eq. 16), fixed so shapes are static


# ------------------------------------------------------------------------ attention selection
class Selection(struct.PyTreeNode):
    """The Dynamic-Switching Attention sets of one critic for one sample (batched: leading dims).

    Attributes:
        slots: int32 ``[3]`` AUV indices of ``AUV_ad`` (slot 0 is the critic's own AUV ``i``).
        valid: bool ``[3]`` whether each slot holds an AUV.
        is_best: bool ``[]`` whether ``i`` is the best AUV of the sample (Eq. 15).
        remaining: bool ``[N]`` membership of ``AUV_ord`` (Eq. 17) within the critic's scope.
        weights: float32 ``[N]`` Eq. 50 weights, zero outside ``remaining``.
    """

    slots: jax.Array
    valid: jax.Array
    is_best: jax.Array
    remaining: jax.Array
    weights: jax.Array


def attention_weights(rewards: jax.Array, remaining: jax.Array, mode: str,
                      temperature: float | jax.Array = 1.0, eps: float = 1e-6) -> jax.Array:
    """Eq. 50 weights ``omega_k`` over the remaining AUVs; they sum to 1 when any remain.

    Args:
        rewards: ``[N]`` rewards of the sample.
        remaining: bool ``[N]``, the set ``AUV_ord``.
        mode: ``"literal"``: ``r_k / sum_m r_m`` (uniform when ``|sum| < eps``; with negative
            rewards it gives the larger weight to the *lower* reward); ``"softmax"``:
            ``softmax(r_k / temperature)``, larger for higher rewards as Sec. V-C intends.
    Returns:
        float32 ``[N]``, zero outside ``remaining`` (all zero when ``remaining`` is empty).
    """
    mask = remaining.astype(jnp.float32)
    count = jnp.sum(mask)
    if mode == "literal":
        total = jnp.sum(rewards * mask)
        safe_total = jnp.where(jnp.abs(total) > eps, total, 1.0)
        weights = jnp.where(jnp.abs(total) > eps, rewards / safe_total,
                            1.0 / jnp.maximum(count, 1.0))
    elif mode == "softmax":
        weights = jax.nn.softmax(jnp.where(remaining, rewards / temperature, -1e30))
    else:
        raise ValueError(f"weights={mode!r} must be 'softmax' or 'literal'")
    return weights * mask


def _largest(values: jax.Array, count: int) -> jax.Array:
    """Indices of the ``count`` largest of ``values [N]``, largest first, ties to the lower index
    (as ``argmax``). Ranked by pairwise comparison: batched over samples and critics this is a
    few vectorised ops, which XLA:CPU runs faster than ``argmax`` / ``top_k`` on rows of
    N <= 12 (``experiments/profile_train.py`` times the selection)."""
    ids = jnp.arange(values.shape[0])
    ahead = (values[None, :] > values[:, None]) | (
        (values[None, :] == values[:, None]) & (ids[None, :] < ids[:, None]))
    rank = jnp.sum(ahead, axis=1)  # how many come before each entry
    return jnp.sum(ids[None, :] * (rank[None, :] == jnp.arange(count)[:, None]), axis=1)


def select_auvs(noise: jax.Array, rewards: jax.Array, i: jax.Array | int, scope: jax.Array,
                mode: str = "softmax", temperature: float | jax.Array = 1.0) -> Selection:
    """Eq. 15-17 and 50 for critic ``i`` on one sample.

    Args:
        noise: ``[N]`` i.i.d. uniform draws; the random picks ``ran(R*, .)`` are the candidates
            with the largest draws (a uniformly random pair). Drawn for a whole batch at once
            (one ``jax.random.uniform`` call, not a key split per sample and critic).
        rewards: ``[N]`` rewards of the sample (the "round" of Eq. 15).
        i: the critic's AUV.
        scope: bool ``[N]`` AUVs this critic may look at (must contain ``i``).
    """
    n = rewards.shape[0]
    ids = jnp.arange(n)
    best = _largest(jnp.where(scope, rewards, -jnp.inf), 1)[0]
    is_best = best == i
    candidates = scope & (ids != i) & (ids != best)
    picks = _largest(jnp.where(candidates, noise, -1.0), 2)
    pick_valid = candidates[picks]
    slots = jnp.where(is_best, jnp.stack([i, picks[0], picks[1]]),
                      jnp.stack([i, best, picks[0]])).astype(jnp.int32)
    valid = jnp.where(is_best, jnp.stack([True, pick_valid[0], pick_valid[1]]),
                      jnp.stack([True, True, pick_valid[0]]))
    chosen = jnp.any((ids[None, :] == slots[:, None]) & valid[:, None], axis=0)
    remaining = scope & ~chosen
    return Selection(slots, valid, is_best, remaining,
                     attention_weights(rewards, remaining, mode, temperature))


def static_selection(i: jax.Array | int, scope: jax.Array) -> Selection:
    """The ablation without Dynamic-Switching Attention (``AlgoConfig.attention=False``): no best
    or random picks, slot 0 is ``i`` and the other slots are empty; every other AUV of the scope
    enters ``m2`` with the same weight (a mean-field centralised critic of the same size)."""
    ids = jnp.arange(scope.shape[0])
    remaining = scope & (ids != i)
    count = jnp.maximum(jnp.sum(remaining), 1)
    return Selection(jnp.full((SELECTED,), i, jnp.int32), jnp.arange(SELECTED) == 0,
                     jnp.zeros((), bool), remaining, remaining.astype(jnp.float32) / count)


#: the tracking distance d_be the measured ranking scores against (m; paper Table 2: 80 m, the
#: environment's ``EnvParams.best_track_distance``)
TRACK_DISTANCE_M = 80.0
#: the error given to an AUV whose sonar does not detect its target (m): ranks it last
UNDETECTED_ERROR_M = 1e4


def measured_errors(obs: jax.Array, layout) -> jax.Array:
    """Each AUV's own measured distance error ``|d - d_be|`` in m, ``obs [..., N, D] ->
    [..., N]``: ``d`` is the range of the target flagged is-my-target in the observation's
    ``targets`` block (the sonar echo: relative position in km, detected flag, is-my-target
    flag; present in both observation layouts), :data:`UNDETECTED_ERROR_M` when undetected."""
    targets = obs[..., layout.slice("targets")]
    targets = targets.reshape(*targets.shape[:-1], layout.num_targets, TARGET_FIELDS)
    mine = targets[..., 7] > 0.5
    seen = mine & (targets[..., 6] > 0.5)
    distance = jnp.linalg.norm(targets[..., :3], axis=-1) * POSITION_SCALE  # [..., N, M]
    error = jnp.where(seen, jnp.abs(distance - TRACK_DISTANCE_M), UNDETECTED_ERROR_M)
    return jnp.min(jnp.where(mine, error, UNDETECTED_ERROR_M), axis=-1)


def selection_rewards(batch: Transition, best_auv: str, layout=None
                      ) -> tuple[jax.Array, jax.Array]:
    """The scores that rank the AUVs (Eq. 15) and weight them (Eq. 50) for ``Q(o, a)`` and for
    the target's ``Q(o', a')``, ``[B, N]`` each (higher is better).

    * ``"previous"`` (default): the reward each AUV received just before the action, known when
      it acts: ``prev_rewards`` for ``o`` and the sample's own ``rewards`` for ``o'``.
    * ``"measured"``: minus each AUV's measured distance error in units of 10 m
      (:func:`measured_errors` of ``o`` and of ``o'``; needs the observation ``layout``): what
      the AUV's own sonar reports, the same information every other critic sees.
    * ``"outcome"``: Eq. 15 read literally, the sample's own post-step ``rewards`` for both (the
      same selection reused for ``o'``). The critic then sees which AUV did best *as a result of*
      ``a``, an input that explains the reward without the action (a leak of the outcome into
      ``Q``); kept as an ablation.
    """
    if best_auv == "outcome":
        return batch.rewards, batch.rewards
    if best_auv == "previous":
        return batch.prev_rewards, batch.rewards
    if best_auv == "measured":
        if layout is None:
            raise ValueError("best_auv='measured' needs the observation layout (EnvSpec.layout)")
        return (-measured_errors(batch.obs, layout) / 10.0,
                -measured_errors(batch.next_obs, layout) / 10.0)
    raise ValueError(f"best_auv={best_auv!r} is invalid: must be 'previous', 'measured' or "
                     f"'outcome'")


# ------------------------------------------------------------------------------ networks
class FeatureMap(nn.Module):
    """``f(o_k, a_k)`` of Eq. 19: one ReLU layer, ``[..., D + A] -> [..., feature_dim]``."""

    feature_dim: int

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        return nn.relu(nn.Dense(self.feature_dim)(x))


class CriticHead(nn.Module):
    """``Q_i(m1, m2)`` of Eq. 18-20 for one AUV ``i``, as the paper writes it: this module
    defines the head's parameters (and their initialisation); training evaluates them with
    :func:`critic_values`, which never builds ``m1``.

    ``__call__(m1 [B, 3 (D + A) + 4], others [B, N, .], weights [B, N]) -> Q [B]``: ``others``
    are the AUVs' features ``f(o_k, a_k)`` ``[B, N, F]`` (a shared feature map), or, with
    ``own_features``, their raw ``(o_k, a_k)`` ``[B, N, D + A]`` mapped by this critic's own ``f``.
    ``m1`` is laid out as :class:`FirstLayer` reads the first kernel.
    """

    hidden: int
    feature_dim: int
    own_features: bool

    @nn.compact
    def __call__(self, m1: jax.Array, others: jax.Array, weights: jax.Array) -> jax.Array:
        if self.own_features:
            others = FeatureMap(self.feature_dim, name="f")(others)
        m2 = jnp.einsum("bn,bnf->bf", weights, others)  # Eq. 19
        q = MLP((self.hidden, self.hidden), 1, name="q")(jnp.concatenate([m1, m2], -1))
        return q[..., 0]


def critic_head(cfg: AlgoConfig) -> tuple[CriticHead, bool]:
    """The per-critic head of ``cfg`` and whether the feature map is shared by the critics."""
    shared = cfg.feature_map == "shared"
    return CriticHead(cfg.hidden, cfg.feature_dim, own_features=not shared), shared


class FirstLayer(NamedTuple):
    """The first Dense kernel of :class:`CriticHead`'s ``q`` split by input block.

    ``m1 = [o_i, a_i, o_s1, a_s1, o_s2, a_s2, is_best, valid_0..2]`` then ``m2``; each field is
    the rows of the kernel that multiply one block, ``[..., rows, H]`` (a leading ``[N]`` axis
    when the heads are stacked). Observation and action rows are apart so that a product whose
    observation part needs no derivative (the actor step, Eq. 23) differentiates through the
    ``A`` action inputs only.
    """

    obs: tuple[jax.Array, jax.Array, jax.Array]  # per slot, [..., D, H]
    act: tuple[jax.Array, jax.Array, jax.Array]  # per slot, [..., A, H]
    flags: jax.Array  # [..., 1 + SELECTED, H]
    m2: jax.Array  # [..., F, H]

    @classmethod
    def split(cls, kernel: jax.Array, obs_dim: int, num_actions: int) -> FirstLayer:
        """Split ``kernel [..., 3 (D + A) + 4 + F, H]`` (:class:`CriticHead`'s layout)."""
        width = obs_dim + num_actions
        rows = [kernel[..., s * width:(s + 1) * width, :] for s in range(SELECTED)]
        flags_end = SELECTED * width + 1 + SELECTED
        return cls(tuple(r[..., :obs_dim, :] for r in rows),
                   tuple(r[..., obs_dim:, :] for r in rows),
                   kernel[..., SELECTED * width:flags_end, :], kernel[..., flags_end:, :])


def _matmul(x: jax.Array, kernel: jax.Array, stacked: bool) -> jax.Array:
    """``x [B, N, in] @ kernel``; with ``stacked`` kernels ``[N, in, out]``, critic ``i``'s on
    row ``i``."""
    return jnp.einsum("bni,nio->bno", x, kernel) if stacked else x @ kernel


def _dense(layer: dict, x: jax.Array, stacked: bool) -> jax.Array:
    """A flax ``nn.Dense``'s parameters ``{"kernel", "bias"}`` applied as :func:`_matmul`."""
    return _matmul(x, layer["kernel"], stacked) + layer["bias"]


def critic_values(cfg: AlgoConfig, params: dict, obs: jax.Array, actions: jax.Array,
                  sel: Selection, own_actions: jax.Array | None = None) -> jax.Array:
    """``Q_i`` of every critic on a batch, ``[B, N]``: :class:`CriticHead` on ``(m1, m2)``
    without building ``m1``.

    The first layer is a sum over the blocks of ``m1`` (:class:`FirstLayer`). A slot's term is
    the selected AUV's ``(o_k, a_k)`` times that slot's kernel rows: with one head for every
    critic, every AUV is projected once and the critics' rows are picked from the small
    projected array by a one-hot contraction; with stacked
    heads, the rows are picked first (one-hot) and each projected by its critic's own kernel.
    No gather is involved: XLA:CPU turns gathers of the selected rows into slow element-wise
    loops, and their gradients into scatters.

    Args:
        cfg: DSBM's config (``hidden``, ``feature_dim``, ``feature_map``, ``share_critic``).
        params: ``{"heads": stacked [N] CriticHead (one, unstacked, with
            ``cfg.share_critic``), "f": FeatureMap}`` (``"f"`` only with a shared feature map).
        obs: ``[B, N, D]``; actions: ``[B, N, A]`` every AUV's action (one-hot).
        sel: selections with leaves ``[B, N, ...]``.
        own_actions: ``[B, N, A]`` or ``None``: critic ``i``'s own action ``a_i`` (slot 0 of
            ``m1``) is ``own_actions[:, i]`` (the actor step's relaxed sample), else
            ``actions[:, i]``. No other input of ``Q_i`` holds ``a_i``: slots 1-2 and
            ``AUV_ord`` never contain ``i``.
    """
    n, d = obs.shape[1:]
    stacked = not cfg.share_critic
    layers = params["heads"]["params"]["q"]
    layer = FirstLayer.split(layers["Dense_0"]["kernel"], d, actions.shape[-1])
    own = actions if own_actions is None else own_actions
    h = (_matmul(obs, layer.obs[0], stacked) + _matmul(own, layer.act[0], stacked)) \
        * sel.valid[..., :1]
    # picks[b, i, s, k]: AUV k fills critic i's slot s (zero where the slot is empty)
    picks = ((sel.slots[..., None] == jnp.arange(n)) & sel.valid[..., None]).astype(jnp.float32)
    for s in range(1, SELECTED):
        if stacked:
            h = h + _matmul(picks[:, :, s] @ obs, layer.obs[s], True) \
                + _matmul(picks[:, :, s] @ actions, layer.act[s], True)
        else:
            h = h + picks[:, :, s] @ (obs @ layer.obs[s] + actions @ layer.act[s])
    flags = jnp.concatenate([sel.is_best[..., None], sel.valid], -1).astype(jnp.float32)
    h = h + _matmul(flags, layer.flags, stacked) + _matmul(_m2(cfg, params, obs, actions, sel),
                                                           layer.m2, stacked)
    h = _dense(layers["Dense_1"], jax.nn.relu(h + layers["Dense_0"]["bias"]), stacked)
    return _dense(layers["Dense_2"], jax.nn.relu(h), stacked)[..., 0]


def _m2(cfg: AlgoConfig, params: dict, obs: jax.Array, actions: jax.Array,
        sel: Selection) -> jax.Array:
    """``m2`` of Eq. 19 for every critic, ``[B, N, F]``: the Eq. 50 weighted sum of the AUVs'
    ``f(o_k, a_k)`` (buffer actions: ``AUV_ord`` never holds the critic's own AUV)."""
    d = obs.shape[-1]
    own_f = cfg.feature_map == "per_critic"
    f = (params["heads"]["params"]["f"] if own_f else params["f"]["params"])["Dense_0"]
    if own_f and not cfg.share_critic:  # stacked [N]: critic i's own f on every AUV
        features = jax.nn.relu(jnp.einsum("bkd,idf->bikf", obs, f["kernel"][:, :d])
                               + jnp.einsum("bka,iaf->bikf", actions, f["kernel"][:, d:])
                               + f["bias"][:, None])
        return jnp.einsum("bik,bikf->bif", sel.weights, features)
    # one f for every critic: each AUV's features once per sample
    features = jax.nn.relu(obs @ f["kernel"][:d] + actions @ f["kernel"][d:] + f["bias"])
    return sel.weights @ features


# ------------------------------------------------------------------------------ state
def critic_selections(cfg: AlgoConfig, num_agents: int, key: jax.Array, rewards: jax.Array,
                      formation: jax.Array) -> Selection:
    """Selections for every sample and critic (Eq. 15-17, 50): leaves ``[B, N, ...]``; each
    critic's scope is the sample's formation (``formation [B, N]``, see
    :func:`jaxauv.hierarchy.critic_mask`). Without attention, the static selection."""
    n = num_agents
    scopes = critic_mask(formation, cfg.critic_scope)
    if not cfg.attention:
        per_critic = jax.vmap(static_selection)
        return jax.vmap(per_critic, in_axes=(None, 0))(jnp.arange(n), scopes)
    noise = jax.random.uniform(key, (rewards.shape[0], n, n))
    per_critic = jax.vmap(partial(select_auvs, mode=cfg.weights,
                                  temperature=cfg.weight_temperature),
                          in_axes=(0, None, 0, 0))
    return jax.vmap(per_critic, in_axes=(0, 0, None, 0))(noise, rewards, jnp.arange(n), scopes)


def critic_loss(cfg: AlgoConfig, critic: dict, batch: Transition, sel: Selection,
                targets: jax.Array, num_actions: int) -> tuple[jax.Array, jax.Array]:
    """Eq. 22 on ``batch``: every critic's mean squared error to ``targets [B, N]``, summed over
    critics, and the values ``Q [B, N]``."""
    actions = jax.nn.one_hot(batch.actions, num_actions)
    q = critic_values(cfg, critic, batch.obs, actions, sel)
    return jnp.sum(jnp.mean(jnp.square(q - targets), axis=0)), q


def actor_loss(cfg: AlgoConfig, actor_net: nn.Module, actor: dict, critic: dict,
               batch: Transition, sel: Selection, key: jax.Array,
               logit_reg: jax.Array | float) -> jax.Array:
    """Eq. 23 on ``batch``: minus each critic's value of its own AUV's relaxed (Gumbel-softmax)
    action from the policy, the others' actions from the buffer, summed over critics; plus the
    logit regulariser."""
    logits = apply_actors(actor_net, actor, batch.obs, cfg.share_actor)  # [B, N, A]
    relaxed = gumbel_softmax(key, logits, cfg.gumbel_temperature)
    one_hot = jax.nn.one_hot(batch.actions, logits.shape[-1])
    q = critic_values(cfg, critic, batch.obs, one_hot, sel, own_actions=relaxed)
    return -jnp.sum(jnp.mean(q, 0)) + logit_reg * jnp.mean(jnp.square(logits))


@struct.dataclass
class DSBMState:
    """Everything DSBM carries between steps (a pytree; vmappable; orbax-saveable)."""

    actor: dict  # stacked [N] actor parameters (unstacked with share_actor)
    critic: dict  # stacked [N] critic parameters
    target_actor: dict
    target_critic: dict
    actor_opt: tuple
    critic_opt: tuple
    buffer: ReplayBuffer
    updates: jax.Array  # int32 [] gradient updates done


def make_dsbm(cfg: AlgoConfig, spec: EnvSpec, total_steps: int) -> Algorithm:
    """Build DSBM's pure functions (see :class:`jaxauv.algos.common.Algorithm`).

    Args:
        cfg: validated :class:`AlgoConfig`.
        spec: environment sizes.
        total_steps: vectorised env steps of the run (for the epsilon schedule).
    """
    n, d, a = spec.num_agents, spec.obs_dim, spec.num_actions
    actor_net = MLP((cfg.hidden, cfg.hidden), a)
    head_net, shared_features = critic_head(cfg)
    feature_net = FeatureMap(cfg.feature_dim)
    actor_optimizer = make_optimizer(cfg.max_grad_norm, 0 if cfg.share_actor else 1)
    critic_optimizer = make_optimizer(cfg.max_grad_norm,
                                      {"heads": 0 if cfg.share_critic else 1, "f": 0})
    if cfg.best_auv == "measured" and spec.layout is None:
        raise ValueError("best_auv='measured' needs the observation layout (EnvSpec.layout)")

    def actor_logits(params, obs):
        """``obs [..., N, D]`` -> logits ``[..., N, A]`` (agent i's MLP on o_i, or the one
        shared MLP on every o_i)."""
        return apply_actors(actor_net, params, obs, cfg.share_actor)

    q_values = partial(critic_values, cfg)
    selections = partial(critic_selections, cfg, n)

    # ---------------------------------------------------------------------------- interface
    def init(key: jax.Array, hp: HParams) -> DSBMState:
        del hp
        k_actor, k_critic = jax.random.split(key)
        actor = init_actors(actor_net, k_actor, n, jnp.zeros((1, d)), cfg.share_actor)
        k_heads, k_features = jax.random.split(k_critic)
        m1 = jnp.zeros((1, SELECTED * (d + a) + 1 + SELECTED))
        others = jnp.zeros((1, n, cfg.feature_dim if shared_features else d + a))
        def init_head(k):
            return head_net.init(k, m1, others, jnp.zeros((1, n)))

        critic = {"heads": init_head(k_heads) if cfg.share_critic
                  else jax.vmap(init_head)(jax.random.split(k_heads, n))}
        if shared_features:
            critic["f"] = feature_net.init(k_features, jnp.zeros((1, d + a)))
        return DSBMState(actor, critic, actor, critic, actor_optimizer.init(actor),
                         critic_optimizer.init(critic),
                         buffer_init(cfg.buffer_size, example_transition(n, d), spec),
                         jnp.zeros((), jnp.int32))

    def act(state: DSBMState, obs: jax.Array, key: jax.Array, explore: bool,
            env_step: jax.Array) -> jax.Array:
        logits = actor_logits(state.actor, obs)
        if not explore:
            return jnp.argmax(logits, -1).astype(jnp.int32)
        return explore_actions(key, logits, env_step, cfg, total_steps)


    def critic_step(state, hp, batch, sel, y):
        (loss, q), grads = jax.value_and_grad(critic_loss, argnums=1, has_aux=True)(
            cfg, state.critic, batch, sel, y, a)
        critic, opt = apply_updates(critic_optimizer, state.critic, state.critic_opt, grads,
                                    hp.lr)
        return state.replace(critic=critic, critic_opt=opt), loss, jnp.mean(q)

    def actor_step(state, hp, batch, sel, key):
        loss, grads = jax.value_and_grad(actor_loss, argnums=2)(
            cfg, actor_net, state.actor, state.critic, batch, sel, key, hp.knobs["logit_reg"])
        actor, opt = apply_updates(actor_optimizer, state.actor, state.actor_opt, grads, hp.lr)
        return state.replace(actor=actor, actor_opt=opt), loss

    def gradient_update(state: DSBMState, key: jax.Array, hp: HParams):
        k_batch, k_sel, k_next_sel, k_next, k_actor = jax.random.split(key, 5)
        d1 = buffer_sample(state.buffer, k_batch, cfg.batch_size)
        before, before_next = selection_rewards(d1, cfg.best_auv, spec.layout)
        # Q(o', a') keeps the step's formation: the next step's is not stored with it
        sel = selections(k_sel, before, d1.formation)
        sel_next = sel if cfg.best_auv == "outcome" else selections(
            k_next_sel, before_next, d1.formation)
        next_actions = gumbel_softmax(k_next, actor_logits(state.target_actor, d1.next_obs),
                                      cfg.gumbel_temperature)
        q_next = q_values(state.target_critic, d1.next_obs, next_actions, sel_next)
        y = d1.rewards + cfg.gamma * (1.0 - d1.terminated)[:, None] * q_next
        y = jax.lax.stop_gradient(y)
        state, loss1, q_mean = critic_step(state, hp, d1, sel, y)
        loss2 = jnp.zeros(())
        if cfg.resample:
            # D2 = top half of D1; its targets are D1's (target networks unchanged so far).
            d2, idx = resample_top_half(d1, cfg.team_reward)
            state, loss2, _ = critic_step(state, hp, d2, jax.tree.map(lambda x: x[idx], sel),
                                          y[idx])
        state, actor_loss = actor_step(state, hp, d1, sel, k_actor)
        state = state.replace(
            target_actor=soft_update(state.target_actor, state.actor, hp.tau),
            target_critic=soft_update(state.target_critic, state.critic, hp.tau),
            updates=state.updates + 1)
        return state, {"critic_loss": loss1, "critic_loss_d2": loss2, "actor_loss": actor_loss,
                       "q_mean": q_mean}

    return Algorithm(init=init, act=act, observe=store,
                     update=gate_on_buffer(gradient_update, cfg.min_buffer))
