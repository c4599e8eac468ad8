"""A multi-process sweep (jax.distributed, two processes on localhost, one CPU device each)
gives every member the results of the single-process sweep, writes one result set and
checkpoints that a single process resumes."""

import json
import os
import shutil
import socket
import subprocess
import sys

import jax
import numpy as np
import pytest

from jaxauv import training
from jaxauv.config import SweepConfig, budget
from jaxauv.training import distributed

# the smallest shapes: MADDPG on one AUV and one target, the smoke budget
CFG = budget("smoke", algo="maddpg", scenario="1v1", sweep=SweepConfig(seeds=2))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def two_process_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("distributed") / "run"
    port = _free_port()
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    procs = [subprocess.Popen(
        [sys.executable, "-m", "jaxauv.cli", "train", "--budget", "smoke", "--algo", "maddpg",
         "--scenario", "1v1", "--seeds", "2",
         "--out", str(out), "--no-progress", "--distributed", "--coordinator",
         f"localhost:{port}", "--num-processes", "2", "--process-id", str(k)],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True) for k in range(2)]
    logs = [p.communicate(timeout=600)[0] for p in procs]
    for p, log in zip(procs, logs, strict=True):
        assert p.returncode == 0, log[-3000:]
    return out, logs


@pytest.mark.slow  # two training processes and a single-process twin: `make test-all`
def test_two_processes_equal_one(two_process_run, tmp_path):
    out, logs = two_process_run
    assert "results in" in logs[0] and "results in" not in logs[1], "process 0 reports"
    assert json.loads((out / "config.json").read_text()) == json.loads(json.dumps(CFG.to_dict()))
    single = training.run(CFG, progress=False)  # the same members in one process
    with np.load(out / "metrics.npz") as saved:  # every member's rows, from both processes
        for name, values in single.metrics.items():
            # the same program per member; XLA's fusion may differ: float32 round-off
            np.testing.assert_allclose(saved[name], values, rtol=1e-3, atol=1e-4, err_msg=name)
    evaluation = json.loads((out / "evaluation.json").read_text())
    for name, values in single.evaluation.items():
        np.testing.assert_allclose(evaluation[name], values, rtol=1e-3, atol=1e-3, err_msg=name)
    # the two processes' checkpoint (each wrote its member's shards) resumes in one process
    copy = tmp_path / "run"
    shutil.copytree(out, copy)
    resumed = training.run(CFG, out=copy, resume=True, progress=False)
    assert resumed.seconds == 0.0, "nothing left to train"
    for a, b in zip(jax.tree.leaves(resumed.carry), jax.tree.leaves(single.carry), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-3, atol=1e-4)


def test_bad_process_arguments_raise():
    from jaxauv import cli

    with pytest.raises(SystemExit, match="need --distributed"):
        cli.main(["train", "--budget", "smoke", "--coordinator", "localhost:1"])
    with pytest.raises(SystemExit, match="--evaluate runs in one process"):
        cli.main(["train", "--budget", "smoke", "--distributed", "--evaluate"])
    with pytest.raises(ValueError, match="go together"):
        distributed.initialize("localhost:1", None, 0)
    with pytest.raises(ValueError, match="process-id=2"):
        distributed.initialize("localhost:1", 2, 2)
