"""The trainer: ``make_train(cfg)`` -> pure jittable functions, and the sweep over members.

No file, figure or summary here: :mod:`jaxauv.training.runner` runs these chunk by chunk with
progress, checkpoints and resume, and writes the run directory.

One training *iteration* is ``update_every`` vectorised steps of ``num_envs`` auto-resetting
environments (every transition goes to the algorithm's ``observe``) followed by
``updates_per_iter`` calls of the algorithm's ``update``. A run is ``num_iterations`` iterations,
cut into ``chunks`` equal chunks; a chunk is a ``lax.scan`` over iterations, so the whole run is
``lax.scan`` over chunks (:attr:`Trainer.train`, one jitted function) or a host loop over one
compiled chunk function (:func:`jaxauv.training.runner.run`).

A *sweep* runs ``seeds x lr x tau`` members in one program: ``jax.vmap`` over members, and, with
several devices, the member axis sharded over a 1-D ``jax.sharding.Mesh`` named ``"sweep"``;
the devices may belong to several processes (:mod:`jaxauv.training.distributed`).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from jaxauv.algos import REGISTRY, Algorithm, EnvSpec, HParams, Transition
from jaxauv.algos.common import hparams_of
from jaxauv.config import TrainConfig
from jaxauv.env import LogWrapper, VecEnv, world_state, world_state_dim
from jaxauv.env.scenarios import make as make_env
from jaxauv.evaluation.rollout import rollout, scripted_policy
from jaxauv.hierarchy import HSARLConfig, HSARLWrapper, LinkParams, tracking_state

#: metrics the trainer records every iteration, each ``[members, iterations]`` in the results;
#: the algorithm's own (the keys of its ``update`` metrics: losses, entropy, ...) follow them.
METRICS = ("env_steps", "episodes", "episode_return", "final_distance", "final_energy")
#: the final evaluation's scores (``Results.evaluation`` keys) and their
#: :func:`jaxauv.evaluation.metrics.steady_state` names; ``return`` is added beside them
EVALUATION_SCORES = {"distance": "final_distance", "accuracy": "accuracy",
                     "hold_accuracy": "hold_accuracy", "error": "error", "arrival": "arrival"}


class Carry(struct.PyTreeNode):
    """The full training state of one member (a pytree; what a checkpoint holds).

    Attributes:
        algo: the algorithm's state (networks, optimisers, targets, replay buffer).
        env_state: ``LogWrapper`` states of the ``E`` environments.
        obs: float32 ``[E, N, D]`` current observations.
        key: uint32 ``[2]`` PRNG key.
        step: int32 ``[]`` vectorised environment steps done.
        episodes: int32 ``[]`` episodes finished (all envs).
        final_distance: float32 ``[E]`` mean AUV-target distance (m) at the end of each env's
            last finished episode (the start distance until one finishes).
        final_energy: float32 ``[E]`` remaining system energy (J, sum over AUVs) at the end of
            each env's last finished episode (the initial energy until one finishes).
        last_rewards: float32 ``[E, N]`` the scaled rewards of each env's latest step (zeros
            after a reset): the next transition's ``prev_rewards``.
    """

    algo: Any
    env_state: Any
    obs: jax.Array
    key: jax.Array
    step: jax.Array
    episodes: jax.Array
    final_distance: jax.Array
    final_energy: jax.Array
    last_rewards: jax.Array


class Trainer(NamedTuple):
    """Pure functions of one member (vmap them for a sweep).

    Attributes:
        init: ``(key uint32 [2], hp) -> Carry``.
        chunk: ``(Carry, hp) -> (Carry, metrics {name: float32 [iterations_per_chunk]})``.
        train: ``(key, hp) -> (Carry, metrics {name: [num_iterations]})``: the whole run.
        evaluate: ``(Carry, key, policy=0) -> {"distance", "alive": [E, T, N], "return":
            [E, N]}``: one episode (:func:`jaxauv.evaluation.rollout.rollout`, the episode of
            ``split(key, eval_envs)[e]``, as :func:`jaxauv.evaluation.evaluate.record_episodes` runs it) in
            each of ``eval_envs`` fresh environments with the greedy policy (``policy`` 0), the
            uniform random policy (1) or the scripted controller (2;
            :func:`jaxauv.evaluation.rollout.scripted_policy`): each AUV's distance to its target (m) and
            liveness at every step, and its episode return (environment reward units,
            unscaled). :func:`jaxauv.training.runner.run` scores them with :func:`jaxauv.evaluation.metrics.steady_state` on the
            keys of :func:`jaxauv.evaluation.metrics.evaluation_key`.
        curve: ``(Carry, key) -> {"distance", "alive": [curve_envs, T, N]}``: the greedy
            policy's episodes of the learning curve, the first ``curve_envs`` of
            :attr:`evaluate`'s episodes for the same key (the same trajectories).
        train_with_curve: ``(key, hp, eval_key) -> (Carry, metrics, curve)``: :attr:`train`
            with :attr:`curve`'s episodes after every chunk (leaves ``[chunks, curve_envs, T,
            N]``), all in one program.
        hparams: the config's :class:`HParams` (one member).
        member_axis: the name the functions expect for the sweep's member ``vmap`` axis
            (``jax.vmap(fn, axis_name=member_axis)``), or ``None`` if they run on their own.
    """

    init: Any
    chunk: Any
    train: Any
    evaluate: Any
    curve: Any
    train_with_curve: Any
    hparams: HParams
    member_axis: str | None = None


#: the name of a sweep's member ``vmap`` axis: the environments' auto-reset is reduced over it,
#: so that it runs only at steps where some environment of some member finished
MEMBER_AXIS = "members"


def env_for(cfg: TrainConfig):
    """The environment and parameters a config trains on (reshaping and precision weights
    applied): the :class:`jaxauv.env.TrackingEnv` and its ``EnvParams``, or with
    ``cfg.hsarl.enabled`` the :class:`jaxauv.hierarchy.HSARLWrapper` around it and its
    ``HSARLParams`` (``env.env_params(params)`` gives the ``EnvParams`` either way)."""
    env, params = make_env(cfg.scenario, current=cfg.current, episode_length=cfg.episode_length,
                           observation=cfg.observation)
    params = params.replace(reshape_weight=jnp.float32(cfg.reshape_weight),
                            w_precision=jnp.float32(cfg.precision_weight))
    if cfg.start_distance is not None:
        params = params.replace(start_distance_range=jnp.asarray(cfg.start_distance, jnp.float32))
    if not cfg.hsarl.enabled:
        return env, params
    h = cfg.hsarl
    wrapper = HSARLWrapper(env, HSARLConfig(beacon_interval=h.beacon_interval,
                                            critic_scope=cfg.algo.critic_scope),
                           LinkParams(loss_prob=h.link_loss, bit_rate=h.bit_rate))
    return wrapper, wrapper.default_params(params, num_failures=h.failures,
                                           failure_window=h.failure_window)


def env_spec(env: Any) -> EnvSpec:
    """What an algorithm needs to know of ``env``: its sizes, observation layout and
    world-state size."""
    return EnvSpec(env.num_agents, env.obs_dim, env.num_actions, env.layout,
                   world_state_dim(env.num_agents, env.num_targets))


def algorithm_for(cfg: TrainConfig, env: Any) -> Algorithm:
    """The pure functions of ``cfg.algo`` for environment ``env`` (as :func:`env_for` makes it),
    with rollout storage of ``update_every`` steps of ``num_envs`` environments for an
    on-policy algorithm. The spec carries the number of environments and the episode length:
    a replay buffer then stores each observation once, and MAPPO bounds the truncations in a
    rollout."""
    spec = env_spec(env).replace(num_envs=cfg.num_envs, episode_length=cfg.episode_length)
    storage = {"num_envs": cfg.num_envs, "rollout_length": cfg.update_every} \
        if cfg.algo.on_policy else {}
    return REGISTRY[cfg.algo.name](cfg.algo, spec, cfg.total_steps, **storage)


def make_train(cfg: TrainConfig, member_axis: str | None = None) -> Trainer:
    """Build the trainer of ``cfg`` (validated here, on the host, before anything is traced).

    The ``num_envs`` environments of a member step as one :class:`jaxauv.env.VecEnv`, whose
    auto-reset runs only at steps where an episode ended. ``member_axis`` (see
    :data:`MEMBER_AXIS`): the functions will run ``vmap``-ped over members under that axis name,
    and the reset's condition is taken over all members, so that it stays a condition (without
    it, a vmapped condition runs the reset at every step; the results are the same)."""
    cfg.validate()
    base_env, params = env_for(cfg)
    e = cfg.num_envs
    shared_currents = cfg.current and cfg.num_currents is not None
    env = LogWrapper(VecEnv(base_env, e, cfg.num_currents if shared_currents else None,
                            member_axis=member_axis))

    def env_states(log_state):
        return tracking_state(log_state.env_state.envs)

    algo = algorithm_for(cfg, base_env)

    def init(key: jax.Array, hp: HParams) -> Carry:
        k_algo, k_env, key = jax.random.split(key, 3)
        obs, env_state = env.reset(k_env, params)
        states = env_states(env_state)
        start = jnp.linalg.norm(states.auv_pos - states.target_pos[
            jnp.arange(e)[:, None], states.assignment], axis=-1).mean(-1)
        return Carry(algo.init(k_algo, hp), env_state, obs, key, jnp.zeros((), jnp.int32),
                     jnp.zeros((), jnp.int32), start, states.energy.sum(-1),
                     jnp.zeros((e, env.num_agents), jnp.float32))

    def env_step(carry: Carry, _):
        key, k_act, k_env = jax.random.split(carry.key, 3)
        actions = algo.act(carry.algo, carry.obs, k_act, True, carry.step)
        obs, env_state, rewards, done, info = env.step(k_env, carry.env_state, actions, params)
        scaled = rewards * cfg.reward_scale
        # the formation this step was taken in (under HSARL it changes at a re-plan)
        formation = jnp.where(info["alive"], info["assignment"], -1).astype(jnp.int32)
        items = Transition(carry.obs, actions, scaled, info["final_observation"],
                           info["terminated"].astype(jnp.float32), done.astype(jnp.float32),
                           carry.last_rewards, formation)
        if algo.world_state:  # the true state before the step and after it (pre-reset)
            items = items._replace(state=world_state(env_states(carry.env_state)),
                                   next_state=world_state(tracking_state(info["final_state"])))
        return carry.replace(
            algo=algo.observe(carry.algo, items), env_state=env_state, obs=obs, key=key,
            step=carry.step + 1, episodes=carry.episodes + jnp.sum(done, dtype=jnp.int32),
            final_distance=jnp.where(done, info["distance"].mean(-1), carry.final_distance),
            final_energy=jnp.where(done, info["energy"].sum(-1), carry.final_energy),
            last_rewards=jnp.where(done[:, None], 0.0, scaled),
        ), None

    def iteration(carry: Carry, hp: HParams):
        carry, _ = jax.lax.scan(env_step, carry, None, cfg.update_every)
        key, k_upd = jax.random.split(carry.key)

        def one_update(algo_state, k):
            return algo.update(algo_state, k, hp)

        algo_state, losses = jax.lax.scan(one_update, carry.algo,
                                          jax.random.split(k_upd, cfg.updates_per_iter))
        carry = carry.replace(algo=algo_state, key=key)
        metrics = {name: value[-1] for name, value in losses.items()}
        metrics.update(
            env_steps=(carry.step * e).astype(jnp.float32),
            episodes=carry.episodes.astype(jnp.float32),
            episode_return=jnp.mean(carry.env_state.returned_episode_return),
            final_distance=jnp.mean(carry.final_distance),
            final_energy=jnp.mean(carry.final_energy))
        return carry, metrics

    def chunk(carry: Carry, hp: HParams):
        return jax.lax.scan(lambda c, _: iteration(c, hp), carry, None, cfg.iterations_per_chunk)

    def train(key: jax.Array, hp: HParams):
        carry, metrics = jax.lax.scan(lambda c, _: chunk(c, hp), init(key, hp), None, cfg.chunks)
        return carry, jax.tree.map(lambda x: x.reshape(-1), metrics)

    scripted = scripted_policy(base_env, base_env.env_params(params))

    def evaluate(carry: Carry, key: jax.Array, policy: jax.Array | int = 0):
        def choose(k, obs, state):
            # one traced program for the three policies: compiled once, run for each; each is
            # what jaxauv evaluate runs (LearnedPolicy, random_policy, scripted_policy)
            greedy = algo.act(carry.algo, obs[None], k, False, state.step)[0]
            options = jnp.stack([greedy, jax.random.randint(k, greedy.shape, 0, env.num_actions),
                                 scripted(k, obs, state)])
            return options[policy]

        record = jax.vmap(lambda k: rollout(base_env, params, choose, k, cfg.episode_length))(
            jax.random.split(key, cfg.eval_envs))
        return {"distance": record["distance"], "alive": record["alive"],
                "return": record["reward"].sum(1)}

    def curve(carry: Carry, key: jax.Array):
        def greedy(k, obs, state):
            return algo.act(carry.algo, obs[None], k, False, state.step)[0]

        keys = jax.random.split(key, cfg.eval_envs)[:cfg.curve_envs]
        record = jax.vmap(lambda k: rollout(base_env, params, greedy, k, cfg.episode_length))(keys)
        return {"distance": record["distance"], "alive": record["alive"]}

    def train_with_curve(key: jax.Array, hp: HParams, eval_key: jax.Array):
        def chunk_and_curve(c, _):
            c, metrics = chunk(c, hp)
            return c, (metrics, curve(c, eval_key))

        carry, (metrics, episodes) = jax.lax.scan(chunk_and_curve, init(key, hp), None,
                                                  cfg.chunks)
        return carry, jax.tree.map(lambda x: x.reshape(-1), metrics), episodes

    return Trainer(init, chunk, train, evaluate, curve, train_with_curve, hparams_of(cfg.algo),
                   member_axis)


# ------------------------------------------------------------------------------ sweeps
@dataclasses.dataclass(frozen=True)
class Members:
    """The members of a sweep, in the order of the vmapped axis (seeds vary fastest)."""

    seed: np.ndarray  # int [M] seed number
    lr: np.ndarray  # float32 [M]
    tau: np.ndarray  # float32 [M]
    knobs: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)  # float32 [M] each

    def __len__(self) -> int:
        return len(self.seed)

    def configuration(self, k: int) -> dict[str, float]:
        """Member ``k``'s hyperparameters: ``{"lr", "tau", knob: value}``."""
        return {"lr": float(self.lr[k]), "tau": float(self.tau[k]),
                **{name: float(values[k]) for name, values in self.knobs.items()}}


