"""Episode media: the phase figure with a current slice, the GIF, the CSV and the current sampler.

One short 4v2 episode with the RANS current (``current=True``) is rolled out once per module.
"""

import csv

import jax
import numpy as np
import pytest
from matplotlib import animation
from PIL import Image

import jaxauv
from jaxauv.env import current as current_model
from jaxauv.env import render
from jaxauv.evaluation.rollout import pursuit_policy, rollout

STEPS = 30
GRID = 13  # the phase figure's default grid: every sampled slice shares one compile
BOX = ((-800.0, 800.0), (-600.0, 600.0))


@pytest.fixture(scope="module")
def episode():
    env, params = jaxauv.make("4v2", current=True, episode_length=STEPS)
    key = jax.random.PRNGKey(0)
    traj = jax.jit(lambda k: rollout(env, params, pursuit_policy(env), k))(key)
    traj = jax.tree.map(np.asarray, traj)
    sampler = render.episode_current_sampler(env, params, jax.random.split(key)[0])
    return env, params, key, traj, sampler


def _pixels(path) -> np.ndarray:
    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"), np.float32)


def test_phases_figure_draws_three_panels_and_the_current(episode, tmp_path):
    env, _, _, traj, sampler = episode
    dt = env.env_config.decision_dt
    with_current = render.plot_phases_3d(traj, tmp_path / "phases.png", current=sampler, dt=dt)
    without = render.plot_phases_3d(traj, tmp_path / "plain.png", dt=dt)
    img, plain = _pixels(with_current), _pixels(without)
    assert img.shape[1] > 2.5 * img.shape[0] > 1000  # three panels side by side
    assert img.std() > 20.0
    # the current slice (filled speed contours, arrows, colourbar) changes many pixels
    assert np.mean(np.any(img != plain, axis=-1)) > 0.05


def test_phases_accepts_precomputed_slices_and_checks_their_number(episode, tmp_path):
    _, _, _, traj, sampler = episode
    sl = render.current_slice(sampler, 0.0, (-500.0, 500.0), (-500.0, 500.0), -100.0, n=GRID)
    path = render.plot_phases_3d(traj, tmp_path / "p.png", phases=[(0, 10), (10, 30)],
                                 current=[sl, sl])
    assert _pixels(path).std() > 20.0
    with pytest.raises(ValueError, match="2 current slices given for 3 panels"):
        render.plot_phases_3d(traj, tmp_path / "q.png", phases=3, current=[sl, sl])
    with pytest.raises(ValueError, match="phase range"):
        render.plot_phases_3d(traj, tmp_path / "q.png", phases=[(5, 5)])


def test_gif_has_one_frame_per_stride_and_moves(episode, tmp_path):
    _, _, _, traj, _ = episode
    written = render.animate_episode(traj, tmp_path / "episode.mp4", stride=4, mp4=False)
    assert written == [tmp_path / "episode.gif"]
    with Image.open(written[0]) as im:
        assert im.n_frames == len(range(0, STEPS + 1, 4)) + 1  # 0, 4, ..., 28 and the last, 30
        im.seek(0)
        first = np.asarray(im.convert("RGB"), np.float32)
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB"), np.float32)
    assert first.std() > 20.0
    assert np.any(first != last)  # the time label and the vehicles move


class _RecordingWriter(animation.AbstractMovieWriter):
    """Stands in for FFMpegWriter (no ffmpeg here): keeps each full redraw as an RGB array."""

    def setup(self, fig, outfile, dpi=None):
        super().setup(fig, outfile, dpi)
        self.frames = []

    def grab_frame(self, **savefig_kwargs):
        self.fig.canvas.draw()
        self.frames.append(np.asarray(self.fig.canvas.buffer_rgba())[..., :3].astype(np.float32))

    def finish(self):
        _RecordingWriter.last = self


def test_mp4_branch_redraws_the_same_frames_as_the_gif(episode, tmp_path, monkeypatch):
    _, _, _, traj, _ = episode
    monkeypatch.setattr(render.shutil, "which", lambda name: "/usr/bin/" + name)
    monkeypatch.setattr(render.animation, "FFMpegWriter", lambda fps: _RecordingWriter(fps))
    written = render.animate_episode(traj, tmp_path / "episode.gif", stride=10)
    assert written == [tmp_path / "episode.gif", tmp_path / "episode.mp4"]
    frames = _RecordingWriter.last.frames
    with Image.open(written[0]) as im:
        assert im.n_frames == len(frames) == 4  # steps 0, 10, 20, 30
        im.seek(3)
        gif_last = np.asarray(im.convert("RGB"), np.float32)
    assert frames[-1].shape == gif_last.shape
    # same picture up to the GIF's palette: the moving artists are drawn in both
    assert np.abs(frames[-1] - gif_last).mean() < 3.0
    assert np.abs(frames[-1] - frames[0]).mean() > 3 * np.abs(frames[-1] - gif_last).mean()


