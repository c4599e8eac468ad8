"""Validation of the RANS ocean solver (jaxauv.env.ocean) against exact solutions and invariants."""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxauv.env import ocean

TWO_PI = 2.0 * math.pi
# One compiled rollout per config (configs are hashable statics).
_simulate = jax.jit(ocean.simulate, static_argnums=(0, 2))
_step = jax.jit(ocean.step, static_argnums=0)
_random_init = jax.jit(ocean.random_init, static_argnums=0)
_project = jax.jit(ocean.project, static_argnums=0)
_divergence = jax.jit(ocean.divergence, static_argnums=0)


def _laminar(shape, extent, nu_h=0.0, nu_v=0.0, u_max=1.0, dt=0.04,
             scheme="ab2") -> ocean.OceanConfig:
    """closure="none" box with viscosity nu (molecular) + the given backgrounds."""
    return ocean.OceanConfig(shape=shape, extent=extent, closure="none", nu_h_background=nu_h,
                             nu_v_background=nu_v, nu_h_max=max(nu_h, 1.0), nu_v_max=max(nu_v, 1.0),
                             u_max=u_max, w_max=0.0, n_vortices=0, tide_speed=0.0, dt=dt,
                             scheme=scheme)


def _columns(field2d: np.ndarray, nz: int) -> np.ndarray:
    return np.repeat(field2d[..., None], nz, axis=-1)


# ----------------------------------------------------------------------------- exact solutions

def _taylor_green_error(n: int, scheme: str, dt: float, nu_h: float = 0.05,
                        duration: float = 10.0) -> float:
    """Relative error of E(t) against exp(-4 nu t) for u = sin x cos y, v = -cos x sin y."""
    steps = round(duration / dt)
    config = _laminar((n, n, 2), ((0.0, TWO_PI), (0.0, TWO_PI), (-1.0, 0.0)), nu_h=nu_h, dt=dt,
                      scheme=scheme)
    xu, yu, _ = ocean.grid_coordinates(config, 0)
    xv, yv, _ = ocean.grid_coordinates(config, 1)
    u = np.sin(xu)[:, None] * np.cos(yu)[None, :]
    v = -np.cos(xv)[:, None] * np.sin(yv)[None, :]
    velocity = np.stack([_columns(u, 2), _columns(v, 2), np.zeros((n, n, 2))])
    state = ocean.init(config, velocity)
    final = _simulate(config, state, steps)
    ratio = ocean.kinetic_energy(final.velocity) / ocean.kinetic_energy(state.velocity)
    exact = math.exp(-4.0 * (config.nu + nu_h) * dt * steps)
    return abs(float(ratio) / exact - 1.0)


@pytest.mark.parametrize("scheme", ocean.SCHEMES)
def test_taylor_green_energy_decay_converges(scheme):
    # To t = 10 s, E falls to e^-2; U3 damping, the Laplacian's modified wavenumber and both time
    # schemes are second order or better, so refining 24 -> 48 (dt within the stability limits,
    # which shrink with dx) must shrink the error.
    coarse = _taylor_green_error(24, scheme, dt=0.04)
    fine = _taylor_green_error(48, scheme, dt=0.016)
    assert coarse < 0.02 and fine < 0.02
    assert fine < 0.5 * coarse, (coarse, fine)


def _kolmogorov_amplitude(config: ocean.OceanConfig, profile: np.ndarray, forcing: float,
                          steps: int) -> float:
    """Amplitude of ``profile`` in u reached from rest under the x-force ``forcing * profile``."""
    force = np.zeros((3, *config.shape), np.float32)
    force[0] = forcing * profile
    state = ocean.init(config, np.zeros((3, *config.shape)), force=force)
    final = _simulate(config, state, steps)
    return float(jnp.sum(final.velocity[0] * profile) / np.sum(profile * profile))


def test_kolmogorov_flow_horizontal():
    # u = A sin(k y) with F = nu k^2 A sin(k y) is an exact steady solution (advection vanishes).
    nu, amp = 0.2, 0.1
    config = _laminar((4, 16, 2), ((0.0, TWO_PI), (0.0, TWO_PI), (-1.0, 0.0)), nu_h=nu,
                      u_max=amp, dt=0.125)
    _, yu, _ = ocean.grid_coordinates(config, 0)
    profile = np.broadcast_to(np.sin(yu)[None, :, None], config.shape)
    amplitude = _kolmogorov_amplitude(config, profile, nu * amp, steps=400)  # 10 e-folds
    assert abs(amplitude / amp - 1.0) < 0.03, amplitude


