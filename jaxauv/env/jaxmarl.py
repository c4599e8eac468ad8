"""A jaxauv environment as a JaxMARL environment: an instance of JaxMARL's own ``MultiAgentEnv``.

JaxMARL code (its baselines, wrappers and utilities) runs on it unchanged::

    import jax
    from jaxmarl.wrappers.baselines import LogWrapper
    from jaxauv.env import jaxmarl as auv_marl

    env = LogWrapper(auv_marl.make("4v2", current=False))
    obs, state = env.reset(jax.random.PRNGKey(0))                  # {agent: [obs_dim]}
    actions = {a: env.action_space(a).sample(key) for a in env.agents}
    obs, state, rewards, dones, infos = env.step(key, state, actions)

What JaxMARL expects, and what this adapter does:

* ``reset(key)`` and ``step(key, state, actions)`` take no params: the :class:`EnvParams` are
  bound to the instance (``env.params``); :meth:`replace_params` returns an instance with others.
  :func:`make` takes them as ``EnvParams`` or as a mapping of fields to change (what a
  baseline's ``ENV_KWARGS`` in a config file can hold).
  The env is a static argument of JaxMARL's jitted methods, so each params value compiles once;
  to sweep params inside one program, vmap the core API (``jaxauv.make``) instead.
* ``step`` is JaxMARL's own: ``step_env`` then its auto-reset on ``dones["__all__"]``.
* ``observation_space(agent)`` is a ``Box`` of shape ``(obs_dim,)`` (normalised, unbounded) and
  ``action_space(agent)`` a ``Discrete(7)``; every action is always available
  (``get_avail_actions``). An agent's action may have shape ``()`` or ``(1,)``.
* ``infos`` hold per-agent values only, each ``[num_agents]`` (JaxMARL's wrappers and baselines
  reshape every info leaf to one value per agent): ``distance``, ``velocity_difference``,
  ``energy``, ``energy_used``, ``assignment``, ``alive``, ``actions``, each reward term as
  ``reward_<term>``, ``num_detected_targets``, ``num_detected_auvs``, and ``terminated`` /
  ``truncated`` repeated per agent. The raw jaxauv environment returns the full ``info``.

Code that builds its environment from a name, ``jaxmarl.make(config["ENV_NAME"], **kwargs)`` (as
JaxMARL's baselines do), runs unchanged after :func:`register`: ``jaxmarl.make("jaxauv_4v2",
current=False)`` then returns this adapter.

Seeds vmapped in one program (``jax.jit(jax.vmap(make_train(config)))``, as JaxMARL's baselines
do) can deadlock XLA:CPU in jax 0.10.2 through the orthogonal initialiser's batched QR: start such
a script with ``PJRT_NPROC=1`` (``docs/jaxmarl.md``, "Seeds vmapped in one program").

JaxMARL is an optional dependency (``pip install 'jaxauv[jaxmarl]'``); this module imports without
it and says how to install it when it is needed.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from typing import Any

import jax
import jax.numpy as jnp

from jaxauv.env.interface import Environment, require
from jaxauv.env.scenarios import SCENARIOS
from jaxauv.env.scenarios import make as make_core
from jaxauv.env.types import EnvParams
from jaxauv.env.wrappers import agent_actions, per_agent

INSTALL_HINT = ("jaxauv.env.jaxmarl needs JaxMARL: pip install 'jaxauv[jaxmarl]' "
                "(or pip install jaxmarl==0.2.0)")
_PER_AGENT_INFO = ("distance", "velocity_difference", "energy", "energy_used", "assignment",
                   "alive", "actions")


def _jaxmarl():
    try:
        from jaxmarl.environments import spaces
        from jaxmarl.environments.multi_agent_env import MultiAgentEnv
    except ImportError as err:
        raise ImportError(INSTALL_HINT) from err
    return MultiAgentEnv, spaces


def per_agent_info(info: dict, num_agents: int) -> dict:
    """The per-agent ``[N]`` part of a jaxauv step's ``info`` (see the module docstring)."""
    out = {name: info[name] for name in _PER_AGENT_INFO}
    out.update({f"reward_{term}": value for term, value in info["reward_terms"].items()})
    out["num_detected_targets"] = jnp.sum(info["detected_targets"], axis=-1, dtype=jnp.int32)
    out["num_detected_auvs"] = jnp.sum(info["detected_auvs"], axis=-1, dtype=jnp.int32)
    for flag in ("terminated", "truncated"):
        out[flag] = jnp.full((num_agents,), info[flag])
    return out


