"""Seeds vmapped in one JaxMARL-style program on jaxauv's JaxMARL env (see docs/jaxmarl.md).

JaxMARL's baselines train ``NUM_SEEDS`` seeds as ``jax.jit(jax.vmap(make_train(config)))(rngs)``.
Their orthogonal initialiser then runs a QR batched over the seeds, and on XLA:CPU with jax 0.10.2
that program can deadlock: the batched LAPACK call waits for chunks it queued on the intra-op
thread pool, and every thread of that pool is blocked the same way. With ``PJRT_NPROC=1`` the pool
has one thread and LAPACK runs each batch inline.

The program below is JaxMARL's feed-forward IPPO in miniature (``make_train(config)`` returning
``train(rng)``, orthogonal Dense init, the env built by ``jaxmarl.make`` and wrapped in JaxMARL's
``LogWrapper``). The test runs it in fresh processes, each under a timeout, so that a deadlock
fails the test instead of freezing the suite. Run as a script (``python
tests/test_jaxmarl_vmap_seeds.py SEED PROGRAM_FILE``), this file runs it once.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

#: the documented workaround: one intra-op thread, so batched LAPACK calls never wait on the pool
WORKAROUND = {"PJRT_NPROC": "1"}
CONFIG = {"ENV_NAME": "jaxauv_4v2", "ENV_KWARGS": {"current": False}, "NUM_SEEDS": 4,
          "NUM_ENVS": 2, "NUM_STEPS": 4, "TOTAL_TIMESTEPS": 8, "UPDATE_EPOCHS": 1,
          "NUM_MINIBATCHES": 2, "LR": 2.5e-4, "GAMMA": 0.99, "GAE_LAMBDA": 0.95, "CLIP_EPS": 0.2,
          "ENT_COEF": 0.01, "VF_COEF": 0.5, "MAX_GRAD_NORM": 0.5}
CALLS = 5
#: for one process; the first also compiles the program
TIMEOUT_S = 90


def make_train(config: dict):
    """``train(rng)`` for one seed, in the structure of JaxMARL's ``ippo_ff_mpe.py``."""
    import flax.linen as nn
    import jax
    import jax.numpy as jnp
    import jaxmarl
    import numpy as np
    import optax
    from flax.training.train_state import TrainState
    from jaxmarl.wrappers.baselines import LogWrapper

    from jaxauv.env import jaxmarl as auv_marl

    auv_marl.register()
    env = LogWrapper(jaxmarl.make(config["ENV_NAME"], **config["ENV_KWARGS"]))
    agents, num_envs, num_steps = env.agents, config["NUM_ENVS"], config["NUM_STEPS"]
    num_actors = env.num_agents * num_envs
    num_updates = config["TOTAL_TIMESTEPS"] // num_steps // num_envs
    minibatch = num_actors * num_steps // config["NUM_MINIBATCHES"]

    class ActorCritic(nn.Module):
        action_dim: int

        @nn.compact
        def __call__(self, x):
            def dense(features, gain):
                return nn.Dense(features, kernel_init=nn.initializers.orthogonal(gain),
                                bias_init=nn.initializers.constant(0.0))

            actor = nn.tanh(dense(64, np.sqrt(2))(x))
            actor = nn.tanh(dense(64, np.sqrt(2))(actor))
            logits = jax.nn.log_softmax(dense(self.action_dim, 0.01)(actor))
            critic = nn.tanh(dense(64, np.sqrt(2))(x))
            critic = nn.tanh(dense(64, np.sqrt(2))(critic))
            value = dense(1, 1.0)(critic)
            return logits, jnp.squeeze(value, axis=-1)

    def log_prob(logits, action):
        return jnp.take_along_axis(logits, action[:, None], axis=-1)[:, 0]

    def batchify(x):
        return jnp.stack([x[a] for a in agents]).reshape((num_actors, -1))

    def unbatchify(x):
        x = x.reshape((len(agents), num_envs, -1))
        return {a: x[i] for i, a in enumerate(agents)}

    def train(rng):
        network = ActorCritic(env.action_space(agents[0]).n)
        rng, init_rng, reset_rng = jax.random.split(rng, 3)
        params = network.init(init_rng, jnp.zeros(env.observation_space(agents[0]).shape))
        tx = optax.chain(optax.clip_by_global_norm(config["MAX_GRAD_NORM"]),
                         optax.adam(config["LR"], eps=1e-5))
        train_state = TrainState.create(apply_fn=network.apply, params=params, tx=tx)
        obs, env_state = jax.vmap(env.reset)(jax.random.split(reset_rng, num_envs))

        def env_step(carry, _):
            train_state, env_state, last_obs, rng = carry
            rng, act_rng, step_rng = jax.random.split(rng, 3)
            obs_batch = batchify(last_obs)
            logits, value = network.apply(train_state.params, obs_batch)
            action = jax.random.categorical(act_rng, logits)
            obs, env_state, reward, done, _ = jax.vmap(env.step)(
                jax.random.split(step_rng, num_envs), env_state, unbatchify(action))
            step = (batchify(done)[:, 0], action, value, batchify(reward)[:, 0],
                    log_prob(logits, action), obs_batch)
            return (train_state, env_state, obs, rng), step

        def loss_fn(params, batch):
            action, old_value, old_log_prob, obs, advantage, target = batch
            logits, value = network.apply(params, obs)
            clipped = old_value + jnp.clip(value - old_value, -config["CLIP_EPS"],
                                           config["CLIP_EPS"])
            value_loss = 0.5 * jnp.maximum(jnp.square(value - target),
                                           jnp.square(clipped - target)).mean()
            ratio = jnp.exp(log_prob(logits, action) - old_log_prob)
            advantage = (advantage - advantage.mean()) / (advantage.std() + 1e-8)
            surrogate = jnp.minimum(ratio * advantage, jnp.clip(
                ratio, 1 - config["CLIP_EPS"], 1 + config["CLIP_EPS"]) * advantage).mean()
            return (-surrogate + config["VF_COEF"] * value_loss
                    + config["ENT_COEF"] * jnp.sum(jnp.exp(logits) * logits, axis=-1).mean())

        def update_step(carry, _):
            carry, traj = jax.lax.scan(env_step, carry, None, num_steps)
            train_state, env_state, last_obs, rng = carry
            done, action, value, reward, old_log_prob, obs = traj
            _, last_value = network.apply(train_state.params, batchify(last_obs))

            def gae(carry, t):
                advantage, next_value = carry
                t_done, t_value, t_reward = t
                delta = t_reward + config["GAMMA"] * next_value * (1 - t_done) - t_value
                advantage = delta + config["GAMMA"] * config["GAE_LAMBDA"] * (1 - t_done) * advantage
                return (advantage, t_value), advantage

            _, advantages = jax.lax.scan(gae, (jnp.zeros_like(last_value), last_value),
                                         (done, value, reward), reverse=True)
            data = (action, value, old_log_prob, obs, advantages, advantages + value)

            def epoch(carry, _):
                train_state, rng = carry
                rng, perm_rng = jax.random.split(rng)
                order = jax.random.permutation(perm_rng, num_steps * num_actors)
                batches = jax.tree.map(
                    lambda x: x.reshape((num_steps * num_actors,) + x.shape[2:])[order].reshape(
                        (config["NUM_MINIBATCHES"], minibatch) + x.shape[2:]), data)

                def minibatch_step(train_state, batch):
                    loss, grads = jax.value_and_grad(loss_fn)(train_state.params, batch)
                    return train_state.apply_gradients(grads=grads), loss

                train_state, losses = jax.lax.scan(minibatch_step, train_state, batches)
                return (train_state, rng), losses

            (train_state, rng), losses = jax.lax.scan(epoch, (train_state, rng), None,
                                                      config["UPDATE_EPOCHS"])
            return (train_state, env_state, last_obs, rng), {"loss": losses}

        carry, metrics = jax.lax.scan(update_step, (train_state, env_state, obs, rng), None,
                                      num_updates)
        return {"runner_state": carry, "metrics": metrics}

    return train