def test_kolmogorov_flow_vertical_free_slip():
    # u = A cos(pi (z - z0) / H) satisfies du/dz = 0 at both lids: with F = nu k^2 u it is the
    # steady state of the vertical viscous operator including its wall treatment.
    nu, amp = 0.2, 0.1
    config = _laminar((4, 4, 16), ((0.0, 1.0), (0.0, 1.0), (-math.pi, 0.0)), nu_v=nu, u_max=amp,
                      dt=0.04)
    _, _, zu = ocean.grid_coordinates(config, 0)
    profile = np.broadcast_to(np.cos(zu + math.pi)[None, None, :], config.shape)
    amplitude = _kolmogorov_amplitude(config, profile, nu * amp, steps=1200)  # 9.6 e-folds
    assert abs(amplitude / amp - 1.0) < 0.03, amplitude


def test_tidal_body_force_gives_exact_uniform_oscillation():
    config = _laminar((4, 4, 2), ((0.0, 1e3), (0.0, 1e3), (-1e2, 0.0)), u_max=0.1, dt=60.0)
    omega = TWO_PI / config.tide_period
    accel = 0.1 * omega
    state = ocean.init(config, np.zeros((3, 4, 4, 2)), tide_accel=[accel, 0.0, 0.0])
    final = _simulate(config, state, 100)
    t = float(final.time)
    np.testing.assert_allclose(np.asarray(final.velocity[0]), 0.1 * math.sin(omega * t), rtol=1e-3)
    np.testing.assert_allclose(np.asarray(final.velocity[1:]), 0.0, atol=1e-7)


# ---------------------------------------------------------------------------------- invariants

@pytest.fixture(scope="module")
def default_config() -> ocean.OceanConfig:
    return ocean.OceanConfig()


def test_projection_is_exact(default_config):
    config = default_config
    noise = jax.random.normal(jax.random.PRNGKey(0), (3, *config.shape))
    projected = _project(config, noise)
    div = _divergence(config, projected)
    scale = float(jnp.max(jnp.abs(projected))) / min(config.spacing)
    assert float(jnp.max(jnp.abs(div))) < 1e-5 * scale
    assert float(jnp.max(jnp.abs(projected[2, ..., -1]))) == 0.0  # rigid lid
    np.testing.assert_allclose(_project(config, projected), projected, atol=1e-5)
    assert ocean.kinetic_energy(projected) < ocean.kinetic_energy(noise)  # orthogonal projection


def test_random_init_determinism_and_ranges(default_config):
    config = default_config
    a, b = _random_init(config, jax.random.PRNGKey(1)), _random_init(config, jax.random.PRNGKey(1))
    c = _random_init(config, jax.random.PRNGKey(2))
    for leaf_a, leaf_b in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        np.testing.assert_array_equal(leaf_a, leaf_b)
    assert float(jnp.max(jnp.abs(a.velocity - c.velocity))) > 0.05
    states = jax.jit(jax.vmap(lambda k: ocean.random_init(config, k)))(
        jax.random.split(jax.random.PRNGKey(3), 16))
    speed = jnp.sqrt(jnp.sum(jnp.square(states.velocity[:, :2]), axis=1))
    peak = jnp.max(speed, axis=(1, 2, 3))
    assert float(jnp.min(peak)) > 0.1 and float(jnp.max(peak)) < config.speed_bound
    div = jax.vmap(lambda v: _divergence(config, v))(states.velocity)
    assert float(jnp.max(jnp.abs(div))) < 1e-5 * float(jnp.max(peak)) / min(config.spacing)


def test_long_default_run_stays_finite_and_solenoidal(default_config):
    config = default_config
    state = _random_init(config, jax.random.PRNGKey(4))
    final = _simulate(config, state, 600)  # one 1200 s episode at dt = 2 s
    for leaf in jax.tree.leaves(final):
        assert bool(jnp.all(jnp.isfinite(leaf)))
    assert float(final.time) == pytest.approx(600 * config.dt)
    peak = float(jnp.max(jnp.abs(final.velocity)))
    assert 0.05 < peak < config.speed_bound
    assert float(ocean.max_courant(config, final.velocity, config.dt)) < config.courant_max
    div = _divergence(config, final.velocity)
    assert float(jnp.max(jnp.abs(div))) < 1e-5 * peak / min(config.spacing)


