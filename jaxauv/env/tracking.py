"""The multi-AUV multi-target tracking environment: pure ``reset`` and ``step``.

One decision step (paper Algorithm 3 lines 9-11, with Algorithm 1 inside):

1. actions -> thrust (``stay`` and depleted or dead AUVs: none);
2. ``substeps`` physics steps of ``physics_dt``: the current at each vehicle, Eq. 4-6 forces,
   damping, speed limit, walls (:mod:`jaxauv.env.dynamics`). The current is sampled once per
   step, at the vehicles' new positions in the advanced field, for the observation; the state
   keeps that sample (``water``, ``water_rate``) for the next step's sub-steps;
3. energy bookkeeping; targets move (bounded random walk of their velocity, kept in the domain);
   the current advances by one decision interval;
4. reward (Eq. 24-30, :mod:`jaxauv.env.reward`) and sonar observations
   (:mod:`jaxauv.env.observation`).

The environment never resets itself: ``done`` is ``terminated | truncated`` and both are in
``info``; :class:`jaxauv.env.wrappers.AutoResetWrapper` handles episode boundaries.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxauv.env import assignment as assignment_rules
from jaxauv.env import current as current_model
from jaxauv.env import dynamics, observation, reward, sonar
from jaxauv.env.interface import Environment
from jaxauv.env.types import EnvConfig, EnvParams, EnvState, VehicleAttributes


def _uniform(key, rng, shape=()):
    return jax.random.uniform(key, shape, minval=rng[0], maxval=rng[1])


def sample_attributes(key: jax.Array, params: EnvParams, n: int) -> VehicleAttributes:
    """Draw heterogeneous per-AUV attributes from the ranges in ``params``.

    The maximum speed is drawn; the thrust is the one whose still-water terminal speed it is and
    the power of a moving action the one that delivers that thrust at that speed through the
    propulsive efficiency, ``P = T v_max / eta`` (:func:`jaxauv.env.dynamics.propulsion_power`).
    """
    keys = jax.random.split(key, 5)  # keys[2] is unused; the others keep their own streams
    max_speed = _uniform(keys[0], params.max_speed_range, (n,))
    max_thrust = dynamics.terminal_thrust(max_speed, params)
    source_level = _uniform(keys[4], params.source_level_range, (n,))
    return VehicleAttributes(
        max_speed=max_speed,
        max_thrust=max_thrust,
        acceleration=max_thrust / params.mass,
        energy_capacity=_uniform(keys[1], params.energy_range, (n,)),
        power=dynamics.propulsion_power(max_thrust, max_speed, params),
        payload=_uniform(keys[3], params.payload_range, (n,)),
        source_level=source_level,
        perception_range=sonar.detection_range(source_level, params.target_strength_target,
                                               params),
    )


class TrackingEnv(Environment):
    """N execution AUVs tracking M moving targets in a 3D ocean (see :mod:`jaxauv.env`).

    The base of every environment stack (:class:`jaxauv.env.interface.Environment`): one
    environment (``batch_size`` None) that never resets itself.

    Args:
        config: static :class:`EnvConfig`, kept as ``env_config``.

    Attributes:
        num_agents, num_targets, num_actions (7), obs_dim, agents (names ``"auv_0"`` ...).
        layout: the :class:`~jaxauv.env.observation.ObservationLayout` of the observations.
    """

    supports_shared_current = True

    def __init__(self, config: EnvConfig):
        config.validate()
        self.env_config = config
        self.num_agents = config.num_agents
        self.num_targets = config.num_targets
        self.num_actions = dynamics.NUM_ACTIONS
        self.layout = observation.ObservationLayout(config.num_agents, config.num_targets,
                                                    config.observation)
        self.obs_dim = self.layout.size
        self.agents = tuple(f"auv_{i}" for i in range(config.num_agents))

    def __repr__(self) -> str:
        return f"TrackingEnv({self.env_config})"

    # ----------------------------------------------------------------------------------- reset
    def reset(self, key: jax.Array, params: EnvParams) -> tuple[jnp.ndarray, EnvState]:
        """Start an episode. Returns ``obs`` float32 ``[N, obs_dim]`` and the state."""
        current = current_model.init(self.env_config, params, jax.random.fold_in(key, 1))
        obs, state = self.reset_in_current(key, params, current)
        return obs, state.replace(current=current)

    def reset_in_current(self, key: jax.Array, params: EnvParams, current):
        """Start an episode in a given current state (shared by several environments).

        The returned ``state.current`` is ``None``: whoever shares the realisation keeps it
        (:class:`jaxauv.env.wrappers.VecEnv`); :meth:`reset` stores it there.
        """
        cfg = self.env_config
        k_attr, k_tgt, k_auv, k_obs = jax.random.split(key, 4)
        attrs = sample_attributes(k_attr, params, cfg.num_agents)
        target_pos, target_vel = self._initial_targets(k_tgt, params)
        auv_pos = self._initial_auvs(k_auv, params)
        zeros = jnp.zeros((cfg.num_agents, 3), jnp.float32)
        state = EnvState(
            step=jnp.zeros((), jnp.int32), auv_pos=auv_pos, auv_vel=zeros, auv_prev_vel=zeros,
            energy=attrs.energy_capacity, alive=jnp.ones((cfg.num_agents,), bool), attrs=attrs,
            target_pos=target_pos, target_vel=target_vel,
            assignment=jnp.zeros((cfg.num_agents,), jnp.int32), water=zeros, water_rate=zeros,
            current=None)
        state = self._sample_water(state.replace(assignment=self.assign(state, params)), params,
                                   current)
        obs, _ = observation.sense(k_obs, state, params, state.water, cfg.episode_length,
                                     self.layout)
        return obs, state

    def assign(self, state: EnvState, params: EnvParams) -> jnp.ndarray:
        """Target index ``[N]`` of each AUV under the configured rule (Algorithm 3 line 7)."""
        distances = jnp.linalg.norm(state.auv_pos[:, None] - state.target_pos[None], axis=-1)
        rule = self.env_config.assignment
        if rule == "balanced_nearest":
            return assignment_rules.balanced_nearest(distances)
        from jaxauv.env import asma
        attrs = asma.AUVAttributes(
            speed=state.attrs.max_speed, acceleration=state.attrs.acceleration,
            battery=state.energy, capacity=state.attrs.payload,
            energy_consumption=state.attrs.power, perception_range=state.attrs.perception_range)
        scores = asma.scores(attrs, distances)
        return asma.assign(scores, balanced=rule == "asma_balanced")

    def _initial_targets(self, key, params):
        m = self.env_config.num_targets
        k_r, k_a, k_z, k_h, k_s, k_w = jax.random.split(key, 6)
        radius = params.target_start_radius * jnp.sqrt(jax.random.uniform(k_r, (m,)))
        angle = jax.random.uniform(k_a, (m,), maxval=2 * jnp.pi)
        depth = _uniform(k_z, params.target_depth_range, (m,))
        pos = jnp.stack([radius * jnp.cos(angle), radius * jnp.sin(angle), depth], axis=-1)
        heading = jax.random.uniform(k_h, (m,), maxval=2 * jnp.pi)
        speed = _uniform(k_s, params.target_speed_range, (m,))
        w = params.target_max_vertical_speed * jax.random.uniform(k_w, (m,), minval=-0.5,
                                                                  maxval=0.5)
        vel = jnp.stack([speed * jnp.cos(heading), speed * jnp.sin(heading), w], axis=-1)
        return pos.astype(jnp.float32), vel.astype(jnp.float32)

    def _initial_auvs(self, key, params):
        n = self.env_config.num_agents
        k_c, k_a, k_r, k_z = jax.random.split(key, 4)
        centre = jax.random.uniform(k_c, (), maxval=2 * jnp.pi)
        half = params.start_sector_half_angle
        angle = centre + jax.random.uniform(k_a, (n,), minval=-half, maxval=half)
        radius = _uniform(k_r, params.start_distance_range, (n,))
        depth = _uniform(k_z, params.start_depth_range, (n,))
        return jnp.stack([radius * jnp.cos(angle), radius * jnp.sin(angle), depth], -1)

    # ------------------------------------------------------------------------------------ step
    def step(self, key: jax.Array, state: EnvState, actions: jnp.ndarray, params: EnvParams):
        """Advance one decision step.

        Args:
            key: PRNG key (target motion and sonar noise).
            state: current :class:`EnvState`.
            actions: int32 ``[N]`` in ``[0, 7)``: up, down, left, right, forward, backward, stay.
            params: :class:`EnvParams`.
        Returns:
            ``obs [N, obs_dim]``, new state, ``reward [N]``, ``done`` (bool), ``info`` dict.
        """
        next_current = current_model.advance(self.env_config, params, state.current,
                                              self.env_config.decision_dt)
        obs, state, rewards, done, info = self.step_in_current(key, state, actions, params,
                                                               next_current)
        return obs, state.replace(current=next_current), rewards, done, info

    def step_in_current(self, key: jax.Array, state: EnvState, actions: jnp.ndarray,
                        params: EnvParams, next_current):
        """:meth:`step` in a current given from outside (e.g. shared by several environments).

        The vehicles move in the current as sampled at their positions in ``state.water`` (by
        the reset, or by the previous step in its ``next_current``); ``next_current`` is the
        field one decision step later, which the observations see, sampled into the returned
        state's ``water``. ``state.current`` is passed through untouched.
        """
        cfg = self.env_config
        k_tgt, k_obs = jax.random.split(key)
        actions = jnp.asarray(actions, jnp.int32)
        can_move = state.alive & (state.energy > 0)
        used, powered = dynamics.energy_drawn(actions, state.attrs.power, state.energy, can_move,
                                              cfg.decision_dt)  # J, and the powered fraction
        thrust = dynamics.thrust(actions, state.attrs.max_thrust, powered)
        auv_pos, auv_vel = dynamics.integrate(cfg, params, state.auv_pos, state.auv_vel, thrust,
                                              state.attrs.max_speed, state.water,
                                              state.water_rate)
        target_pos, target_vel = self._move_targets(k_tgt, state, params)
        state = state.replace(
            step=state.step + 1, auv_pos=auv_pos, auv_vel=auv_vel, auv_prev_vel=state.auv_vel,
            energy=jnp.maximum(state.energy - used, 0.0), target_pos=target_pos,
            target_vel=target_vel)

        rewards, terms = reward.compute(params, cfg.collision_mode, state.auv_pos, state.auv_vel,
                                        state.auv_prev_vel, state.target_pos, state.target_vel,
                                        state.assignment, state.alive)
        state = self._sample_water(state, params, next_current)
        obs, detections = observation.sense(k_obs, state, params, state.water,
                                            cfg.episode_length, self.layout)
        terminated = ~jnp.any(state.alive & (state.energy > 0))
        truncated = state.step >= cfg.episode_length
        my_target = state.assignment
        info = {
            "distance": jnp.linalg.norm(state.auv_pos - state.target_pos[my_target], axis=-1),
            "velocity_difference": jnp.linalg.norm(state.auv_vel - state.target_vel[my_target],
                                                   axis=-1),
            "actions": actions,
            "energy": state.energy,
            "energy_used": used,
            "assignment": state.assignment,
            "alive": state.alive,
            "reward_terms": terms,
            "terminated": terminated,
            "truncated": truncated,
            **detections,
        }
        return obs, state, rewards, terminated | truncated, info

    def _sample_water(self, state: EnvState, params: EnvParams, current) -> EnvState:
        """``state`` with the current and its rate sampled at the AUVs (one sample per step)."""
        if self.env_config.current == "none":
            return state
        water, rate = current_model.sample(self.env_config, params, current, state.auv_pos, 0.0)
        return state.replace(water=water, water_rate=rate)

    def _move_targets(self, key, state: EnvState, params: EnvParams):
        """Bounded random walk of each target's velocity; reflected away from the domain edges."""
        cfg = self.env_config
        dt = cfg.decision_dt
        kick = jax.random.normal(key, state.target_vel.shape) * jnp.asarray([1.0, 1.0, 0.25])
        vel = state.target_vel + params.target_accel_std * jnp.sqrt(dt) * kick
        horizontal = jnp.linalg.norm(vel[:, :2], axis=-1, keepdims=True) + 1e-6
        lo, hi = params.target_speed_range
        vel = vel.at[:, :2].multiply(jnp.clip(horizontal, lo, hi) / horizontal)
        vel = vel.at[:, 2].set(jnp.clip(vel[:, 2], -params.target_max_vertical_speed,
                                        params.target_max_vertical_speed))
        margin = 20.0  # m kept from the surface and the bottom
        bound_lo = jnp.asarray([-0.8 * cfg.domain_half_width, -0.8 * cfg.domain_half_width,
                                -cfg.domain_depth + margin])
        bound_hi = jnp.asarray([0.8 * cfg.domain_half_width, 0.8 * cfg.domain_half_width,
                                -margin])
        pos = state.target_pos
        outward = ((pos < bound_lo) & (vel < 0)) | ((pos > bound_hi) & (vel > 0))
        vel = jnp.where(outward, -vel, vel)
        return pos + vel * dt, vel
