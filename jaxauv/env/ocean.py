"""Mean ocean current: a RANS solver on a box, periodic in x and y, free-slip at surface and bottom.

The paper (Sec. III-B, Eq. 3, Algorithm 1) integrates the Reynolds-averaged Navier-Stokes equations
for the mean current ``u`` inside the environment loop. This module solves, per unit mass,

    du/dt + (u . grad) u = -grad(p) / rho + div(nu_eff grad u) + F,        div u = 0,

with the Reynolds stress ``-u'u'`` closed by a Boussinesq eddy viscosity (below) and ``F`` a body
force. All functions are pure, jittable and vmappable; sizes come from the static, hashable
:class:`OceanConfig`. Units are SI, arrays float32. Coordinates: ``x, y`` horizontal, ``z`` up, the
sea surface at the top of the extent (``z = 0`` in the scenarios) and the bottom at its low end.

Why an eddy viscosity
---------------------
Water has ``rho = 1000 kg/m^3`` and ``mu = 1e-3 Pa s`` (paper Table 2), so ``nu = mu/rho = 1e-6
m^2/s``. On the default grid (``dx ~ 94 m``) a 1 m/s current has a cell Reynolds number
``Re_dx = U dx / nu ~ 1e8``; a discretisation of advection-diffusion stays free of grid-scale
oscillations only for ``Re_dx <~ 2`` (the cell-Peclet condition, e.g. Patankar 1980, Sec. 5.2), and
the dissipative (Kolmogorov) scale ``(nu^3/eps)^(1/4)`` is millimetres, ten orders of magnitude
below the grid. Molecular viscosity alone therefore removes essentially no energy at the grid scale:
a centred scheme would blow up and an upwind one would hide the physics in numerical diffusion. The
unresolved eddies carry the momentum flux ``-u'u'`` that the RANS equations parametrise; with the
Boussinesq hypothesis it becomes ``nu_t (grad u + grad u^T)``, applied here in the anisotropic
Laplacian form of ocean models (horizontal ``nu_h``, vertical ``nu_v``; the transpose term vanishes
for constant ``nu`` and divergence-free ``u`` and is dropped, as in MITgcm/ROMS Laplacian viscosity).

Closure (``closure="smagorinsky_mixing"``)
-------------------------------------------
* Horizontal: Smagorinsky (1963, Mon. Wea. Rev. 91, 99-164), in his original horizontal-deformation
  form used by ocean GCMs (Griffies & Hallberg 2000, Mon. Wea. Rev. 128, 2935):
  ``nu_h = nu + nu_h_background + (C_s D)^2 |D|``, ``D = sqrt(dx dy)``,
  ``|D| = sqrt((u_x - v_y)^2 + (u_y + v_x)^2)``, ``C_s = 0.15`` (0.1-0.2 in the literature; Lilly 1967
  derives 0.17). The background (default 1 m^2/s, the low end of the Munk-type horizontal values)
  keeps grid noise damped where the resolved deformation vanishes, e.g. in a uniform drift.
* Vertical: Prandtl's (1925, ZAMM 5, 136) mixing length,
  ``nu_v = nu + nu_v_background + (kappa l)^2 |du_h/dz|``, von Karman ``kappa = 0.41``, and the length
  ``l = d_s d_b / (d_s + d_b)`` from the distances ``d_s, d_b`` to surface and bottom (``l -> d``
  near either boundary, ``H/4`` at mid-depth). The background ``1e-4 m^2/s`` is the classic interior
  value (Munk 1966, Deep-Sea Res. 13, 707). Stratification, which limits mixing in the real ocean,
  is not modelled, so this ``nu_v`` is an upper estimate.
* Both are clipped at ``nu_h_max`` / ``nu_v_max``; the explicit diffusion limit is checked against
  these caps on the host (:meth:`OceanConfig.validate`), so no flow can make the solver unstable.
* ``closure="none"`` keeps only ``nu + background`` (constant), for checks against laminar exact
  solutions (Taylor-Green, Kolmogorov flow).

Discretisation
--------------
* Grid: staggered Arakawa C / MAC grid (Harlow & Welch 1965), ``nx x ny x nz`` cells of size
  ``dx x dy x dz``. ``velocity[0][i, j, k]`` (u) lives on the east face of cell ``(i, j, k)``,
  ``velocity[1]`` (v) on its north face, ``velocity[2]`` (w) on its upper face; ``w[..., nz - 1]`` is
  the sea surface and is always 0, the bottom face ``w = 0`` is not stored. Pressure sits at the
  centres. The discrete divergence :func:`divergence` is the compact one of this grid, and
  :func:`project` makes it zero to round-off (no odd-even decoupling as on collocated grids).
* Boundary conditions: periodic in x and y; at surface and bottom a rigid, free-slip lid:
  ``w = 0``, ``du/dz = dv/dz = 0`` (mirror ghost cells: even for u, v, odd for w).
* Advection: advective form, third-order upwind-biased differences in each direction (Leonard 1979
  QUICK family; the "U3" scheme of ROMS, Shchepetkin & McWilliams 1998, Mon. Wea. Rev. 126, 1541):
  a fourth-order centred difference plus a ``|u| dx^3 / 12`` hyper-diffusion that damps only the
  grid scale. Velocities are averaged to each component's points.
* Diffusion: conservative flux form, second order, viscosity averaged to the flux points.
* Time (``scheme``): Adams-Bashforth 2 by default, ``u* = u^n + h (3/2 F^n - 1/2 F^(n-1))`` with
  ``F`` advection, diffusion and body force, then one Chorin (1968) projection per step (the
  classic explicit projection method; AB2 is the momentum stepper of e.g. MITgcm). One tendency and
  one projection per step; the previous tendency is kept in the state, and the first step (from
  :func:`init`) is forward Euler. ``scheme="rk2"``: SSP Runge-Kutta 2 (Heun; Shu & Osher 1988,
  J. Comput. Phys. 77, 439) with a projection after each of its two stages, twice the work for a
  wider stability region. The eddy viscosity is frozen over one (sub-)step in both.
* Projection: in vertical modes (cosine, DCT-II, for u, v and p, which are even about the lids;
  sine, DST-I, for w on the interior faces) the Poisson equation ``D G p = D u`` of the MAC grid
  splits into one periodic 2D problem per mode, diagonal under rfft2 with the exact eigenvalues of
  the compact operators. The mode transforms are small dense matrix products, so the whole
  projection is exact to round-off.
* Stability (host-side, :meth:`OceanConfig.validate`), with ``h = dt / substeps``: advective CFL
  ``h (u_max/dx + u_max/dy + w_max/dz) <= courant_max`` (default 0.5; von Neumann analysis of U3
  gives 0.58 with AB2, 0.87 with SSP-RK2, in 1D), explicit diffusion
  ``h <= r / (4 (nu_h_max (1/dx^2 + 1/dy^2) + nu_v_max/dz^2))`` (``r`` the reach of the scheme's
  stability region along the negative real axis: 1 for AB2, 2 for RK2; ``closure="none"`` uses its
  constant viscosities), and both together, ``h / h_cfl + h / h_diffusion <= 1``: each limit alone
  is not enough, since advection and diffusion each at its limit are unstable together, while the
  sum rule held for every mixture on the 1D symbols of both schemes.
  Defaults: ``dt = 2 s`` (one environment decision), limits 7.6 s (CFL, for the default forcing's
  speed bound of 2.9 m/s), 10.3 s (diffusion) and 4.4 s (combined).

Forcing ``F`` (drawn per episode by :func:`random_init`)
--------------------------------------------------------
* Tide: a uniform oscillating pressure gradient, i.e. the body force
  ``F = tide_speed * omega * cos(omega t + phase) e`` (a uniform gradient has no periodic pressure),
  giving a tidal current of amplitude ``tide_speed``; default period M2 = 12.4206 h
  (:data:`M2_PERIOD`).
* Vortex sources: a steady body force ``u_vortex(x) / vortex_source_timescale`` that re-supplies the
  initial vortices against eddy-viscous decay (``inf`` switches it off).
* The mean drift needs no force: on this domain a uniform current is an exact, undamped solution.

Initial field: a uniform drift (speed in ``drift_speed_range``, random direction) plus
``n_vortices`` Lamb-Oseen vortices (Oseen 1912; Lamb 1932): Gaussian vorticity with random centre,
sign, core radius and peak swirl, inverted on the periodic grid through a stream function (so the
net circulation, impossible on a torus, is balanced by a uniform background) and decaying with depth
as ``exp((z - z_top) / vortex_depth_scale)``; the sum is projected, so it is divergence-free.

Default forcing, shared with the analytic current of :mod:`jaxauv.env.current` (both read these
:class:`OceanConfig` fields; the environment's are ``EnvConfig.ocean``). They are modelling
choices for a coastal shelf sea, not measurements of one site: a mean drift of 0.1-0.5 m/s
(coastal and shelf mean currents are typically tenths of a m/s; western boundary currents such
as the Gulf Stream exceed 1 m/s), an M2 tidal current of 0.2 m/s amplitude (tidal currents range
from a few cm/s on open shelves to several m/s in straits) and 4 vortices of 100-400 m core radius and 0.1-0.5 m/s peak swirl
decaying with a 100 m e-folding depth. With the AUVs' 1.8-2.5 m/s the current is a disturbance
(at most ``0.5 + 0.2 + 0.5 = 1.2`` m/s near a single vortex core), not a barrier.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

CLOSURES = ("smagorinsky_mixing", "none")
SCHEMES = ("ab2", "rk2")
# Time schemes with the U3 advection: the largest 1D Courant number of von Neumann stability, and
# the reach of the stability region along the negative real axis (explicit diffusion), in units of
# dt times the eigenvalue: AB2 [-1, 0], SSP-RK2 [-2, 0]. The Courant limits come from the
# amplification factors of the U3 symbol ``-c (i (8 sin t - sin 2t) / 6 + (1 - cos t)^2 / 3)``
# scanned over t in (0, pi] (computed for this module; AB2 0.58, RK2 0.87).
_COURANT_LIMIT = {"ab2": 0.58, "rk2": 0.87}
_REAL_AXIS_REACH = {"ab2": 1.0, "rk2": 2.0}

#: Peak swirl of a Lamb-Oseen vortex, ``v(r) = Gamma / (2 pi r) (1 - exp(-r^2 / r_c^2))``:
#: ``v_max = 0.63817 Gamma / (2 pi r_c)`` at ``r = 1.1209 r_c`` (Saffman, "Vortex Dynamics", 1992,
#: Sec. 2.6). Shared with the analytic current (:mod:`jaxauv.env.current`).
LAMB_OSEEN_PEAK = 0.63817
#: Principal lunar semidiurnal (M2) tidal period in s: the constituent's speed is
#: 28.9841042 deg per mean solar hour (Doodson 1921; NOAA CO-OPS harmonic constituents), so
#: 360 / 28.9841042 = 12.4206012 h = 44714.16 s.
M2_PERIOD = 12.4206012 * 3600.0


def _fail(field: str, value, allowed: str) -> ValueError:
    return ValueError(f"OceanConfig.{field}={value!r} is invalid: {allowed}")


def _check_range(name: str, rng: tuple[float, float], low: float, strict_low: bool) -> None:
    lo, hi = rng
    ok_low = lo > low if strict_low else lo >= low
    if not (math.isfinite(lo) and math.isfinite(hi) and ok_low and lo <= hi):
        rel = ">" if strict_low else ">="
        raise _fail(name, rng, f"need finite (lo, hi) with lo {rel} {low} and lo <= hi")


@dataclasses.dataclass(frozen=True)
class OceanConfig:
    """Static configuration of the ocean solver (frozen and hashable, so it can be a jit static).

    Attributes (SI units):
        shape: cells ``(nx, ny, nz)``; nx, ny >= 4, nz >= 2.
        extent: ``((x0, x1), (y0, y1), (z0, z1))`` in m; z1 is the sea surface, z0 the bottom.
        rho, mu: density (kg/m^3) and dynamic viscosity (Pa s) of water.
        closure: ``"smagorinsky_mixing"`` or ``"none"`` (molecular + background viscosity only).
        smagorinsky_cs: Smagorinsky constant C_s.
        kappa: von Karman constant of the vertical mixing length.
        nu_h_background, nu_v_background: background eddy viscosities (m^2/s).
        nu_h_max, nu_v_max: caps on the total horizontal / vertical viscosity (m^2/s).
        drift_speed_range: speed range of the random uniform drift (m/s).
        tide_speed: amplitude of the tidal current (m/s); tide_period: its period (s).
        n_vortices: number of random Lamb-Oseen vortices.
        vortex_radius_range: core radius range (m); vortex_speed_range: peak swirl range (m/s).
        vortex_depth_scale: e-folding depth of the vortices (m); ``inf`` for depth-uniform.
        vortex_source_timescale: time scale (s) of the vortex-source body force; ``inf`` disables.
        dt: default step (s) of one :func:`step`; substeps: time steps per :func:`step`.
        scheme: time integration, ``"ab2"`` (Adams-Bashforth 2, one tendency and one projection
            per step) or ``"rk2"`` (SSP-RK2 / Heun, two of each; a wider stability region).
        courant_max: largest advective Courant number allowed by :meth:`validate`; at most the
            scheme's von Neumann limit with U3 advection (AB2 0.58, RK2 0.87).
        u_max: horizontal speed bound (m/s) for the CFL check; ``None`` derives it from the forcing
            ranges (:attr:`speed_bound`). w_max: vertical speed bound (m/s) for the CFL check.
    """

    shape: tuple[int, int, int] = (32, 32, 8)
    extent: tuple[tuple[float, float], tuple[float, float], tuple[float, float]] = (
        (-1500.0, 1500.0), (-1500.0, 1500.0), (-200.0, 0.0))
    rho: float = 1000.0
    mu: float = 1.0e-3
    closure: str = "smagorinsky_mixing"
    smagorinsky_cs: float = 0.15
    kappa: float = 0.41
    nu_h_background: float = 1.0
    nu_v_background: float = 1.0e-4
    nu_h_max: float = 100.0
    nu_v_max: float = 1.0
    drift_speed_range: tuple[float, float] = (0.1, 0.5)
    tide_speed: float = 0.2
    tide_period: float = M2_PERIOD
    n_vortices: int = 4
    vortex_radius_range: tuple[float, float] = (100.0, 400.0)
    vortex_speed_range: tuple[float, float] = (0.1, 0.5)
    vortex_depth_scale: float = 100.0
    vortex_source_timescale: float = 3600.0
    dt: float = 2.0
    substeps: int = 1
    scheme: str = "ab2"
    courant_max: float = 0.5
    u_max: float | None = None
    w_max: float = 0.1

    def __post_init__(self) -> None:
        self._normalise()
        self._check_fields()
        self.validate()

    def _normalise(self) -> None:
        # Lists from a CLI or JSON become tuples, so the config stays hashable.
        try:
            shape = tuple(int(n) for n in self.shape)
            extent = tuple((float(a), float(b)) for a, b in self.extent)
        except (TypeError, ValueError) as err:
            raise ValueError(f"OceanConfig.shape/extent malformed: {err}") from err
        object.__setattr__(self, "shape", shape)
        object.__setattr__(self, "extent", extent)
        for name in ("drift_speed_range", "vortex_radius_range", "vortex_speed_range"):
            rng = tuple(float(v) for v in getattr(self, name))
            if len(rng) != 2:
                raise _fail(name, rng, "need a pair (lo, hi)")
            object.__setattr__(self, name, rng)

    def _check_fields(self) -> None:
        if len(self.shape) != 3:
            raise _fail("shape", self.shape, "need three cell counts (nx, ny, nz)")
        nx, ny, nz = self.shape
        if nx < 4 or ny < 4 or nz < 2:
            raise _fail("shape", self.shape, "need nx >= 4, ny >= 4 (5-point upwind stencil), nz >= 2")
        if len(self.extent) != 3:
            raise _fail("extent", self.extent, "need ((x0, x1), (y0, y1), (z0, z1))")
        for axis, (lo, hi) in zip("xyz", self.extent, strict=True):
            if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
                raise _fail("extent", self.extent, f"{axis}-range ({lo}, {hi}) needs finite lo < hi")
        positive = {"rho": self.rho, "smagorinsky_cs": self.smagorinsky_cs, "kappa": self.kappa,
                    "tide_period": self.tide_period, "vortex_depth_scale": self.vortex_depth_scale,
                    "vortex_source_timescale": self.vortex_source_timescale,
                    "courant_max": self.courant_max}
        for name, value in positive.items():
            if not value > 0:
                raise _fail(name, value, "must be > 0")
        non_negative = {"mu": self.mu, "nu_h_background": self.nu_h_background,
                        "nu_v_background": self.nu_v_background, "tide_speed": self.tide_speed,
                        "w_max": self.w_max}
        for name, value in non_negative.items():
            if not (math.isfinite(value) and value >= 0):
                raise _fail(name, value, "must be finite and >= 0")
        if self.closure not in CLOSURES:
            raise _fail("closure", self.closure, f"must be one of {CLOSURES}")
        if self.scheme not in SCHEMES:
            raise _fail("scheme", self.scheme, f"must be one of {SCHEMES}")
        if self.courant_max > _COURANT_LIMIT[self.scheme]:
            raise _fail("courant_max", self.courant_max,
                        f"must be <= {_COURANT_LIMIT[self.scheme]}, the von Neumann limit of "
                        f"scheme={self.scheme!r} with U3 advection")
        if self.smagorinsky_cs > 1:
            raise _fail("smagorinsky_cs", self.smagorinsky_cs, "expected 0 < C_s <= 1 (0.1-0.2)")
        for name, floor in (("nu_h_max", self.nu + self.nu_h_background),
                            ("nu_v_max", self.nu + self.nu_v_background)):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0 and value >= floor):
                raise _fail(name, value, f"must be finite, > 0 and >= nu + background = {floor:g}")
        _check_range("drift_speed_range", self.drift_speed_range, 0.0, strict_low=False)
        _check_range("vortex_speed_range", self.vortex_speed_range, 0.0, strict_low=False)
        _check_range("vortex_radius_range", self.vortex_radius_range, 0.0, strict_low=True)
        if not (isinstance(self.n_vortices, int) and self.n_vortices >= 0):
            raise _fail("n_vortices", self.n_vortices, "must be an int >= 0")
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise _fail("substeps", self.substeps, "must be an int >= 1")
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise _fail("dt", self.dt, "must be finite and > 0")
        if self.u_max is not None and not (math.isfinite(self.u_max) and self.u_max > 0):
            raise _fail("u_max", self.u_max, "must be None or finite and > 0")

    @property
    def spacing(self) -> tuple[float, float, float]:
        """Cell size ``(dx, dy, dz)`` in m."""
        return tuple((hi - lo) / n for (lo, hi), n in zip(self.extent, self.shape, strict=True))

    @property
    def lengths(self) -> tuple[float, float, float]:
        """Domain size ``(Lx, Ly, H)`` in m."""
        return tuple(hi - lo for lo, hi in self.extent)

    @property
    def nu(self) -> float:
        """Molecular kinematic viscosity mu / rho (m^2/s)."""
        return self.mu / self.rho

    @property
    def speed_bound(self) -> float:
        """Horizontal speed (m/s) assumed by the CFL check: ``u_max`` if set, else
        ``drift_hi + n_vortices * vortex_speed_hi + 2 tide_speed`` (a bound on the initial field
        plus the tidal swing; vortex sources add at most ``vortex_speed_hi * t / timescale``)."""
        if self.u_max is not None:
            return self.u_max
        return (self.drift_speed_range[1] + self.n_vortices * self.vortex_speed_range[1]
                + 2.0 * self.tide_speed)

    def _viscosity_bounds(self) -> tuple[float, float]:
        if self.closure == "none":
            return self.nu + self.nu_h_background, self.nu + self.nu_v_background
        return self.nu_h_max, self.nu_v_max

    def stability_limits(self) -> tuple[float, float, float]:
        """Largest sub-step (s) allowed by the advective CFL alone, by explicit diffusion alone,
        and by both together: ``h / cfl + h / diffusion <= 1``. Each limit alone is not enough
        (advection and diffusion at their limits together are unstable for both schemes); the
        sum rule is stable for all their mixtures, checked on the 1D von Neumann symbols."""
        dx, dy, dz = self.spacing
        u, w = self.speed_bound, self.w_max
        rate = u / dx + u / dy + w / dz
        cfl = self.courant_max / rate if rate > 0 else math.inf
        nu_h, nu_v = self._viscosity_bounds()
        diff_rate = 4.0 * (nu_h * (1 / dx**2 + 1 / dy**2) + nu_v / dz**2)  # largest eigenvalue
        diffusion = _REAL_AXIS_REACH[self.scheme] / diff_rate if diff_rate > 0 else math.inf
        both_unbounded = cfl == diffusion == math.inf
        combined = math.inf if both_unbounded else 1.0 / (1.0 / cfl + 1.0 / diffusion)
        return cfl, diffusion, combined

    def validate(self, dt: float | None = None) -> None:
        """Host-side stability check of a :func:`step` of ``dt`` seconds (default ``self.dt``),
        split into ``substeps`` sub-steps. Raises ``ValueError`` naming the broken limit, the
        value, and a ``dt`` that would work (the combined limit)."""
        dt = self.dt if dt is None else float(dt)
        if not (math.isfinite(dt) and dt > 0):
            raise _fail("dt", dt, "must be finite and > 0")
        h, n = dt / self.substeps, self.substeps
        cfl, diffusion, combined = self.stability_limits()
        dx, dy, dz = self.spacing
        nu_h, nu_v = self._viscosity_bounds()
        fix = f"use dt <= {combined * n:.4g} s or more substeps"
        viscous_fix = (f"{fix} (or lower nu_h_max / nu_v_max"
                       + (", or scheme='rk2')" if self.scheme == "ab2" else ")"))
        if h > cfl:
            courant = self.courant_max * h / cfl
            raise ValueError(
                f"OceanConfig: dt={dt:g} s (substeps={n}) breaks the advective CFL limit: Courant "
                f"number {courant:.3g} > courant_max={self.courant_max:g}, assuming |u|,|v| <= "
                f"{self.speed_bound:g} m/s and |w| <= {self.w_max:g} m/s on dx={dx:g}, dy={dy:g}, "
                f"dz={dz:g} m; {fix}")
        reach = _REAL_AXIS_REACH[self.scheme]
        if h > diffusion:
            raise ValueError(
                f"OceanConfig: dt={dt:g} s (substeps={n}) breaks the explicit diffusion limit of "
                f"scheme={self.scheme!r}: dt/substeps={h:g} s > {reach:g}/(4 (nu_h (1/dx^2 + "
                f"1/dy^2) + nu_v/dz^2)) = {diffusion:.4g} s with nu_h <= {nu_h:g}, nu_v <= "
                f"{nu_v:g} m^2/s; {viscous_fix}")
        if h > combined:
            raise ValueError(
                f"OceanConfig: dt={dt:g} s (substeps={n}) breaks the combined advection-diffusion "
                f"limit: h/cfl + h/diffusion = {h / cfl + h / diffusion:.3g} > 1 with the CFL "
                f"limit {cfl:.4g} s and the diffusion limit {diffusion:.4g} s; {viscous_fix}")


@struct.dataclass
class OceanState:
    """One ocean realisation (a pytree; vmap over a leading axis for many).

    Attributes:
        velocity: ``[3, nx, ny, nz]`` m/s, (u, v, w) on the staggered faces (module docstring).
        dudt: ``[3, nx, ny, nz]`` m/s^2, Eulerian ``(u_new - u_old) / dt`` over the last step.
        tendency: ``[3, nx, ny, m]`` m/s^2, the unprojected right-hand side (advection,
            diffusion, body force) at the last step's start, in vertical modes (cosine modes of
            u and v, sine modes of w; ``m`` indexes the mode): the Adams-Bashforth history
            (``scheme="ab2"``; :func:`init` sets it at the initial field, so the first step is
            forward Euler). Zeros and unused with ``scheme="rk2"``.
        time: ``[]`` s since the start of the episode.
        force: ``[3, nx, ny, nz]`` m/s^2, steady body force (vortex sources), same layout.
        tide_accel: ``[3]`` m/s^2, amplitude vector of the tidal body force.
        tide_omega: ``[]`` rad/s, tidal angular frequency.
        tide_phase: ``[]`` rad, tidal phase at ``time = 0``.
    """

    velocity: jax.Array
    dudt: jax.Array
    tendency: jax.Array
    time: jax.Array
    force: jax.Array
    tide_accel: jax.Array
    tide_omega: jax.Array
    tide_phase: jax.Array


# ----------------------------------------------------------------------------------- grid helpers

def grid_coordinates(config: OceanConfig, component: int | None = None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """1D coordinates (m) ``(x [nx], y [ny], z [nz])`` of the cell centres (``component=None``) or
    of the points where velocity component 0 (u), 1 (v) or 2 (w) is stored."""
    dx, dy, dz = config.spacing
    offset = [0.5, 0.5, 0.5]
    if component is not None:
        offset[component] = 1.0
    return tuple(np.asarray(lo + (np.arange(n) + o) * d, np.float32)
                 for (lo, _), n, d, o in zip(config.extent, config.shape, (dx, dy, dz), offset,
                                             strict=True))


def _xs(f: jax.Array, s: int) -> jax.Array:
    """``f[i + s]`` along x (axis -3), periodic."""
    return jnp.roll(f, -s, axis=-3)


def _ys(f: jax.Array, s: int) -> jax.Array:
    """``f[j + s]`` along y (axis -2), periodic."""
    return jnp.roll(f, -s, axis=-2)


def _below(f: jax.Array) -> jax.Array:
    """Value one face down on the upper-face lattice, 0 at the bottom wall."""
    return jnp.concatenate([jnp.zeros_like(f[..., :1]), f[..., :-1]], axis=-1)


def _surface_mask(nz: int) -> np.ndarray:
    return (np.arange(nz) < nz - 1).astype(np.float32)


# Stencils read a field with two ghost layers on every side ("halo", [..., nx+4, ny+4, nz+4]):
# periodic in x and y, mirrored at surface and bottom. Slices of a materialised halo fuse into
# one vectorised loop; rolls or concatenations inside the loops would not.

def _pad_z_centre(f: jax.Array) -> jax.Array:
    """Cell-centred lattice in z: even mirror (free slip), two ghosts each side."""
    nz = f.shape[-1]
    return jnp.concatenate([f[..., 1::-1], f, f[..., nz - 2:][..., ::-1]], axis=-1)


def _pad_z_face(f: jax.Array, wall: float, sign: float) -> jax.Array:
    """Upper-face lattice in z (stored k at z_{k+1/2}): the bottom face ``wall`` prepended, then
    mirrored with ``sign`` about the bottom and the surface face, so stored k sits at k + 2."""
    nz = f.shape[-1]
    full = jnp.concatenate([jnp.full_like(f[..., :1], wall), f], axis=-1)
    return jnp.concatenate([sign * f[..., :1], full, sign * full[..., nz - 2:nz][..., ::-1]],
                           axis=-1)


def _halo(f: jax.Array, pad_z) -> jax.Array:
    """Halo of ``f [..., nx, ny, nz]``: periodic in x, y, ``pad_z`` in z. The barrier keeps XLA
    from fusing the concatenations into every stencil, which recomputes them per element."""
    f = jnp.concatenate([f[..., -2:, :, :], f, f[..., :2, :, :]], axis=-3)
    f = jnp.concatenate([f[..., :, -2:, :], f, f[..., :, :2, :]], axis=-2)
    return jax.lax.optimization_barrier(pad_z(f))


class _Halos(NamedTuple):
    u: jax.Array
    v: jax.Array
    w: jax.Array


def _velocity_halos(components: Components) -> _Halos:
    """Halos of u, v (even in z) and w (odd about the walls, 0 on them)."""
    u, v, w = components
    return _Halos(_halo(u, _pad_z_centre), _halo(v, _pad_z_centre),
                  _halo(w, lambda f: _pad_z_face(f, 0.0, -1.0)))


def _at(p: jax.Array, di: int = 0, dj: int = 0, dk: int = 0) -> jax.Array:
    """Value at ``(i + di, j + dj, k + dk)`` from a halo, ``[..., nx, ny, nz]``."""
    *_, px, py, pz = p.shape
    return p[..., 2 + di:px - 2 + di, 2 + dj:py - 2 + dj, 2 + dk:pz - 2 + dk]


def _mean(*terms: jax.Array) -> jax.Array:
    return sum(terms) / len(terms)


# --------------------------------------------------------------------------- projection (exact)

class _Modes(NamedTuple):
    """Vertical modes of the MAC grid with free-slip lids, and the horizontal Poisson inverse."""

    cos_analysis: np.ndarray  # [nz(m), nz(k)] cosine coefficients of a cell-centred column
    cos_synthesis: np.ndarray  # [nz(k), nz(m)] cos(m pi (k + 1/2) / nz)
    sin_analysis: np.ndarray  # [nz(m), nz(k)] sine coefficients of a w column (mode 0 and the
    sin_synthesis: np.ndarray  # surface row are 0); synthesis sin(m pi (k + 1) / nz)
    sigma: np.ndarray  # [nz] 2 sin(m pi / (2 nz)) / dz: d/dz maps sine mode m to cosine m
    inverse: np.ndarray  # [nx, ny//2+1, nz] -1 / eigenvalue of D G, 0 for the mean mode


def _laplacian_eigs(n: int, d: float, real: bool) -> np.ndarray:
    freq = np.fft.rfftfreq(n) if real else np.fft.fftfreq(n)
    return (2.0 * np.sin(np.pi * freq) / d) ** 2


@functools.cache
def _modes(config: OceanConfig) -> _Modes:
    nx, ny, nz = config.shape
    dx, dy, dz = config.spacing
    m = np.arange(nz)
    cos_synthesis = np.cos(np.pi * np.outer(m + 0.5, m) / nz)  # DCT-II: Neumann at both lids
    sin_synthesis = np.sin(np.pi * np.outer(m + 1, m) / nz)  # DST-I on the interior faces
    sin_synthesis[nz - 1, :] = 0.0  # the surface face carries no mode
    sin_analysis = np.zeros((nz, nz))
    sin_analysis[1:, :nz - 1] = np.linalg.inv(sin_synthesis[:nz - 1, 1:])
    sigma = 2.0 * np.sin(np.pi * m / (2 * nz)) / dz
    lam = (_laplacian_eigs(nx, dx, False)[:, None, None] + _laplacian_eigs(ny, dy, True)[:, None]
           + np.square(sigma))
    inverse = np.where(lam > 0, -1.0 / np.where(lam > 0, lam, 1.0), 0.0)
    f32 = functools.partial(np.asarray, dtype=np.float32)
    return _Modes(f32(np.linalg.inv(cos_synthesis)), f32(cos_synthesis), f32(sin_analysis),
                  f32(sin_synthesis), f32(sigma), f32(inverse))


Components = tuple[jax.Array, jax.Array, jax.Array]


def _split(velocity: jax.Array) -> Components:
    return velocity[..., 0, :, :, :], velocity[..., 1, :, :, :], velocity[..., 2, :, :, :]


def _stack(components: Components) -> jax.Array:
    # Materialise each component first: a stack fused into the producers would evaluate all
    # three stencils per element.
    return jnp.stack(jax.lax.optimization_barrier(components), axis=-4)


def _divergence(config: OceanConfig, u: jax.Array, v: jax.Array, w: jax.Array) -> jax.Array:
    dx, dy, dz = config.spacing
    return (u - _xs(u, -1)) / dx + (v - _ys(v, -1)) / dy + (w - _below(w)) / dz


def divergence(config: OceanConfig, velocity: jax.Array) -> jax.Array:
    """Compact MAC divergence (1/s) ``[nx, ny, nz]`` of ``velocity [3, nx, ny, nz]`` at the cell
    centres, counting the flux through the stored surface face; :func:`project` zeroes it."""
    return _divergence(config, *_split(velocity))


def _analyse(config: OceanConfig, components: Components) -> Components:
    """Vertical-mode coefficients ``[..., x, y, m]`` of (u, v, w): cosine modes for u and v,
    sine modes for w (which drops the surface face: the lid)."""
    ops = _modes(config)
    u, v, w = components
    return u @ ops.cos_analysis.T, v @ ops.cos_analysis.T, w @ ops.sin_analysis.T


def _project_modes(config: OceanConfig, modes: Components) -> Components:
    """Divergence-free part, on the grid, of a field given by its vertical modes."""
    # In vertical modes the MAC Poisson problem splits into one periodic 2D problem per mode,
    # solved by rfft2. The dense mode transforms are exact (to round-off) and, as matrix products
    # over the minor (z) axis, read the stage results in place without re-evaluating them.
    nx, ny, _ = config.shape
    dx, dy, _ = config.spacing
    ops = _modes(config)
    um, vm, wm = modes
    div = (um - _xs(um, -1)) / dx + (vm - _ys(vm, -1)) / dy + ops.sigma * wm
    p_hat = jnp.fft.rfft2(div, axes=(-3, -2)) * ops.inverse
    p = jnp.fft.irfft2(p_hat, s=(nx, ny), axes=(-3, -2))
    um = um - (_xs(p, 1) - p) / dx
    vm = vm - (_ys(p, 1) - p) / dy
    wm = wm + ops.sigma * p
    return um @ ops.cos_synthesis.T, vm @ ops.cos_synthesis.T, wm @ ops.sin_synthesis.T


def _project(config: OceanConfig, components: Components) -> Components:
    return _project_modes(config, _analyse(config, components))


def project(config: OceanConfig, velocity: jax.Array) -> jax.Array:
    """Divergence-free part ``[3, nx, ny, nz]`` of ``velocity`` (Chorin projection): drops the
    surface ``w`` (the lid), then subtracts the MAC gradient ``G p`` with ``D G p = D u`` solved
    exactly (to round-off)."""
    return _stack(_project(config, _split(velocity)))


# -------------------------------------------------------------------------------- closure, fluxes

@functools.cache
def _mixing_length(config: OceanConfig) -> np.ndarray:
    """Mixing length (m) ``[nz]`` on the upper faces: d_s d_b / (d_s + d_b)."""
    (_, _), (_, _), (z0, z1) = config.extent
    _, _, z_face = grid_coordinates(config, 2)
    d_s, d_b = z1 - z_face, z_face - z0
    return np.maximum(d_s * d_b / (d_s + d_b), 0.0).astype(np.float32)


def _eddy_viscosity(config: OceanConfig, halos: _Halos) -> tuple[jax.Array, jax.Array]:
    dx, dy, dz = config.spacing
    hu, hv = halos.u, halos.v
    tension = (_at(hu) - _at(hu, -1)) / dx - (_at(hv) - _at(hv, 0, -1)) / dy  # centres
    # Shear deformation on the four corners (i+1/2+a, j+1/2+b) around each centre.
    shear2 = _mean(*(jnp.square((_at(hu, a, b + 1) - _at(hu, a, b)) / dy
                                + (_at(hv, a + 1, b) - _at(hv, a, b)) / dx)
                     for a in (-1, 0) for b in (-1, 0)))
    smag = (config.smagorinsky_cs**2 * dx * dy) * jnp.sqrt(jnp.square(tension) + shear2)
    nu_h = jnp.minimum(config.nu + config.nu_h_background + smag, config.nu_h_max)
    # |du_h/dz| on the upper faces, from the two u (v) points beside each column.
    shear_z2 = (_mean(*(jnp.square(_at(hu, a, 0, 1) - _at(hu, a)) for a in (-1, 0)))
                + _mean(*(jnp.square(_at(hv, 0, b, 1) - _at(hv, 0, b)) for b in (-1, 0))))
    mixing = jnp.square(config.kappa * _mixing_length(config)) * jnp.sqrt(shear_z2) / dz
    nu_v = jnp.minimum(config.nu + config.nu_v_background + mixing, config.nu_v_max)
    return nu_h, nu_v


def eddy_viscosity(config: OceanConfig, velocity: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Total viscosities (m^2/s): ``nu_h [nx, ny, nz]`` at the cell centres (Smagorinsky) and
    ``nu_v [nx, ny, nz]`` on the upper cell faces (mixing length; the surface entry is the wall
    value ``nu + nu_v_background``). Both include ``nu`` and the backgrounds and are capped."""
    if config.closure == "none":
        nu_h, nu_v = config.nu + config.nu_h_background, config.nu + config.nu_v_background
        return (jnp.full(config.shape, nu_h, jnp.float32),
                jnp.full(config.shape, nu_v, jnp.float32))
    return _eddy_viscosity(config, _velocity_halos(_split(velocity)))


