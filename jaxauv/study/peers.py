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

import dataclasses
import os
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
from jaxauv.study.peer_scripts import (
    CHECKOUT,
    Peer,
    checkout_commit,
    load_script,
)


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
