"""Vehicle dynamics: discrete action -> thrust, physics sub-steps, speed limit, walls, energy.

Each AUV is a point mass ``m`` in the world frame (the paper's MPE-style particle model):

    m dv/dt = T(a) + F_hydro(u - v, du/dt) - m D (v - u),     dp/dt = v

with thrust ``T`` along the axis of the chosen action, the Eq. 4-6 forces of
:mod:`jaxauv.env.hydro` and the linear damping ``D`` of Table 2 acting on the velocity through the
water. One sub-step of ``physics_dt``: the damping term is integrated exactly (exponential decay)
and the forces explicitly (semi-implicit Euler for the position). The speed through the water is
limited to the AUV's maximum speed. Positions are kept inside the domain; a wall stops the velocity
component that points out of it.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxauv.env import hydro
from jaxauv.env.types import EnvConfig, EnvParams

NUM_ACTIONS = 7
ACTION_NAMES = ("up", "down", "left", "right", "forward", "backward", "stay")
STAY = 6
# World-frame unit thrust directions, in the order of the paper's action list (Sec. III-C):
# up = +z, down = -z, left = +y, right = -y, forward = +x, backward = -x, stay = no thrust.
# A NumPy constant: a module-level JAX array would start the JAX backend on import, before a user
# can choose devices (e.g. ``jax_num_cpu_devices``).
ACTION_DIRECTIONS = np.asarray(
    [[0, 0, 1], [0, 0, -1], [0, 1, 0], [0, -1, 0], [1, 0, 0], [-1, 0, 0], [0, 0, 0]], np.float32)


def terminal_thrust(max_speed: jnp.ndarray, params: EnvParams) -> jnp.ndarray:
    """Thrust in N whose still-water terminal speed is ``max_speed``: m D v + 1/2 rho C_D A v^2."""
    area = hydro.frontal_area(params.diameter)
    return (params.mass * params.damping * max_speed
            + 0.5 * params.rho * params.drag_coef * area * jnp.square(max_speed))


def propulsion_power(max_thrust: jnp.ndarray, max_speed: jnp.ndarray,
                     params: EnvParams) -> jnp.ndarray:
    """Electrical power in W of a moving action: ``T v_max / eta``.

    The thrust ``T`` at the terminal speed ``v_max`` delivers the useful power ``T v_max``; the
    battery supplies it through the motor, gearing and propeller, whose overall efficiency is
    ``params.propulsive_efficiency`` (see :class:`~jaxauv.env.types.EnvParams`). So
    ``T v_max = eta P`` for every vehicle: no efficiency above 100%. The hotel load (computer,
    sensors) is not charged, as before: ``stay`` draws nothing.
    """
    return max_thrust * max_speed / params.propulsive_efficiency


def thrust(actions: jnp.ndarray, max_thrust: jnp.ndarray, throttle: jnp.ndarray) -> jnp.ndarray:
    """Thrust vectors ``[N, 3]`` in N for int actions ``[N]``: ``max_thrust`` times ``throttle``
    ``[N]`` (a bool or the powered fraction of :func:`energy_drawn`; 0: no thrust)."""
    return jnp.asarray(ACTION_DIRECTIONS)[actions] * (max_thrust * throttle)[:, None]


# The integrator works component-major, ``[3, N]``: with the 3 components as the minor axis the
# norms and broadcasts of every sub-step defeat vectorisation.

def _limit_speed(relative: jnp.ndarray, max_speed: jnp.ndarray) -> jnp.ndarray:
    speed = jnp.sqrt(jnp.sum(jnp.square(relative), axis=0) + 1e-12)
    return relative * jnp.minimum(1.0, max_speed / speed)


def _walls(config: EnvConfig, pos: jnp.ndarray, vel: jnp.ndarray):
    lo = jnp.asarray([-config.domain_half_width, -config.domain_half_width,
                      -config.domain_depth])[:, None]
    hi = jnp.asarray([config.domain_half_width, config.domain_half_width, 0.0])[:, None]
    clipped = jnp.clip(pos, lo, hi)
    outward = ((pos <= lo) & (vel < 0)) | ((pos >= hi) & (vel > 0))
    return clipped, jnp.where(outward, 0.0, vel)


def integrate(config: EnvConfig, params: EnvParams, pos: jnp.ndarray, vel: jnp.ndarray,
              thrust_n: jnp.ndarray, max_speed: jnp.ndarray, water: jnp.ndarray,
              water_rate: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Run ``config.substeps`` physics steps from ``pos``, ``vel`` ``[N, 3]``.

    ``water`` (m/s) and ``water_rate`` (m/s^2), ``[N, 3]``, are the current and its time
    derivative at the vehicles at the start of the decision step; the sub-steps see
    ``water + water_rate tau``. A vehicle moves at most ~5 m in a decision step, a twentieth of
    an ocean grid cell, while sampling at every sub-step would multiply the cost of the current
    twenty-fold. Both are ignored in still water (``config.current == "none"``).
    """
    dt = config.physics_dt
    decay = jnp.exp(-params.damping * dt)
    still = config.current == "none"  # lift and virtual mass vanish identically in still water
    area = hydro.frontal_area(params.diameter)
    thrust_n = thrust_n.T
    if not still:
        # du/dt is held over the decision step, so the virtual-mass force is too.
        volume = params.mass / params.rho
        thrust_n = thrust_n + hydro.virtual_mass_force(water_rate.T, params.rho,
                                                       params.virtual_mass_coef, volume)
        u0, dudt = water.T, water_rate.T

    def substep(carry, k):
        pos, vel = carry
        if still:
            u = jnp.zeros_like(vel)
            force = thrust_n + hydro.drag_force(-vel, params.rho, params.drag_coef, area, 0)
        else:
            u = u0 + dudt * (k * dt)
            force = thrust_n + hydro.drag_and_lift(u - vel, hydro.heading(vel, 0), params, 0)
        relative = (vel - u) * decay + force / params.mass * dt
        vel = u + _limit_speed(relative, max_speed)
        pos, vel = _walls(config, pos + vel * dt, vel)
        return (pos, vel), None

    steps = jnp.arange(config.substeps, dtype=jnp.float32)
    (pos, vel), _ = jax.lax.scan(substep, (pos.T, vel.T), steps, unroll=4)
    return pos.T, vel.T