def main(seed: int, program: Path) -> None:
    """Train ``NUM_SEEDS`` seeds in one program, as JaxMARL's baselines do, and print the loss.

    Without ``program`` on disk, compiles ``jax.jit(jax.vmap(make_train(CONFIG)))`` (its metrics)
    and saves the executable there; with it, loads that executable, which skips importing JaxMARL
    and tracing the env.
    """
    import pickle

    import jax
    import jax.numpy as jnp
    import numpy as np
    from jax.experimental import serialize_executable

    building = not program.exists()
    if building:
        # an executable loaded from the compilation cache serialises without its kernels (and
        # jax reads this setting at its first compile)
        jax.config.update("jax_enable_compilation_cache", False)
    rngs = jax.random.split(jax.random.PRNGKey(seed), CONFIG["NUM_SEEDS"])
    if building:
        train_seeds = jax.vmap(make_train(CONFIG))
        train = jax.jit(lambda rngs: train_seeds(rngs)["metrics"]).lower(rngs).compile()
        program.write_bytes(pickle.dumps(serialize_executable.serialize(train)))
    else:
        # jaxlib binds its LAPACK kernels when it lowers one; a loaded executable lowers nothing
        jax.jit(jnp.linalg.qr).lower(jnp.eye(2))
        train = serialize_executable.deserialize_and_load(*pickle.loads(program.read_bytes()))
    loss = np.asarray(jax.block_until_ready(train(rngs))["loss"])
    assert loss.shape[0] == CONFIG["NUM_SEEDS"] and np.isfinite(loss).all()
    print(f"trained {CONFIG['NUM_SEEDS']} seeds: mean loss {loss.mean():.4f}", flush=True)


def run_once(seed: int, program: Path, env: dict) -> subprocess.CompletedProcess:
    """This file as a script in a fresh process; raises ``subprocess.TimeoutExpired`` on a hang."""
    return subprocess.run([sys.executable, __file__, str(seed), str(program)], env=env,
                          capture_output=True, text=True, timeout=TIMEOUT_S)


@pytest.mark.slow  # five fresh processes that each import jaxmarl: `make test-all`
def test_seed_vmapped_ippo_runs_five_times_with_the_workaround(tmp_path):
    """Five fresh processes in a row each run the seed-vmapped program to the end: the first
    builds it from the JaxMARL-style code, the others load the same program."""
    env = {**os.environ, **WORKAROUND}
    program = tmp_path / "ippo_vmapped_seeds.jax"
    for call in range(CALLS):
        try:
            result = run_once(call, program, env)
        except subprocess.TimeoutExpired:
            pytest.fail(f"call {call} did not return within {TIMEOUT_S} s (deadlocked)")
        assert result.returncode == 0, result.stderr[-2000:]
        assert "trained 4 seeds" in result.stdout


if __name__ == "__main__":
    main(int(sys.argv[1]), Path(sys.argv[2]))
