"""Resilience under HSARL: tracking with a lossy acoustic link and failed AUVs (paper Sec. IV).

The paper claims that "even if individual ET-AUVs fail or are destroyed, it does not affect the
overall efficiency of the network". :func:`resilience_run` measures it for a trained run: every
policy (the run's greedy one, and the scripted controller on the same keys) runs episodes under
:class:`jaxauv.hierarchy.HSARLWrapper` for each setting of a grid of link-loss probabilities x
numbers of failed AUVs (``k`` AUVs drawn per episode, failing at random steps of the middle two
thirds of the episode; the global controller then re-plans over the AUVs it believes alive).

A run trained under HSARL is evaluated in its own hierarchy (its beacon interval and bit rate),
with only the link loss and failures changed. A run trained on the plain task is evaluated under
the default hierarchy: its policy sees the observation it was trained on (the first
``obs_dim`` values; the estimates the LC relays, appended by HSARL, are cut off) and acts on the
assignment its AUVs last received. The scripted controller steers with the true state of the
target its AUV holds (privileged, as everywhere in jaxauv), so under HSARL it shows what the
hierarchy's assignments allow, not what a sensor-limited policy can do.

Per setting and policy, over the members (seeds), mean and 95% t-interval of:

* ``accuracy``: steady-state tracking accuracy of the alive AUVs (``[T/2, T)``,
  :func:`jaxauv.evaluation.metrics.steady_state`);
* ``tracked``: share of target-steps of that window on which an alive AUV holding the target is
  within :data:`jaxauv.evaluation.metrics.ARRIVAL_RADIUS` (100 m) of it;
* ``replan_delay_s``: time from an AUV's failure to the global controller's next re-plan (over
  the failures followed by one in the episode), and ``replanned_fraction`` of failures that are;
* ``messages``, ``messages_lost_fraction``, ``bytes``: acoustic traffic per episode;
* ``gc_staleness_s``, ``lc_staleness_s``: mean age of the global and local views;
* ``energy_final_fraction``: remaining system energy at the end over that at reset;
* ``failed``: AUVs dead at the end (the setting's ``k``: a check).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import jax
import numpy as np
from flax import struct

from jaxauv.evaluation.evaluate import LearnedPolicy, learned_policy, record_episodes
from jaxauv.evaluation.metrics import ARRIVAL_RADIUS, format_mean_interval, steady_state, t_interval
from jaxauv.evaluation.rollout import scripted_policy
from jaxauv.hierarchy import HSARLConfig, HSARLParams, HSARLWrapper

#: the resilience grid: link-loss probabilities and numbers of failed AUVs
LINK_LOSSES = (0.0, 0.1, 0.3, 0.5)
FAILURE_COUNTS = (0, 1, 2, 3)
#: the scores of one setting (see the module docstring)
SCORES = ("accuracy", "tracked", "replan_delay_s", "replanned_fraction", "messages",
          "messages_lost_fraction", "bytes", "gc_staleness_s", "lc_staleness_s",
          "energy_final_fraction", "failed")


@struct.dataclass
class ObservationPrefix:
    """A learned policy that sees the first ``size`` observation values (what it was trained
    on) of a longer HSARL observation."""

    policy: LearnedPolicy
    size: int = struct.field(pytree_node=False)

    def __call__(self, key: jax.Array, obs: jax.Array, state: Any) -> jax.Array:
        return self.policy(key, obs[..., :self.size], state)


def hsarl_stack(cfg: Any) -> tuple[HSARLWrapper, HSARLParams]:
    """The hierarchy a run's policies are evaluated in: its own (trained under HSARL) or the
    default one around its tracking task, with the run's critic scope."""
    from jaxauv import training

    env, params = training.env_for(cfg)
    if isinstance(env, HSARLWrapper):
        return env, params
    wrapper = HSARLWrapper(env, HSARLConfig(critic_scope=cfg.algo.critic_scope))
    return wrapper, wrapper.default_params(params)


def setting_params(wrapper: HSARLWrapper, base: HSARLParams, link_loss: float,
                   failures: int) -> HSARLParams:
    """``base`` with the link-loss probability and ``failures`` AUVs failing per episode (at
    steps drawn from ``base``'s failure window)."""
    return wrapper.default_params(base.env, link=base.link.replace(loss_prob=link_loss),
                                  num_failures=failures,
                                  failure_window=tuple(int(x) for x in base.failure_window))


