"""JaxMARL's own baselines, unchanged, on a jaxauv scenario, scored by jaxauv's own evaluation.

A *peer* is a baseline script of JaxMARL's repository (:data:`PEERS`): ``ippo_ff_mpe.py``
(independent PPO, one shared 64-64 actor-critic) and ``pqn_vdn_ff.py`` (PQN with a VDN sum of
the agents' Q-values). They are not part of the ``jaxmarl`` package; ``experiments/fetch_jaxmarl.sh``
puts them, at the pinned :data:`JAXMARL_COMMIT`, into the gitignored checkout :data:`CHECKOUT`.
This module imports each script's module from there and calls its own ``make_train(config)``
(its own network class, loss and loop, its own wrappers), with ``config`` read from the
script's own YAML files and a few overrides (:func:`peer_config`): the environment
(``jaxmarl.make("jaxauv_4v2", ...)`` after :func:`jaxauv.env.jaxmarl.register`, the reward of
jaxauv's trainer), ``TOTAL_TIMESTEPS``, ``NUM_SEEDS``, wandb off.

What is measured (:func:`measure`), per peer and per ``TOTAL_TIMESTEPS`` budget, each budget
its own training run from scratch (the scripts anneal their learning rate or exploration over
``TOTAL_TIMESTEPS``, so a shorter budget is not a prefix of a longer one):

* ``S`` seeds trained in one program, ``jax.jit(jax.vmap(make_train(config)))`` on the seed
  keys the scripts' own ``main`` makes (``split(PRNGKey(SEED), NUM_SEEDS)``), compiled
  ahead of time and timed apart from the run;
* each seed's final greedy policy (argmax of the actor's logits or of the Q-values, the
  script's network class with the trained variables) plays jaxauv's evaluation episodes of
  jaxauv seed ``s`` (:func:`episodes`): ``split(evaluation_key(s), eval_envs)`` on the plain
  environment of :func:`jaxauv.training.trainer.env_for` with :func:`jaxauv.evaluation.rollout.rollout`, what the
  trainer's ``evaluate`` plays; the curve's point is the first ``curve_envs`` of them
  (:func:`jaxauv.evaluation.curves.score_episodes`), the scripted controller's level is its score on the
  same episodes.

The budgets make one :class:`jaxauv.evaluation.curves.Curve` (one point per budget: transitions per seed,
the run's gradient steps, the run's wall seconds with all seeds together) and a
``time_to_accuracy`` summary (:func:`summary_of`) that the time-to-accuracy page shows beside
jaxauv's algorithms.
"""

from __future__ import annotations

import copy
import dataclasses
import importlib.util
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxauv.config import PRECISION_WEIGHT, TrainConfig, reward_label
from jaxauv.evaluation.curves import SCORES, Curve, score_episodes
from jaxauv.evaluation.metrics import evaluation_key, steady_state
from jaxauv.evaluation.rollout import Policy, rollout, scripted_policy

#: the JaxMARL commit whose baselines run with the jaxmarl 0.2.0 package and jax 0.10
#: (``experiments/fetch_jaxmarl.sh`` fetches it)
JAXMARL_COMMIT = "c793d095618c6d3edfb5632802348f57b70a4b94"
#: the checkout of JaxMARL's ``baselines/``, relative to the repository root (gitignored)
CHECKOUT = Path(".jaxmarl")
#: the ``TOTAL_TIMESTEPS`` budgets of a curve by default (env steps per seed)
TIMESTEPS = (250_000, 500_000, 1_000_000, 2_000_000)
FETCH_HINT = ("JaxMARL's baselines are not in {checkout}: run `bash experiments/fetch_jaxmarl.sh` "
              "(it clones https://github.com/FLAIROx/JaxMARL at {commit}; offline, it says how "
              "to use a local copy)")


