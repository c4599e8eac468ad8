"""Independent PPO in the shape of JaxMARL's feed-forward IPPO baseline, on a jaxauv environment.

How a JaxMARL user trains on jaxauv: build the environment with :func:`jaxauv.env.jaxmarl.make`, wrap it
in JaxMARL's own ``LogWrapper`` and hand it to the baseline. This file is such a baseline, written
for jaxauv's tests and benchmarks in the structure of JaxMARL's ``ippo_ff_mpe.py``: one shared
64-64 tanh actor-critic over every agent's observation, ``NUM_ENVS`` vmapped environments,
``NUM_STEPS``-step rollouts, GAE, ``UPDATE_EPOCHS`` x ``NUM_MINIBATCHES`` clipped-surrogate
updates, the whole run one ``jax.jit``. Agents' observations are stacked agent-major into
``NUM_ACTORS = num_agents x NUM_ENVS`` rows (JaxMARL's ``batchify``) and actions go back to the
environment as one ``(1,)`` array per agent (``unbatchify``), as in JaxMARL.

The same loop also runs on a jaxauv environment directly (:class:`RawEnv`: arrays instead of
per-agent dicts, jaxauv's own auto-reset and episode log), which is how
``experiments/bench_jaxmarl.py`` measures what the adapter costs.

    .venv/bin/python experiments/jaxmarl_ippo.py --scenario 4v2 --timesteps 200000
"""

from __future__ import annotations

import argparse
import time
from typing import Any, NamedTuple

import distrax
import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax.training.train_state import TrainState

import jaxauv
from jaxauv.env.jaxmarl import per_agent_info

DEFAULT_CONFIG = {
    "LR": 2.5e-4, "NUM_ENVS": 16, "NUM_STEPS": 128, "TOTAL_TIMESTEPS": 200_000,
    "UPDATE_EPOCHS": 4, "NUM_MINIBATCHES": 4, "GAMMA": 0.99, "GAE_LAMBDA": 0.95,
    "CLIP_EPS": 0.2, "ENT_COEF": 0.01, "VF_COEF": 0.5, "MAX_GRAD_NORM": 0.5, "ANNEAL_LR": True,
}


class ActorCritic(nn.Module):
    """Separate 64-64 tanh actor (categorical over the actions) and critic, shared by agents."""

    action_dim: int

    @nn.compact
    def __call__(self, x):
        def torso(h, name):
            for i in range(2):
                h = nn.tanh(nn.Dense(64, kernel_init=nn.initializers.orthogonal(np.sqrt(2)),
                                     name=f"{name}_{i}")(h))
            return h
        logits = nn.Dense(self.action_dim, kernel_init=nn.initializers.orthogonal(0.01))(
            torso(x, "actor"))
        value = nn.Dense(1, kernel_init=nn.initializers.orthogonal(1.0))(torso(x, "critic"))
        return distrax.Categorical(logits=logits), jnp.squeeze(value, axis=-1)


class Transition(NamedTuple):
    done: jax.Array
    action: jax.Array
    value: jax.Array
    reward: jax.Array
    log_prob: jax.Array
    obs: jax.Array
    info: Any


class RawEnv:
    """A jaxauv environment behind the calls the loop makes, without the JaxMARL adapter.

    Observations and rewards stay arrays ``[N, ...]``; episodes end through
    :class:`jaxauv.LogWrapper` (jaxauv's auto-reset); ``info`` is the adapter's per-agent set plus
    the log's ``returned_episode_*``, so both runs carry the same data.
    """

    dict_api = False

    def __init__(self, env: jaxauv.Environment, params):
        self.env, self.params = jaxauv.LogWrapper(env), params
        self.agents, self.num_agents = list(env.agents), env.num_agents
        self.obs_dim, self.num_actions = env.obs_dim, env.num_actions

    def reset(self, key):
        return self.env.reset(key, self.params)

    def step(self, key, state, actions):
        obs, state, rewards, done, info = self.env.step(key, state, actions[:, 0], self.params)
        out = per_agent_info(info, self.num_agents)
        out["returned_episode_returns"] = info["returned_episode_return"]
        out["returned_episode_lengths"] = jnp.broadcast_to(info["returned_episode_length"],
                                                           (self.num_agents,))
        out["returned_episode"] = jnp.full((self.num_agents,), done)
        return obs, state, rewards, done, out