def episode_scores(record: dict[str, np.ndarray], preset: float, decision_dt: float,
                   settle_steps: int | None = None) -> dict[str, float]:
    """The resilience scores (module docstring) of one HSARL record ``[E, T, ...]``."""
    distance, alive = record["distance"], np.asarray(record["alive"], bool)
    num_steps, num_targets = distance.shape[1], record["target_pos"].shape[2]
    start = num_steps // 2 if settle_steps is None else settle_steps
    held = (alive & (distance <= ARRIVAL_RADIUS))[..., None] & (
        record["assignment"][..., None] == np.arange(num_targets))  # [E, T, N, M]
    tracked = held.any(2)[:, start:]
    # failures: alive at the step before (or at reset) and dead after this step
    was_alive = np.concatenate([np.ones_like(alive[:, :1]), alive[:, :-1]], 1)
    events = np.argwhere(was_alive & ~alive)  # (episode, step, auv)
    delays = []
    for episode, step, _ in events:
        later = np.flatnonzero(record["replanned"][episode, step:])
        if later.size:
            delays.append(later[0] * decision_dt)
    sent = record["messages_sent"].sum(1).astype(np.float64)
    energy = record["energy"][:, -1].sum(-1) / record["initial_energy"].sum(-1)

    def mean(values) -> float:
        return float(np.mean(values)) if len(values) else math.nan

    return {"accuracy": steady_state(distance, alive, preset, start)["accuracy"],
            "tracked": float(tracked.mean()),
            "replan_delay_s": mean(delays),
            "replanned_fraction": len(delays) / len(events) if len(events) else math.nan,
            "messages": float(sent.mean()),
            "messages_lost_fraction": float(record["messages_lost"].sum() / max(sent.sum(), 1)),
            "bytes": float(record["bytes_sent"].sum(1).mean()),
            "gc_staleness_s": float(record["gc_staleness_mean"].mean()),
            "lc_staleness_s": float(record["lc_staleness_mean"].mean()),
            "energy_final_fraction": float(energy.mean()),
            "failed": float((~alive[:, -1]).sum(-1).mean())}


def _interval(values: Sequence[float]) -> dict[str, Any]:

    finite = np.asarray([v for v in values if np.isfinite(v)], np.float64)
    if not finite.size:  # undefined for every member (e.g. a re-plan delay without failures)
        return {"mean": None, "ci95": None, "members": [None] * len(values)}
    mean, half = t_interval(finite)
    return {"mean": mean, "ci95": None if np.isnan(half) else half, "members": [None if not np.isfinite(v) else float(v)
                                                     for v in values]}