# ------------------------------------------------------------------------------ the scripts
@dataclasses.dataclass(frozen=True)
class Peer:
    """One JaxMARL baseline script and how to read its trained state (subclasses per script).

    Attributes:
        algo: the algorithm's name in summaries (``jaxmarl_ippo``).
        script: the script, relative to the checkout.
        configs: its YAML config files, relative to the checkout, as its ``main`` loads them.
        overrides: config values set besides the environment and the budget (recorded).
    """

    algo: str
    script: str
    configs: tuple[str, ...]
    overrides: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def base_config(self, checkout: Path) -> dict[str, Any]:
        """The script's config as its hydra ``main`` composes it (without the command line)."""
        from omegaconf import OmegaConf

        return OmegaConf.to_container(OmegaConf.load(checkout / self.configs[0]), resolve=True)

    def make_train(self, module: Any, config: dict[str, Any]) -> tuple[Callable, Any]:
        """``(train, env)``: the script's ``train(rng)`` and the JaxMARL env it trains on."""
        raise NotImplementedError

    def variables(self, out: Mapping[str, Any]) -> Any:
        """The trained network variables in ``train``'s output (leading seed axis)."""
        raise NotImplementedError

    def network(self, module: Any, config: Mapping[str, Any], env: Any) -> tuple[Any, Callable]:
        """``(network, features)``: the script's network as its ``make_train`` builds it, and
        ``features(obs [N, obs_dim]) -> [N, F]``, what that network reads for each agent."""
        raise NotImplementedError

    def observed(self, module: Any, config: Mapping[str, Any], env: Any, key: jax.Array
                 ) -> tuple[jax.Array, jax.Array]:
        """``(rows, obs)`` of one reset of ``env``: the per-agent rows the script feeds its
        network (through its own code: its batchify or its rollout wrapper) and the
        observations ``[N, obs_dim]`` the adapter stacked from, to check :meth:`network`'s
        ``features`` against."""
        raise NotImplementedError

    def greedy(self, network: Any, features: Callable) -> Callable[[Any], Policy]:
        """``policy_of(variables) -> Policy``: the greedy policy of one seed's variables."""
        raise NotImplementedError

    def counts(self, config: Mapping[str, Any], out: Mapping[str, Any]) -> dict[str, int]:
        """``transitions`` (env steps per seed) and ``updates`` (gradient steps per seed) of
        the run, read off the trained state where it counts them."""
        raise NotImplementedError

    def recipe(self, config: Mapping[str, Any]) -> dict[str, Any]:
        """The fields of ``config`` that set the run's data and updates (num_envs, rollout,
        samples per gradient step, network width)."""
        raise NotImplementedError


def _same_per_seed(values: Any, what: str) -> int:
    values = np.asarray(values).ravel()
    if not (values == values[0]).all():
        raise ValueError(f"{what} differs between seeds: {values}")
    return int(values[0])


@dataclasses.dataclass(frozen=True)
class IPPO(Peer):
    """``baselines/IPPO/ippo_ff_mpe.py``: ``make_train(config)`` builds its environment with
    ``jaxmarl.make(ENV_NAME, **ENV_KWARGS)`` and ``MPELogWrapper``; ``ActorCritic``."""

    def make_train(self, module, config):
        import jaxmarl

        return module.make_train(config), jaxmarl.make(config["ENV_NAME"], **config["ENV_KWARGS"])

    def variables(self, out):
        return out["runner_state"][0].params

    def network(self, module, config, env):
        network = module.ActorCritic(env.action_space(env.agents[0]).n,
                                     activation=config["ACTIVATION"])
        return network, lambda obs: obs  # one shared network over each agent's own row

    def observed(self, module, config, env, key):
        obs, _ = env.reset(key)
        rows = module.batchify(obs, env.agents, env.num_agents)  # one env: num_agents rows
        return rows, jnp.stack([obs[a] for a in env.agents])

    def greedy(self, network, features):
        def policy_of(variables):
            def policy(key, obs, state):
                pi, _ = network.apply(variables, features(obs))
                return jnp.argmax(pi.logits, axis=-1)
            return policy
        return policy_of

    def counts(self, config, out):
        # make_train writes NUM_UPDATES into config; TrainState.step counts apply_gradients
        return {"transitions": config["NUM_UPDATES"] * config["NUM_STEPS"] * config["NUM_ENVS"],
                "updates": _same_per_seed(out["runner_state"][0].step, "gradient steps")}

    def recipe(self, config):
        rollout_steps = config["NUM_ENVS"] * config["NUM_STEPS"]
        return {"num_envs": config["NUM_ENVS"], "rollout_steps": config["NUM_STEPS"],
                "epochs": config["UPDATE_EPOCHS"], "minibatches": config["NUM_MINIBATCHES"],
                "batch_size": rollout_steps // config["NUM_MINIBATCHES"], "hidden": 64,
                "update_to_data": config["UPDATE_EPOCHS"]}


