"""The compact replay buffer (each observation stored once) returns the items of the full one."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxauv.algos import common
from jaxauv.algos.common import EnvSpec, Transition

E, N, D, W, L = 3, 2, 4, 5, 4  # environments, agents, obs size, world-state size, episode length


def _stream(steps: int, seed: int = 0):
    """Vectorised steps of E environments with auto-reset: truncation every L steps of an
    episode, early termination at random; each step's next observation is the following step's
    observation unless the episode ended (then a distinct final observation)."""
    rng = np.random.default_rng(seed)
    obs = rng.normal(size=(E, N, D)).astype(np.float32)
    state = rng.normal(size=(E, W)).astype(np.float32)
    age = np.zeros(E, int)
    out = []
    for _ in range(steps):
        age += 1
        terminated = rng.random(E) < 0.1
        done = terminated | (age >= L)
        nxt = rng.normal(size=(E, N, D)).astype(np.float32)  # the step's next observation
        nxt_state = rng.normal(size=(E, W)).astype(np.float32)
        item = Transition(obs, rng.integers(0, 7, (E, N)).astype(np.int32),
                          rng.normal(size=(E, N)).astype(np.float32), nxt,
                          terminated.astype(np.float32), done.astype(np.float32),
                          np.zeros((E, N), np.float32), np.zeros((E, N), np.int32), state,
                          nxt_state)
        out.append(jax.tree.map(jnp.asarray, item))
        # the next step starts from the next observation, or from a reset one
        reset = rng.normal(size=(E, N, D)).astype(np.float32)
        reset_state = rng.normal(size=(E, W)).astype(np.float32)
        obs = np.where(done[:, None, None], reset, nxt)
        state = np.where(done[:, None], reset_state, nxt_state)
        age[done] = 0
    return out


def test_compact_buffer_returns_the_full_buffers_items():
    capacity = 17  # not a multiple of E: the slots wrap unevenly
    example = common.example_transition(N, D, W)
    spec = EnvSpec(N, D, 7, num_envs=E, episode_length=L)
    full = common.buffer_init(capacity, example)
    compact = common.buffer_init(capacity, example, spec)
    assert compact.compact and not full.compact
    add = jax.jit(common.buffer_add)
    gather = jax.jit(common.buffer_gather)
    for items in _stream(40):  # partly filled, then wrapped around several times
        full, compact = add(full, items), add(compact, items)
        idx = jnp.arange(int(full.size))
        a, b = gather(full, idx), gather(compact, idx)
        live = np.asarray(a.terminated) == 0  # a terminated item's next obs is never used
        for name in ("obs", "actions", "rewards", "terminated", "done", "state"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        np.testing.assert_array_equal(np.asarray(a.next_obs)[live], np.asarray(b.next_obs)[live])
        np.testing.assert_array_equal(np.asarray(a.next_state)[live],
                                      np.asarray(b.next_state)[live])
        assert np.isfinite(np.asarray(b.next_obs)).all()


def test_compact_buffer_halves_a_12v4_transition():
    """Bytes per stored transition on 12v4 (DSBM's shapes, the small budget's 16 environments
    and 600-decision episodes): the observation once instead of twice."""
    from jaxauv.env.observation import obs_dim

    n, d = 12, obs_dim(12, 4)
    example = common.example_transition(n, d)

    def nbytes(buffer):
        return sum(x.size * x.dtype.itemsize for x in jax.tree.leaves(buffer))

    capacity = 100_000
    full = jax.eval_shape(lambda: common.buffer_init(capacity, example))
    compact = jax.eval_shape(lambda: common.buffer_init(
        capacity, example, EnvSpec(n, d, 7, num_envs=16, episode_length=600)))
    per_item = n * d * 4  # one float32 observation of every AUV
    assert nbytes(full) - nbytes(compact) > 0.99 * capacity * per_item
    assert nbytes(compact) / capacity < 0.55 * nbytes(full) / capacity