class _Viscosity(NamedTuple):
    """Halos of nu_h (centres) and nu_v (upper faces), or Python floats for ``closure="none"``."""

    h: jax.Array | float
    v: jax.Array | float


def _viscosity_halos(config: OceanConfig, halos: _Halos) -> _Viscosity:
    nu_v0 = config.nu + config.nu_v_background
    if config.closure == "none":
        return _Viscosity(config.nu + config.nu_h_background, nu_v0)
    nu_h, nu_v = _eddy_viscosity(config, halos)
    return _Viscosity(_halo(nu_h, _pad_z_centre),
                      _halo(nu_v, lambda f: _pad_z_face(f, nu_v0, 1.0)))


def _nu(p: jax.Array | float, di: int = 0, dj: int = 0, dk: int = 0) -> jax.Array | float:
    return p if isinstance(p, float) else _at(p, di, dj, dk)


def _upwind3(a: jax.Array, fm2, fm1, f0, fp1, fp2, h: float) -> jax.Array:
    """``a df/ds``, third-order upwind-biased: 4th-order centred + |a| h^3/12 d^4f/ds^4."""
    centred = 8.0 * (fp1 - fm1) - (fp2 - fm2)
    hyper = (fp2 + fm2) - 4.0 * (fp1 + fm1) + 6.0 * f0
    return (a * centred + jnp.abs(a) * hyper) / (12.0 * h)