def test_plot_trajectories_3d_still_works(episode, tmp_path):
    _, _, _, traj, _ = episode
    path = render.plot_trajectories_3d(traj, tmp_path / "t.png", "title")
    assert _pixels(path).std() > 20.0


def _read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def _states(traj: dict, name: str) -> np.ndarray:
    """``[T+1, ...]``: a record's reset row, then its steps."""
    return np.concatenate([traj["initial_" + name][None], traj[name]])


def test_csv_rows_columns_and_positions_round_trip(episode, tmp_path):
    env, _, _, traj, _ = episode
    n, m = env.num_agents, env.num_targets
    header, rows = _read_csv(render.export_csv(traj, tmp_path / "e.csv",
                                               dt=env.env_config.decision_dt))
    assert header == ["step", "time_s", "kind", "id", "formation", "x", "y", "z", "vx", "vy",
                      "vz"]
    assert len(rows) == (STEPS + 1) * (n + m) and all(len(r) == 11 for r in rows)
    xyz = np.asarray([r[5:8] for r in rows], np.float32).reshape(STEPS + 1, n + m, 3)
    # row 0 is the record's reset row, rows 1..T its steps
    np.testing.assert_array_equal(xyz[:, :n], _states(traj, "auv_pos"))
    np.testing.assert_array_equal(xyz[:, n:], _states(traj, "target_pos"))
    vel = np.asarray([r[8:11] for r in rows], np.float32).reshape(STEPS + 1, n + m, 3)
    np.testing.assert_array_equal(vel[:, :n], _states(traj, "auv_vel"))
    last = rows[-1]
    assert last[:5] == [str(STEPS), f"{STEPS * env.env_config.decision_dt:g}", "target",
                        str(m - 1), str(m - 1)]
    formation = np.asarray([r[4] for r in rows[:n]], int)
    np.testing.assert_array_equal(formation, traj["initial_assignment"])


def test_csv_of_a_batched_record_with_velocities(episode, tmp_path):
    _, _, _, traj, _ = episode
    positions = _states(traj, "auv_pos")  # a plain [T+1] trajectory, not a record
    batched = {"auv_pos": np.stack([positions, positions + 1.0]),
               "target_pos": np.stack([_states(traj, "target_pos")] * 2),
               "assignment": np.stack([traj["initial_assignment"]] * 2),
               "auv_vel": np.ones((2, STEPS, 4, 3), np.float32),  # steps 1..T only
               "target_vel": np.zeros((2, STEPS + 1, 2, 3), np.float32)}
    with pytest.raises(ValueError, match="pass env_index"):
        render.export_csv(batched, tmp_path / "b.csv")
    header, rows = _read_csv(render.export_csv(batched, tmp_path / "b.csv", env_index=1))
    assert header[-3:] == ["vx", "vy", "vz"] and all(len(r) == 11 for r in rows)
    assert float(rows[0][5]) == pytest.approx(positions[0, 0, 0] + 1.0)
    assert np.isnan(float(rows[0][8])) and float(rows[6][8]) == 1.0  # AUV 0 at steps 0, 1


def test_current_sampler_gives_finite_slices_and_is_order_independent(episode):
    env, params, key, traj, sampler = episode
    dt = env.env_config.decision_dt
    late = render.current_slice(sampler, 20 * dt, *BOX, -90.0, n=GRID)
    early = render.current_slice(sampler, 5 * dt + 0.5, *BOX, -90.0, n=GRID)
    assert late.u.shape == late.v.shape == (GRID, GRID) and late.x.shape == (GRID,)
    assert np.all(np.isfinite(late.u)) and np.all(np.isfinite(late.v))
    assert 0.0 < late.speed.max() < 3.0  # m/s
    # the reset key of rollout(..., key) is split(key)[0]: same start as the recorded episode
    reset_key = jax.random.split(key)[0]
    start = jax.jit(lambda k: env.reset(k, params)[1].auv_pos)(reset_key)
    np.testing.assert_array_equal(start, traj["initial_auv_pos"])
    # a fresh sampler asked in time order agrees with the cached one asked out of order
    current0 = render._reset_current(env, reset_key, params)
    fresh = render.current_sampler(env, params, current0)
    first = render.current_slice(fresh, 0.0, *BOX, -90.0, n=GRID)
    again = render.current_slice(fresh, 5 * dt + 0.5, *BOX, -90.0, n=GRID)
    np.testing.assert_allclose(again.u, early.u, rtol=1e-6, atol=1e-7)
    # at t = 0 it is the model's own sample of the reset state; later the field has evolved
    gx, gy = np.meshgrid(first.x, first.y)
    points = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, -90.0)], -1).astype(np.float32)
    expected = current_model.sample(env.env_config, params, current0, points, 0.0)[0]
    np.testing.assert_allclose(first.u, np.asarray(expected[:, 0]).reshape(GRID, GRID),
                               rtol=1e-5, atol=1e-6)
    assert not np.allclose(first.u, late.u, rtol=1e-3, atol=1e-4)
    with pytest.raises(ValueError, match="before the sampler's start step"):
        render.current_sampler(env, params, current0, start_step=3)(points, 2 * dt)