@dataclasses.dataclass(frozen=True)
class PQNVDN(Peer):
    """``baselines/QLearning/pqn_vdn_ff.py``: ``make_train(config, env)`` with the env of its
    ``env_from_config`` (``LogWrapper(jaxmarl.make(ENV_NAME, **ENV_KWARGS))``), inside it
    ``CTRolloutManager`` (each agent's observation with its one-hot id); ``QNetwork``."""

    def base_config(self, checkout):
        from omegaconf import OmegaConf

        # hydra's composition: config.yaml with `+alg=...` under "alg", then single_run's merge
        config = OmegaConf.to_container(OmegaConf.load(checkout / self.configs[0]), resolve=True)
        config["alg"] = OmegaConf.to_container(OmegaConf.load(checkout / self.configs[1]),
                                               resolve=True)
        return {**config, **config["alg"]}

    def make_train(self, module, config):
        env, _ = module.env_from_config(copy.deepcopy(config))
        return module.make_train(config, env), env

    def variables(self, out):
        state = out["runner_state"][0]
        return {"params": state.params, "batch_stats": state.batch_stats}

    def _manager(self, module, env):
        return module.CTRolloutManager(env, batch_size=1, preprocess_obs=True)

    def network(self, module, config, env):
        manager = self._manager(module, env)
        network = module.QNetwork(action_dim=manager.max_action_space,
                                  hidden_size=config["HIDDEN_SIZE"],
                                  num_layers=config["NUM_LAYERS"],
                                  norm_type=config["NORM_TYPE"],
                                  norm_input=config.get("NORM_INPUT", False),
                                  dueling=config.get("DUELING", False))
        return network, rollout_features(manager)

    def observed(self, module, config, env, key):
        manager = self._manager(module, env)
        obs, _ = manager.wrapped_reset(key)
        raw, _ = env.reset(key)
        return (jnp.stack([obs[a] for a in env.agents]),
                jnp.stack([raw[a] for a in env.agents]))

    def greedy(self, network, features):
        def policy_of(variables):
            def policy(key, obs, state):
                # every action is always available (the adapter's get_avail_actions), so the
                # script's masked argmax is the plain one
                return jnp.argmax(network.apply(variables, features(obs), False), axis=-1)
            return policy
        return policy_of

    def counts(self, config, out):
        state = out["runner_state"][0]
        return {"transitions": _same_per_seed(state.timesteps, "env steps"),
                "updates": _same_per_seed(state.grad_steps, "gradient steps")}

    def recipe(self, config):
        rollout_steps = config["NUM_ENVS"] * config["NUM_STEPS"]
        return {"num_envs": config["NUM_ENVS"], "rollout_steps": config["NUM_STEPS"],
                "epochs": config["NUM_EPOCHS"], "minibatches": config["NUM_MINIBATCHES"],
                "batch_size": rollout_steps // config["NUM_MINIBATCHES"],
                "hidden": config["HIDDEN_SIZE"], "update_to_data": config["NUM_EPOCHS"]}


def rollout_features(manager: Any) -> Callable[[jax.Array], jax.Array]:
    """``features(obs [N, obs_dim]) -> [N, F]``: each agent's observation as JaxMARL's
    ``CTRolloutManager`` hands it to a Q-learner (its own ``_preprocess_obs``: flattened,
    padded to the longest observation, the agent's one-hot id appended)."""
    ids = jnp.stack([manager.agents_one_hot[a] for a in manager.agents])
    return lambda obs: jax.vmap(manager._preprocess_obs)(obs, ids)


#: the peers by algorithm name; the test set (TEST_DURING_TRAINING) of PQN is off: the run is
#: scored by jaxauv's evaluation afterwards, and jaxauv's timing leaves evaluations out too
PEERS: dict[str, Peer] = {
    "jaxmarl_ippo": IPPO("jaxmarl_ippo", "baselines/IPPO/ippo_ff_mpe.py",
                         ("baselines/IPPO/config/ippo_ff_mpe.yaml",)),
    "jaxmarl_pqn_vdn": PQNVDN("jaxmarl_pqn_vdn", "baselines/QLearning/pqn_vdn_ff.py",
                              ("baselines/QLearning/config/config.yaml",
                               "baselines/QLearning/config/alg/pqn_vdn_ff_mpe.yaml"),
                              {"TEST_DURING_TRAINING": False}),
}