def _advect(p: jax.Array, a: tuple[jax.Array, jax.Array, jax.Array],
            spacing: tuple[float, float, float]) -> jax.Array:
    """``(a . grad) f`` for one velocity component ``f`` given by its halo ``p``."""
    def shifted(axis: int, s: int) -> jax.Array:
        return _at(p, *(s if ax == axis else 0 for ax in range(3)))

    return sum(_upwind3(a[ax], *(shifted(ax, s) for s in (-2, -1, 0, 1, 2)), spacing[ax])
               for ax in range(3))


def _advection(config: OceanConfig, halos: _Halos) -> Components:
    """``(u . grad) u`` per component; advecting velocities averaged to each lattice."""
    hu, hv, hw = halos
    u, v, w = _at(hu), _at(hv), _at(hw)
    a_u = (u, _mean(v, _at(hv, 0, -1), _at(hv, 1), _at(hv, 1, -1)),
           _mean(w, _at(hw, 0, 0, -1), _at(hw, 1), _at(hw, 1, 0, -1)))
    a_v = (_mean(u, _at(hu, -1), _at(hu, 0, 1), _at(hu, -1, 1)), v,
           _mean(w, _at(hw, 0, 0, -1), _at(hw, 0, 1), _at(hw, 0, 1, -1)))
    a_w = (_mean(u, _at(hu, -1), _at(hu, 0, 0, 1), _at(hu, -1, 0, 1)),
           _mean(v, _at(hv, 0, -1), _at(hv, 0, 0, 1), _at(hv, 0, -1, 1)), w)
    spacing = config.spacing
    return (_advect(hu, a_u, spacing), _advect(hv, a_v, spacing),
            _advect(hw, a_w, spacing) * _surface_mask(config.shape[2]))