def sweep_members(cfg: TrainConfig) -> tuple[Members, jax.Array, HParams]:
    """Members, their keys (uint32 ``[M, 2]``) and :class:`HParams` (leaves ``[M]``).

    Members run every combination of ``sweep.lr x sweep.tau x`` the knobs' values (or each of
    ``sweep.configurations``), each on seeds ``sweep.seed .. sweep.seed + seeds - 1``. The same
    seed gets the same key whatever its hyperparameters (common random numbers).
    """
    defaults = hparams_of(cfg.algo)
    names = list(defaults.knobs)
    base_values = {"lr": cfg.algo.lr, "tau": cfg.algo.tau,
                   **{name: float(defaults.knobs[name]) for name in names}}
    if cfg.sweep.configurations:
        points = [tuple({**base_values, **dict(point)}.values())
                  for point in cfg.sweep.configurations]
    else:
        swept = dict(cfg.sweep.knobs)
        axes = [tuple(cfg.sweep.lr) or (cfg.algo.lr,), tuple(cfg.sweep.tau) or (cfg.algo.tau,)]
        axes += [tuple(swept.get(name, (base_values[name],))) for name in names]
        points = list(itertools.product(*axes))
    seeds = range(cfg.sweep.seed, cfg.sweep.seed + cfg.sweep.seeds)
    grid = np.asarray([(*values, s) for values in points for s in seeds])
    columns = grid[:, :-1].astype(np.float32).T  # lr, tau, then the knobs
    members = Members(grid[:, -1].astype(np.int64), columns[0], columns[1],
                      dict(zip(names, columns[2:], strict=True)))
    base = jax.random.PRNGKey(0)
    keys = jax.vmap(lambda s: jax.random.fold_in(base, s))(jnp.asarray(members.seed))
    return members, keys, HParams(lr=jnp.asarray(members.lr), tau=jnp.asarray(members.tau),
                                  knobs={n: jnp.asarray(v) for n, v in members.knobs.items()})


