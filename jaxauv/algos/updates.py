"""Gradient steps and exploration: the Gumbel-softmax relaxation, soft target updates, per-network
gradient clipping, an Adam step whose learning rate is a traced value (so sweeps ``vmap`` over
it), epsilon schedules and the warm-up gate on the buffer."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import optax

from jaxauv.algos.interface import HParams

PyTree = Any


def gumbel_softmax(key: jax.Array, logits: jax.Array, temperature: jax.Array | float,
                   hard: bool = True) -> jax.Array:
    """Relaxed one-hot sample over the last axis (Jang et al. 2017; MADDPG on MPE).

    With ``hard=True`` the forward value is the one-hot of the sample and the gradient is the
    soft sample's (straight-through), so critics always see one-hot actions as in the buffer.
    """
    gumbel = jax.random.gumbel(key, logits.shape, logits.dtype)
    soft = jax.nn.softmax((logits + gumbel) / temperature, axis=-1)
    if not hard:
        return soft
    one_hot = jax.nn.one_hot(jnp.argmax(soft, axis=-1), logits.shape[-1], dtype=soft.dtype)
    return soft + jax.lax.stop_gradient(one_hot - soft)


def soft_update(target: PyTree, online: PyTree, tau: jax.Array | float) -> PyTree:
    """Eq. 21: ``target <- tau * online + (1 - tau) * target`` leaf by leaf."""
    return jax.tree.map(lambda t, o: tau * o + (1.0 - tau) * t, target, online)


#: how many leading axes of a network's parameters stack independent networks: an int for the
#: whole pytree, or ``{top-level key: int}`` for a dict of parts stacked differently
Stacking = int | dict[str, int]


def clip_by_network_norm(grads: PyTree, max_norm: float | jax.Array, stacked: int) -> PyTree:
    """Scale each network's gradient to norm ``<= max_norm`` on its own: the leading
    ``stacked`` axes of every leaf index independent networks (``[N]`` agents, ``[2, N]`` twins
    and agents, 0 for one network), and the norm of network ``k`` is over its leaves' entries
    ``[k, ...]`` only, so one AUV's large gradient does not shrink another's step."""
    leaves = jax.tree.leaves(grads)
    if not leaves:
        return grads
    squares = sum(jnp.sum(jnp.square(g), axis=tuple(range(stacked, g.ndim))) for g in leaves)
    norm = jnp.sqrt(squares)
    scale = jnp.where(norm > max_norm, max_norm / jnp.maximum(norm, 1e-12), 1.0)
    return jax.tree.map(lambda g: g * scale.reshape(scale.shape + (1,) * (g.ndim - stacked)),
                        grads)


def clip_per_network(max_norm: float, stacked: Stacking = 0) -> optax.GradientTransformation:
    """:func:`clip_by_network_norm` as an optax transformation (``stacked`` per top-level key
    when a dict: e.g. DSBM's ``{"heads": 1, "f": 0}``, stacked heads and one feature map)."""

    def update(updates, state, params=None):
        del params
        if isinstance(stacked, dict):
            return {k: clip_by_network_norm(v, max_norm, stacked[k])
                    for k, v in updates.items()}, state
        return clip_by_network_norm(updates, max_norm, stacked), state

    return optax.GradientTransformation(lambda params: optax.EmptyState(), update)


def make_optimizer(max_grad_norm: float, stacked: Stacking = 0) -> optax.GradientTransformation:
    """Adam direction (with per-network norm clipping when ``max_grad_norm > 0``, see
    :func:`clip_per_network`), without the learning-rate scaling: :func:`apply_updates`
    multiplies by the traced learning rate."""
    adam = optax.scale_by_adam()
    if max_grad_norm > 0:
        return optax.chain(clip_per_network(max_grad_norm, stacked), adam)
    return adam


def apply_updates(optimizer: optax.GradientTransformation, params: PyTree, opt_state: PyTree,
                  grads: PyTree, lr: jax.Array) -> tuple[PyTree, PyTree]:
    """One descent step ``params - lr * adam(grads)`` with a dynamic ``lr``."""
    direction, opt_state = optimizer.update(grads, opt_state, params)
    return jax.tree.map(lambda p, d: p - lr * d, params, direction), opt_state


def linear_schedule(step: jax.Array, start: float, end: float, duration: float) -> jax.Array:
    """``start`` -> ``end`` linearly over ``duration`` steps, then constant."""
    frac = jnp.clip(step.astype(jnp.float32) / jnp.maximum(duration, 1.0), 0.0, 1.0)
    return start + frac * (end - start)


def explore_actions(key: jax.Array, logits: jax.Array, env_step: jax.Array, cfg: Any,
                    total_steps: int) -> jax.Array:
    """Exploration of the deterministic-policy methods (DSBM, MADDPG family; Algorithm 3's
    noise N_t): a Gumbel-max sample of ``softmax(logits / cfg.gumbel_temperature)``, replaced by
    a uniformly random action with probability epsilon, decayed linearly from ``cfg.eps_start``
    to ``cfg.eps_end`` over ``cfg.explore_fraction * total_steps`` steps. ``logits [..., A]``
    -> int32 ``[...]``."""
    k_g, k_e, k_r = jax.random.split(key, 3)
    sampled = jax.random.categorical(k_g, logits / cfg.gumbel_temperature)
    eps = linear_schedule(env_step, cfg.eps_start, cfg.eps_end,
                          cfg.explore_fraction * total_steps)
    random = jax.random.randint(k_r, sampled.shape, 0, logits.shape[-1])
    return jnp.where(jax.random.uniform(k_e, sampled.shape) < eps, random,
                     sampled).astype(jnp.int32)


def categorical_entropy(logits: jax.Array) -> jax.Array:
    """Entropy of ``softmax(logits)`` over the last axis: ``[..., A]`` -> ``[...]`` (nats)."""
    log_p = jax.nn.log_softmax(logits, -1)
    return -jnp.sum(jnp.exp(log_p) * log_p, -1)


UpdateFn = Callable[[PyTree, jax.Array, HParams], tuple[PyTree, dict[str, jax.Array]]]


def gate_on_buffer(gradient_update: UpdateFn, min_buffer: int) -> UpdateFn:
    """An off-policy ``update``: ``gradient_update`` once ``state.buffer`` holds ``min_buffer``
    items, otherwise the state unchanged and zero metrics with the same keys (``lax.cond``)."""

    def skip(state, key, hp):
        shapes = jax.eval_shape(gradient_update, state, key, hp)[1]
        return state, jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), shapes)

    def update(state, key, hp):
        return jax.lax.cond(state.buffer.size >= min_buffer, gradient_update, skip, state, key,
                            hp)

    return update
