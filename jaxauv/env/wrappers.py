"""Wrappers: auto-reset, vectorisation, episode statistics, a per-agent dict view, input checks.

Each implements :class:`jaxauv.env.interface.Environment` and checks, when it is built, that the
environment it wraps fits (e.g. :class:`VecEnv` and :class:`AutoResetWrapper` need one environment
that does not reset itself). Supported stacks, innermost first::

    TrackingEnv [-> HSARLWrapper] -> AutoResetWrapper | VecEnv [-> LogWrapper]
    TrackingEnv [-> HSARLWrapper] -> LogWrapper          (adds the AutoResetWrapper itself)
    TrackingEnv [-> HSARLWrapper] -> AgentDictWrapper    (adds the AutoResetWrapper itself)
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxauv.env import current as current_model
from jaxauv.env.interface import DiscreteSpec, Environment, Wrapper, require, stack_name


def _select(done, new, old):
    return jax.tree.map(lambda a, b: jnp.where(done, a, b), new, old)


class AutoResetWrapper(Wrapper):
    """Resets an environment when its episode ends, inside jit.

    ``step`` returns the first observation of the new episode when ``done``; the last observation
    of the finished episode is ``info["final_observation"]`` and its last state
    ``info["final_state"]`` (e.g. for a centralised critic's world state; unused entries cost
    nothing under ``jit``). ``info["terminated"]`` and
    ``info["truncated"]`` stay distinct, so a learner can bootstrap through truncation.
    """

    def __init__(self, env: Environment):
        super().__init__(env)
        require("AutoResetWrapper", env, unbatched=True, not_resetting=True)
        self.resets_itself = True

    def reset(self, key, params):
        return self.env.reset(key, params)

    def step(self, key, state, actions, params):
        k_step, k_reset = jax.random.split(key)
        obs, next_state, rewards, done, info = self.env.step(k_step, state, actions, params)
        reset_obs, reset_state = self.env.reset(k_reset, params)
        info = {**info, "final_observation": obs, "final_state": next_state}
        return (_select(done, reset_obs, obs), _select(done, reset_state, next_state), rewards,
                done, info)


@struct.dataclass
class VecState:
    """State of a :class:`VecEnv`: ``envs`` batched ``[B, ...]``; ``currents`` the ``K`` shared
    current realisations ``[K, ...]`` (``None`` when every environment owns its current)."""

    envs: Any
    currents: Any = None


class VecEnv(Wrapper):
    """``num_envs`` copies of an environment, vmapped, with a batch-level auto-reset.

    ``reset(key, params) -> (obs [B, N, D], VecState)``;
    ``step(key, vstate, actions [B, N], params) -> (obs, vstate, rewards [B, N], dones [B], info)``.
    Finished environments restart exactly as with :class:`AutoResetWrapper`
    (``info["final_observation"]`` and ``info["final_state"]`` hold their last observation and
    state), but the reset is computed under a ``lax.cond`` on "any environment done", so the
    steps of an episode don't pay for it. Without shared currents ``VecEnv(env, B)`` is
    ``jax.vmap`` of :class:`AutoResetWrapper` over ``jax.random.split(key, B)``, step for step
    and key for key.

    Under an outer ``vmap`` the predicate is batched and the cond becomes a select that runs
    the reset at every step. ``member_axis`` names that outer vmap axis (``jax.vmap(...,
    axis_name=member_axis)``, as the trainer's sweeps do): the predicate is then reduced over it
    ("any environment of any member done", a ``pmax``), so the cond stays a cond. The steps
    computed are the same either way; ``step`` may then only be traced under that axis.

    ``num_currents=K`` lets groups of ``B / K`` environments share one current realisation: the
    ocean does not depend on the vehicles, so the solver then runs ``K`` times per step instead of
    ``B``. Environment ``b`` lives in realisation ``b // (B / K)``. Shared realisations are drawn
    anew when all environments finish together (the usual case: fixed-length episodes), otherwise
    the ocean simply flows on into the next episodes.
    """

    def __init__(self, env: Environment, num_envs: int, num_currents: int | None = None,
                 member_axis: str | None = None):
        super().__init__(env)
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r} must be a positive integer")
        if num_currents is not None and (not isinstance(num_currents, int) or num_currents < 1
                                         or num_envs % num_currents):
            raise ValueError(f"num_currents={num_currents!r} must be a positive divisor of "
                             f"num_envs={num_envs}")
        require("VecEnv", env, unbatched=True, not_resetting=True,
                shared_current=num_currents is not None)
        self.num_envs = num_envs
        self.num_currents = num_currents
        self.member_axis = member_axis
        self.batch_size, self.resets_itself = num_envs, True

    def __repr__(self) -> str:
        return (f"VecEnv({self.env!r}, {self.num_envs}, num_currents={self.num_currents}, "
                f"member_axis={self.member_axis!r})")

    # Grouped views [K, B/K, ...] of the batch, for environments sharing a realisation.
    def _grouped(self, tree):
        k = self.num_currents
        return jax.tree.map(lambda x: x.reshape(k, x.shape[0] // k, *x.shape[1:]), tree)

    def _flat(self, tree):
        return jax.tree.map(lambda x: x.reshape(x.shape[0] * x.shape[1], *x.shape[2:]), tree)

    def _draw_currents(self, key, params):
        keys = jax.random.split(key, self.num_currents)
        env_params = self.env.env_params(params)
        return jax.vmap(lambda k: current_model.init(self.env_config, env_params, k))(keys)

    def _reset_envs(self, key, params, currents):
        keys = jax.random.split(key, self.num_envs)
        if currents is None:
            return jax.vmap(self.env.reset, in_axes=(0, None))(keys, params)
        in_group = jax.vmap(self.env.reset_in_current, in_axes=(0, None, None))
        obs, states = jax.vmap(in_group, in_axes=(0, None, 0))(self._grouped(keys), params,
                                                               currents)
        return self._flat(obs), self._flat(states)

    def reset(self, key, params):
        if self.num_currents is None:
            obs, envs = self._reset_envs(key, params, None)
            return obs, VecState(envs)
        k_cur, k_env = jax.random.split(key)
        currents = self._draw_currents(k_cur, params)
        obs, envs = self._reset_envs(k_env, params, currents)
        return obs, VecState(envs, currents)

    def _step_envs(self, keys, vstate: VecState, actions, params):
        if vstate.currents is None:
            return (*jax.vmap(self.env.step, in_axes=(0, 0, 0, None))(keys, vstate.envs, actions,
                                                                      params), None)
        cfg, env_params = self.env_config, self.env.env_params(params)
        nxt = jax.vmap(lambda c: current_model.advance(cfg, env_params, c, cfg.decision_dt))(
            vstate.currents)
        in_group = jax.vmap(self.env.step_in_current, in_axes=(0, 0, 0, None, None))
        out = jax.vmap(in_group, in_axes=(0, 0, 0, None, 0))(
            self._grouped(keys), self._grouped(vstate.envs), self._grouped(actions), params, nxt)
        return (*self._flat(out), nxt)

    def _keys(self, key):
        """Step keys ``[B, 2]`` and reset keys: per environment as :class:`AutoResetWrapper`
        splits its own key, or with shared currents one reset key for the batch."""
        if self.num_currents is None:
            pairs = jax.vmap(jax.random.split)(jax.random.split(key, self.num_envs))
            return pairs[:, 0], pairs[:, 1]
        k_step, k_reset = jax.random.split(key)
        return jax.random.split(k_step, self.num_envs), k_reset

    def _any(self, dones):
        """Whether a reset is due: any environment done (in any member, with ``member_axis``)."""
        due = jnp.any(dones)
        if self.member_axis is None:
            return due
        return jax.lax.pmax(due.astype(jnp.int32), self.member_axis) > 0

    def step(self, key, vstate: VecState, actions, params):
        k_steps, k_reset = self._keys(key)
        obs, envs, rewards, dones, info, currents = self._step_envs(k_steps, vstate, actions,
                                                                    params)

        def restart(carry):
            obs, envs, currents = carry
            if currents is None:
                fresh_obs, fresh_envs = jax.vmap(self.env.reset, in_axes=(0, None))(k_reset,
                                                                                    params)
            else:
                k_cur, k_env = jax.random.split(k_reset)
                currents = _select(jnp.all(dones), self._draw_currents(k_cur, params), currents)
                fresh_obs, fresh_envs = self._reset_envs(k_env, params, currents)
            select = jax.vmap(_select)
            return select(dones, fresh_obs, obs), select(dones, fresh_envs, envs), currents

        envs_before_reset = envs
        obs_out, envs, currents = jax.lax.cond(self._any(dones), restart, lambda carry: carry,
                                               (obs, envs, currents))
        return obs_out, VecState(envs, currents), rewards, dones, {
            **info, "final_observation": obs, "final_state": envs_before_reset}


@struct.dataclass
class LogState:
    env_state: Any
    episode_return: jnp.ndarray  # [(B,) N] running return of the current episode
    episode_length: jnp.ndarray  # [(B,)] int32
    returned_episode_return: jnp.ndarray  # [(B,) N] return of the last finished episode
    returned_episode_length: jnp.ndarray  # [(B,)] int32


class LogWrapper(Wrapper):
    """Auto-resetting environment that also keeps per-AUV episode returns (for training logs).

    Wraps one environment that does not reset itself (through an :class:`AutoResetWrapper`;
    returns ``[N]``), or one that does: an :class:`AutoResetWrapper`, or a :class:`VecEnv`
    (returns ``[B, N]``, lengths ``[B]``).
    """

    def __init__(self, env: Environment):
        if _stack_has(env, LogWrapper):
            raise ValueError(f"LogWrapper cannot wrap {stack_name(env)}: it already logs "
                             f"episodes")
        if env.batch_size is not None and not env.resets_itself:
            raise ValueError(f"LogWrapper cannot wrap {stack_name(env)}: a batch must reset "
                             f"itself (use VecEnv)")
        super().__init__(env if env.resets_itself else AutoResetWrapper(env))

    def reset(self, key, params):
        obs, state = self.env.reset(key, params)
        zeros = jnp.zeros(obs.shape[:-1], jnp.float32)
        lengths = jnp.zeros(obs.shape[:-2], jnp.int32)
        return obs, LogState(state, zeros, lengths, zeros, lengths)

    def step(self, key, state: LogState, actions, params):
        obs, env_state, rewards, done, info = self.env.step(key, state.env_state, actions, params)
        ret = state.episode_return + rewards
        length = state.episode_length + 1
        per_agent = done[..., None]
        state = LogState(
            env_state=env_state,
            episode_return=jnp.where(per_agent, 0.0, ret),
            episode_length=jnp.where(done, 0, length),
            returned_episode_return=jnp.where(per_agent, ret, state.returned_episode_return),
            returned_episode_length=jnp.where(done, length, state.returned_episode_length),
        )
        info = {**info, "returned_episode_return": state.returned_episode_return,
                "returned_episode_length": state.returned_episode_length,
                "returned_episode": done}
        return obs, state, rewards, done, info


def _stack_has(env: Environment, kind: type) -> bool:
    while True:
        if isinstance(env, kind):
            return True
        if not isinstance(env, Wrapper):
            return False
        env = env.env


def agent_actions(actions: dict, agents) -> jax.Array:
    """Stack per-agent actions (each of shape ``()`` or ``(1,)``) into int32 ``[N]``."""
    missing = [name for name in agents if name not in actions]
    if missing:
        raise ValueError(f"actions has no entry for agent(s) {missing}")
    return jnp.stack([jnp.reshape(jnp.asarray(actions[name]), ()) for name in agents]
                     ).astype(jnp.int32)


def per_agent(array: jax.Array, agents) -> dict:
    """``{agent: array[i]}`` along the leading (agent) axis."""
    return {name: array[i] for i, name in enumerate(agents)}


class AgentDictWrapper(Wrapper):
    """Per-agent dicts keyed by agent name, ``dones["__all__"]``, auto-reset; params explicit.

    ``reset(key, params) -> (obs_dict, state)``;
    ``step(key, state, actions_dict, params) -> (obs_dict, state, rewards, dones, infos)``.
    Each agent's action may have shape ``()`` or ``(1,)``. For JaxMARL code (params bound,
    JaxMARL spaces, JaxMARL's own base class) use :func:`jaxauv.env.jaxmarl.make` instead.
    """

    def __init__(self, env: Environment):
        super().__init__(AutoResetWrapper(env))

    def reset(self, key, params):
        obs, state = self.env.reset(key, params)
        return per_agent(obs, self.agents), state

    def step(self, key, state, actions: dict, params):
        stacked = agent_actions(actions, self.agents)
        obs, state, rewards, done, info = self.env.step(key, state, stacked, params)
        dones = {name: done for name in self.agents}
        dones["__all__"] = done
        return per_agent(obs, self.agents), state, per_agent(rewards, self.agents), dones, info

    def observation_spec(self) -> dict:
        """One :class:`ArraySpec` ``[obs_dim]`` per agent."""
        spec = self.env.observation_spec()
        return {name: type(spec)(spec.shape[1:], spec.dtype) for name in self.agents}

    def action_spec(self) -> dict:
        """One scalar :class:`DiscreteSpec` per agent."""
        return {name: DiscreteSpec((), self.num_actions) for name in self.agents}


def check_actions(env: Environment, actions) -> np.ndarray:
    """Host-side validation of an action array; returns it as int32 ``[N]`` or raises ValueError."""
    array = np.asarray(actions)
    if array.shape != (env.num_agents,):
        raise ValueError(f"actions.shape={array.shape} must be ({env.num_agents},)")
    if not np.issubdtype(array.dtype, np.integer):
        raise ValueError(f"actions.dtype={array.dtype} must be an integer type")
    bad = (array < 0) | (array >= env.num_actions)
    if bad.any():
        raise ValueError(f"actions={array.tolist()} out of range: each must be in "
                         f"[0, {env.num_actions}) (0 up, 1 down, 2 left, 3 right, 4 forward, "
                         f"5 backward, 6 stay)")
    return array.astype(np.int32)
