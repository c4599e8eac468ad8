"""What the config classes say of their own fields: each field's documentation (from the class
docstring's ``Attributes:`` section) and the values a choice field allows. The command line is
generated from these, so that an option is declared once, on its config class."""

from __future__ import annotations

import dataclasses
import functools
import re
import textwrap

from jaxauv.config.algo import (
    ALGORITHMS,
    BEST_AUV_RULES,
    CRITIC_ENCODERS,
    CRITIC_SCOPES,
    CRITIC_STATES,
    FEATURE_MAPS,
    TEAM_REWARDS,
    WEIGHT_MODES,
    AlgoConfig,
)
from jaxauv.config.budgets import budget
from jaxauv.config.train import HierarchyConfig, TrainConfig
from jaxauv.env.types import OBSERVATION_LAYOUTS

#: field name -> the values it allows (the tuples each ``validate()`` checks against)
CHOICES: dict[str, tuple[str, ...]] = {
    "weights": WEIGHT_MODES, "team_reward": TEAM_REWARDS, "best_auv": BEST_AUV_RULES,
    "feature_map": FEATURE_MAPS, "critic_scope": CRITIC_SCOPES, "critic_state": CRITIC_STATES,
    "critic_encoder": CRITIC_ENCODERS, "observation": OBSERVATION_LAYOUTS,
}

#: fields the command line sets through options of its own (``--algo``, ``--lr`` / ``--tau``
#: sweeps, ``--seeds``, ``--scenario``, ``--current``, ``--hsarl``)
SET_BY_RUN_OPTIONS: dict[type, tuple[str, ...]] = {
    AlgoConfig: ("name", "lr", "tau"),
    TrainConfig: ("algo", "sweep", "scenario", "current", "hsarl"),
    HierarchyConfig: ("enabled",),
}
#: every other config field, an option of ``jaxauv train`` named as the field: name -> its class
CONFIG_OPTIONS: dict[str, type] = {field.name: cls for cls, skip in SET_BY_RUN_OPTIONS.items()
                                   for field in dataclasses.fields(cls) if field.name not in skip}


def flag(name: str) -> str:
    """The command-line flag of config field ``name``."""
    return "--" + name.replace("_", "-")


_ENTRY = re.compile(r"^(?P<names>[a-z_]+(?:, [a-z_]+)*): (?P<text>.*)$")


def attribute_docs(cls: type) -> dict[str, str]:
    """``field -> its documentation`` from ``cls``'s ``Attributes:`` section, on one line (an
    entry that names several fields, ``a, b: ...``, documents each). Raises ``ValueError`` for a
    dataclass field the section leaves out."""
    doc = textwrap.dedent("\n".join((cls.__doc__ or "").split("\n")[1:]))
    section = doc.split("Attributes:", 1)[1] if "Attributes:" in doc else ""
    docs: dict[str, str] = {}
    names: list[str] = []
    for line in textwrap.dedent(section).split("\n"):
        match = _ENTRY.match(line)
        if match and not line.startswith(" "):
            names = match["names"].split(", ")
            docs.update(dict.fromkeys(names, match["text"].strip()))
        elif line.strip() and names:
            for name in names:
                docs[name] += " " + line.strip()
    missing = [f.name for f in dataclasses.fields(cls) if f.name not in docs]
    if missing:
        raise ValueError(f"{cls.__name__}'s docstring documents no {missing}")
    return docs


def plain(text: str) -> str:
    """Documentation as help text: reST roles and literals written plainly."""
    text = re.sub(r":[a-z]+:`~?(?:[\w.]+\.)?([\w]+)`", r"\1", text)
    return text.replace("``", "")


@functools.cache
def _budget_configs(budget_name: str) -> dict[str, TrainConfig]:
    """``algorithm -> budget(budget_name, algorithm)``, built once per budget."""
    return {algo: budget(budget_name, algo) for algo in ALGORITHMS}


def budget_values(name: str, budget_name: str) -> str:
    """``"0.003; mappo: 0.0007"``: config field ``name``'s value under budget ``budget_name``
    for every algorithm, the most common first, then the algorithms whose value differs
    (a :class:`HierarchyConfig` field: its default)."""
    cls = CONFIG_OPTIONS[name]
    if cls is HierarchyConfig:
        return repr(getattr(HierarchyConfig(), name))
    made = _budget_configs(budget_name)
    values = [repr(getattr(cfg.algo if cls is AlgoConfig else cfg, name)) for cfg in made.values()]
    common = max(values, key=values.count)
    others = [f"{algo}: {v}" for algo, v in zip(made, values, strict=True) if v != common]
    return "; ".join([common, *others])
