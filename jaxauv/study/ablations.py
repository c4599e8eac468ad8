"""Every ablation of the studies in one registry: what it changes, from which algorithm's
configuration, and what the pages call it.

- :data:`PAPER_ABLATIONS`: the paper's DSBM ablations, run by ``experiments/paper.py`` from
  DSBM's own configuration, each on the scenario where it can act.
- :data:`CROSS_ABLATIONS`: the cross-ablations of the fair comparison, run by
  ``experiments/cross_ablations.py`` from an algorithm's tuned selection; they explain the gap
  between DSBM and the flat critics.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from jaxauv.config import FLAT_CRITICS, AlgoConfig, TrainConfig
from jaxauv.config.fields import CONFIG_OPTIONS, flag
from jaxauv.study.markdown import LABELS


@dataclasses.dataclass(frozen=True)
class Ablation:
    """One ablation.

    Attributes:
        base: the algorithm whose configuration it changes (and whose row it is compared with).
        changes: config fields changed (``AlgoConfig`` or ``TrainConfig``, by name); a changed
            ``name`` trains that algorithm's learner with ``base``'s configuration.
        label: its name on the pages.
        scenario: where the paper's protocol runs it (``None``: wherever the study runs).
    """

    base: str
    changes: Mapping[str, Any]
    label: str
    scenario: str | None = None

    @property
    def trained_algo(self) -> str:
        """The algorithm whose learner trains (its summary's ``algo``)."""
        return self.changes.get("name", self.base)

    def options(self) -> list[str]:
        """The ``jaxauv train`` options that make the change."""
        return [item for name, value in self.changes.items()
                for item in (flag(name), f"{value:g}" if isinstance(value, float) else str(value))]

    def apply(self, cfg: TrainConfig) -> TrainConfig:
        """``cfg`` with the change made, validated."""
        algo = {k: v for k, v in self.changes.items() if k == "name" or CONFIG_OPTIONS.get(k) is AlgoConfig}
        top = {k: v for k, v in self.changes.items() if k not in algo}
        return dataclasses.replace(cfg, algo=dataclasses.replace(cfg.algo, **algo), **top).validate()


#: The Eq. 50 weights act only on the AUVs outside the three selected slots: in 4v2 that is one
#: AUV, whose weight is 1 whatever the formula, so the weights ablation runs on 6v3 (three).
PAPER_ABLATIONS: dict[str, Ablation] = {
    "no-attention": Ablation("dsbm", {"attention": False}, "DSBM, no-attention", "4v2"),
    "no-resampling": Ablation("dsbm", {"resample": False}, "DSBM, no-resampling", "4v2"),
    "no-reshaping": Ablation("dsbm", {"reshape_weight": 0.0}, "DSBM, no-reshaping", "4v2"),
    # Eq. 15 read literally: the outcome leaks into the critic's inputs
    "outcome-selection": Ablation("dsbm", {"best_auv": "outcome"}, "DSBM, outcome-selection",
                                  "4v2"),
    "literal-weights": Ablation("dsbm", {"weights": "literal"}, "DSBM, literal-weights", "6v3"),
}

CROSS_ABLATIONS: dict[str, Ablation] = {
    "maddpg-mean-field-critic": Ablation(
        "maddpg", {"name": "dsbm", "attention": False, "resample": False},
        "MADDPG with DSBM's mean-field critic"),
    "dsbm-no-dsa-dsr": Ablation("dsbm", {"attention": False, "resample": False},
                                "DSBM without DSA and DSR"),
    "dsbm-previous": Ablation("dsbm", {"best_auv": "previous"},
                              "DSBM, best AUV by the previous step's reward (privileged)"),
    "maddpg-dsr": Ablation("maddpg", {"resample": True}, "MADDPG with DSR"),
    "maddpg-critic-per-auv": Ablation("maddpg", {"share_critic": False},
                                      "MADDPG, one critic per AUV"),
    "maddpg-world-critic": Ablation("maddpg", {"critic_state": "world"},
                                    "MADDPG, critic on the world state"),
    **{f"{algo}-mean-field-encoder": Ablation(algo, {"critic_encoder": "mean_field"},
                                              f"{LABELS[algo]} with the mean-field encoder")
       for algo in FLAT_CRITICS},
}
#: the cross-ablations of the comparison's ``encoders`` stage (``experiments/comparison.py``)
ENCODER_ABLATIONS = tuple(name for name in CROSS_ABLATIONS if name.endswith("-mean-field-encoder"))


#: the labels of ablations that committed cells ran and the registries no longer offer:
#: ``dsbm-measured`` changed DSBM's best-AUV rule to what is now its default
RETIRED_LABELS = {"dsbm-measured": "DSBM, best AUV by measured error"}


def label(name: str) -> str | None:
    """What the pages call ablation ``name`` (``None`` for a name no registry holds)."""
    found = PAPER_ABLATIONS.get(name) or CROSS_ABLATIONS.get(name)
    return RETIRED_LABELS.get(name) if found is None else found.label