def member_sharding(num_members: int, devices: list | None = None) -> NamedSharding:
    """Sharding of the member axis over as many devices as divide ``num_members``. In a
    multi-process sweep (:mod:`jaxauv.training.distributed`) every device must hold members."""
    devices = jax.devices() if devices is None else devices
    if jax.process_count() > 1 and num_members % len(devices):
        raise ValueError(f"a sweep over {jax.process_count()} processes spreads its members "
                         f"evenly over all {len(devices)} devices: {num_members} members do not "
                         f"divide (choose seeds x hyperparameters as a multiple of "
                         f"{len(devices)})")
    count = max(k for k in range(1, len(devices) + 1) if num_members % k == 0)
    mesh = Mesh(np.asarray(devices[:count]), ("sweep",))
    return NamedSharding(mesh, PartitionSpec("sweep"))


class SweepFunctions(NamedTuple):
    """Jitted, member-vmapped functions of a sweep (leaves carry a leading ``[M]`` axis)."""

    trainer: Trainer
    sharding: NamedSharding | None
    init: Any  # (keys [M, 2], hp [M]) -> Carry
    chunk: Any  # (Carry, hp) -> (Carry, metrics {name: [M, iterations_per_chunk]}); donates Carry
    evaluate: Any  # (Carry, keys, policy [M]) -> {"distance", "alive": [M, E, T, N], "return"}
    curve: Any  # (Carry, keys) -> {"distance", "alive": [M, curve_envs, T, N]}
    #: ahead-of-time compiled ``chunk`` and ``curve`` (:func:`compiled_functions`), kept so that
    #: later runs of the same config in this process reuse them
    executables: dict


