"""Episode pictures and media (paper Fig. 8 analogue): 3D phase panels with a current slice, an
animated GIF / MP4, and a long-format CSV for external viewers (ParaView, Blender).

Every function takes the episode record of :func:`jaxauv.evaluation.rollout.rollout` (or, batched, of
:func:`jaxauv.evaluation.evaluate.record_episodes`): per-step arrays ``[T, ...]`` plus the reset row
``initial_*``, put together into ``T + 1`` states. Any other trajectory dict of arrays, looked
up by key name (numpy or JAX), works too:

* ``auv_pos [T+1, N, 3]`` and ``target_pos [T+1, M, 3]`` in m (``z`` up, surface ``z = 0``),
  row ``k`` the state after ``k`` decision steps (row 0: the reset state);
* ``assignment``: the target index each AUV tracks, i.e. its formation: ``[N]`` for the whole
  episode, or per step ``[T+1, N]`` / ``[T, N]`` (a ``[T, N]`` record is taken to hold the
  assignment used during steps ``1..T``; step 0 gets its first row);
* optional ``auv_vel [T+1 | T, N, 3]`` and ``target_vel [T+1 | T, M, 3]`` in m/s (CSV only; a
  ``[T, ...]`` record is aligned with steps ``1..T`` and step 0 is written as NaN).

Batched records with a leading environment axis (``auv_pos [E, T(+1), N, 3]``, ``assignment
[E, N]`` ...) are accepted with ``env_index=e``, which picks one episode.

Time: step ``k`` is at ``k * dt`` seconds, ``dt`` the decision interval
(:attr:`jaxauv.env.types.EnvConfig.decision_dt`, 2 s by default).

Currents: the phase figure draws a horizontal slice of the water velocity. It takes either a
:data:`CurrentSampler` (``u = sampler(positions [n, 3], t_s)``), e.g. from
:func:`episode_current_sampler`, which re-runs only the current model of the episode forward,
or precomputed :class:`CurrentSlice` grids, one per panel.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import shutil
from collections.abc import Callable, Sequence
from pathlib import Path

import jax
import jax.numpy as jnp
import matplotlib
import numpy as np
from PIL import Image

from jaxauv.env import current as current_model
from jaxauv.env.tracking import TrackingEnv
from jaxauv.env.types import EnvConfig, EnvParams

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib import animation  # noqa: E402
from matplotlib.colors import Normalize  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Line3DCollection  # noqa: E402

#: Default decision interval in s (``EnvConfig`` defaults: 0.1 s x 20 sub-steps).
DEFAULT_DT_S: float = EnvConfig.physics_dt * EnvConfig.substeps

#: ``sampler(positions [n, 3] m, t_s) -> water velocity [n, 3] m/s`` at time ``t_s`` s.
CurrentSampler = Callable[[np.ndarray, float], np.ndarray]

_COLOURS = plt.get_cmap("tab10")
_CURRENT_CMAP = plt.get_cmap("viridis")
_GIF_DPI = 90  # animation frame resolution (576 x 504 px)
_CSV_COLUMNS = ("step", "time_s", "kind", "id", "formation", "x", "y", "z")
_CSV_VELOCITY_COLUMNS = ("vx", "vy", "vz")


# ------------------------------------------------------------------------------------ episodes

@dataclasses.dataclass(frozen=True)
class _Episode:
    """One episode as numpy arrays, everything per step ``k = 0..T``."""

    auv: np.ndarray  # [T+1, N, 3] m
    target: np.ndarray  # [T+1, M, 3] m
    formation: np.ndarray  # [T+1, N] int
    auv_vel: np.ndarray | None  # [T+1, N, 3] m/s (NaN where not recorded)
    target_vel: np.ndarray | None  # [T+1, M, 3] m/s

    @property
    def num_steps(self) -> int:
        """Decision steps ``T`` of the episode."""
        return self.auv.shape[0] - 1


def _per_step(a: np.ndarray, rows: int, static_ndim: int, name: str, fill) -> np.ndarray:
    """``a`` with one row per step ``0..rows-1``: broadcast a static array, or prepend ``fill``
    (``"first"``: the first row) to a record of steps ``1..rows-1``."""
    if a.ndim == static_ndim:
        return np.broadcast_to(a, (rows, *a.shape)).copy()
    if a.ndim == static_ndim + 1 and a.shape[0] == rows:
        return a
    if a.ndim == static_ndim + 1 and a.shape[0] == rows - 1:
        head = a[:1] if fill == "first" else np.full_like(a[:1], fill)
        return np.concatenate([head, a])
    raise ValueError(f"traj[{name!r}] has shape {a.shape}: expected {rows} or {rows - 1} steps "
                     f"(T+1 = {rows} positions)")


def _episode(traj: dict, env_index: int | None) -> _Episode:
    """Pick one episode out of ``traj`` (see the module docstring for the layouts)."""
    ndim = np.ndim(traj["auv_pos"])
    if ndim not in (3, 4):
        raise ValueError(f"traj['auv_pos'] has {ndim} dims: expected [T+1, N, 3] or "
                         "[E, T+1, N, 3]")
    batched = ndim == 4
    if batched and env_index is None:
        raise ValueError(f"traj holds {np.shape(traj['auv_pos'])[0]} episodes "
                         "(auv_pos [E, T+1, N, 3]): pass env_index")
    if not batched and env_index is not None:
        raise ValueError(f"env_index={env_index} given but traj holds one episode "
                         "(auv_pos [T+1, N, 3])")

    def pick(name: str) -> np.ndarray:
        if name not in traj:
            raise KeyError(f"traj has no {name!r} (keys: {sorted(traj)})")
        a = np.asarray(traj[name])
        return a[env_index] if batched else a

    if "initial_auv_pos" in traj:  # the episode record: steps 1..T plus the reset row
        def pick_steps(name: str) -> np.ndarray:
            return np.concatenate([pick("initial_" + name)[None], pick(name)])
    else:
        pick_steps = pick
    auv = pick_steps("auv_pos").astype(np.float32)
    rows = auv.shape[0]
    vel = {name: None if name not in traj
           else _per_step(pick_steps(name).astype(np.float32), rows, 2, name, np.nan)
           for name in ("auv_vel", "target_vel")}
    return _Episode(
        auv=auv, target=pick_steps("target_pos").astype(np.float32),
        formation=_per_step(pick_steps("assignment").astype(np.int64), rows, 1, "assignment",
                            "first"),
        auv_vel=vel["auv_vel"], target_vel=vel["target_vel"])


def _phase_ranges(phases: int | Sequence[tuple[int, int]], num_steps: int
                  ) -> list[tuple[int, int]]:
    """Step ranges ``(start, end)`` of the panels: ``phases`` equal parts of ``0..T`` or the
    given ranges (``0 <= start < end <= T``)."""
    if isinstance(phases, int):
        if not 1 <= phases <= num_steps:
            raise ValueError(f"phases={phases} must be in [1, T={num_steps}]")
        edges = np.linspace(0, num_steps, phases + 1).round().astype(int)
        return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True)]
    ranges = [(int(a), int(b)) for a, b in phases]
    for a, b in ranges:
        if not 0 <= a < b <= num_steps:
            raise ValueError(f"phase range ({a}, {b}) must satisfy 0 <= start < end <= "
                             f"T={num_steps}")
    return ranges


def _limits(ep: _Episode, margin: float = 0.06) -> np.ndarray:
    """Axis limits ``[3, 2]`` (m) enclosing every AUV and target position of the episode."""
    points = np.concatenate([ep.auv.reshape(-1, 3), ep.target.reshape(-1, 3)])
    lo, hi = points.min(0), points.max(0)
    pad = margin * np.maximum(hi - lo, 1.0)
    return np.stack([lo - pad, hi + pad], axis=-1)


# ------------------------------------------------------------------------------------ currents

@dataclasses.dataclass(frozen=True)
class CurrentSlice:
    """Horizontal water velocity on a grid at one depth and time.

    Attributes:
        x: ``[nx]`` m; y: ``[ny]`` m; z: depth of the slice in m (``z`` up, negative).
        u, v: ``[ny, nx]`` horizontal velocity components in m/s (``u[j, i]`` at ``(x[i], y[j])``).
        time_s: time of the slice in s since reset.
    """

    x: np.ndarray
    y: np.ndarray
    z: float
    u: np.ndarray
    v: np.ndarray
    time_s: float

    @property
    def speed(self) -> np.ndarray:
        """Horizontal speed ``[ny, nx]`` in m/s."""
        return np.hypot(self.u, self.v)


def current_slice(sampler: CurrentSampler, time_s: float, xlim: tuple[float, float],
                  ylim: tuple[float, float], z: float, n: int = 13) -> CurrentSlice:
    """Sample ``sampler`` on an ``n x n`` horizontal grid over ``xlim x ylim`` (m) at depth ``z``
    (m) and time ``time_s`` (s)."""
    x = np.linspace(*xlim, n, dtype=np.float32)
    y = np.linspace(*ylim, n, dtype=np.float32)
    gx, gy = np.meshgrid(x, y)
    positions = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, z, np.float32)], -1)
    u = np.asarray(sampler(positions, time_s), np.float32).reshape(n, n, 3)
    return CurrentSlice(x=x, y=y, z=float(z), u=u[..., 0], v=u[..., 1], time_s=float(time_s))


def current_sampler(env: TrackingEnv, params: EnvParams, current, start_step: int = 0
                    ) -> CurrentSampler:
    """A :data:`CurrentSampler` that runs ``env``'s current model forward from ``current``.

    Args:
        env: the environment (its ``config.current`` picks the model).
        params: its :class:`EnvParams`.
        current: the current model's state at decision step ``start_step`` (``EnvState.current``,
            or one realisation of ``VecState.currents`` of a :class:`jaxauv.env.VecEnv`).
        start_step: the decision step of ``current``.

    At ``t_s = k * dt + tau`` (``0 <= tau < dt``) the sampler returns what the vehicles feel:
    the model's state after ``k`` decision steps, sampled ``tau`` seconds into the interval, as in
    :meth:`TrackingEnv.step`. States are computed on demand (only the current model runs, never the
    vehicles) and cached per step, so sampling a few phase times of a 600-step episode costs about
    600 model steps in total. Times before ``start_step * dt`` raise ``ValueError``.
    """
    dt = env.env_config.decision_dt
    cache = {int(start_step): current}

    def state_at(step: int):
        if step not in cache:
            base = max(s for s in cache if s <= step)
            cache[step] = _advance_current(env.env_config, cache[base], jnp.int32(step - base),
                                           params)
        return cache[step]

    def sampler(positions: np.ndarray, t_s: float) -> np.ndarray:
        step = int(np.floor(t_s / dt + 1e-6))
        if step < start_step:
            raise ValueError(f"t_s={t_s} s is before the sampler's start step {start_step} "
                             f"({start_step * dt} s)")
        tau = jnp.float32(max(t_s - step * dt, 0.0))
        return np.asarray(_sample_current(env.env_config, state_at(step),
                                          jnp.asarray(positions, jnp.float32), tau, params))

    return sampler


def episode_current_sampler(env: TrackingEnv, params: EnvParams, reset_key: jax.Array
                            ) -> CurrentSampler:
    """:func:`current_sampler` of the episode started by ``env.reset(reset_key, params)``.

    The reset is jitted and only its ``current`` output is kept, so XLA drops the rest. For an
    episode of :func:`jaxauv.evaluation.rollout.rollout` ``(env, params, policy, key)`` the reset key is
    ``jax.random.split(key)[0]``.
    """
    return current_sampler(env, params, _reset_current(env, reset_key, params))


@functools.partial(jax.jit, static_argnums=0)
def _reset_current(env: TrackingEnv, key: jax.Array, params: EnvParams):
    return env.reset(key, params)[1].current


@functools.partial(jax.jit, static_argnums=0)
def _advance_current(config: EnvConfig, state, n: jax.Array, params: EnvParams):
    """``n`` decision steps of the current model (one compile per config)."""
    return jax.lax.fori_loop(
        0, n, lambda _, s: current_model.advance(config, params, s, config.decision_dt), state)


@functools.partial(jax.jit, static_argnums=0)
def _sample_current(config: EnvConfig, state, positions: jax.Array, tau: jax.Array,
                    params: EnvParams) -> jax.Array:
    return current_model.sample(config, params, state, positions, tau)[0]


def _panel_slices(current: CurrentSampler | Sequence[CurrentSlice], times_s: list[float],
                  limits: np.ndarray, depth: float, n: int) -> list[CurrentSlice]:
    if callable(current):
        return [current_slice(current, t, tuple(limits[0]), tuple(limits[1]), depth, n)
                for t in times_s]
    slices = list(current)
    if len(slices) != len(times_s):
        raise ValueError(f"{len(slices)} current slices given for {len(times_s)} panels")
    return slices


def _draw_current(ax, sl: CurrentSlice, norm: Normalize) -> None:
    """The slice at depth ``sl.z``: speed as translucent filled contours (colourbar colours) and
    direction as dark arrows whose length is proportional to speed (the figure's fastest water
    spans ~0.9 grid cells)."""
    gx, gy = np.meshgrid(sl.x, sl.y)
    levels = np.linspace(norm.vmin, norm.vmax, 11)
    ax.contourf(gx, gy, sl.speed, levels=levels, zdir="z", offset=sl.z, cmap=_CURRENT_CMAP,
                norm=norm, alpha=0.35, zorder=0)
    cell = min(np.ptp(sl.x), np.ptp(sl.y)) / max(len(sl.x) - 1, 1)
    segments = _arrow_segments(gx.ravel(), gy.ravel(), sl.z, sl.u.ravel(), sl.v.ravel(),
                               0.9 * cell / max(norm.vmax, 1e-6))
    ax.add_collection3d(Line3DCollection(segments, colors="0.2", linewidths=0.8, zorder=1))


def _arrow_segments(x: np.ndarray, y: np.ndarray, z: float, u: np.ndarray, v: np.ndarray,
                    scale: float, head: float = 0.3, angle: float = np.deg2rad(25.0)
                    ) -> np.ndarray:
    """Line segments ``[3 n, 2, 3]`` of ``n`` horizontal arrows at depth ``z`` (shafts, then both
    head barbs in the horizontal plane): from ``(x, y)`` to ``(x, y) + scale (u, v)``."""
    tail = np.stack([x, y], -1)
    vec = scale * np.stack([u, v], -1)
    tip = tail + vec
    barbs = []
    for sign in (1.0, -1.0):
        c, s = np.cos(np.pi - sign * angle), np.sin(np.pi - sign * angle)
        back = head * np.stack([c * vec[:, 0] - s * vec[:, 1], s * vec[:, 0] + c * vec[:, 1]], -1)
        barbs.append(np.stack([tip, tip + back], 1))
    segs2 = np.concatenate([np.stack([tail, tip], 1), *barbs])  # [3 n, 2, 2]
    return np.concatenate([segs2, np.full((*segs2.shape[:2], 1), z)], axis=-1)


# -------------------------------------------------------------------------------------- panels

def _style_axes(ax, limits: np.ndarray) -> None:
    ax.set_xlim(*limits[0])
    ax.set_ylim(*limits[1])
    ax.set_zlim(*limits[2])
    ax.set_box_aspect((1.0, 1.0, 0.55))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m] (up)")
    ax.tick_params(labelsize=7)


def _draw_panel(ax, ep: _Episode, start: int, end: int) -> None:
    """Paths over steps ``start..end`` (bold), the earlier history (faint), and markers at the
    phase start (hollow) and end (filled); AUVs coloured by their formation at ``end``."""
    formation = ep.formation[end]
    for i in range(ep.auv.shape[1]):
        c = _COLOURS(int(formation[i]) % 10)
        ax.plot(*ep.auv[: start + 1, i].T, color=c, lw=0.7, alpha=0.3)
        ax.plot(*ep.auv[start: end + 1, i].T, color=c, lw=1.3, alpha=0.95)
        ax.scatter(*ep.auv[start, i], facecolor="none", edgecolor=c, marker="o", s=22, zorder=3)
        ax.scatter(*ep.auv[end, i], color=c, edgecolor="k", linewidth=0.4, marker="^", s=40,
                   zorder=3)
    for j in range(ep.target.shape[1]):
        c = _COLOURS(j % 10)
        ax.plot(*ep.target[: start + 1, j].T, color="k", lw=1.0, alpha=0.3)
        ax.plot(*ep.target[start: end + 1, j].T, color="k", lw=2.2)
        ax.scatter(*ep.target[start, j], facecolor="none", edgecolor="k", marker="s", s=40,
                   zorder=3)
        ax.scatter(*ep.target[end, j], color=c, edgecolor="k", marker="s", s=90, zorder=3)


def _legend_handles(ep: _Episode, step: int, span: str = "phase") -> list[Line2D]:
    """Formation entries (sizes at ``step``) and the marker key; ``span`` names the panel's
    time span (``"phase"`` or ``"episode"``)."""
    sizes = np.bincount(ep.formation[step], minlength=ep.target.shape[1])
    handles = [Line2D([], [], color=_COLOURS(j % 10), lw=2.0,
                      label=f"formation {j}: target {j}, {sizes[j]} AUVs")
               for j in range(ep.target.shape[1])]
    return handles + [
        Line2D([], [], color="k", lw=2.2, label="target path"),
        Line2D([], [], color="gray", lw=0, marker="o", markerfacecolor="none",
               label=f"AUV at {span} start"),
        Line2D([], [], color="gray", lw=0, marker="^", markeredgecolor="k",
               label=f"AUV at {span} end"),
        Line2D([], [], color="gray", lw=0, marker="s", markeredgecolor="k",
               label="target (hollow: start, filled: end)"),
    ]


def _save(fig, path: str | Path, dpi: int) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def plot_trajectories_3d(traj: dict, path: str | Path, title: str = "",
                         env_index: int | None = None) -> Path:
    """The whole episode in one 3D panel: AUV paths coloured by formation, target paths in black,
    start (o) and end (^ AUVs, filled squares targets) markers; save a PNG at ``path``."""
    ep = _episode(traj, env_index)
    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    _draw_panel(ax, ep, 0, ep.num_steps)
    _style_axes(ax, _limits(ep))
    ax.set_title(title or "AUV (colour = formation) and target (black) paths", fontsize=10)
    ax.legend(handles=_legend_handles(ep, ep.num_steps, "episode"), loc="upper left", fontsize=7)
    fig.subplots_adjust(left=0.02, right=0.95, bottom=0.03, top=0.94)
    return _save(fig, path, dpi=120)


def plot_phases_3d(traj: dict, path: str | Path, phases: int | Sequence[tuple[int, int]] = 3,
                   current: CurrentSampler | Sequence[CurrentSlice] | None = None,
                   title: str = "Multi-AUV tracking by phase", *, env_index: int | None = None,
                   dt: float = DEFAULT_DT_S, current_depth: float | None = None,
                   current_grid: int = 13) -> Path:
    """Paper Fig. 8 analogue: one 3D panel per phase of the episode; save a PNG at ``path``.

    Args:
        traj: trajectory dict (module docstring); ``env_index`` picks one of a batched record.
        path: output PNG.
        phases: number of equal phases of steps ``0..T`` (default: start / middle / end thirds)
            or explicit step ranges ``[(start, end), ...]``.
        current: ``None`` (no current drawn), a :data:`CurrentSampler` (sampled on a
            ``current_grid``-square grid over the panels' x-y extent), or one
            :class:`CurrentSlice` per panel. The slice of a panel is taken at its end step (the
            moment of the filled markers), at ``current_depth`` m (default: the mean target depth
            of the episode, where the tracking happens), drawn as translucent filled contours of
            the speed (one colourbar in m/s shared by all panels) under dark arrows whose length
            is proportional to the speed.
        title: figure title.
        dt: decision interval in s to label times and to pick the sampler's times; pass
            ``env.env_config.decision_dt`` when the environment's differs from the default.

    All panels share the same axis limits (the whole episode's extent). Each shows the phase's
    paths in bold over the faint earlier history, hollow markers at the phase start and filled
    ones at its end; AUVs are coloured by formation (the target they track).
    """
    ep = _episode(traj, env_index)
    ranges = _phase_ranges(phases, ep.num_steps)
    limits = _limits(ep)
    fig = plt.figure(figsize=(5.6 * len(ranges) + 1.2, 6.4))
    axes = [fig.add_subplot(1, len(ranges), k + 1, projection="3d", computed_zorder=False)
            for k in range(len(ranges))]
    slices = None
    if current is not None:
        depth = float(ep.target[..., 2].mean()) if current_depth is None else current_depth
        slices = _panel_slices(current, [end * dt for _, end in ranges], limits, depth,
                               current_grid)
        norm = Normalize(0.0, max(float(max(s.speed.max() for s in slices)), 1e-3))
    for k, (ax, (start, end)) in enumerate(zip(axes, ranges, strict=True)):
        _draw_panel(ax, ep, start, end)
        if slices is not None:
            _draw_current(ax, slices[k], norm)
        _style_axes(ax, limits)
        ax.set_title(f"phase {k + 1}: steps {start}-{end} ({start * dt:.0f}-{end * dt:.0f} s)",
                     fontsize=10)
    fig.suptitle(title, fontsize=12)
    fig.legend(handles=_legend_handles(ep, ranges[-1][1]), loc="lower center",
               ncol=min(4, ep.target.shape[1] + 4), fontsize=8, frameon=False)
    fig.subplots_adjust(left=0.0, right=0.9 if slices else 0.99, bottom=0.12, top=0.9,
                        wspace=0.05)
    if slices is not None:
        bar_ax = fig.add_axes((0.93, 0.25, 0.012, 0.5))
        bar = fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=_CURRENT_CMAP), cax=bar_ax)
        bar.set_label(f"current speed at z = {slices[0].z:.0f} m [m/s]", fontsize=9)
    return _save(fig, path, dpi=110)


# ------------------------------------------------------------------------------------ animation

def animate_episode(traj: dict, path: str | Path, fps: int = 10, stride: int | None = None,
                    *, max_frames: int = 100, env_index: int | None = None,
                    dt: float = DEFAULT_DT_S, title: str = "", mp4: bool = True) -> list[Path]:
    """Animate the episode in 3D: paths so far, current positions, formation colours, time label.

    Writes an animated GIF at ``path`` (suffix forced to ``.gif``) and, when ``mp4`` is set and
    ``ffmpeg`` is on the PATH (``shutil.which``), also an MP4 next to it (matplotlib's
    ``FFMpegWriter``); without ffmpeg only the GIF is written. The GIF frames are blitted (the
    static 3D box is rendered once, only the moving artists per frame) and saved with Pillow,
    which ships with matplotlib: a 100-frame GIF takes a few seconds on a CPU core. The MP4
    redraws every frame in full.

    Args:
        traj: trajectory dict (module docstring); ``env_index`` picks one of a batched record.
        path: output file.
        fps: frames per second.
        stride: decision steps per frame; default: the smallest stride giving at most
            ``max_frames`` frames. The last step is always the final frame.
        dt: decision interval in s (``EnvConfig.decision_dt``) for the time label.
        title: figure title.

    Returns:
        The written paths (GIF first).
    """
    ep = _episode(traj, env_index)
    steps = _frame_steps(ep.num_steps, stride, max_frames)
    fig, draw, artists = _animation_figure(ep, dt, title)
    gif = Path(path).with_suffix(".gif")
    gif.parent.mkdir(parents=True, exist_ok=True)
    frames = _blit_frames(fig, draw, artists, steps)
    frames[0].save(gif, save_all=True, append_images=frames[1:], duration=round(1000 / fps),
                   loop=0)
    written = [gif]
    if mp4 and shutil.which("ffmpeg"):
        for artist in artists:
            artist.set_animated(False)
        writer = animation.FFMpegWriter(fps=fps)
        with writer.saving(fig, gif.with_suffix(".mp4"), dpi=_GIF_DPI):
            for step in steps:
                draw(step)
                writer.grab_frame()
        written.append(gif.with_suffix(".mp4"))
    plt.close(fig)
    return written



def _animation_figure(ep: _Episode, dt: float, title: str):
    """The animation's 3D figure, its per-step updater ``draw(step)`` and its moving artists."""
    fig = plt.figure(figsize=(6.4, 5.6), dpi=_GIF_DPI)
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    _style_axes(ax, _limits(ep))
    ax.set_title(title or "AUVs (colour = formation) tracking targets (squares)", fontsize=10)
    ax.legend(handles=_legend_handles(ep, 0)[: ep.target.shape[1] + 1], loc="upper right",
              fontsize=7)
    fig.subplots_adjust(left=0.0, right=0.97, bottom=0.02, top=0.93)
    n, m = ep.auv.shape[1], ep.target.shape[1]
    auv_paths = [ax.plot([], [], [], lw=1.1, zorder=2)[0] for _ in range(n)]
    auv_heads = [ax.plot([], [], [], marker="^", ms=6, mec="k", mew=0.4, lw=0, zorder=3)[0]
                 for _ in range(n)]
    tgt_paths = [ax.plot([], [], [], color="k", lw=2.0, zorder=2)[0] for _ in range(m)]
    tgt_heads = [ax.plot([], [], [], marker="s", ms=8, mec="k", lw=0, color=_COLOURS(j % 10),
                         zorder=3)[0] for j in range(m)]
    label = ax.text2D(0.02, 0.95, "", transform=ax.transAxes, fontsize=9, family="monospace")

    def draw(step: int) -> None:
        for i, (line, head) in enumerate(zip(auv_paths, auv_heads, strict=True)):
            c = _COLOURS(int(ep.formation[step, i]) % 10)
            line.set_data_3d(*ep.auv[: step + 1, i].T)
            head.set_data_3d(*ep.auv[step: step + 1, i].T)
            line.set_color(c)
            head.set_color(c)
            head.set_markeredgecolor("k")
        for j, (line, head) in enumerate(zip(tgt_paths, tgt_heads, strict=True)):
            line.set_data_3d(*ep.target[: step + 1, j].T)
            head.set_data_3d(*ep.target[step: step + 1, j].T)
        label.set_text(f"t = {step * dt:6.0f} s  step {step:4d}/{ep.num_steps}")

    artists = [*auv_paths, *tgt_paths, *auv_heads, *tgt_heads, label]
    for artist in artists:
        artist.set_animated(True)
    return fig, draw, artists


def _blit_frames(fig, draw, artists, steps: list[int]) -> list[Image.Image]:
    """Render the static figure once, then per step restore it and draw only ``artists``."""
    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)
    frames = []
    for step in steps:
        draw(step)
        fig.canvas.restore_region(background)
        for artist in artists:
            fig.draw_artist(artist)
        frames.append(Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()))
    return frames