def test_ab2_agrees_with_rk2_on_the_default_ocean(default_config):
    # Both schemes are second order and dt = 2 s is far below the flow's time scales, so over an
    # episode (300 steps) they must agree closely; a stale Adams-Bashforth history would not.
    rk2 = dataclasses.replace(default_config, scheme="rk2")
    key = jax.random.PRNGKey(4)
    a = _simulate(default_config, _random_init(default_config, key), 300)
    b = _simulate(rk2, _random_init(rk2, key), 300)
    scale = float(jnp.max(jnp.abs(b.velocity)))
    assert float(jnp.max(jnp.abs(a.velocity - b.velocity))) < 1e-4 * scale
    rate = float(jnp.max(jnp.abs(b.dudt)))
    assert float(jnp.max(jnp.abs(a.dudt - b.dudt))) < 1e-2 * rate


def test_step_jit_vmap_and_dudt(default_config):
    config = default_config
    states = jax.vmap(lambda k: _random_init(config, k))(jax.random.split(jax.random.PRNGKey(5), 2))
    batched = jax.jit(jax.vmap(lambda s: ocean.step(config, s)))(states)
    for i in range(2):
        single = _step(config, jax.tree.map(lambda x, i=i: x[i], states))
        np.testing.assert_allclose(batched.velocity[i], single.velocity, atol=1e-6)
    expected = (batched.velocity - states.velocity) / config.dt
    np.testing.assert_allclose(batched.dudt, expected, atol=1e-6)
    np.testing.assert_allclose(batched.time, config.dt)
    assert float(jnp.max(jnp.abs(batched.dudt))) > 0.0


# ------------------------------------------------------------------------------------ closure

def test_mixing_length_viscosity_for_linear_shear():
    config = ocean.OceanConfig(shape=(4, 4, 8))
    (_, _), (_, _), (z0, z1) = config.extent
    _, _, zu = ocean.grid_coordinates(config, 0)
    shear = 1.0e-3  # (kappa H/4)^2 shear = 0.42 m^2/s, below nu_v_max
    velocity = np.zeros((3, *config.shape), np.float32)
    velocity[0] = shear * (zu - z0)
    _, nu_v = ocean.eddy_viscosity(config, jnp.asarray(velocity))
    _, _, zf = ocean.grid_coordinates(config, 2)
    length = (z1 - zf) * (zf - z0) / (z1 - z0)
    expected = config.nu + config.nu_v_background + (config.kappa * length) ** 2 * shear
    np.testing.assert_allclose(nu_v[0, 0], expected, rtol=1e-4)  # surface entry: l = 0


def test_smagorinsky_viscosity_of_a_shear_wave():
    config = ocean.OceanConfig(shape=(8, 64, 2))
    _, yu, _ = ocean.grid_coordinates(config, 0)
    amp, k = 0.5, TWO_PI / config.lengths[1]
    velocity = np.zeros((3, *config.shape), np.float32)
    velocity[0] = amp * np.sin(k * yu)[None, :, None]
    nu_h, _ = ocean.eddy_viscosity(config, jnp.asarray(velocity))
    dx, dy, _ = config.spacing
    peak = config.nu + config.nu_h_background + config.smagorinsky_cs**2 * dx * dy * amp * k
    assert float(jnp.max(nu_h)) == pytest.approx(peak, rel=0.02)
    closed = dataclasses.replace(config, closure="none")
    nu_h, nu_v = ocean.eddy_viscosity(closed, jnp.asarray(velocity))
    np.testing.assert_allclose(nu_h, config.nu + config.nu_h_background)
    np.testing.assert_allclose(nu_v, config.nu + config.nu_v_background)


# ----------------------------------------------------------------------------------- sampling