def checkout_commit(checkout: str | Path = CHECKOUT) -> str:
    """The JaxMARL commit of ``checkout`` (its ``JAXMARL_COMMIT`` file); raises
    ``FileNotFoundError`` saying how to fetch it when the checkout is absent."""
    checkout = Path(checkout)
    marker = checkout / "JAXMARL_COMMIT"
    if not marker.exists():
        raise FileNotFoundError(FETCH_HINT.format(checkout=checkout, commit=JAXMARL_COMMIT))
    return marker.read_text().strip()


def load_script(peer: Peer, checkout: str | Path = CHECKOUT) -> Any:
    """Import ``peer``'s script from ``checkout`` as a module, unchanged.

    :func:`jaxauv.env.jaxmarl.register` runs first: ``pqn_vdn_ff.py`` binds ``from jaxmarl import
    make`` when it is imported. wandb is initialised disabled (IPPO's ``wandb.log`` callback
    needs a run; PQN's logs only when ``WANDB_MODE`` is not ``"disabled"``)."""
    import wandb

    from jaxauv.env import jaxmarl as auv_marl

    checkout = Path(checkout)
    checkout_commit(checkout)
    auv_marl.register()
    if wandb.run is None:
        wandb.init(mode="disabled")
    path = checkout / peer.script
    name = f"jaxmarl_baselines_{path.stem}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


# ------------------------------------------------------------------------------ config
def evaluation_config(scenario: str = "4v2", current: bool = False, reward: str = "shaped"
                      ) -> TrainConfig:
    """The jaxauv config whose environment, reward and evaluation a peer is measured on: the
    trainer's defaults (600-step episodes, 16 evaluation episodes, the curve's first 4),
    with the precision term (:data:`jaxauv.config.PRECISION_WEIGHT`) for ``"shaped"``."""
    if reward not in ("shaped", "paper"):
        raise ValueError(f"reward={reward!r} is invalid: must be 'shaped' or 'paper'")
    return TrainConfig(scenario=scenario, current=current,
                       precision_weight=PRECISION_WEIGHT if reward == "shaped" else 0.0)


def env_kwargs(cfg: TrainConfig) -> dict[str, Any]:
    """``ENV_KWARGS`` for :func:`jaxauv.env.jaxmarl.make` that build the environment and reward of
    :func:`jaxauv.training.trainer.env_for` for ``cfg`` (plain values: they are recorded)."""
    return {"current": cfg.current, "episode_length": cfg.episode_length,
            "observation": cfg.observation,
            "params": {"reshape_weight": float(cfg.reshape_weight),
                       "w_precision": float(cfg.precision_weight)}}


def overrides(peer: Peer, cfg: TrainConfig, total_timesteps: int, seeds: int
              ) -> dict[str, Any]:
    """What :func:`peer_config` sets in the script's config."""
    return {"ENV_NAME": f"jaxauv_{cfg.scenario}", "ENV_KWARGS": env_kwargs(cfg),
            "TOTAL_TIMESTEPS": int(total_timesteps), "NUM_SEEDS": int(seeds),
            "WANDB_MODE": "disabled", **peer.overrides}


def peer_config(peer: Peer, cfg: TrainConfig, total_timesteps: int, seeds: int,
                checkout: str | Path = CHECKOUT) -> dict[str, Any]:
    """The script's own config with :func:`overrides` (a fresh dict: ``make_train`` writes
    into it)."""
    return {**peer.base_config(Path(checkout)), **overrides(peer, cfg, total_timesteps, seeds)}


# ------------------------------------------------------------------------------ checks
def check_environment(peer: Peer, module: Any, config: Mapping[str, Any], cfg: TrainConfig,
                      key: jax.Array) -> None:
    """Raise ``AssertionError`` unless the script's environment is jaxauv's evaluation
    environment (same :class:`EnvConfig`, same params) and its network reads, row per agent,
    what :meth:`Peer.network`'s ``features`` make of the core environment's observation."""
    from jaxauv.training.trainer import env_for

    _, env = peer.make_train(module, dict(config))
    core, params = env_for(cfg)
    marl = getattr(env, "_env", env)  # under the script's LogWrapper
    assert marl.env.env_config == core.env_config, (marl.env.env_config, core.env_config)
    for (path, a), b in zip(jax.tree_util.tree_leaves_with_path(marl.params),
                            jax.tree.leaves(params), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), err_msg=str(path))
    rows, stacked = peer.observed(module, config, env, key)
    obs, _ = jax.jit(core.reset)(key, params)
    # the same arithmetic compiled apart: equal up to the last bit of float32
    np.testing.assert_allclose(np.asarray(stacked), np.asarray(obs), rtol=1e-5, atol=1e-6)
    _, features = peer.network(module, config, env)
    np.testing.assert_allclose(np.asarray(rows), np.asarray(features(stacked)), rtol=1e-6,
                               atol=1e-7)