def _flux_difference(p: jax.Array, axis: int, nu_minus, nu_plus, h: float) -> jax.Array:
    """``(nu+ (f[+1] - f) - nu- (f - f[-1])) / h^2`` along ``axis`` of the halo ``p``."""
    def shifted(s: int) -> jax.Array:
        return _at(p, *(s if ax == axis else 0 for ax in range(3)))

    f = shifted(0)
    return (nu_plus * (shifted(1) - f) - nu_minus * (f - shifted(-1))) / (h * h)


def _diffusion(config: OceanConfig, halos: _Halos, nu: _Viscosity) -> Components:
    """``div(nu grad u)`` per component, conservative, viscosity averaged to the flux points;
    the mirror ghosts give zero stress at surface and bottom (free slip) and w = 0 there."""
    dx, dy, dz = config.spacing
    n, m = nu.h, nu.v
    # nu_h at the xy-corners (i+1/2+a, j+1/2+b), at (i+1/2+a, j, k+1/2), at (i, j+1/2+b, k+1/2).
    def corner(a, b):
        return _mean(_nu(n, a, b), _nu(n, a + 1, b), _nu(n, a, b + 1), _nu(n, a + 1, b + 1))

    def xz(a):
        return _mean(_nu(n, a), _nu(n, a + 1), _nu(n, a, 0, 1), _nu(n, a + 1, 0, 1))

    def yz(b):
        return _mean(_nu(n, 0, b), _nu(n, 0, b + 1), _nu(n, 0, b, 1), _nu(n, 0, b + 1, 1))

    du = (_flux_difference(halos.u, 0, _nu(n), _nu(n, 1), dx)
          + _flux_difference(halos.u, 1, corner(0, -1), corner(0, 0), dy)
          + _flux_difference(halos.u, 2, _mean(_nu(m, 0, 0, -1), _nu(m, 1, 0, -1)),
                             _mean(_nu(m), _nu(m, 1)), dz))
    dv = (_flux_difference(halos.v, 0, corner(-1, 0), corner(0, 0), dx)
          + _flux_difference(halos.v, 1, _nu(n), _nu(n, 0, 1), dy)
          + _flux_difference(halos.v, 2, _mean(_nu(m, 0, 0, -1), _nu(m, 0, 1, -1)),
                             _mean(_nu(m), _nu(m, 0, 1)), dz))
    dw = (_flux_difference(halos.w, 0, xz(-1), xz(0), dx)
          + _flux_difference(halos.w, 1, yz(-1), yz(0), dy)
          + _flux_difference(halos.w, 2, _mean(_nu(m), _nu(m, 0, 0, -1)),
                             _mean(_nu(m), _nu(m, 0, 0, 1)), dz))
    return du, dv, dw * _surface_mask(config.shape[2])