def test_sample_is_exact_for_linear_fields_and_periodic(default_config):
    config = default_config
    rng = np.random.default_rng(0)
    velocity = np.zeros((3, *config.shape), np.float32)
    for c, coef in ((0, (0.2, 1e-4, -2e-4, 1e-3)), (1, (-0.1, 3e-4, 1e-4, -2e-3))):
        x, y, z = ocean.grid_coordinates(config, c)
        velocity[c] = (coef[0] + coef[1] * x[:, None, None] + coef[2] * y[None, :, None]
                       + coef[3] * z[None, None, :])
    z0 = config.extent[2][0]
    velocity[2] = 1e-4 * (ocean.grid_coordinates(config, 2)[2] - z0)  # vanishes on the bottom
    state = ocean.init(config, np.zeros_like(velocity)).replace(
        velocity=jnp.asarray(velocity), dudt=jnp.asarray(2.0 * velocity))
    # Inside the hull of every lattice: away from the periodic seam and the outer half cells.
    dx, dy, dz = config.spacing
    lo = np.array([config.extent[0][0] + dx, config.extent[1][0] + dy, z0 + dz])
    hi = np.array([config.extent[0][1] - dx, config.extent[1][1] - dy, -dz])
    points = lo + (hi - lo) * rng.random((64, 3))
    u, dudt = ocean.sample(config, state, points)
    c0, c1 = (0.2, 1e-4, -2e-4, 1e-3), (-0.1, 3e-4, 1e-4, -2e-3)
    exact = np.stack([c0[0] + points @ np.array(c0[1:]), c1[0] + points @ np.array(c1[1:]),
                      1e-4 * (points[:, 2] - z0)], axis=-1)
    np.testing.assert_allclose(u, exact, atol=2e-6)
    np.testing.assert_allclose(dudt, 2.0 * exact, atol=4e-6)
    # Periodic in x and y, clamped above the surface / below the bottom.
    random_state = _random_init(config, jax.random.PRNGKey(6))
    shift = np.array([config.lengths[0], -config.lengths[1], 0.0])
    np.testing.assert_allclose(ocean.sample(config, random_state, points + shift)[0],
                               ocean.sample(config, random_state, points)[0], atol=1e-5)
    top = np.array([[10.0, 20.0, 50.0], [10.0, 20.0, -0.5 * dz]])
    sampled = ocean.sample(config, random_state, top)[0]
    np.testing.assert_allclose(sampled[0, :2], sampled[1, :2], atol=1e-6)


# ------------------------------------------------------------------------------- configuration

@pytest.mark.parametrize("field, kwargs", [
    ("shape", {"shape": (3, 32, 8)}),
    ("shape", {"shape": (32, 32, 1)}),
    ("shape", {"shape": (32, 32)}),
    ("extent", {"extent": ((0.0, 0.0), (0.0, 1.0), (-1.0, 0.0))}),
    ("extent", {"extent": ((0.0, 1.0), (1.0, 0.0), (-1.0, 0.0))}),
    ("rho", {"rho": 0.0}),
    ("mu", {"mu": -1.0}),
    ("closure", {"closure": "k-epsilon"}),
    ("smagorinsky_cs", {"smagorinsky_cs": 0.0}),
    ("smagorinsky_cs", {"smagorinsky_cs": 2.0}),
    ("kappa", {"kappa": -0.41}),
    ("nu_h_background", {"nu_h_background": -1.0}),
    ("nu_h_max", {"nu_h_max": 0.5}),
    ("nu_v_max", {"nu_v_max": 0.0}),
    ("drift_speed_range", {"drift_speed_range": (1.0, 0.5)}),
    ("vortex_radius_range", {"vortex_radius_range": (0.0, 100.0)}),
    ("vortex_speed_range", {"vortex_speed_range": (-0.1, 0.5)}),
    ("n_vortices", {"n_vortices": -1}),
    ("tide_speed", {"tide_speed": -0.1}),
    ("tide_period", {"tide_period": 0.0}),
    ("vortex_depth_scale", {"vortex_depth_scale": 0.0}),
    ("vortex_source_timescale", {"vortex_source_timescale": 0.0}),
    ("dt", {"dt": -1.0}),
    ("substeps", {"substeps": 0}),
    ("courant_max", {"courant_max": 0.0}),
    ("courant_max", {"courant_max": 0.7}),  # above AB2's von Neumann limit (0.58)
    ("scheme", {"scheme": "euler"}),
    ("u_max", {"u_max": 0.0}),
    ("w_max", {"w_max": -1.0}),
    ("advective CFL limit", {"dt": 30.0}),
    ("explicit diffusion limit", {"nu_h_max": 2000.0}),
    ("combined advection-diffusion limit", {"dt": 6.0}),  # each limit alone holds
])
def test_bad_config_raises(field, kwargs):
    with pytest.raises(ValueError, match=field):
        ocean.OceanConfig(**kwargs)


def test_validate_suggests_a_working_dt(default_config):
    with pytest.raises(ValueError, match="advective CFL limit") as err:
        default_config.validate(60.0)
    suggested = float(str(err.value).rsplit("dt <= ", 1)[1].split(" s")[0])
    default_config.validate(suggested * 0.999)
    sub = dataclasses.replace(default_config, substeps=15)
    sub.validate(60.0)  # sub-steps lift the limit
    ocean.OceanConfig(scheme="rk2", courant_max=0.8)  # within RK2's wider limit (0.87)
    assert hash(sub) != hash(default_config)