def check_variables(network: Any, features: Callable, variables: Any, obs_shape: tuple,
                    key: jax.Array) -> None:
    """Raise ``ValueError`` unless one seed's trained ``variables`` have the tree and shapes
    that ``network`` initialises (the network was rebuilt as the script builds it)."""
    init = network.init(key, features(jnp.zeros(obs_shape)))
    want = jax.tree.map(lambda x: x.shape, init)
    got = jax.tree.map(lambda x: x.shape, variables)
    if want != got:
        raise ValueError(f"the trained variables {got} are not those of the rebuilt network "
                         f"{want}")


# ------------------------------------------------------------------------------ evaluation
def evaluation_keys(seeds: Sequence[int], episodes: int) -> jax.Array:
    """``[M, episodes, 2]``: the trainer's evaluation keys of each seed,
    ``split(evaluation_key(s), episodes)``."""
    return jnp.stack([jax.random.split(evaluation_key(int(s)), episodes) for s in seeds])


def episodes(cfg: TrainConfig, policy_of: Callable[[Any], Policy]) -> Callable:
    """A jitted ``play(members, keys [M, E, 2]) -> {"distance", "alive": [M, E, T, N]}``: member
    ``m``'s policy ``policy_of(members[m])`` (``members``: a pytree with a leading ``[M]`` axis)
    plays one :func:`jaxauv.evaluation.rollout.rollout` episode of ``cfg``'s environment
    (:func:`jaxauv.training.trainer.env_for`) per key, as the trainer's ``evaluate`` does."""
    from jaxauv.training.trainer import env_for

    env, params = env_for(cfg)

    def one_member(member, keys):
        policy = policy_of(member)
        record = jax.vmap(lambda k: rollout(env, params, policy, k, cfg.episode_length))(keys)
        return {"distance": record["distance"], "alive": record["alive"]}

    return jax.jit(jax.vmap(one_member))


def scripted_of(cfg: TrainConfig) -> Callable[[Any], Policy]:
    """``policy_of`` of the scripted controller (the same for every member) on ``cfg``'s env."""
    from jaxauv.training.trainer import env_for

    env, params = env_for(cfg)
    policy = scripted_policy(env, env.env_params(params))
    return lambda member: policy


def preset(cfg: TrainConfig) -> float:
    """The best tracking distance of ``cfg``'s environment (m), which the scores count from."""
    from jaxauv.training.trainer import env_for

    env, params = env_for(cfg)
    return float(env.env_params(params).best_track_distance)


def scores(played: Mapping[str, np.ndarray], cfg: TrainConfig) -> dict[str, dict]:
    """Scores of the episodes ``played`` (``[M, eval_envs, T, N]``): ``curve``, the curve
    point's :func:`jaxauv.evaluation.curves.score_episodes` of the first ``curve_envs`` episodes, and
    ``final``, the trainer's final evaluation (:func:`jaxauv.evaluation.metrics.steady_state` of all of
    them, member by member), each ``{name: float [M]}``."""
    distance, alive = np.asarray(played["distance"]), np.asarray(played["alive"])
    level = preset(cfg)
    e = cfg.curve_envs
    curve = score_episodes(distance[:, :e], alive[:, :e], level)
    final = [steady_state(distance[m], alive[m], level) for m in range(len(distance))]
    return {"curve": curve,
            "final": {name: np.asarray([f[name] for f in final], np.float64)
                      for name in final[0]}}


def score_policy(cfg: TrainConfig, policy_of: Callable[[Any], Policy], members: Any,
                 seeds: Sequence[int], play: Callable | None = None) -> dict[str, dict]:
    """:func:`scores` of the policies ``policy_of(members[m])`` on seed ``seeds[m]``'s
    evaluation episodes (``play``: an :func:`episodes` function to reuse)."""
    play = episodes(cfg, policy_of) if play is None else play
    keys = evaluation_keys(seeds, cfg.eval_envs)
    return scores(jax.device_get(play(members, keys)), cfg)