def jit_sweep(trainer: Trainer, sharding: NamedSharding | None = None) -> SweepFunctions:
    """Jit the member-vmapped functions of ``trainer``; sharded over ``sharding`` if given.

    ``chunk`` donates its carry: XLA writes the new carry into the old one's buffers (the
    replay buffers are most of it), so a chunk needs one copy of the
    training state, not two. A carry passed to ``chunk`` is consumed; use the one it returns.
    """
    def members(fn):
        """``fn`` vmapped over members; with a sharding, each device runs its own members'
        vmap (``shard_map``): the members are independent, and the partitioner would otherwise
        add collectives across devices (a vmapped while-loop's predicate is reduced over the
        whole batch; XLA partitions ``top_k`` with an all-gather), which cost a gloo round
        trip each between processes."""
        batched = jax.vmap(fn, axis_name=trainer.member_axis)
        if sharding is None:
            return batched
        # every input and output is split along the members (nothing replicated to check)
        return jax.shard_map(batched, mesh=sharding.mesh, in_specs=sharding.spec,
                             out_specs=sharding.spec, check_vma=False)

    kwargs = {} if sharding is None else {"in_shardings": sharding, "out_shardings": sharding}
    return SweepFunctions(trainer, sharding,
                          jax.jit(members(trainer.init), **kwargs),
                          jax.jit(members(trainer.chunk), donate_argnums=0, **kwargs),
                          jax.jit(members(trainer.evaluate), **kwargs),
                          jax.jit(members(trainer.curve), **kwargs), {})