# ---------------------------------------------------------------------------------- time stepping

def _body_force(state: OceanState, t: jax.Array) -> Components:
    tide = state.tide_accel * jnp.cos(state.tide_omega * t + state.tide_phase)
    return tuple(state.force[c] + tide[c] for c in range(3))


def _tendency(config: OceanConfig, state: OceanState, halos: _Halos, nu: _Viscosity,
              t: jax.Array) -> Components:
    """Right-hand side without the pressure gradient: ``div(nu grad u) - (u . grad) u + F``."""
    terms = zip(_diffusion(config, halos, nu), _advection(config, halos), _body_force(state, t),
                strict=True)
    return tuple(diff - adv + force for diff, adv, force in terms)


def _rk2_step(config: OceanConfig, state: OceanState, u0: Components, t: jax.Array,
              h: jax.Array) -> Components:
    """One SSP-RK2 (Heun) step of size h, projected after each stage, viscosity frozen at u0."""
    halos0 = _velocity_halos(u0)
    nu = _viscosity_halos(config, halos0)

    def euler(u: Components, halos: _Halos, tt: jax.Array) -> Components:
        rhs = _tendency(config, state, halos, nu, tt)
        return tuple(f + h * r for f, r in zip(u, rhs, strict=True))

    u1 = _project(config, euler(u0, halos0, t))
    u2 = euler(u1, _velocity_halos(u1), t + h)
    return _project(config, tuple(0.5 * (a + b) for a, b in zip(u0, u2, strict=True)))