def _frame_steps(num_steps: int, stride: int | None, max_frames: int) -> list[int]:
    """Steps shown as frames: ``0, stride, 2 stride, ...`` and always the last step ``T``."""
    if stride is None:
        stride = max(1, -(-num_steps // max(max_frames - 1, 1)))
    if stride < 1:
        raise ValueError(f"stride={stride} must be >= 1")
    steps = list(range(0, num_steps + 1, stride))
    return steps if steps[-1] == num_steps else [*steps, num_steps]


# ------------------------------------------------------------------------------------------ CSV

def export_csv(traj: dict, path: str | Path, *, env_index: int | None = None,
               dt: float = DEFAULT_DT_S) -> Path:
    """Write the episode as a long-format CSV, one row per (step, vehicle), for ParaView, Blender
    or pandas.

    Columns (header row first):

    * ``step``: decision step ``k = 0..T`` (0: the reset state);
    * ``time_s``: ``k * dt`` in s;
    * ``kind``: ``auv`` or ``target``;
    * ``id``: AUV index ``0..N-1`` or target index ``0..M-1``;
    * ``formation``: for an AUV the target index it tracks at that step, for a target its own index
      (so AUVs and the target of a formation share the value);
    * ``x``, ``y``, ``z``: position in m (``z`` up, surface ``z = 0``);
    * ``vx``, ``vy``, ``vz``: velocity in m/s (ground frame), only when ``traj`` has both
      ``auv_vel`` and ``target_vel``; ``nan`` at steps without a record.

    Rows are ordered by step, then the N AUVs, then the M targets: ``(T+1) (N+M)`` rows.
    Floats are written with 9 significant digits, which round-trips float32 exactly.
    """
    ep = _episode(traj, env_index)
    rows, n = ep.auv.shape[0], ep.auv.shape[1]
    m = ep.target.shape[1]
    with_vel = ep.auv_vel is not None and ep.target_vel is not None
    pos = np.concatenate([ep.auv, ep.target], axis=1)  # [T+1, N+M, 3]
    formation = np.concatenate([ep.formation, np.broadcast_to(np.arange(m), (rows, m))], axis=1)
    kinds = ["auv"] * n + ["target"] * m
    ids = [*range(n), *range(m)]
    vel = np.concatenate([ep.auv_vel, ep.target_vel], axis=1) if with_vel else None
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(_CSV_COLUMNS + (_CSV_VELOCITY_COLUMNS if with_vel else ()))
        for k in range(rows):
            for v in range(n + m):
                values = pos[k, v] if vel is None else np.concatenate([pos[k, v], vel[k, v]])
                writer.writerow([k, f"{k * dt:.9g}", kinds[v], ids[v], int(formation[k, v]),
                                 *(f"{x:.9g}" for x in values)])
    return path