@functools.lru_cache(maxsize=8)
def compiled_sweep(cfg: TrainConfig, shard: bool = True) -> SweepFunctions:
    """:func:`jit_sweep` of ``make_train(cfg)``, cached per (hashable) config so that repeated
    runs in one process (resume, tests, notebooks) reuse the compiled chunk function. With
    ``shard`` and several devices the member axis is sharded over them."""
    sharding = member_sharding(cfg.num_members) if shard and len(jax.devices()) > 1 else None
    return jit_sweep(make_train(cfg, MEMBER_AXIS), sharding)


def compiled_functions(fns: SweepFunctions, carry: Any, hp: HParams, eval_keys: jax.Array,
                       with_curve: bool) -> tuple[Any, Any]:
    """``fns.chunk`` and ``fns.curve`` (``None`` without a curve) compiled ahead of time for
    these shapes (``carry`` may be ``ShapeDtypeStruct`` leaves), so that their compile is timed
    apart from the chunks; compiled once per :class:`SweepFunctions`."""
    if "chunk" not in fns.executables:
        fns.executables["chunk"] = fns.chunk.lower(carry, hp).compile()
    if with_curve and "curve" not in fns.executables:
        fns.executables["curve"] = fns.curve.lower(carry, eval_keys).compile()
    return fns.executables["chunk"], fns.executables.get("curve") if with_curve else None