def _tendency_modes(config: OceanConfig, state: OceanState, u: Components, t: jax.Array
                    ) -> Components:
    """:func:`_tendency` at ``u`` in vertical modes. Its only consumers are the mode matrix
    products, so its stencils are evaluated once; a grid-space copy for the next step's history
    would be fused into a second consumer and evaluated again."""
    halos = _velocity_halos(u)
    return _analyse(config, _tendency(config, state, halos, _viscosity_halos(config, halos), t))


def _ab2_step(config: OceanConfig, state: OceanState, u: Components, previous: Components,
              t: jax.Array, h: jax.Array) -> tuple[Components, Components]:
    """One Adams-Bashforth 2 step of size h, ``u* = u + h (3/2 F(u) - 1/2 F_previous)``, then
    projected (the classic explicit projection method), all in vertical modes. ``previous`` and
    the returned ``F(u)`` are mode coefficients (:func:`_analyse`)."""
    rhs = _tendency_modes(config, state, u, t)
    predicted = tuple(f + h * (1.5 * r - 0.5 * p)
                      for f, r, p in zip(_analyse(config, u), rhs, previous, strict=True))
    return _project_modes(config, predicted), rhs


def step(config: OceanConfig, state: OceanState, dt: float | jax.Array | None = None
         ) -> OceanState:
    """Advance the mean flow by ``dt`` seconds (default ``config.dt``) in ``config.substeps``
    sub-steps of ``config.scheme``; sets ``dudt = (u_new - u_old) / dt`` (m/s^2) and
    ``time += dt``. Check a ``dt`` other than the default with ``config.validate(dt)`` on the host
    first."""
    dt = jnp.asarray(config.dt if dt is None else dt, jnp.float32)
    h = dt / config.substeps

    def body(_, carry):
        u, previous, t = carry
        if config.scheme == "rk2":
            return _rk2_step(config, state, u, t, h), previous, t + h
        u, rhs = _ab2_step(config, state, u, previous, t, h)
        return u, rhs, t + h

    u, previous, _ = jax.lax.fori_loop(
        0, config.substeps, body, (_split(state.velocity), _split(state.tendency), state.time))
    u = _stack(u)
    tendency = state.tendency if config.scheme == "rk2" else _stack(previous)
    return state.replace(velocity=u, dudt=(u - state.velocity) / dt, tendency=tendency,
                         time=state.time + dt)