# ------------------------------------------------------------------------------ measurement
@dataclasses.dataclass
class Point:
    """One budget's run: ``transitions`` and ``updates`` per seed, the training run's
    ``seconds`` (all seeds), its ``compile_seconds`` (for the first budget also the evaluation's
    compile), the evaluation's ``eval_seconds``, and the members' :func:`scores`."""

    total_timesteps: int
    transitions: int
    updates: int
    seconds: float
    compile_seconds: float
    eval_seconds: float
    scores: dict[str, dict]


@dataclasses.dataclass
class Measurement:
    """What :func:`measure` returns (host values)."""

    peer: Peer
    cfg: TrainConfig
    seeds: list[int]
    commit: str
    config: dict[str, Any]
    points: list[Point]
    scripted: dict[str, dict]
    recipe: dict[str, Any]

    def curve(self) -> Curve:
        """The learning curve: one point per budget (each its own run: ``seconds``,
        ``eval_seconds`` are that run's, not cumulative)."""
        pts = self.points
        return Curve(transitions=np.asarray([p.transitions for p in pts], np.int64),
                     updates=np.asarray([p.updates for p in pts], np.int64),
                     seconds=np.asarray([p.seconds for p in pts], np.float64),
                     eval_seconds=np.asarray([p.eval_seconds for p in pts], np.float64),
                     compile_seconds=float(sum(p.compile_seconds for p in pts)),
                     episodes=self.cfg.curve_envs,
                     scores={name: np.stack([p.scores["curve"][name] for p in pts], axis=1)
                             for name in SCORES},
                     scripted=dict(self.scripted["curve"]))


def log(message: str) -> None:
    print(message, flush=True)


def measure(peer: Peer, cfg: TrainConfig, timesteps: Sequence[int], seeds: int,
            checkout: str | Path = CHECKOUT, report: Callable[[str], None] = log
            ) -> Measurement:
    """Train ``peer`` at every budget of ``timesteps`` (``seeds`` seeds, one program per
    budget) and score each run's final greedy policies on jaxauv's evaluation episodes of
    ``cfg`` (:func:`evaluation_config`); the scripted controller on the same episodes.

    Start the process with ``PJRT_NPROC=1`` on a CPU: the seed-vmapped programs can deadlock
    XLA:CPU otherwise (``docs/jaxmarl.md``, "Seeds vmapped in one program")."""
    if os.environ.get("PJRT_NPROC") != "1" and jax.default_backend() == "cpu":
        report("warning: PJRT_NPROC is not 1; seed-vmapped JaxMARL programs may hang on CPU")
    checkout = Path(checkout)
    commit = checkout_commit(checkout)
    module = load_script(peer, checkout)
    members = list(range(seeds))
    key = jax.random.PRNGKey(0)
    first = peer_config(peer, cfg, min(timesteps), seeds, checkout)
    check_environment(peer, module, first, cfg, key)
    _, env = peer.make_train(module, dict(first))
    network, features = peer.network(module, first, env)
    policy_of = peer.greedy(network, features)
    play, compiled_play = episodes(cfg, policy_of), None
    keys = evaluation_keys(members, cfg.eval_envs)
    scripted = scores(jax.device_get(episodes(cfg, scripted_of(cfg))(jnp.zeros(seeds), keys)),
                      cfg)
    points = []
    for total in sorted(timesteps):
        config = peer_config(peer, cfg, total, seeds, checkout)
        train, _ = peer.make_train(module, config)
        rngs = jax.random.split(jax.random.PRNGKey(config["SEED"]), config["NUM_SEEDS"])
        tick = time.perf_counter()
        compiled = jax.jit(jax.vmap(train)).lower(rngs).compile()
        compile_seconds = time.perf_counter() - tick
        tick = time.perf_counter()
        out = jax.block_until_ready(compiled(rngs))
        seconds = time.perf_counter() - tick
        counts = peer.counts(config, out)
        variables = peer.variables(out)
        check_variables(network, features, jax.tree.map(lambda x: x[0], variables),
                        (env.num_agents, *env.observation_space(env.agents[0]).shape), key)
        del out, compiled
        if compiled_play is None:  # compiled once, for the first budget; timed as compile
            tick = time.perf_counter()
            compiled_play = play.lower(variables, keys).compile()
            compile_seconds += time.perf_counter() - tick
        tick = time.perf_counter()
        point_scores = scores(jax.device_get(compiled_play(variables, keys)), cfg)
        eval_seconds = time.perf_counter() - tick
        points.append(Point(total, counts["transitions"], counts["updates"], seconds,
                            compile_seconds, eval_seconds, point_scores))
        report(f"{peer.algo} {total:,} timesteps: {counts['transitions']:,} transitions, "
               f"{counts['updates']:,} updates per seed; train {seconds:.1f} s, compile "
               f"{compile_seconds:.1f} s, evaluation {eval_seconds:.1f} s; curve accuracy "
               f"{100 * np.nanmean(point_scores['curve']['accuracy']):.1f}% (scripted "
               f"{100 * np.nanmean(scripted['curve']['accuracy']):.1f}%)")
    recorded = {k: v for k, v in overrides(peer, cfg, max(timesteps), seeds).items()
                if k != "TOTAL_TIMESTEPS"}
    recorded["TOTAL_TIMESTEPS"] = sorted(int(t) for t in timesteps)
    return Measurement(peer, cfg, members, commit, recorded, points, scripted,
                       peer.recipe(config))


