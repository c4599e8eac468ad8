"""A trained policy beats the random one on the task's own measure, steady-state tracking.

One AUV, one target, 100-140 m apart (horizontally) at the start, 60-decision episodes: a
learner that closes the gap and holds the 80 m tracking distance is measurably better than random
after a few seconds of training. The trainer's final evaluation runs the learned, random and
scripted policies on the same keys."""

from __future__ import annotations

import numpy as np

from jaxauv import training
from jaxauv.config import SweepConfig, TrainConfig, algo_config


def test_trained_policy_tracks_better_than_random():
    algo = algo_config("maddpg", hidden=32, batch_size=64, buffer_size=20_000, min_buffer=256,
                       explore_fraction=0.3)
    cfg = TrainConfig(algo=algo, sweep=SweepConfig(seeds=1), scenario="1v1",
                      episode_length=60, num_envs=8, total_steps=2400, update_every=1,
                      updates_per_iter=1, chunks=2, eval_envs=32, precision_weight=1.0,
                      start_distance=(100.0, 140.0))
    ev = training.run(cfg, progress=False).evaluation
    learned, rand, scripted = ev["error"][0], ev["random_error"][0], ev["scripted_error"][0]
    # mean |d - 80 m| over the second half of the episodes, same keys for all three
    assert scripted < 10.0, "the reference controller holds the distance on this task"
    assert learned < 0.6 * rand, (learned, rand)
    assert ev["accuracy"][0] > ev["random_accuracy"][0] + 0.1  # steady-state, |d - 80| <= 5 m
    assert ev["distance"][0] < ev["random_distance"][0]
    assert np.isfinite(ev["arrival"]).all()