def simulate(config: OceanConfig, state: OceanState, num_steps: int,
             dt: float | jax.Array | None = None) -> OceanState:
    """``num_steps`` successive :func:`step` calls in one ``lax.fori_loop``."""
    return jax.lax.fori_loop(0, num_steps, lambda _, s: step(config, s, dt), state)


# ------------------------------------------------------------------------------- initial states

def init(config: OceanConfig, velocity: jax.Array, force: jax.Array | None = None,
         tide_accel: jax.Array | None = None, tide_phase: float | jax.Array = 0.0) -> OceanState:
    """State at ``time = 0`` from ``velocity [3, nx, ny, nz]`` (m/s, staggered layout), which is
    projected to be divergence-free. ``force [3, nx, ny, nz]`` (m/s^2) defaults to 0,
    ``tide_accel [3]`` (m/s^2) to 0 (no tide); the tidal frequency comes from ``tide_period``."""
    velocity = project(config, jnp.asarray(velocity, jnp.float32))
    zeros = jnp.zeros_like(velocity)
    state = OceanState(
        velocity=velocity,
        dudt=zeros,
        tendency=zeros,
        time=jnp.zeros((), jnp.float32),
        force=zeros if force is None else jnp.asarray(force, jnp.float32),
        tide_accel=(jnp.zeros((3,), jnp.float32) if tide_accel is None
                    else jnp.asarray(tide_accel, jnp.float32)),
        tide_omega=jnp.asarray(2.0 * np.pi / config.tide_period, jnp.float32),
        tide_phase=jnp.asarray(tide_phase, jnp.float32),
    )
    if config.scheme == "rk2":
        return state
    return state.replace(tendency=_stack(_tendency_modes(config, state, _split(velocity),
                                                         state.time)))