# ------------------------------------------------------------------------------ summaries
#: how the peers share parameters and what their value functions read (the layout fields of
#: jaxauv's cells, :func:`jaxauv.study.summary.layout_of`)
LAYOUTS = {
    "jaxmarl_ippo": {"share_actor": True, "share_critic": True,
                     "critic_state": "own observation", "critic_encoder": None},
    "jaxmarl_pqn_vdn": {"share_actor": True, "share_critic": True,
                        "critic_state": "own observation and agent id (VDN sum of Q-values)",
                        "critic_encoder": None},
}


def cell_of(measurement: Measurement, command: str, wall_seconds: float | None
            ) -> dict[str, Any]:
    """The learning-like cell of ``measurement`` (what
    :func:`jaxauv.study.summary.time_to_accuracy_summary` reads): final accuracies of the largest
    budget's policies on all ``eval_envs`` episodes, the scripted controller's on the same, and
    the curve."""
    from jaxauv.study import summary
    from jaxauv.training import provenance

    m, cfg = measurement, measurement.cfg
    reward = reward_label(cfg.precision_weight)
    final = m.points[-1].scores["final"]

    def values(s: Mapping[str, np.ndarray]) -> dict[str, list]:
        return summary.policy_values(m.seeds, s["accuracy"], s["error"], s["arrival"],
                                     s["hold_accuracy"])

    return {"kind": "learning",
            "name": summary.cell_name("learning", m.peer.algo, cfg.scenario, cfg.current,
                                      reward, "custom", "peer"),
            **provenance.provenance(command, wall_seconds),
            "algo": m.peer.algo, "scenario": cfg.scenario, "current": cfg.current,
            "reward": reward, "budget": "custom", "layout": LAYOUTS[m.peer.algo],
            "config": m.config, "eval_episodes": cfg.eval_envs,
            "episode_length": cfg.episode_length, **values(final),
            "scripted": values(m.scripted["final"]),
            "curve": summary.curve_values(m.curve(), range(len(m.seeds)))}


def recipe_of(measurement: Measurement) -> dict[str, Any]:
    """The recipe of a peer's curve: the largest budget's run (``num_envs`` x ``total_steps``
    vectorised steps, its transitions and gradient steps, the update-to-data ratio: epochs over
    each rollout), the script, its config files and JaxMARL commit, and the budgets."""
    m = measurement
    recipe, last = m.recipe, m.points[-1]
    return {**recipe, "total_steps": last.transitions // recipe["num_envs"],
            "transitions": last.transitions, "updates": last.updates,
            "script": m.peer.script, "config_files": list(m.peer.configs),
            "jaxmarl_commit": m.commit,
            "points": "one run per TOTAL_TIMESTEPS budget, from scratch",
            "total_timesteps": [p.total_timesteps for p in m.points],
            "compile_seconds": [round(p.compile_seconds, 1) for p in m.points]}


def summary_of(measurement: Measurement, command: str, wall_seconds: float | None
               ) -> dict[str, Any]:
    """The ``time_to_accuracy`` summary of ``measurement``
    (:func:`jaxauv.study.summary.time_to_accuracy_summary`)."""
    from jaxauv.study import summary

    return summary.time_to_accuracy_summary(cell_of(measurement, command, wall_seconds),
                                            recipe_of(measurement))