def resilience_run(path: Any, link_losses: Sequence[float] = LINK_LOSSES,
                   failures: Sequence[int] = FAILURE_COUNTS, num_envs: int | None = None,
                   seed: int = 2**20 + 3, progress: bool = True) -> dict[str, Any]:
    """Evaluate a run's policies (and the scripted controller) under HSARL on the grid
    ``link_losses x failures``; writes ``resilience.json`` and ``figures/resilience.png`` into
    the run directory and returns the JSON content. Every setting and policy uses the same keys
    (member ``m``: ``fold_in(PRNGKey(seed), seed_m)``); the programs compile once per policy."""
    from tqdm.auto import tqdm

    from jaxauv.evaluation import plots
    from jaxauv.training import run_dir as results

    run = results.load_run(path)
    cfg = run.config
    wrapper, base = hsarl_stack(cfg)
    n = wrapper.num_agents
    bad = [k for k in failures if not (isinstance(k, int) and 0 <= k < n)]
    if bad:
        raise ValueError(f"failures={list(failures)} is invalid: each must be an integer in "
                         f"[0, {n}) for {cfg.scenario} (one AUV survives)")
    bad = [p for p in link_losses if not 0.0 <= p <= 1.0]
    if bad:
        raise ValueError(f"link_losses={list(link_losses)} is invalid: each must be in [0, 1]")
    carry = results.restore_carry(run, policy_only=True)  # acting needs no replay buffer
    algo, env, _ = results.algorithm(run)
    policies = {"learned": [learned_policy(algo, results.member_state(carry.algo, m))
                            for m in range(len(run.members))],
                "scripted": [scripted_policy(wrapper, base.env)] * len(run.members)}
    if env.obs_dim != wrapper.obs_dim:  # trained on the plain task: its own observation only
        policies["learned"] = [ObservationPrefix(p, env.obs_dim) for p in policies["learned"]]
    del carry
    num_envs = cfg.eval_envs if num_envs is None else num_envs
    keys = [jax.random.fold_in(jax.random.PRNGKey(seed), int(s)) for s in run.members.seed]
    preset = float(base.env.best_track_distance)
    dt = wrapper.env_config.decision_dt
    settings = [(float(p), int(k)) for p in link_losses for k in failures]
    out_settings = []
    bar = tqdm(total=len(settings), disable=not progress, unit="setting", desc="resilience")
    for loss, k in settings:
        params = setting_params(wrapper, base, loss, k)
        entry: dict[str, Any] = {"link_loss": loss, "failures": k}
        for name, members in policies.items():
            scores = [episode_scores(jax.device_get(record_episodes(
                wrapper, params, policy, key, num_envs)), preset, dt)
                for policy, key in zip(members, keys, strict=True)]
            entry[name] = {score: _interval([s[score] for s in scores]) for score in SCORES}
        out_settings.append(entry)
        bar.update(1)
    bar.close()
    out = {"run": str(run.path), "algo": cfg.algo.name, "scenario": cfg.scenario,
           "current": cfg.current, "trained_under_hsarl": cfg.hsarl.enabled,
           "critic_scope": cfg.algo.critic_scope, "critic_state": cfg.algo.critic_state,
           "num_envs": num_envs,
           "members": len(run.members), "link_losses": [float(p) for p in link_losses],
           "failures": [int(k) for k in failures], "settings": out_settings}
    (run.path / "resilience.json").write_text(json.dumps(out, indent=1, allow_nan=False))
    plots.resilience({label_of(out): out}, run.path / "figures" / "resilience.png",
                     title=f"{cfg.scenario}, current {'on' if cfg.current else 'off'}")
    return out


def label_of(result: dict[str, Any]) -> str:
    """A legend label for a run's resilience result, e.g. ``DSBM (HSARL, local scope)``."""
    from jaxauv.evaluation.plots import ALGO_LABELS

    name = ALGO_LABELS.get(result["algo"], result["algo"])
    if result["algo"] == "mappo":
        name += {"world": ", world-state critic",
                 "observations": ", observations critic"}[result["critic_state"]]
    if not result["trained_under_hsarl"]:
        return f"{name} (trained without HSARL)"
    scope = {"all": "global", "local": "local"}[result["critic_scope"]]
    return f"{name} (HSARL, {scope} scope)" if result["algo"] == "dsbm" else f"{name} (HSARL)"


def settings_table(out: Mapping[str, Any]) -> str:
    """:func:`resilience_run`'s result as a fixed-width table: one row per (link loss, failures)
    setting and policy, mean ± 95% t over seeds."""
    columns = (("accuracy", "accuracy", ".3f"), ("tracked", "tracked", ".3f"),
               ("re-plan s", "replan_delay_s", ".1f"), ("msgs", "messages", ".0f"),
               ("lost", "messages_lost_fraction", ".2f"), ("LC age s", "lc_staleness_s", ".1f"),
               ("energy left", "energy_final_fraction", ".3f"))
    lines = [f"{label_of(out)}, {out['scenario']} current={'on' if out['current'] else 'off'}: "
             f"{out['members']} seed(s) x {out['num_envs']} episodes per setting; mean ± 95% t "
             f"over seeds",
             " ".join(f"{c:>16}" for c in ("loss", "failed", "policy",
                                            *(label for label, _, _ in columns)))]
    for setting in out["settings"]:
        for policy in ("learned", "scripted"):
            cells = [format_mean_interval(setting[policy][key]["mean"],
                                          setting[policy][key]["ci95"], fmt, "±")
                     for _, key, fmt in columns]
            lines.append(" ".join(f"{c:>16}" for c in (f"{setting['link_loss']:g}",
                                                        str(setting["failures"]), policy, *cells)))
    return "\n".join(lines)
