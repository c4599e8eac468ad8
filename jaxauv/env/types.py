"""Static configuration, dynamic parameters and state of the tracking environment.

Conventions (used throughout :mod:`jaxauv.env`):

* SI units inside: metres, seconds, kilograms, newtons, joules, watts; sonar levels in dB.
* Coordinates: ``x``, ``y`` horizontal, ``z`` vertical *up*; the sea surface is ``z = 0`` and the
  bottom ``z = -domain_depth``. Horizontal extent ``[-domain_half_width, +domain_half_width]``.
* :class:`EnvConfig` holds sizes and switches: a frozen, hashable dataclass, part of the compiled
  program's identity. The ocean current's physics (drift, tide, vortices) lives in its ``ocean``
  field, an :class:`jaxauv.env.ocean.OceanConfig`, the one place both current models read. :class:`EnvParams` holds physical coefficients, reward weights and ranges as
  array leaves of a ``flax.struct.dataclass``, so a sweep can ``vmap`` over them without recompiling.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax.numpy as jnp
from flax import struct

from jaxauv.env import ocean as ocean_solver

CURRENT_MODES = ("none", "analytic", "rans")
COLLISION_MODES = ("formation", "all_pairs", "repulsive")
ASSIGNMENT_RULES = ("balanced_nearest", "asma", "asma_balanced")
#: observation layouts (jaxauv.env.observation.ObservationLayout): egocentric blocks + the paper's,
#: or the paper's Sec. III-C blocks only
OBSERVATION_LAYOUTS = ("egocentric", "paper")


def _fail(field: str, value: Any, allowed: str) -> None:
    raise ValueError(f"EnvConfig.{field}={value!r} is invalid: {allowed}")


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """Static environment configuration (sizes and switches; hashable).

    Attributes:
        num_agents: number of execution AUVs (ET-AUVs), N >= 1.
        num_targets: number of moving targets, 1 <= M <= N.
        episode_length: decision steps per episode (paper Table 2: 600).
        physics_dt: physics integration step in s (paper Table 2: 0.1 s).
        substeps: physics steps per decision step. The paper's 600 decisions of 0.1 s would last
            60 s, in which a 2 m/s vehicle covers 120 m of the ~1 km start distance. With the
            default 20 sub-steps a decision spans 2 s and an episode 1200 s, so a vehicle at
            1.5-2.5 m/s closes 1 km in 200-330 decisions, about half an episode.
        current: ``"none"`` (still water), ``"analytic"`` (Lamb-Oseen vortices on a tidal drift,
            :mod:`jaxauv.env.current`) or ``"rans"`` (the finite-difference RANS solver of
            :mod:`jaxauv.env.ocean`).
        collision_mode: form of the collision-avoidance reward (Eq. 26); see
            :func:`jaxauv.env.reward.collision_reward`.
        assignment: target-assignment rule used at reset; see :mod:`jaxauv.env.assignment`.
        domain_half_width: horizontal half extent of the domain in m.
        domain_depth: water depth in m.
        ocean: an :class:`jaxauv.env.ocean.OceanConfig`; ``None`` uses its defaults. Its drift,
            tide and vortex fields (``drift_speed_range``, ``tide_speed``, ``tide_period``,
            ``n_vortices``, ``vortex_radius_range``, ``vortex_speed_range``,
            ``vortex_depth_scale``) are the current's physics for *both* models
            (:attr:`current_physics`); its grid, closure and time stepping serve
            ``current="rans"``, whose extent and time step are always set from the domain and
            ``decision_dt`` (:meth:`ocean_config`).
        observation: observation layout, ``"egocentric"`` (default: egocentric blocks of the own
            target, own limits and formation-mates in front of the paper's blocks) or
            ``"paper"`` (Sec. III-C as written); see :mod:`jaxauv.env.observation`.
    """

    num_agents: int
    num_targets: int
    episode_length: int = 600
    physics_dt: float = 0.1
    substeps: int = 20
    current: str = "none"
    collision_mode: str = "formation"
    assignment: str = "asma_balanced"
    domain_half_width: float = 1500.0
    domain_depth: float = 200.0
    ocean: Any = None
    observation: str = "egocentric"

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ``ValueError`` naming the field, the value and what is allowed."""
        for name in ("num_agents", "num_targets", "episode_length", "substeps"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                _fail(name, value, "must be a positive integer")
        if self.num_targets > self.num_agents:
            _fail("num_targets", self.num_targets,
                  f"must be <= num_agents={self.num_agents} (every target needs a tracker)")
        for name in ("physics_dt", "domain_half_width", "domain_depth"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                _fail(name, value, "must be a finite number > 0")
        if self.ocean is not None and not isinstance(self.ocean, ocean_solver.OceanConfig):
            _fail("ocean", self.ocean, "must be None or a jaxauv.env.ocean.OceanConfig")
        for name, allowed in (("current", CURRENT_MODES), ("collision_mode", COLLISION_MODES),
                              ("assignment", ASSIGNMENT_RULES),
                              ("observation", OBSERVATION_LAYOUTS)):
            if getattr(self, name) not in allowed:
                _fail(name, getattr(self, name), f"must be one of {allowed}")
        if self.current == "rans":
            self.ocean_config()  # raises if the solver would be unstable at decision_dt

    @property
    def decision_dt(self) -> float:
        """Duration of one decision step in s."""
        return self.physics_dt * self.substeps

    @property
    def current_physics(self) -> ocean_solver.OceanConfig:
        """The :class:`~jaxauv.env.ocean.OceanConfig` whose drift, tide and vortex fields both
        current models read: ``ocean``, or the defaults."""
        return self.ocean if self.ocean is not None else ocean_solver.OceanConfig()

    def ocean_config(self) -> ocean_solver.OceanConfig:
        """The RANS solver configuration of this environment: :attr:`current_physics` fitted to
        the domain and to one decision step (validated: a time step that breaks a stability limit
        raises)."""
        half, depth = self.domain_half_width, self.domain_depth
        return dataclasses.replace(self.current_physics,
                                   extent=((-half, half), (-half, half), (-depth, 0.0)),
                                   dt=self.decision_dt)


def _pair(lo: float, hi: float) -> jnp.ndarray:
    return jnp.asarray([lo, hi], jnp.float32)


@struct.dataclass
class EnvParams:
    """Dynamic parameters (array leaves; vmappable). Defaults and their sources.

    Ranges are ``[low, high]`` arrays; per-episode values are drawn uniformly from them.
    """

    # Water (paper Table 2).
    rho: jnp.ndarray = 1000.0  # kg/m^3
    mu: jnp.ndarray = 1e-3  # Pa s
    # Linear velocity damping rate in 1/s: Table 2's "damping factor 0.25", read as a rate so that
    # dv/dt = F/m - D v (MPE's per-step factor at dt = 0.1 s would mean 2.9 1/s and need ~190 N of
    # thrust to reach 2.5 m/s, far beyond a REMUS-100 thruster).
    damping: jnp.ndarray = 0.25
    # REMUS-100 hull (Prestero 2001, MIT MSc thesis, Table 2.1-2.3): mass 30.48 kg, diameter
    # 0.191 m; axial drag coefficient 0.2 on the frontal area (ibid., after Hoerner 1965).
    mass: jnp.ndarray = 30.48  # kg
    diameter: jnp.ndarray = 0.191  # m
    drag_coef: jnp.ndarray = 0.2
    # Hull lift slope per radian of incidence (Prestero 2001, c_ydb = 1.2, after Hoerner 1965).
    lift_slope: jnp.ndarray = 1.2
    # Added-mass coefficient: ~1 in sway/heave for a slender hull (Prestero: Y_vdot ~ 1.16 m).
    virtual_mass_coef: jnp.ndarray = 1.0
    # Heterogeneous vehicle attributes (drawn per AUV at reset; see VehicleAttributes). The
    # maximum speed is drawn (REMUS-100: up to 2.5 m/s, 5 kn); the thrust follows from it (the
    # still-water terminal speed, dynamics.terminal_thrust: 23.0-37.0 N) and the power from both,
    # P = T v_max / propulsive_efficiency (dynamics.propulsion_power): 103.5-231.0 W.
    max_speed_range: jnp.ndarray = dataclasses.field(default_factory=lambda: _pair(1.8, 2.5))  # m/s
    # Overall propulsive efficiency (electrical power -> thrust power: motor, gearing, shaft and
    # propeller), 0.4: the total efficiency used to size the thruster of the 1.2 m, 0.17 m
    # diameter ISiMI AUV, a REMUS-100-class vehicle (B.-H. Jun et al., "Development of the AUV
    # 'ISiMI' and a free running test in an Ocean Engineering Basin", Ocean Eng. 36 (2009) 2-14).
    propulsive_efficiency: jnp.ndarray = 0.4
    # Energy allotted to the mission (a REMUS-100 carries ~1 kWh = 3.6 MJ in all): 200-400 kJ, so
    # the most power-hungry AUV with the smallest allotment can move for 866 s, 433 decisions.
    energy_range: jnp.ndarray = dataclasses.field(
        default_factory=lambda: _pair(2.0e5, 4.0e5))  # J
    payload_range: jnp.ndarray = dataclasses.field(default_factory=lambda: _pair(0.0, 10.0))  # kg
    source_level_range: jnp.ndarray = dataclasses.field(
        default_factory=lambda: _pair(205.0, 215.0))  # dB re 1 uPa @ 1 m
    # Sonar (Eq. 1). Frequency and levels chosen so that a 10 dB target is detected beyond 1 km:
    # EM = 0 at 2.37-3.05 km for a target and 1.27-1.77 km for an AUV over SL 205-215 dB.
    frequency_khz: jnp.ndarray = 20.0
    target_strength_target: jnp.ndarray = 10.0  # dB, a manned submersible (Urick 1983, ch. 9)
    target_strength_auv: jnp.ndarray = -10.0  # dB, a ~1.3 m vehicle (ibid.)
    directivity_index: jnp.ndarray = 20.0  # dB
    detection_threshold: jnp.ndarray = 10.0  # dB
    shipping_activity: jnp.ndarray = 0.5  # Wenz/Coates shipping factor in [0, 1]
    wind_speed: jnp.ndarray = 5.0  # m/s
    bandwidth_hz: jnp.ndarray = 1000.0  # receiver band
    noise_level_db: jnp.ndarray = 0.0  # > 0 overrides the ambient-noise model, dB re 1 uPa
    position_noise_m: jnp.ndarray = 10.0  # range error (1 sigma, m) at 0 dB signal excess
    velocity_noise_ms: jnp.ndarray = 0.1  # Doppler radial-velocity error (1 sigma, m/s) at 0 dB
    # Reward (Eq. 24-30). Table 2: best tracking and inter-AUV distances 80 m.
    w_track: jnp.ndarray = 1.0  # alpha of Eq. 24
    w_collision: jnp.ndarray = 1.0  # beta
    w_current: jnp.ndarray = 1.0  # delta
    w_velocity: jnp.ndarray = 1.0  # gamma
    omega_track: jnp.ndarray = 1.0  # omega_1 of Eq. 25
    omega_collision: jnp.ndarray = 0.5  # omega_2 of Eq. 26
    omega_current: jnp.ndarray = 0.05  # omega_3 of Eq. 27
    omega_velocity: jnp.ndarray = 0.1  # omega_4 of Eq. 28
    best_track_distance: jnp.ndarray = 80.0  # m
    best_auv_distance: jnp.ndarray = 80.0  # m
    speed_eps: jnp.ndarray = 0.1  # m/s, regularises the speed divisions of Eq. 27-29
    reshape_weight: jnp.ndarray = 1.0  # weight of the Eq. 29 term; 0 switches reshaping off
    # Not in the paper: a bump of height w_precision and width precision_width (m) at d_be
    # (reward.precision_reward). 0 = the paper's reward; training configs set it
    # (TrainConfig.precision_weight).
    w_precision: jnp.ndarray = 0.0
    precision_width: jnp.ndarray = 5.0  # m, the tracking tolerance of Sec. VI-B
    # Targets.
    target_speed_range: jnp.ndarray = dataclasses.field(
        default_factory=lambda: _pair(0.3, 0.8))  # m/s
    target_accel_std: jnp.ndarray = 0.02  # m/s^2 per sqrt(s): random-walk intensity of velocity
    target_max_vertical_speed: jnp.ndarray = 0.2  # m/s
    target_start_radius: jnp.ndarray = 50.0  # m around the origin
    target_depth_range: jnp.ndarray = dataclasses.field(
        default_factory=lambda: _pair(-120.0, -80.0))  # m (z up)
    # AUV start region: a sector ~1 km from the targets (paper Sec. VI-A).
    start_distance_range: jnp.ndarray = dataclasses.field(
        default_factory=lambda: _pair(900.0, 1100.0))  # m, horizontal
    start_sector_half_angle: jnp.ndarray = 0.5236  # rad (30 deg)
    start_depth_range: jnp.ndarray = dataclasses.field(
        default_factory=lambda: _pair(-180.0, -20.0))  # m
    # The ocean current's physics (drift, tide, vortices) is not here but in EnvConfig.ocean
    # (an OceanConfig, static: the RANS solver's stability check needs its speeds on the host),
    # the single definition read by both current models.

    def validate(self) -> EnvParams:
        """Host-side check of the ranges; returns ``self``. Raises ``ValueError`` naming the field."""
        for field in dataclasses.fields(self):
            value = jnp.asarray(getattr(self, field.name))
            if not bool(jnp.all(jnp.isfinite(value))):
                raise ValueError(f"EnvParams.{field.name}={value} must be finite")
            if field.name.endswith("_range") and value.shape[-1:] == (2,):
                if bool(jnp.any(value[..., 0] > value[..., 1])):
                    raise ValueError(f"EnvParams.{field.name}={value}: low must be <= high")
        for name in ("rho", "mass", "diameter", "best_track_distance", "best_auv_distance",
                     "speed_eps", "frequency_khz", "bandwidth_hz", "propulsive_efficiency",
                     "precision_width"):
            if bool(jnp.any(jnp.asarray(getattr(self, name)) <= 0)):
                raise ValueError(f"EnvParams.{name}={getattr(self, name)} must be > 0")
        if bool(jnp.any(jnp.asarray(self.propulsive_efficiency) > 1)):
            raise ValueError(f"EnvParams.propulsive_efficiency={self.propulsive_efficiency} must "
                             "be <= 1 (the thrust power cannot exceed the electrical power)")
        return self


@struct.dataclass
class VehicleAttributes:
    """Per-AUV attributes drawn at reset (Table 1 notations); each field is ``[N]``."""

    max_speed: jnp.ndarray  # m/s through the water (v_i)
    max_thrust: jnp.ndarray  # N; set so that max_speed is the still-water terminal speed
    acceleration: jnp.ndarray  # m/s^2 = max_thrust / mass from rest (alpha_i)
    energy_capacity: jnp.ndarray  # J at the start of the episode (beta_i)
    power: jnp.ndarray  # W drawn by a moving action (epsilon_i): max_thrust max_speed / eta
    payload: jnp.ndarray  # kg carrying capacity (kappa_i)
    source_level: jnp.ndarray  # dB re 1 uPa @ 1 m
    perception_range: jnp.ndarray  # m, sonar detection range of a reference target (D_i)


@struct.dataclass
class EnvState:
    """Full simulation state of one environment (pytree).

    Shapes: N agents, M targets. ``current`` is the state of the configured current model;
    ``water`` and ``water_rate`` its sample at the AUVs, taken at reset and at the end of each
    step (for the observation) and reused by the next step's vehicle dynamics.
    """

    step: jnp.ndarray  # int32 [], decision steps taken
    auv_pos: jnp.ndarray  # [N, 3] m
    auv_vel: jnp.ndarray  # [N, 3] m/s (ground)
    auv_prev_vel: jnp.ndarray  # [N, 3] m/s at the start of the last step
    energy: jnp.ndarray  # [N] J remaining
    alive: jnp.ndarray  # [N] bool
    attrs: VehicleAttributes
    target_pos: jnp.ndarray  # [M, 3] m
    target_vel: jnp.ndarray  # [M, 3] m/s
    assignment: jnp.ndarray  # [N] int32 target index tracked by each AUV
    water: jnp.ndarray  # [N, 3] m/s current at each AUV (zeros in still water)
    water_rate: jnp.ndarray  # [N, 3] m/s^2 its time derivative there
    current: Any  # pytree of the current model
