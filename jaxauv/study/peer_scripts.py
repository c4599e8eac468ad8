"""JaxMARL's baseline scripts as jaxauv sees them (:data:`PEERS`): where they are checked out
(:data:`CHECKOUT`, at :data:`JAXMARL_COMMIT`), how each one's module is loaded, trained and
its greedy policy read back from its own network class and variables. :mod:`jaxauv.study.peers`
measures them."""

from __future__ import annotations

import copy
import dataclasses
import importlib.util
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxauv.evaluation.rollout import Policy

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


