"""Sonar equation, hydrodynamic forces, vehicle energy and reward terms against independent
values: published formulas and hand computations written out here, never the code's output."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import brentq

import jaxauv
from jaxauv.env import dynamics, hydro, reward, sonar
from jaxauv.env.tracking import TrackingEnv, sample_attributes
from jaxauv.env.types import EnvConfig

PARAMS = jaxauv.EnvParams()
KM_IN_KYD = 1000.0 / 914.4  # 1 km in kiloyards (1 yd = 0.9144 m exactly)


def thorp_db_per_kyd(f_khz: float) -> float:
    """Thorp (1967) in his own unit, dB per kiloyard (coefficients 0.1 and 40)."""
    f2 = f_khz**2
    return 0.1 * f2 / (1 + f2) + 40.0 * f2 / (4100 + f2) + 2.75e-4 * f2 + 0.003


@pytest.mark.parametrize("f_khz", [1.0, 5.0, 10.0, 20.0, 50.0])
def test_thorp_absorption_is_the_published_formula_in_db_per_km(f_khz):
    got = float(sonar.thorp_absorption_db_per_km(f_khz))
    # Thorp's dB/kyd formula converted exactly; the dB/km form (rounded coefficients) is within
    # 0.6% of it. A second conversion would be 9.4% too high.
    assert got == pytest.approx(thorp_db_per_kyd(f_khz) * KM_IN_KYD, rel=7e-3)
    assert got < 1.01 * thorp_db_per_kyd(f_khz) * KM_IN_KYD


def test_thorp_absorption_hand_values():
    # 20 kHz: 4.1338 dB/kyd * 1.0936 = 4.121 dB/km; Jensen et al.'s dB/km form
    # 0.11*400/401 + 44*400/4500 + 3.0e-4*400 + 3.3e-3 = 0.10973 + 3.91111 + 0.12 + 0.0033 = 4.1441
    assert float(sonar.thorp_absorption_db_per_km(20.0)) == pytest.approx(4.1441, abs=1e-3)
    assert thorp_db_per_kyd(20.0) * KM_IN_KYD == pytest.approx(4.121, abs=1e-3)
    # 10 kHz: 0.1*100/101 + 40*100/4200 + 0.0275 + 0.003 = 1.0818 dB/kyd = 1.183 dB/km (the
    # textbook "about 1 dB/kyd at 10 kHz")
    assert float(sonar.thorp_absorption_db_per_km(10.0)) == pytest.approx(1.183, rel=7e-3)


def test_transmission_loss_hand_value():
    alpha = float(sonar.thorp_absorption_db_per_km(20.0))
    assert float(sonar.transmission_loss_db(1000.0, 20.0)) == pytest.approx(60.0 + alpha,
                                                                            rel=1e-5)


def test_ambient_noise_is_dominated_by_wind_at_20_khz():
    nl = float(sonar.ambient_noise_db(20.0, 0.5, 5.0, 1000.0))
    # wind: 50 + 7.5 sqrt(5) + 20 log10 20 - 40 log10 20.4 = 40.40 dB/Hz; +30 dB for 1 kHz
    assert nl == pytest.approx(70.4, abs=0.3)
    assert float(sonar.noise_level_db(PARAMS.replace(noise_level_db=80.0))) == 80.0


def test_signal_excess_monotonic_and_detection_around_1km():
    ranges = jnp.linspace(10.0, 5000.0, 200)
    em = sonar.signal_excess_db(ranges, 210.0, PARAMS.target_strength_target, PARAMS)
    assert bool(jnp.all(jnp.diff(em) < 0))
    lo, hi = PARAMS.source_level_range
    for sl in (float(lo), float(hi)):  # the weakest and strongest sonar of the fleet
        assert float(sonar.signal_excess_db(1000.0, sl, PARAMS.target_strength_target,
                                            PARAMS)) > 0
        assert float(sonar.signal_excess_db(1000.0, sl, PARAMS.target_strength_auv, PARAMS)) > 0
        r = float(sonar.detection_range(jnp.float32(sl), PARAMS.target_strength_target, PARAMS))
        assert 1500.0 < r < 4000.0
        assert float(sonar.signal_excess_db(r, sl, PARAMS.target_strength_target,
                                            PARAMS)) == pytest.approx(0.0, abs=1e-2)


def _coates_noise_db(f_khz, shipping, wind, band_hz):
    """Coates (1990) turbulence, shipping, wind and thermal noise spectra, summed in power."""
    lf = math.log10(f_khz)
    levels = [17.0 - 30.0 * lf,
              40.0 + 20.0 * (shipping - 0.5) + 26.0 * lf - 60.0 * math.log10(f_khz + 0.03),
              50.0 + 7.5 * math.sqrt(wind) + 20.0 * lf - 40.0 * math.log10(f_khz + 0.4),
              -15.0 + 20.0 * lf]
    return 10.0 * math.log10(sum(10.0 ** (x / 10.0) for x in levels)) + 10.0 * math.log10(band_hz)


def test_detection_ranges_solve_the_sonar_equation():
    """EM(r) = SL - 2 (20 log10 r + alpha r / 1000) + TS - (NL - DI) - DT = 0, solved by brentq
    with alpha from Thorp's dB/kyd formula converted to dB/km, at the fleet's source-level
    endpoints; the stated ranges are targets 2.37-3.05 km, AUVs 1.27-1.77 km."""
    p = PARAMS
    nl = _coates_noise_db(20.0, 0.5, 5.0, 1000.0)
    assert nl == pytest.approx(70.41, abs=0.01)
    alpha = thorp_db_per_kyd(20.0) * KM_IN_KYD  # 4.121 dB/km

    def solve(sl, ts, alpha=alpha):
        em = lambda r: (sl - 2.0 * (20.0 * math.log10(r) + alpha * r / 1000.0) + ts  # noqa: E731
                        - (nl - 20.0) - 10.0)
        return brentq(em, 1.0, 1e5, xtol=1e-6)

    stated = {(10.0, 205.0): 2370.0, (10.0, 215.0): 3050.0,
              (-10.0, 205.0): 1270.0, (-10.0, 215.0): 1770.0}
    for (ts, sl), km_stated in stated.items():
        assert ts in (float(p.target_strength_target), float(p.target_strength_auv))
        got = float(sonar.detection_range(jnp.float32(sl), ts, p))
        # alpha differs by 0.6% between the exact conversion and the dB/km form, which moves
        # the range by at most 0.6% here; the double-converted 4.52 dB/km would move it by 4%.
        assert got == pytest.approx(solve(sl, ts), rel=7e-3)
        assert got == pytest.approx(km_stated, abs=10.0)
        assert abs(solve(sl, ts, alpha * KM_IN_KYD) - got) > 0.03 * got
    lo, hi = (float(x) for x in p.source_level_range)
    assert (lo, hi) == (205.0, 215.0)


def test_undetected_echoes_are_masked(env4):
    far = PARAMS.replace(noise_level_db=150.0)  # drowns every echo
    obs, state = env4.reset(jnp.zeros(2, jnp.uint32), far)
    n, m = 4, 2
    targets = obs[:, env4.env.layout.slice("targets")].reshape(n, m, 8)
    assert float(jnp.abs(targets[..., :7]).sum()) == 0.0  # positions, velocities and flags
    assert float(jnp.abs(obs[:, -(m + n - 1):]).sum()) == 0.0  # echo intensities
    ego = obs[:, env4.env.layout.slice("ego_target")]
    assert float(jnp.abs(ego).sum()) == 0.0  # the own target hidden too
    obs, state = env4.reset(jnp.zeros(2, jnp.uint32), PARAMS)
    targets = obs[:, env4.env.layout.slice("targets")].reshape(n, m, 8)
    assert bool(jnp.all(targets[..., 6] == 1.0))  # all detected at ~1 km


# --------------------------------------------------------------------------------- forces
AREA = float(hydro.frontal_area(PARAMS.diameter))


def test_zero_relative_velocity_gives_zero_drag_and_lift():
    v = jnp.asarray([[0.3, -0.2, 0.1]])
    f = hydro.net_force(v, jnp.zeros_like(v), v, PARAMS)
    np.testing.assert_allclose(f, 0.0, atol=1e-7)


def test_drag_quadratic_and_along_flow():
    u1 = jnp.asarray([[0.5, 0.0, 0.0]])
    f1 = hydro.drag_force(u1, 1000.0, 0.2, AREA)
    f2 = hydro.drag_force(2 * u1, 1000.0, 0.2, AREA)
    np.testing.assert_allclose(f2, 4 * f1, rtol=1e-4)
    # hand value: 0.5 * 1000 * 0.2 * (pi 0.191^2 / 4) * 0.5^2 = 0.7163 N
    assert float(f1[0, 0]) == pytest.approx(0.5 * 1000 * 0.2 * AREA * 0.25, rel=1e-4)
    u = jnp.asarray([[0.3, -0.4, 0.2]])
    f = hydro.drag_force(u, 1000.0, 0.2, AREA)
    cos = jnp.sum(f * u) / (jnp.linalg.norm(f) * jnp.linalg.norm(u))
    assert float(cos) == pytest.approx(1.0, abs=1e-6)


def test_lift_perpendicular_zero_head_on_and_hand_value():
    u = jnp.asarray([[1.0, 0.0, 0.0], [-0.5, 0.3, 0.2], [-2.0, 0.0, 0.0]])
    head = hydro.heading(jnp.asarray([[0.0, 1.0, 0.0], [1.0, 0.4, 0.0], [2.0, 0.0, 0.0]]))
    f = hydro.lift_force(u, head, 1000.0, 1.2, AREA)
    np.testing.assert_allclose(jnp.sum(f * u, axis=-1), 0.0, atol=1e-5)  # perpendicular
    np.testing.assert_allclose(f[2], 0.0, atol=1e-6)  # flow head-on: no incidence, no lift
    # heading (0, 1, 0) in flow (1, 0, 0): incidence 90 deg -> sin cos = 0 -> no lift
    np.testing.assert_allclose(f[0], 0.0, atol=1e-5)
    # incidence 30 deg: 1/2 rho A 1.2 |u|^2 sin30 cos30, along the heading's perpendicular part
    u30 = jnp.asarray([[-1.0, 0.0, 0.0]])
    h30 = jnp.asarray([[np.cos(np.pi / 6), 0.0, np.sin(np.pi / 6)]])
    f30 = hydro.lift_force(u30, h30, 1000.0, 1.2, AREA)
    expected = 0.5 * 1000 * 1.2 * AREA * np.sin(np.pi / 6) * np.cos(np.pi / 6)
    np.testing.assert_allclose(f30[0], [0.0, 0.0, expected], rtol=1e-4, atol=1e-6)
    still = hydro.net_force(jnp.zeros((1, 3)), jnp.zeros((1, 3)), jnp.asarray([[2.0, 0, 0]]),
                            PARAMS)
    np.testing.assert_allclose(still[0, 1:], 0.0, atol=1e-6)  # only drag in still water


@pytest.mark.parametrize("speed", [1.0, 1.7])
def test_lift_sign_for_flow_from_ahead_and_from_behind(speed):
    """A hull pitched 10 deg nose-up, h = (cos 10, 0, sin 10). Flow from ahead (the vehicle
    moves along +x through the water, u_rel = -speed e_x): incidence a = 10 deg, cos a > 0,
    lift up. Flow from behind (the water overtakes it, u_rel = +speed e_x): the flow meets the
    tail first, a = 170 deg, cos a < 0, the same magnitude downward. Magnitude by hand with the
    REMUS-100 defaults: 1/2 rho A c_L_alpha |u|^2 sin a cos a, A = pi d^2 / 4."""
    rho, d, slope = float(PARAMS.rho), float(PARAMS.diameter), float(PARAMS.lift_slope)
    assert (rho, d, slope) == (1000.0, pytest.approx(0.191), pytest.approx(1.2))
    area = math.pi * d**2 / 4.0  # 0.028652 m^2
    a = math.radians(10.0)
    magnitude = 0.5 * rho * area * slope * speed**2 * math.sin(a) * math.cos(a)
    if speed == 1.0:
        assert magnitude == pytest.approx(2.94, abs=0.005)  # 17.19 N * 0.17101
    head = jnp.asarray([[math.cos(a), 0.0, math.sin(a)]] * 2)
    u_rel = jnp.asarray([[-speed, 0.0, 0.0], [speed, 0.0, 0.0]])  # from ahead, from behind
    f = np.asarray(hydro.lift_force(u_rel, head, PARAMS.rho, PARAMS.lift_slope,
                                    hydro.frontal_area(PARAMS.diameter)))
    np.testing.assert_allclose(f[0], [0.0, 0.0, magnitude], rtol=1e-4, atol=2e-5)
    np.testing.assert_allclose(f[1], [0.0, 0.0, -magnitude], rtol=1e-4, atol=2e-5)
    # The integrator's path (drag + lift, component-major) has the same lift.
    both = np.asarray(hydro.drag_and_lift(u_rel.T, head.T, PARAMS, axis=0)).T
    drag = np.asarray(hydro.drag_force(u_rel, PARAMS.rho, PARAMS.drag_coef,
                                       hydro.frontal_area(PARAMS.diameter)))
    np.testing.assert_allclose(both - drag, f, rtol=1e-4, atol=1e-5)
    # Lift is even in the heading: the reversed hull sees the same cross-flow.
    np.testing.assert_allclose(hydro.lift_force(u_rel, -head, PARAMS.rho, PARAMS.lift_slope,
                                                hydro.frontal_area(PARAMS.diameter)), f,
                               rtol=1e-4, atol=2e-5)


def test_lift_direction_for_oblique_flow_from_behind():
    """Heading along +x in the horizontal plane, water overtaking from astern at 20 deg off the
    axis: u_rel = U (cos 20, sin 20, 0). The incidence is 160 deg (cos a = -cos 20); the
    heading's part perpendicular to the flow is e_x - cos20 (cos 20, sin 20, 0) = sin 20
    (sin 20, -cos 20, 0), so the lift is 1/2 rho A c_L U^2 sin20 cos20 along (-sin 20, cos 20, 0):
    towards +y, the way the cross-flow u_rel - (u_rel . h) h = (0, U sin 20, 0) pushes the hull
    (that direction's part perpendicular to the flow is cos 20 (-sin 20, cos 20, 0))."""
    u = 0.8
    b = math.radians(20.0)
    area = math.pi * float(PARAMS.diameter) ** 2 / 4.0
    magnitude = 0.5 * 1000.0 * area * 1.2 * u**2 * math.sin(b) * math.cos(b)
    expected = magnitude * np.asarray([-math.sin(b), math.cos(b), 0.0])
    f = hydro.lift_force(jnp.asarray([[u * math.cos(b), u * math.sin(b), 0.0]]),
                         jnp.asarray([[1.0, 0.0, 0.0]]), 1000.0, 1.2, area)
    np.testing.assert_allclose(np.asarray(f[0]), expected, rtol=1e-4, atol=1e-6)


def test_virtual_mass_zero_in_steady_flow_and_hand_value():
    volume = float(PARAMS.mass / PARAMS.rho)
    assert float(jnp.abs(hydro.virtual_mass_force(jnp.zeros((1, 3)), 1000.0, 1.0,
                                                  volume)).max()) == 0.0
    f = hydro.virtual_mass_force(jnp.asarray([[0.01, 0.0, 0.0]]), 1000.0, 1.0, volume)
    assert float(f[0, 0]) == pytest.approx(1000.0 * volume * 0.01, rel=1e-5)


def test_net_force_component_major_layout_matches():
    """The integrator's component-major call (axis=0 on [3, N]) gives the row-major forces."""
    rng = np.random.default_rng(3)
    u, dudt, vel = (jnp.asarray(rng.normal(size=(5, 3)), jnp.float32) for _ in range(3))
    rows = hydro.net_force(u, 0.01 * dudt, vel, PARAMS)
    cols = hydro.net_force(u.T, 0.01 * dudt.T, vel.T, PARAMS, axis=0)
    np.testing.assert_allclose(cols.T, rows, rtol=1e-5, atol=1e-4)


# --------------------------------------------------------------------------- vehicle energy
def test_energy_drawn_is_capped_by_the_battery_hand_values():
    power = jnp.asarray([100.0, 100.0, 100.0, 100.0, 80.0])
    energy = jnp.asarray([100.0, 1000.0, 0.0, 50.0, 40.0])
    actions = jnp.asarray([4, 0, 4, dynamics.STAY, 2], jnp.int32)
    can_move = energy > 0
    drawn, fraction = dynamics.energy_drawn(actions, power, energy, can_move, 2.0)
    # asked 100 W * 2 s = 200 J: half a step's energy left -> 100 J, half the interval powered;
    # plenty left -> 200 J, all of it; empty -> 0; stay -> 0; 80 W * 2 s = 160 J from 40 J -> 1/4
    np.testing.assert_array_equal(np.asarray(drawn), [100.0, 200.0, 0.0, 0.0, 40.0])
    np.testing.assert_allclose(np.asarray(fraction), [0.5, 1.0, 0.0, 0.0, 0.25], rtol=1e-7)
    thrust = dynamics.thrust(actions, jnp.full((5,), 30.0), fraction)
    np.testing.assert_allclose(np.asarray(thrust), [[15.0, 0, 0], [0, 0, 30.0], [0, 0, 0],
                                                    [0, 0, 0], [0, 7.5, 0]], rtol=1e-6)


def test_last_moving_step_charges_what_is_left_and_powers_that_fraction():
    """One decision step of one 0.1 s sub-step from rest in still water, so the speed reached is
    by hand v = f T / m dt (no drag at rest, no damping of a zero relative velocity), with
    T = m D v_max + 1/2 rho C_D A v_max^2 and f the powered fraction."""
    config = EnvConfig(num_agents=2, num_targets=1, substeps=1, episode_length=4)
    env = TrackingEnv(config)
    _, state = jax.jit(env.reset)(jax.random.PRNGKey(0), PARAMS)
    dt = 0.1
    power = np.asarray(state.attrs.power, np.float64)
    half = np.float32(0.5 * power[0] * dt)  # half a step's energy for AUV 0
    state = state.replace(energy=jnp.asarray([half, 1.0e5], jnp.float32))
    _, new, _, _, info = jax.jit(env.step)(jax.random.PRNGKey(1), state,
                                           jnp.asarray([4, 4], jnp.int32), PARAMS)
    used, left = np.asarray(info["energy_used"]), np.asarray(new.energy)
    assert used[0] == half and left[0] == 0.0  # all that was there, and no more
    assert used[0] == np.asarray(state.energy)[0] - left[0]
    assert used[1] == pytest.approx(power[1] * dt, rel=1e-6)
    assert np.asarray(state.energy)[1] - left[1] == pytest.approx(power[1] * dt, abs=0.02)
    m, damping, rho, cd = 30.48, 0.25, 1000.0, 0.2
    area = math.pi * 0.191**2 / 4.0
    v_max = np.asarray(state.attrs.max_speed, np.float64)
    thrust = m * damping * v_max + 0.5 * rho * cd * area * v_max**2
    vel = np.asarray(new.auv_vel)
    np.testing.assert_allclose(vel[:, 0], [0.5 * thrust[0] / m * dt, thrust[1] / m * dt],
                               rtol=1e-4)
    np.testing.assert_allclose(vel[:, 1:], 0.0, atol=1e-7)
    # Depleted now: the next moving step draws nothing and gives no thrust.
    _, after, _, _, info = jax.jit(env.step)(jax.random.PRNGKey(2), new,
                                             jnp.asarray([4, 4], jnp.int32), PARAMS)
    assert float(info["energy_used"][0]) == 0.0 and float(after.energy[0]) == 0.0


def test_thrust_power_never_exceeds_the_electrical_power():
    """Every drawn vehicle: T v_max = eta P with eta = 0.4 (the ISiMI AUV's sizing efficiency),
    T from the terminal-speed balance computed here by hand; so T v_max <= P always."""
    attrs = jax.jit(lambda k: sample_attributes(k, PARAMS, 4096))(
        jax.random.PRNGKey(7))
    v = np.asarray(attrs.max_speed, np.float64)
    t = np.asarray(attrs.max_thrust, np.float64)
    p = np.asarray(attrs.power, np.float64)
    area = math.pi * 0.191**2 / 4.0
    np.testing.assert_allclose(t, 30.48 * 0.25 * v + 0.5 * 1000.0 * 0.2 * area * v**2, rtol=1e-5)
    assert float(PARAMS.propulsive_efficiency) == pytest.approx(0.4)
    np.testing.assert_allclose(t * v, 0.4 * p, rtol=1e-5)
    assert np.all(t * v <= 0.4 * p * (1 + 1e-5)) and np.all(t * v < p)
    # The stated ranges: 1.8 m/s -> T = 13.716 + 9.283 = 23.00 N, P = 23.00 * 1.8 / 0.4 = 103.5 W;
    # 2.5 m/s -> T = 19.05 + 17.91 = 36.96 N, P = 231.0 W.
    assert 1.8 <= v.min() and v.max() <= 2.5
    assert 103.4 < p.min() and p.max() < 231.1 and p.max() - p.min() > 100.0
    with pytest.raises(ValueError, match="propulsive_efficiency"):
        PARAMS.replace(propulsive_efficiency=1.2).validate()


# ------------------------------------------------------------------------------- currents
def test_m2_period_and_lamb_oseen_constant_hand_values():
    from jaxauv.env import current, ocean
    # M2 is half a mean lunar day: the Earth turns once a solar day while the Moon, relative
    # to the Sun, goes round once a synodic month (29.530589 d, the Astronomical Almanac), so
    # a lunar day is 1 / (1 - 1 / 29.530589) solar days
    lunar_day = 86400.0 / (1.0 - 1.0 / 29.530589)
    assert ocean.M2_PERIOD == pytest.approx(lunar_day / 2, abs=1.0)
    # Lamb-Oseen: v(r) r_c 2 pi / Gamma = (1 - exp(-x^2)) / x, x = r / r_c; its maximum
    x = np.linspace(0.5, 2.0, 150_001)
    shape = (1.0 - np.exp(-x**2)) / x
    assert ocean.LAMB_OSEEN_PEAK == pytest.approx(shape.max(), abs=1e-5)
    assert x[shape.argmax()] == pytest.approx(1.1209, abs=1e-3)
    assert current.LAMB_OSEEN_PEAK is ocean.LAMB_OSEEN_PEAK  # one definition


def test_both_current_models_read_one_parameter_set():
    """Set the current's physics once (EnvConfig.ocean) and both models draw from it."""
    from jaxauv.env import current as current_model
    from jaxauv.env import ocean
    physics = ocean.OceanConfig(shape=(8, 8, 4), drift_speed_range=(0.3, 0.3), tide_speed=0.37,
                                tide_period=40000.0, n_vortices=2, vortex_radius_range=(150., 150.),
                                vortex_speed_range=(0.25, 0.25), vortex_depth_scale=80.0)
    omega = 2.0 * math.pi / 40000.0
    key = jax.random.PRNGKey(5)
    analytic = EnvConfig(num_agents=2, num_targets=1, current="analytic", ocean=physics)
    a = current_model.init(analytic, PARAMS, key)
    assert float(jnp.linalg.norm(a.drift)) == pytest.approx(0.3, rel=1e-6)
    assert float(a.tide_speed) == pytest.approx(0.37) and float(a.tide_omega) == pytest.approx(omega)
    assert a.centres.shape == (2, 2)
    np.testing.assert_allclose(np.abs(a.swirl), 0.25, rtol=1e-6)
    np.testing.assert_allclose(a.radius, 150.0, rtol=1e-6)
    assert float(a.vortex_depth_scale) == pytest.approx(80.0)
    rans = EnvConfig(num_agents=2, num_targets=1, current="rans", ocean=physics)
    solver = rans.ocean_config()
    for name in ("drift_speed_range", "tide_speed", "tide_period", "n_vortices",
                 "vortex_radius_range", "vortex_speed_range", "vortex_depth_scale"):
        assert getattr(solver, name) == getattr(analytic.current_physics, name), name
    r = current_model.init(rans, PARAMS, key)
    assert float(r.tide_omega) == pytest.approx(omega)
    assert float(jnp.linalg.norm(r.tide_accel)) == pytest.approx(0.37 * omega, rel=1e-5)
    # The vortices' velocity has zero mean on the periodic grid: the mean is the drift.
    mean = jnp.mean(r.velocity[:2], axis=(1, 2, 3))
    assert float(jnp.linalg.norm(mean)) == pytest.approx(0.3, rel=1e-4)
    # The defaults are one set too.
    default = EnvConfig(num_agents=2, num_targets=1, current="analytic")
    assert default.current_physics == ocean.OceanConfig()
    d = ocean.OceanConfig()
    assert (d.drift_speed_range, d.tide_speed, d.tide_period, d.n_vortices) == (
        (0.1, 0.5), 0.2, ocean.M2_PERIOD, 4)


def test_env_modules_import_in_one_direction():
    """ocean <- types <- ocean_current / current: types imports neither current model and the
    solver imports nothing of the environment."""
    import ast
    from pathlib import Path

    root = Path(jaxauv.__file__).parent / "env"

    def imported(name):
        tree = ast.parse((root / f"{name}.py").read_text())
        found = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                found.add(node.module)
                found.update(f"{node.module}.{a.name}" for a in node.names)
            elif isinstance(node, ast.Import):
                found.update(a.name for a in node.names)
        return found

    types_imports = imported("types")
    assert not any(m.startswith(("jaxauv.env.ocean_current", "jaxauv.env.current"))
                   for m in types_imports)
    assert not any(m.startswith("jaxauv") for m in imported("ocean"))


def test_virtual_mass_force_is_small_with_or_without_the_convective_term():
    """The documented reason for the local du/dt in Eq. 6: with the default analytic current
    both du/dt and (u . grad) u give rho C_VM V |a| under 1% of the weakest thrust (23 N)."""
    from jaxauv.env import current as current_model
    config = EnvConfig(num_agents=2, num_targets=1, current="analytic")

    def accelerations(key):
        state = current_model.init(config, PARAMS, key)
        k1, k2 = jax.random.split(jax.random.fold_in(key, 1))
        pos = jnp.concatenate([jax.random.uniform(k1, (512, 2), minval=-1200.0, maxval=1200.0),
                               jax.random.uniform(k2, (512, 1), minval=-180.0, maxval=-20.0)], -1)
        u, dudt = current_model.sample(config, PARAMS, state, pos, 0.0)
        _, convective = jax.jvp(lambda x: current_model.sample(config, PARAMS, state, x, 0.0)[0],
                                (pos,), (u,))
        return (jnp.max(jnp.linalg.norm(dudt, axis=-1)),
                jnp.max(jnp.linalg.norm(convective, axis=-1)))

    local, convective = jax.jit(jax.vmap(accelerations))(jax.random.split(jax.random.PRNGKey(0), 8))
    mass = float(PARAMS.rho * PARAMS.virtual_mass_coef * PARAMS.mass / PARAMS.rho)  # 30.48 kg
    assert mass * float(jnp.max(local)) < 0.01 * 23.0
    assert mass * float(jnp.max(convective)) < 0.01 * 23.0
    assert float(jnp.max(convective)) > 0.1 * float(jnp.max(local))  # not negligible relatively


# --------------------------------------------------------------------------------- rewards
def _two_auvs_one_target():
    pos = jnp.asarray([[100.0, 0.0, -50.0], [0.0, 50.0, -50.0]])
    vel = jnp.asarray([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    prev = jnp.asarray([[-0.5, 0.0, 0.0], [0.0, 1.0, 0.0]])
    tpos = jnp.asarray([[0.0, 0.0, -50.0]])
    tvel = jnp.asarray([[0.0, 0.5, 0.0]])
    return pos, vel, prev, tpos, tvel, jnp.zeros(2, jnp.int32), jnp.ones(2, bool)


def test_reward_terms_hand_computed():
    p = PARAMS
    total, terms = reward.compute(p, "formation", *_two_auvs_one_target())
    # tracking: d = 100 and 50 -> -|100-80|/80 = -0.25, -|50-80|/80 = -0.375
    np.testing.assert_allclose(terms["track"], [-0.25, -0.375], rtol=1e-5)
    # collision (same formation): pair distance sqrt(100^2 + 50^2) = 111.80 -> |111.80-80|/80
    d = np.hypot(100.0, 50.0)
    np.testing.assert_allclose(terms["collision"], -0.5 * abs(d - 80) / 80 * np.ones(2), rtol=1e-5)
    # current stability: |dv| / (|v_pre| + 0.1) = 0.5 / 0.6 and 0
    np.testing.assert_allclose(terms["current"], [-0.05 * 0.5 / 0.6, 0.0], atol=1e-6)
    # velocity matching: |v - v_t| / (|v_t| + 0.1): sqrt(1 + 0.25)/0.6 and 0.5/0.6
    np.testing.assert_allclose(terms["velocity"], [-0.1 * np.sqrt(1.25) / 0.6, -0.1 * 0.5 / 0.6],
                               rtol=1e-5)
    # reshaping: AUV 0 heads straight at the target: cos = 1 * |v| / (|v| + eps) = 1 / 1.1;
    # AUV 1 moves away along +y from a target below it in y: cos = -1 / 1.1
    np.testing.assert_allclose(terms["reshape"], [1 / 1.1, -1 / 1.1], rtol=1e-5)
    np.testing.assert_allclose(total, sum(terms.values()), rtol=1e-6)
    off, off_terms = reward.compute(p.replace(reshape_weight=0.0), "formation",
                                    *_two_auvs_one_target())
    np.testing.assert_allclose(off, total - terms["reshape"], rtol=1e-5)


def test_collision_modes():
    far = jnp.asarray([[0.0, 200.0], [200.0, 0.0]])
    near = jnp.asarray([[0.0, 40.0], [40.0, 0.0]])
    alive = jnp.ones(2, bool)
    same, other = jnp.ones((2, 2), bool), jnp.eye(2, dtype=bool)
    r = lambda d, s, mode: reward.collision_reward(d, s, alive, PARAMS, mode)  # noqa: E731
    np.testing.assert_allclose(r(far, same, "all_pairs"), -0.5 * 120 / 80, rtol=1e-5)
    np.testing.assert_allclose(r(far, other, "all_pairs"), -0.5 * 120 / 80, rtol=1e-5)
    np.testing.assert_allclose(r(far, other, "formation"), 0.0, atol=1e-7)  # other formation
    np.testing.assert_allclose(r(far, same, "formation"), -0.5 * 120 / 80, rtol=1e-5)
    np.testing.assert_allclose(r(near, other, "formation"), -0.5 * 40 / 80, rtol=1e-5)
    np.testing.assert_allclose(r(far, same, "repulsive"), 0.0, atol=1e-7)
    np.testing.assert_allclose(r(near, same, "repulsive"), -0.5 * 40 / 80, rtol=1e-5)
    dead = reward.collision_reward(near, same, jnp.asarray([True, False]), PARAMS, "repulsive")
    assert float(dead[0]) == 0.0


def test_reward_finite_at_rest():
    pos = jnp.zeros((2, 3)).at[1, 0].set(1e-3)
    zero = jnp.zeros((2, 3))
    total, _ = reward.compute(PARAMS, "all_pairs", pos, zero, zero, jnp.zeros((1, 3)),
                              jnp.zeros((1, 3)), jnp.zeros(2, jnp.int32), jnp.ones(2, bool))
    assert bool(jnp.all(jnp.isfinite(total)))


def test_every_hash_word_maps_to_a_finite_normal():
    """The extreme words (a 1-in-2^24 event per draw, so millions of steps would hit them) must
    not give inf: one inf observation poisons every network it reaches."""
    from jaxauv.env.observation import uniform_bits_to_normal
    words = np.asarray([0, 1, 511, 512, 2**31, 2**32 - 513, 2**32 - 512, 2**32 - 1], np.uint32)
    z = np.asarray(uniform_bits_to_normal(jnp.asarray(words)))
    assert np.isfinite(z).all() and np.abs(z).max() < 5.5
    np.testing.assert_allclose(z[0], -z[-1], rtol=1e-5)  # the extremes mirror each other
    assert z[0] < -5.0 and abs(z[4]) < 1e-3


def test_hashed_normals_statistics_and_vmap_invariance():
    import jax

    from jaxauv.env.observation import hashed_normals
    z = np.asarray(hashed_normals(jax.random.PRNGKey(0), (200_000,)))
    assert abs(z.mean()) < 0.01 and abs(z.std() - 1.0) < 0.01
    assert abs(np.mean(np.abs(z) > 1.96) - 0.05) < 0.003  # two-sided 5% tail of a normal
    assert abs(np.corrcoef(z[:-1], z[1:])[0, 1]) < 0.01  # no serial correlation
    keys = jax.random.split(jax.random.PRNGKey(1), 4)
    batched = jax.vmap(lambda k: hashed_normals(k, (3, 5)))(keys)
    single = np.stack([hashed_normals(k, (3, 5)) for k in keys])
    np.testing.assert_array_equal(batched, single)
    assert not np.allclose(single[0], single[1])