@functools.cache
def adapter_class() -> type:
    """The adapter class, a subclass of ``jaxmarl.environments.MultiAgentEnv`` (built on first use,
    so that importing :mod:`jaxauv.env.jaxmarl` does not import JaxMARL)."""
    base, spaces = _jaxmarl()

    class JaxAUVEnv(base):
        """A jaxauv :class:`~jaxauv.env.interface.Environment` with bound params, as JaxMARL's
        ``MultiAgentEnv`` (see :mod:`jaxauv.env.jaxmarl`)."""

        def __init__(self, env: Environment, params: Any, name: str | None = None):
            require("jaxauv.env.jaxmarl", env, unbatched=True, not_resetting=True)
            super().__init__(num_agents=env.num_agents)
            self.env, self.params = env, params
            self.agents = list(env.agents)
            self._name = name or type(env).__name__
            self.observation_spaces = {a: spaces.Box(-jnp.inf, jnp.inf, (env.obs_dim,))
                                       for a in self.agents}
            self.action_spaces = {a: spaces.Discrete(env.num_actions) for a in self.agents}

        def __repr__(self) -> str:
            return f"JaxAUVEnv({self.env!r})"

        def replace_params(self, params: Any = None, **changes) -> JaxAUVEnv:
            """A new instance with ``params`` (or the bound ones with ``changes`` replaced)."""
            if params is None:
                params = self.params.replace(**changes)
            elif changes:
                raise ValueError("give either params or field changes, not both")
            return type(self)(self.env, params, self._name)

        def reset(self, key: jax.Array):
            obs, state = self.env.reset(key, self.params)
            return per_agent(obs, self.agents), state

        def step_env(self, key: jax.Array, state: Any, actions: dict):
            obs, state, rewards, done, info = self.env.step(
                key, state, agent_actions(actions, self.agents), self.params)
            dones = {a: done for a in self.agents}
            dones["__all__"] = done
            return (per_agent(obs, self.agents), state, per_agent(rewards, self.agents), dones,
                    per_agent_info(info, self.num_agents))

        def get_avail_actions(self, state: Any) -> dict:
            return {a: jnp.ones((self.env.num_actions,), bool) for a in self.agents}

        @property
        def name(self) -> str:
            return self._name

        @property
        def agent_classes(self) -> dict:
            return {"auv": list(self.agents)}

    return JaxAUVEnv


def wrap(env: Environment, params: Any, name: str | None = None):
    """Any unbatched, non-resetting jaxauv environment (``TrackingEnv``, ``HSARLWrapper``) with
    its ``params`` bound, as a JaxMARL ``MultiAgentEnv``."""
    return adapter_class()(env, params, name)


def params_with(params: EnvParams, changes: Mapping[str, Any]) -> EnvParams:
    """``params`` with the fields in ``changes`` replaced, each value cast to the field's dtype
    (so that a config file's ``5.0`` or ``1`` gives the same program as the float32 default)."""
    fields = {f.name for f in dataclasses.fields(params)}
    unknown = sorted(set(changes) - fields)
    if unknown:
        raise ValueError(f"unknown EnvParams field(s) {unknown}")
    return params.replace(**{name: jnp.asarray(value, jnp.asarray(getattr(params, name)).dtype)
                             for name, value in changes.items()})


def make(scenario: str, current: bool | str = False,
         params: EnvParams | Mapping[str, Any] | None = None, **config):
    """The scenario ``"4v2"``, ``"6v3"`` or ``"12v4"`` as a JaxMARL ``MultiAgentEnv``.

    ``current`` and ``config`` as in :func:`jaxauv.make`. ``params`` replaces the scenario's
    default :class:`EnvParams`: an ``EnvParams``, or a mapping of the fields to change in the
    default (:func:`params_with`), which a config file can hold, e.g. ``ENV_KWARGS: {current:
    false, params: {w_precision: 5.0}}`` for a JaxMARL baseline.
    """
    env, default = make_core(scenario, current=current, **config)
    if isinstance(params, Mapping):
        params = params_with(default, params)
    return wrap(env, default if params is None else params, name=f"jaxauv_{scenario}")


#: JaxMARL environment ids of the scenarios, for :func:`register`
JAXMARL_IDS = {f"jaxauv_{scenario}": scenario for scenario in SCENARIOS}


def register() -> None:
    """Make ``jaxmarl.make`` build the jaxauv scenarios by id (``"jaxauv_4v2"``, ``"jaxauv_6v3"``,
    ``"jaxauv_12v4"``; keywords go to :func:`make`) and list them in
    ``jaxmarl.registered_envs``.

    JaxMARL 0.2.0 has no registration hook (its ``make`` is a fixed chain of names), so this
    replaces ``jaxmarl.make`` and ``jaxmarl.registration.make`` with a function that builds
    jaxauv ids and hands every other id to JaxMARL's own ``make``. Call it before the code that
    looks ``make`` up (``import jaxmarl; jaxmarl.make(...)`` looks it up at each call; a
    ``from jaxmarl import make`` done earlier keeps the original). Calling it again does nothing.
    """
    _jaxmarl()
    import jaxmarl
    from jaxmarl import registration

    original = registration.make
    if getattr(original, "jaxauv_ids", None):
        return

    def make_with_jaxauv(env_id: str, **env_kwargs):
        if env_id in JAXMARL_IDS:
            return make(JAXMARL_IDS[env_id], **env_kwargs)
        return original(env_id, **env_kwargs)

    make_with_jaxauv.jaxauv_ids = tuple(JAXMARL_IDS)
    make_with_jaxauv.__doc__ = original.__doc__
    registration.make = jaxmarl.make = make_with_jaxauv
    for env_id in JAXMARL_IDS:
        if env_id not in registration.registered_envs:
            registration.registered_envs.append(env_id)


def __getattr__(name: str):
    if name == "JaxAUVEnv":
        return adapter_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