def sizes(env) -> tuple[int, int]:
    """Observation and action sizes of a JaxMARL env or a :class:`RawEnv`."""
    if getattr(env, "dict_api", True):
        agent = env.agents[0]
        return int(np.prod(env.observation_space(agent).shape)), env.action_space(agent).n
    return env.obs_dim, env.num_actions


def batchify(x, agents, num_actors: int) -> jax.Array:
    """Per-agent values of every env, agent-major: ``[num_actors, ...]``."""
    stacked = jnp.stack([x[a] for a in agents]) if isinstance(x, dict) else jnp.moveaxis(x, 1, 0)
    return stacked.reshape((num_actors, -1))


def unbatchify(x, agents, num_envs: int, dict_api: bool):
    """Actor rows back to the env: ``{agent: [num_envs, 1]}`` (or ``[num_envs, N, 1]``)."""
    x = x.reshape((len(agents), num_envs, -1))
    return {a: x[i] for i, a in enumerate(agents)} if dict_api else jnp.moveaxis(x, 0, 1)


def make_train(config: dict, env):
    """``train(key) -> {"runner_state", "metrics"}`` for a JaxMARL env (or a :class:`RawEnv`)."""
    cfg = {**DEFAULT_CONFIG, **config}
    dict_api = getattr(env, "dict_api", True)
    num_envs, num_steps = cfg["NUM_ENVS"], cfg["NUM_STEPS"]
    num_actors = env.num_agents * num_envs
    num_updates = cfg["TOTAL_TIMESTEPS"] // num_steps // num_envs
    minibatch = num_actors * num_steps // cfg["NUM_MINIBATCHES"]
    obs_dim, num_actions = sizes(env)

    def schedule(count):
        done = count // (cfg["NUM_MINIBATCHES"] * cfg["UPDATE_EPOCHS"])
        return cfg["LR"] * (1.0 - done / num_updates)

    def train(key):
        network = ActorCritic(num_actions)
        key, k_init, k_reset = jax.random.split(key, 3)
        tx = optax.chain(optax.clip_by_global_norm(cfg["MAX_GRAD_NORM"]),
                         optax.adam(schedule if cfg["ANNEAL_LR"] else cfg["LR"], eps=1e-5))
        state = TrainState.create(apply_fn=network.apply,
                                  params=network.init(k_init, jnp.zeros((obs_dim,))), tx=tx)
        obs, env_state = jax.vmap(env.reset)(jax.random.split(k_reset, num_envs))

        def env_step(carry, _):
            state, env_state, last_obs, key = carry
            key, k_act, k_step = jax.random.split(key, 3)
            obs_batch = batchify(last_obs, env.agents, num_actors)
            pi, value = network.apply(state.params, obs_batch)
            action = pi.sample(seed=k_act)
            log_prob = pi.log_prob(action)
            env_act = unbatchify(action, env.agents, num_envs, dict_api)
            obs, env_state, reward, done, info = jax.vmap(env.step)(
                jax.random.split(k_step, num_envs), env_state, env_act)
            info = jax.tree.map(lambda x: batchify(x, env.agents, num_actors)[:, 0], info)
            done_rows = (batchify(done, env.agents, num_actors)[:, 0] if dict_api
                         else jnp.tile(done, env.num_agents))
            transition = Transition(done_rows, action, value,
                                    batchify(reward, env.agents, num_actors)[:, 0], log_prob,
                                    obs_batch, info)
            return (state, env_state, obs, key), transition

        def advantages(traj: Transition, last_value):
            def back(carry, t: Transition):
                gae, next_value = carry
                delta = t.reward + cfg["GAMMA"] * next_value * (1 - t.done) - t.value
                gae = delta + cfg["GAMMA"] * cfg["GAE_LAMBDA"] * (1 - t.done) * gae
                return (gae, t.value), gae

            _, adv = jax.lax.scan(back, (jnp.zeros_like(last_value), last_value), traj,
                                  reverse=True, unroll=16)
            return adv, adv + traj.value

        def loss_fn(params, traj: Transition, adv, targets):
            pi, value = network.apply(params, traj.obs)
            log_prob = pi.log_prob(traj.action)
            clipped = traj.value + jnp.clip(value - traj.value, -cfg["CLIP_EPS"], cfg["CLIP_EPS"])
            value_loss = 0.5 * jnp.maximum(jnp.square(value - targets),
                                           jnp.square(clipped - targets)).mean()
            ratio = jnp.exp(log_prob - traj.log_prob)
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
            surrogate = jnp.minimum(ratio * adv, jnp.clip(ratio, 1 - cfg["CLIP_EPS"],
                                                          1 + cfg["CLIP_EPS"]) * adv)
            entropy = pi.entropy().mean()
            return -surrogate.mean() + cfg["VF_COEF"] * value_loss - cfg["ENT_COEF"] * entropy

        def update_step(carry, _):
            carry, traj = jax.lax.scan(env_step, carry, None, num_steps)
            state, env_state, last_obs, key = carry
            _, last_value = network.apply(state.params,
                                          batchify(last_obs, env.agents, num_actors))
            adv, targets = advantages(traj, last_value)

            def epoch(ep_carry, _):
                state, key = ep_carry
                key, k_perm = jax.random.split(key)
                data = jax.tree.map(lambda x: x.reshape((num_steps * num_actors,) + x.shape[2:]),
                                    (traj, adv, targets))
                order = jax.random.permutation(k_perm, num_steps * num_actors)
                batches = jax.tree.map(
                    lambda x: x[order].reshape((cfg["NUM_MINIBATCHES"], minibatch) + x.shape[1:]),
                    data)

                def minibatch_step(state, batch):
                    t, a, g = batch
                    loss, grads = jax.value_and_grad(loss_fn)(state.params, t, a, g)
                    return state.apply_gradients(grads=grads), loss

                state, losses = jax.lax.scan(minibatch_step, state, batches)
                return (state, key), losses

            (state, key), losses = jax.lax.scan(epoch, (state, key), None, cfg["UPDATE_EPOCHS"])
            metric = {"returned_episode_returns": traj.info["returned_episode_returns"],
                      "returned_episode": traj.info["returned_episode"],
                      "distance": traj.info["distance"], "reward": traj.reward,
                      "loss": losses.mean()}
            return (state, env_state, last_obs, key), metric

        carry, metrics = jax.lax.scan(update_step, (state, env_state, obs, key), None,
                                      num_updates)
        return {"runner_state": carry, "metrics": metrics}

    return train


