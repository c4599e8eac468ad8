"""The package's layout: the README's map matches the tree, every config field is an option of
the command line, and the trainer runs without the reporting modules."""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
import textwrap
from pathlib import Path

from jaxauv import cli
from jaxauv.config import PRECISION_WEIGHT, AlgoConfig, HierarchyConfig, TrainConfig

ROOT = Path(__file__).resolve().parents[1]


def _layout_block() -> list[str]:
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Layout", 1)[1]
    return section.split("```", 2)[1].strip("\n").split("\n")


def test_readme_layout_is_short_and_names_every_package_of_the_tree():
    lines = _layout_block()
    assert len(lines) <= 12
    named = {token.rstrip("/") for line in lines for token in line.split()
             if "/" in token or token.endswith(".py")}
    for path in named:
        assert (ROOT / path).exists(), f"the README's layout names {path}, which is not there"
    packages = {str(p.parent.relative_to(ROOT)) for p in (ROOT / "jaxauv").glob("*/__init__.py")}
    modules = {str(p.relative_to(ROOT)) for p in (ROOT / "jaxauv").glob("*.py")
               if p.name != "__init__.py"}
    assert packages | modules <= named, f"not in the README's layout: {(packages | modules) - named}"


def test_every_config_field_is_an_option_of_jaxauv_train():
    options = {field.name for field in dataclasses.fields(cli.TrainArgs)}
    set_otherwise = {"name": "algo", "lr": "lr", "tau": "tau", "algo": "algo", "sweep": "seeds",
                     "scenario": "scenario", "current": "current", "hsarl": "hsarl",
                     "enabled": "hsarl"}
    for cls in (AlgoConfig, TrainConfig, HierarchyConfig):
        for field in dataclasses.fields(cls):
            assert set_otherwise.get(field.name, field.name) in options, \
                f"{cls.__name__}.{field.name} cannot be set from the command line"


def test_config_options_reach_the_config_with_their_own_help(capsys):
    args = cli.TrainArgs(algo="matd3", budget="smoke", gamma=0.9, policy_delay=3, hidden=16,
                         precision_weight=0.0, reshape_weight=0.0, eval_envs=8)
    cfg = args.config()
    assert (cfg.algo.gamma, cfg.algo.policy_delay, cfg.algo.hidden) == (0.9, 3, 16)
    assert (cfg.precision_weight, cfg.reshape_weight, cfg.eval_envs) == (0.0, 0.0, 8)
    try:
        cli.main(["train", "--help"])
    except SystemExit:
        pass
    text = re.sub(r"[\s│]+", " ", capsys.readouterr().out)
    assert "--policy-delay" in text and "--target-entropy-ratio" in text
    assert "Fujimoto et al. 2018" in text  # policy_delay's own documentation is its help
    assert "small: 1.0; mappo: 10.0" in text  # max_grad_norm: each algorithm's own value


def test_the_precision_weight_has_one_name_and_its_short_alias():
    import tyro

    for argv, weight in ((["--precision-weight", "0"], 0.0), (["--precision", "2"], 2.0),
                         ([], PRECISION_WEIGHT)):
        args = tyro.cli(cli.TrainArgs, args=["--budget", "smoke", *argv])
        assert args.config().precision_weight == weight
    assert "precision" not in {f.name for f in dataclasses.fields(cli.TrainArgs)}
    tune = tyro.cli(cli.TuneArgs, args=["--precision", "0", "--budget", "smoke"])
    assert tune.precision_weight == 0.0 and "_paper_" in tune.run_dir().name
    assert "_shaped_" in cli.TuneArgs(budget="smoke").run_dir().name


def test_the_trainer_runs_without_the_reporting_modules():
    script = textwrap.dedent("""
        import sys
        import jax
        import numpy as np
        from jaxauv.config import budget
        from jaxauv.training import trainer

        cfg = budget("smoke", algo="maddpg", total_steps=10, chunks=1, curve_envs=0)
        fns = trainer.make_train(cfg)
        carry, metrics = jax.jit(fns.train)(jax.random.PRNGKey(0), fns.hparams)
        assert np.isfinite(np.asarray(metrics["episode_return"])).all()
        loaded = sorted(name for name in sys.modules
                        if name.startswith(("jaxauv.study", "jaxauv.training.runner",
                                            "jaxauv.training.run_dir", "jaxauv.training.checkpoint",
                                            "jaxauv.evaluation.plots", "matplotlib", "orbax")))
        print(loaded)
        assert not loaded, loaded
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]


def test_a_paper_ablation_makes_the_same_change_as_options_and_as_config():
    import tyro

    from jaxauv.config import budget
    from jaxauv.study.ablations import PAPER_ABLATIONS

    for name, ablation in PAPER_ABLATIONS.items():
        parsed = tyro.cli(cli.TrainArgs, args=["--algo", ablation.base, "--budget", "smoke",
                                               *ablation.options()]).config()
        applied = ablation.apply(budget("smoke", ablation.base))
        assert parsed.to_dict() == applied.to_dict(), name
        assert applied != budget("smoke", ablation.base), f"{name} changes nothing"