def energy_used(actions: jnp.ndarray, power: jnp.ndarray, can_move: jnp.ndarray,
                duration: float) -> jnp.ndarray:
    """Energy in J asked for over ``duration`` s: ``power`` for a moving action, nothing for
    ``stay``, with no regard to what is left (see :func:`energy_drawn`)."""
    moving = (actions != STAY) & can_move
    return jnp.where(moving, power * duration, 0.0)


def energy_drawn(actions: jnp.ndarray, power: jnp.ndarray, energy: jnp.ndarray,
                 can_move: jnp.ndarray, duration: float) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Energy in J drawn over a decision step of ``duration`` s and the powered fraction ``[N]``.

    A moving action asks for ``power * duration`` (:func:`energy_used`) and gets at most the
    stored ``energy``: ``drawn = min(power * duration, energy)``, so the battery never pays for
    more than it holds. The motor then runs for the fraction ``drawn / (power * duration) =
    min(1, energy / (power * duration))`` of the interval; the thrust is scaled by it (the same
    impulse spread over the step, which the sub-steps cannot resolve). ``stay`` and vehicles
    that cannot move: 0 and 0.
    """
    asked = energy_used(actions, power, can_move, duration)
    drawn = jnp.minimum(asked, jnp.maximum(energy, 0.0))
    fraction = jnp.where(asked > 0, drawn / jnp.where(asked > 0, asked, 1.0), 0.0)
    return drawn, fraction
