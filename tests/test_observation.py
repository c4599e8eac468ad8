"""The observation layout: named blocks tile the vector, the egocentric block is the own sonar
measurement re-expressed (checked against numpy from the state), hidden stays hidden, and the
paper's literal layout is the egocentric one without its front blocks."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxauv
from jaxauv.env.observation import ObservationLayout

KEY = jax.random.PRNGKey(7)


def test_blocks_tile_the_vector_in_order():
    layout = ObservationLayout(12, 4)
    starts = [start for start, _ in layout.blocks.values()]
    ends = [start + size for start, size in layout.blocks.values()]
    assert starts[0] == 0 and starts[1:] == ends[:-1] and ends[-1] == layout.size
    # 12v4 by hand: ego 11 + 2 + 4 * 2 mates; paper 11 + 8*4 + 8*11 + 4 + 11
    assert layout.mate_slots == 2 and layout.size == 21 + 11 + 32 + 88 + 4 + 11
    paper = ObservationLayout(12, 4, "paper")
    assert list(paper.blocks)[0] == "own" and paper.size == 11 + 9 * 4 + 9 * 11
    with pytest.raises(KeyError, match="ego_target"):
        paper.slice("ego_target")
    with pytest.raises(ValueError, match="observation"):
        ObservationLayout(4, 2, "raw")


def _noise_free(env_params):
    return env_params.replace(position_noise_m=jnp.float32(0.0),
                              velocity_noise_ms=jnp.float32(0.0))


def test_egocentric_block_matches_numpy_from_state():
    env, params = jaxauv.make("6v3")
    params = _noise_free(params)
    obs, state = jax.jit(env.reset)(KEY, params)
    obs, state, *_ = jax.jit(env.step)(KEY, state, jnp.full((6,), 4, jnp.int32), params)
    obs, s = np.asarray(obs), jax.device_get(state)
    layout = env.layout
    for i in range(6):
        rel = s.target_pos[s.assignment[i]] - s.auv_pos[i]
        rel_vel = s.target_vel[s.assignment[i]] - s.auv_vel[i]
        d = np.linalg.norm(rel)
        want = np.concatenate([np.clip(rel / 100.0, -10, 10), np.clip(rel_vel, -10, 10),
                               [np.clip((d - 80.0) / 10.0, -10, 10)], rel / d, [1.0]])
        np.testing.assert_allclose(obs[i, layout.slice("ego_target")], want, rtol=1e-4,
                                   atol=1e-5)
        limits = [s.attrs.max_speed[i] / 2.5, s.attrs.max_thrust[i] / 30.48]
        np.testing.assert_allclose(obs[i, layout.slice("ego_limits")], limits, rtol=1e-5)
        mates = [k for k in range(6) if k != i and s.assignment[k] == s.assignment[i]]
        slots = obs[i, layout.slice("ego_mates")].reshape(layout.mate_slots, 4)
        for j in range(layout.mate_slots):
            if j < len(mates):
                rel_m = np.clip((s.auv_pos[mates[j]] - s.auv_pos[i]) / 100.0, -10, 10)
                np.testing.assert_allclose(slots[j], [*rel_m, 1.0], rtol=1e-4, atol=1e-5)
            else:
                np.testing.assert_array_equal(slots[j], 0.0)


def test_undetected_own_target_and_mates_give_zeros():
    env, params = jaxauv.make("4v2")
    deaf = params.replace(noise_level_db=jnp.float32(150.0))  # drowns every echo
    obs, _ = env.reset(KEY, deaf)
    layout = env.layout
    obs = np.asarray(obs)
    for name in ("ego_target", "ego_mates"):
        assert float(np.abs(obs[:, layout.slice(name)]).sum()) == 0.0, name
    # the paper blocks keep only the assignment flags (known without sonar)
    assert float(np.abs(obs[:, layout.slice("targets")].reshape(4, 2, 8)[..., :7]).sum()) == 0
    assert float(np.abs(obs[:, layout.slice("ego_limits")]).min()) > 0.0


def test_paper_layout_is_the_egocentric_tail():
    ego_env, params = jaxauv.make("4v2")
    paper_env, _ = jaxauv.make("4v2", observation="paper")
    assert paper_env.obs_dim == 11 + 9 * 2 + 9 * 3
    ego, _ = ego_env.reset(KEY, params)
    paper, _ = paper_env.reset(KEY, params)
    start = ego_env.layout.blocks["own"][0]
    np.testing.assert_array_equal(np.asarray(ego)[:, start:], np.asarray(paper))