def _vortex_field(config: OceanConfig, centres: jax.Array, radii: jax.Array,
                  swirl: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Horizontal velocity (u on east faces, v on north faces) ``[nx, ny]`` each of Lamb-Oseen
    vortices ``centres [K, 2]`` m, ``radii [K]`` m, signed peak ``swirl [K]`` m/s, from the stream
    function on the cell corners, so the discrete horizontal divergence is exactly 0."""
    nx, ny, _ = config.shape
    dx, dy, _ = config.spacing
    lx, ly, _ = config.lengths
    xc = grid_coordinates(config, 0)[0]  # corners: x of the u points, y of the v points
    yc = grid_coordinates(config, 1)[1]
    ddx = (xc[None, :] - centres[:, :1] + 0.5 * lx) % lx - 0.5 * lx  # nearest periodic image
    ddy = (yc[None, :] - centres[:, 1:] + 0.5 * ly) % ly - 0.5 * ly
    r2 = jnp.square(ddx)[:, :, None] + jnp.square(ddy)[:, None, :]  # [K, nx, ny]
    circulation = 2.0 * np.pi * radii * swirl / LAMB_OSEEN_PEAK
    vorticity = jnp.sum((circulation / (np.pi * radii**2))[:, None, None]
                        * jnp.exp(-r2 / jnp.square(radii)[:, None, None]), axis=0)
    lam = (_laplacian_eigs(nx, dx, False)[:, None] + _laplacian_eigs(ny, dy, True)[None, :])
    inverse = np.where(lam > 0, -1.0 / np.where(lam > 0, lam, 1.0), 0.0).astype(np.float32)
    psi = jnp.fft.irfft2(jnp.fft.rfft2(vorticity) * inverse, s=(nx, ny))  # lap psi = vorticity
    return -(psi - jnp.roll(psi, 1, axis=1)) / dy, (psi - jnp.roll(psi, 1, axis=0)) / dx


def random_init(config: OceanConfig, key: jax.Array) -> OceanState:
    """Draw one episode: uniform drift + ``n_vortices`` Lamb-Oseen vortices (projected), vortex
    sources ``u_vortex / vortex_source_timescale`` and a tide of random direction and phase."""
    (x0, x1), (y0, y1), (_, z1) = config.extent
    n = config.n_vortices
    keys = jax.random.split(key, 8)
    lo, hi = config.drift_speed_range
    speed = jax.random.uniform(keys[0], (), minval=lo, maxval=hi)
    heading = jax.random.uniform(keys[1], (), maxval=2.0 * np.pi)
    centres = jax.random.uniform(keys[2], (n, 2), minval=jnp.array([x0, y0]),
                                 maxval=jnp.array([x1, y1]))
    radii = jax.random.uniform(keys[3], (n,), minval=config.vortex_radius_range[0],
                               maxval=config.vortex_radius_range[1])
    sign = jnp.where(jax.random.bernoulli(keys[4], 0.5, (n,)), 1.0, -1.0)
    swirl = sign * jax.random.uniform(keys[5], (n,), minval=config.vortex_speed_range[0],
                                      maxval=config.vortex_speed_range[1])
    vu, vv = _vortex_field(config, centres, radii, swirl)
    _, _, zc = grid_coordinates(config)
    depth = np.exp((zc - z1) / config.vortex_depth_scale).astype(np.float32)
    vortex = jnp.stack([vu[..., None] * depth, vv[..., None] * depth,
                        jnp.zeros(config.shape, jnp.float32)])
    drift = speed * jnp.stack([jnp.cos(heading), jnp.sin(heading), jnp.zeros(())])
    tide_heading = jax.random.uniform(keys[6], (), maxval=2.0 * np.pi)
    omega = 2.0 * np.pi / config.tide_period
    tide = (config.tide_speed * omega) * jnp.stack(
        [jnp.cos(tide_heading), jnp.sin(tide_heading), jnp.zeros(())])
    return init(config, vortex + drift[:, None, None, None],
                force=vortex / config.vortex_source_timescale, tide_accel=tide,
                tide_phase=jax.random.uniform(keys[7], (), maxval=2.0 * np.pi))


# ------------------------------------------------------------------------------------ queries

def velocity(state: OceanState) -> jax.Array:
    """Velocity ``[3, nx, ny, nz]`` (m/s) on the staggered faces."""
    return state.velocity


def kinetic_energy(velocity: jax.Array) -> jax.Array:
    """Volume-mean kinetic energy per unit mass (m^2/s^2) of ``velocity [..., 3, nx, ny, nz]``."""
    return 0.5 * jnp.mean(jnp.sum(jnp.square(velocity), axis=-4), axis=(-3, -2, -1))


def max_courant(config: OceanConfig, velocity: jax.Array, dt: float | jax.Array) -> jax.Array:
    """Advective Courant number ``dt (max|u|/dx + max|v|/dy + max|w|/dz)`` of a field, the quantity
    :meth:`OceanConfig.validate` bounds with its assumed speeds."""
    dx, dy, dz = config.spacing
    peak = jnp.max(jnp.abs(velocity), axis=(-3, -2, -1))
    return dt * (peak[..., 0] / dx + peak[..., 1] / dy + peak[..., 2] / dz)


def _interpolate(config: OceanConfig, grid: jax.Array, positions: jax.Array, component: int
                 ) -> jax.Array:
    """Trilinear interpolation of ``grid [c, nx, ny, nzc]`` on the lattice of ``component`` at
    ``positions [n, 3]`` -> ``[c, n]``; periodic in x, y, clamped in z.

    Gathers whole water columns (all ``nzc`` levels of all ``c`` fields, contiguous) at the four
    horizontal corners and weights the levels with hat functions, which are the linear weights of
    the two levels around ``z`` and zero elsewhere: a row gather costs about half as much on CPU
    as the eight scalar gathers per field it replaces.
    """
    nx, ny, _ = config.shape
    fields, nzc = grid.shape[0], grid.shape[-1]
    (x0, _), (y0, _), (z0, _) = config.extent
    dx, dy, dz = config.spacing
    # Index coordinates: cell centres at 0.5 cells; u, v shifted half a cell; the w lattice here
    # starts at the bottom wall (index 0 at z0).
    fx = (positions[:, 0] - x0) / dx - (1.0 if component == 0 else 0.5)
    fy = (positions[:, 1] - y0) / dy - (1.0 if component == 1 else 0.5)
    fz = jnp.clip((positions[:, 2] - z0) / dz - (0.0 if component == 2 else 0.5), 0.0, nzc - 1.0)
    i0, j0 = jnp.floor(fx), jnp.floor(fy)
    di, dj = np.array([0, 0, 1, 1]), np.array([0, 1, 0, 1])  # the four horizontal corners
    rows = (((i0.astype(jnp.int32)[:, None] + di) % nx) * ny
            + (j0.astype(jnp.int32)[:, None] + dj) % ny)  # [n, 4]
    w_xy = (jnp.where(di == 1, (fx - i0)[:, None], (1.0 + i0 - fx)[:, None])
            * jnp.where(dj == 1, (fy - j0)[:, None], (1.0 + j0 - fy)[:, None]))
    w_z = jnp.maximum(0.0, 1.0 - jnp.abs(fz[:, None] - np.arange(nzc, dtype=np.float32)))
    columns = jnp.moveaxis(grid, 0, -1).reshape(nx * ny, nzc * fields)[rows]
    columns = columns.reshape(*rows.shape, nzc, fields)  # [n, 4, nzc, c]
    return jnp.einsum("nqkc,nq,nk->cn", columns, w_xy, w_z)


def sample(config: OceanConfig, state: OceanState, positions: jax.Array
           ) -> tuple[jax.Array, jax.Array]:
    """Current ``u`` (m/s) and ``dudt`` (m/s^2), ``[n, 3]`` each, at ``positions [n, 3]`` (m),
    trilinear on each component's lattice; periodic in x and y, clamped in z to the top and bottom
    stored points (w is interpolated to its zero at the bottom wall)."""
    positions = jnp.asarray(positions, jnp.float32)
    both = jnp.stack([state.velocity, state.dudt], axis=1)  # [3, 2, nx, ny, nz]
    w_grid = jnp.concatenate([jnp.zeros_like(both[2, ..., :1]), both[2]], axis=-1)
    comps = [_interpolate(config, both[c], positions, c) for c in (0, 1)]
    comps.append(_interpolate(config, w_grid, positions, 2))
    values = jnp.stack(comps, axis=-1)  # [2, n, 3]
    return values[0], values[1]
