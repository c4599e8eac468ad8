"""Cross-ablations that explain the gap between DSBM and MADDPG, each from the tuned
configuration (``jaxauv tune``'s ``tuning.json``) on the report seeds:

* ``dsbm-no-dsa-dsr``: DSBM without Dynamic-Switching Attention and Resampling (a mean-field
  critic, one critic step per update);
* ``dsbm-previous``: DSBM ranking the best AUV by the previous step's rewards, which come from
  true positions (an input no other critic has), instead of its default, the measured distance
  errors;
* ``maddpg-dsr``: MADDPG with DSBM's second critic step on the top half of each batch;
* ``maddpg-critic-per-auv``: MADDPG with one critic per AUV (its paper's layout) instead of the
  shared own-first critic every algorithm defaults to;
* ``maddpg-world-critic``: MADDPG whose critic reads the world state and every action instead
  of every AUV's observation (``critic_state="world"``, an option of every algorithm): whether
  its critic's input, which grows with the number of AUVs, is what limits it;
* ``maddpg-mean-field-critic``: MADDPG's selected configuration trained with DSBM's critic
  without DSA and DSR: AUV ``i``'s own observation and action, and the mean over the other
  AUVs of one shared feature layer ``f(o_k, a_k)``, in place of MADDPG's concatenation of every
  observation and action. DSBM with ``attention=False, resample=False`` is MADDPG in every other
  part (actor, exploration, targets, losses, clipping, the algorithms' defaults), so this row
  differs from MADDPG (tuned) only in how its critic reads the other AUVs, and from
  ``dsbm-no-dsa-dsr`` only in the hyperparameters (MADDPG's selection instead of DSBM's);
* ``<algo>-mean-field-encoder`` for each flat critic (MADDPG, MATD3, MASAC, MADDPG-SAC): the
  algorithm's own learner with ``critic_encoder="mean_field"``
  (:class:`jaxauv.algos.common.MeanFieldCritic`): whether the critic structure that
  ``maddpg-mean-field-critic`` measures decides for every baseline that concatenates, and, for
  MADDPG, the same structure through MADDPG's own code.

    python -m jaxauv.study.cross_ablations --scenario 4v2 --summary-dir results/summary

The selections are read from ``--tuned``: the committed tuning summaries (``results/summary``,
the default) or a directory of ``jaxauv tune`` directories (``runs/tune``). ``--tuned-on 4v2``
takes the 4v2 selection for another scenario (the selection its tuned row retrained with
``jaxauv tune --selected-from``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from jaxauv import training
from jaxauv.config import reward_label
from jaxauv.study import summary, tune
from jaxauv.study.ablations import CROSS_ABLATIONS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="4v2")
    parser.add_argument("--budget", default="small")
    parser.add_argument("--precision-weight", "--precision", type=float, default=None,
                        help="precision weight (0: the paper's reward; default: the budget's)")
    parser.add_argument("--tuned", type=Path, default=summary.SUMMARY_DIR,
                        help="the tuning summaries (tuning_<cell>.json) or a directory of "
                             "tuning directories (<cell>/tuning.json)")
    parser.add_argument("--tuned-on", default=None,
                        help="the scenario whose tuning.json holds the selection "
                             "(default: --scenario)")
    parser.add_argument("--out", type=Path, default=Path("runs/ablations"))
    parser.add_argument("--only", nargs="*", default=list(CROSS_ABLATIONS),
                        choices=list(CROSS_ABLATIONS))
    parser.add_argument("--summary-dir", type=Path, default=summary.SUMMARY_DIR)
    parser.add_argument("--cpu-devices", type=int, default=1)
    args = parser.parse_args()
    if args.cpu_devices > 1:
        import jax
        jax.config.update("jax_num_cpu_devices", args.cpu_devices)
    reward = reward_label(args.precision_weight)
    for name in args.only:
        ablation = CROSS_ABLATIONS[name]
        algo = ablation.base
        cell = summary.condition_name(ablation.trained_algo, args.scenario, False, reward,
                                      args.budget)
        source = summary.condition_name(algo, args.tuned_on or args.scenario, False, reward,
                                        args.budget)
        protocol = tune.current_protocol()
        tuning_cell = summary.with_protocol(f"tuning_{source}", protocol)
        tuning = tune.tuning_config(algo, args.scenario, False, args.budget, args.precision_weight)
        paths = [args.tuned / source / "tuning.json", args.tuned / f"{tuning_cell}.json"]
        found = [p for p in paths if p.exists()]
        if not found:
            raise SystemExit(f"neither of {[str(p) for p in paths]} exists: run `jaxauv tune "
                             f"--algo {algo} --scenario {args.tuned_on or args.scenario}` first")
        selected = tune.load_selection(found[0], tuning)["selected"]
        cfg = tune.report_config(tuning, selected)
        cfg = ablation.apply(cfg)
        out = args.out / f"{summary.with_protocol(cell, protocol)}_{name}"
        if not (out / "evaluation.json").exists():  # a finished ablation is only summarised
            training.run(cfg, out=out, resume=(out / "config.json").exists())
        for learning in summary.learning_summaries(out, label=f"ablation-{name}",
                                                   protocol=protocol):
            print(f"wrote {summary.write(learning, args.summary_dir)}")


if __name__ == "__main__":
    main()