def episode_returns(metrics: dict) -> np.ndarray:
    """Mean return of the episodes that ended in each update ``[num_updates]`` (nan if none)."""
    ended = np.asarray(metrics["returned_episode"], bool)
    returns = np.asarray(metrics["returned_episode_returns"])
    axes = tuple(range(1, ended.ndim))
    count = ended.sum(axis=axes)
    total = np.where(ended, returns, 0.0).sum(axis=axes)
    return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def main() -> None:
    from jaxmarl.wrappers.baselines import LogWrapper

    from jaxauv.env import jaxmarl as auv_marl

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="4v2", choices=sorted(jaxauv.SCENARIOS))
    parser.add_argument("--current", default="off", choices=["off", "on", "analytic"])
    parser.add_argument("--timesteps", type=int, default=DEFAULT_CONFIG["TOTAL_TIMESTEPS"])
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    current = {"off": False, "on": True, "analytic": "analytic"}[args.current]
    env = LogWrapper(auv_marl.make(args.scenario, current=current))
    train = jax.jit(make_train({"TOTAL_TIMESTEPS": args.timesteps}, env))
    start = time.perf_counter()
    out = jax.block_until_ready(train(jax.random.PRNGKey(args.seed)))
    returns = episode_returns(out["metrics"])
    distance = np.asarray(out["metrics"]["distance"]).mean(axis=(1, 2))
    print(f"{args.scenario} current={args.current}: {args.timesteps} env steps in "
          f"{time.perf_counter() - start:.1f} s (compile included)")
    for i in np.linspace(0, len(returns) - 1, min(8, len(returns))).astype(int):
        print(f"  update {i:4d}: episode return {returns[i]:9.2f}   "
              f"mean AUV-target distance {distance[i]:7.1f} m")


if __name__ == "__main__":
    main()
