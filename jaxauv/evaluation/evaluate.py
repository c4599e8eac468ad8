"""Evaluation of tracking policies: jitted batched recordings and the metrics of paper Sec. VI.

Two layers:

* :func:`record_episodes` runs ``E`` episodes of any :data:`jaxauv.evaluation.rollout.Policy` in one XLA
  program (``vmap`` over environments, ``lax.scan`` over steps) and returns a *record*: a dict of
  arrays with a leading ``[E, T]`` (see :data:`RECORD_FIELDS`). :func:`learned_policy` adapts a
  trained :class:`jaxauv.algos.common.Algorithm` (greedy actions).
* Metrics are pure functions of numpy (or JAX) arrays, evaluated on the host:

  - distance and velocity-difference distributions (Fig. 4-7): :func:`distribution`,
    :func:`distance_distribution`, :func:`velocity_distribution`;
  - intra-formation strategy consistency (Tables 3-4): :func:`formation_consistency`;
  - energy (Fig. 8-9): :func:`system_energy`, :func:`energy_use`;
  - :func:`summarise`: every episode metric of a record as JSON-friendly floats, with the
    tracking accuracy (Table 5) of :mod:`jaxauv.evaluation.metrics`, where the pure metrics of seeds and
    runs (steady state, convergence, intervals, aggregates, evaluation keys) live.

Units are SI (m, m/s, J) unless a name says otherwise; the paper's normalised distances are
metres divided by :data:`jaxauv.env.observation.POSITION_SCALE` (1 km), so its tracking tolerance
of 0.005 is 5 m. Dead AUVs (``alive == False``) are left out of every per-AUV metric.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from jax.tree_util import Partial

from jaxauv.env.dynamics import NUM_ACTIONS
from jaxauv.env.observation import POSITION_SCALE
from jaxauv.env.tracking import TrackingEnv
from jaxauv.env.types import EnvParams, EnvState
from jaxauv.evaluation.metrics import (
    TRACKING_TOLERANCE,
    accuracy_after_arrival,
    steady_state,
)
from jaxauv.evaluation.rollout import HSARL_RECORD_FIELDS, RECORD_FIELDS, Policy, rollout  # noqa: F401 (re-exported: the record this module scores)

if TYPE_CHECKING:
    from jaxauv.algos.common import Algorithm

#: Default bin edges of the distance distribution: 0-1000 m in 20 m bins (0.02 normalised).
DISTANCE_EDGES = np.linspace(0.0, 1000.0, 51)
#: Default bin edges of the velocity-difference distribution: 0-5 m/s in 0.1 m/s bins.
VELOCITY_EDGES = np.linspace(0.0, 5.0, 51)
#: Default quantile levels reported with a distribution.
QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)


# ------------------------------------------------------------------------------ recording
@struct.dataclass
class LearnedPolicy:
    """Greedy policy of a trained algorithm, a :data:`jaxauv.evaluation.rollout.Policy` and a pytree.

    ``algo_state`` is a pytree leaf, so :func:`record_episodes` receives it as a traced argument:
    a new checkpoint of the same algorithm reuses the compiled program, and the state (replay
    buffer included) is not baked into it as constants.
    """

    act: Callable[..., jax.Array] = struct.field(pytree_node=False)
    algo_state: Any

    def __call__(self, key: jax.Array, obs: jnp.ndarray, state: EnvState) -> jnp.ndarray:
        """``act(algo_state, obs[None], key, explore=False, env_step=state.step)[0]``: int32 [N]."""
        return self.act(self.algo_state, obs[None], key, False, state.step)[0]


def learned_policy(algo: Algorithm, algo_state: Any) -> LearnedPolicy:
    """Adapt a trained :class:`Algorithm` to the :data:`Policy` interface (greedy actions)."""
    return LearnedPolicy(algo.act, algo_state)


@functools.partial(jax.jit, static_argnames=("env", "num_envs", "num_steps"))
def _record(env: TrackingEnv, params: EnvParams, policy: Any, key: jax.Array, num_envs: int,
            num_steps: int) -> dict[str, jax.Array]:
    keys = jax.random.split(key, num_envs)
    return jax.vmap(lambda k: rollout(env, params, policy, k, num_steps))(keys)


def record_episodes(env: TrackingEnv, params: EnvParams, policy: Policy, key: jax.Array,
                    num_envs: int, num_steps: int | None = None) -> dict[str, jax.Array]:
    """Run ``num_envs`` episodes in parallel under jit and record them (no auto-reset).

    Args:
        env: the environment; static (one compile per environment object).
        params: :class:`EnvParams`, traced (a new value does not recompile).
        policy: ``policy(key, obs [N, D], state) -> int32 [N]``, applied to each environment.
            A pytree policy (:class:`LearnedPolicy`, ``jax.tree_util.Partial``) is a traced
            argument; any other callable is static, compiled once per object.
        key: PRNG key; environment ``e`` uses the ``e``-th of ``split(key, num_envs)``.
        num_envs: ``E``, episodes run in parallel.
        num_steps: ``T``, decisions recorded; default ``env.env_config.episode_length``.

    Returns:
        The record, device arrays described in :data:`RECORD_FIELDS` (and, under HSARL,
        :data:`HSARL_RECORD_FIELDS`); ``jax.device_get`` (or ``np.asarray``) turns them into
        numpy.
    """
    steps = env.env_config.episode_length if num_steps is None else num_steps
    if not (isinstance(num_envs, int) and num_envs >= 1):
        raise ValueError(f"num_envs={num_envs!r} must be a positive integer")
    if not (isinstance(steps, int) and steps >= 1):
        raise ValueError(f"num_steps={steps!r} must be a positive integer")
    leaves = jax.tree.leaves(policy)
    if len(leaves) == 1 and leaves[0] is policy:  # an opaque callable: static, in the treedef
        policy = Partial(policy)
    return _record(env, params, policy, key, num_envs, steps)


# ------------------------------------------------------------------------------ distributions
def _window(x: np.ndarray, start: int = 0, stop: int | None = None) -> np.ndarray:
    """Steps ``[start, stop)`` of an ``[E, T, ...]`` array."""
    return np.asarray(x)[:, start:stop]


def distribution(values: np.ndarray, edges: Sequence[float] | np.ndarray,
                 mask: np.ndarray | None = None,
                 quantiles: Sequence[float] = QUANTILES) -> dict[str, Any]:
    """Histogram with fixed bin edges, quantiles and mean of ``values`` (any shape, any unit).

    Args:
        values: samples; those where ``mask`` is False are left out.
        edges: increasing bin edges ``[B + 1]``; bins are ``[e_k, e_{k+1})``, the last one closed.
        mask: optional bool array broadcastable to ``values``.
        quantiles: levels in ``[0, 1]``.

    Returns:
        ``{"edges" [B+1], "counts" int [B], "underflow", "overflow" (samples below the first /
        above the last edge), "n" (samples kept; counts + underflow + overflow sum to it),
        "quantile_levels", "quantiles", "mean"}`` in the unit of ``values`` (NaN quantiles and
        mean when no sample is kept).
    """
    values = np.asarray(values, np.float64)
    if mask is not None:
        values = values[np.broadcast_to(np.asarray(mask, bool), values.shape)]
    values = values.ravel()
    edges = np.asarray(edges, np.float64)
    counts, _ = np.histogram(values, edges)
    empty = values.size == 0
    return {
        "edges": edges, "counts": counts,
        "underflow": int(np.sum(values < edges[0])), "overflow": int(np.sum(values > edges[-1])),
        "n": int(values.size), "quantile_levels": np.asarray(quantiles, np.float64),
        "quantiles": np.full(len(quantiles), np.nan) if empty else np.quantile(values, quantiles),
        "mean": math.nan if empty else float(values.mean()),
    }


def distance_distribution(record: Mapping[str, Any], start: int = 0, stop: int | None = None,
                          edges: Sequence[float] | np.ndarray = DISTANCE_EDGES) -> dict[str, Any]:
    """Fig. 4-5 analogue: :func:`distribution` of AUV-target distances in m of live AUVs over
    steps ``[start, stop)`` (e.g. ``start`` = a settling time) of all episodes of a record.
    Call it per scenario (one record each)."""
    return distribution(_window(record["distance"], start, stop), edges,
                        _window(record["alive"], start, stop))


def velocity_distribution(record: Mapping[str, Any], start: int = 0, stop: int | None = None,
                          edges: Sequence[float] | np.ndarray = VELOCITY_EDGES) -> dict[str, Any]:
    """Fig. 6-7 analogue: :func:`distribution` of AUV-target velocity differences in m/s of live
    AUVs over steps ``[start, stop)`` of all episodes of a record."""
    return distribution(_window(record["velocity_difference"], start, stop), edges,
                        _window(record["alive"], start, stop))


# ------------------------------------------------------------------------------ consistency
def formation_consistency(actions: np.ndarray, assignment: np.ndarray, alive: np.ndarray,
                          num_targets: int, size: int | None = None) -> dict[str, Any]:
    """Intra-formation strategy consistency (Tables 3-4), as fractions of formation-steps.

    A formation at a step is the set of live AUVs sharing an assignment; with ``k`` members and
    ``c`` distinct actions among them it is *all alike* (``c = 1``), *all different* (``c = k``)
    or *partly alike* (otherwise; for ``k = 3`` exactly the paper's "two alike"). Formations of
    fewer than two live members have no consistency and are excluded (a formation of two is
    either all alike or all different).

    Args:
        actions: int ``[..., N]`` (e.g. ``[E, T, N]``) actions.
        assignment: int ``[..., N]`` target index of each AUV, same shape.
        alive: bool ``[..., N]``; dead AUVs are not members.
        num_targets: ``M``, assignment values are in ``[0, M)``.
        size: count only formations of exactly this many live members, ``>= 2`` (``None``: all
            formations of two or more).

    Returns:
        ``{"all_alike", "partly_alike", "all_different"}`` fractions (sum 1), ``"largest_group"``
        ``[N + 1]`` float, the fraction of formation-steps whose largest same-action group has
        ``g`` members (index ``g``; 0 and 1 would be "no group", so index 1 = all different),
        and ``"formation_steps"`` (int, the denominator). Fractions are NaN when no formation
        qualifies.
    """
    if size is not None and size < 2:
        raise ValueError(f"size={size!r} must be >= 2 (smaller formations have no consistency)")
    actions = np.asarray(actions)
    n = actions.shape[-1]
    member = (np.asarray(assignment)[..., None, :] == np.arange(num_targets)[:, None]) \
        & np.asarray(alive, bool)[..., None, :]  # [..., M, N]
    chosen = actions[..., None, :, None] == np.arange(NUM_ACTIONS)  # [..., 1, N, A]
    counts = (member[..., None] & chosen).sum(axis=-2).reshape(-1, NUM_ACTIONS)
    k = counts.sum(-1)  # live members of each formation-step
    keep = k >= 2 if size is None else k == size
    counts, k = counts[keep], k[keep]
    distinct = (counts > 0).sum(-1)
    largest = counts.max(-1) if counts.size else np.zeros(0, int)
    total = int(k.size)

    def frac(x: np.ndarray) -> float:
        return float(np.sum(x) / total) if total else math.nan

    return {
        "all_alike": frac(distinct == 1),
        "partly_alike": frac((distinct > 1) & (distinct < k)),
        "all_different": frac(distinct == k),
        "largest_group": (np.bincount(largest, minlength=n + 1) / total if total
                          else np.full(n + 1, np.nan)),
        "formation_steps": total,
    }


# ------------------------------------------------------------------------------ energy
def system_energy(energy: np.ndarray) -> np.ndarray:
    """Remaining system energy in J, the sum over AUVs: ``[..., N] -> [...]`` (e.g. ``[E, T]``)."""
    return np.asarray(energy, np.float64).sum(-1)


def energy_use(energy: np.ndarray, initial_energy: np.ndarray) -> np.ndarray:
    """Per-step system energy use in J, ``[E, T]``, from ``energy [E, T, N]`` (remaining after
    each step) and ``initial_energy [E, N]`` (at reset); sums to the episode's total use."""
    totals = np.concatenate([system_energy(initial_energy)[:, None], system_energy(energy)], 1)
    return -np.diff(totals, axis=1)


# ------------------------------------------------------------------------------ summary
def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def summarise(record: Mapping[str, Any], params: EnvParams, settle_steps: int | None = None,
              tolerance: float = TRACKING_TOLERANCE) -> dict[str, float | int | None]:
    """The episode metrics of a record as JSON-friendly numbers (``None`` where undefined).

    Window metrics use steps ``[settle_steps, T)``; ``settle_steps`` defaults to ``T // 2`` (the
    AUVs start ~1 km away and need about half of a default episode to arrive). Dead AUVs are
    left out.

    Keys: ``num_envs``, ``num_steps``, ``settle_steps``;
    ``distance_start_m`` (mean at reset), ``distance_final_m`` (mean at the last step),
    ``distance_mean_m``, ``distance_median_m``, ``distance_error_mean_m`` (mean ``|d - d_be|``)
    over the window; ``tracking_accuracy`` (the steady-state accuracy: window,
    :func:`tracking_accuracy`) and ``tracking_tolerance_m``; ``tracking_accuracy_after_arrival``
    (from each AUV's arrival within :data:`ARRIVAL_RADIUS`, :func:`accuracy_after_arrival`);
    ``arrival_step_mean`` (over AUVs that arrive) and
    ``arrived_fraction`` (:func:`arrival_steps`); ``distance_error_median_m`` and
    ``distance_error_p90_m`` (``|d - d_be|`` over the window); ``velocity_difference_mean_ms``, ``velocity_difference_median_ms``
    (window); ``consistency_all_alike``, ``consistency_partly_alike``,
    ``consistency_all_different``, ``formation_steps`` (window, all formations of >= 2 live
    AUVs, :func:`formation_consistency`); ``energy_final_fraction`` (remaining system energy at
    the end over that at reset, mean over episodes), ``energy_use_per_step_j`` (mean system use
    per step over the whole episode); ``return_mean`` (episode return per AUV, mean).
    """
    rec = {name: np.asarray(value) for name, value in record.items()}
    num_envs, num_steps, num_agents = rec["distance"].shape
    start = num_steps // 2 if settle_steps is None else settle_steps
    alive = _window(rec["alive"], start)
    distance = _window(rec["distance"], start)[alive]
    velocity = _window(rec["velocity_difference"], start)[alive]
    preset = float(np.asarray(params.best_track_distance))
    consistency = formation_consistency(_window(rec["actions"], start),
                                        _window(rec["assignment"], start), alive,
                                        rec["target_pos"].shape[2])
    scores = steady_state(rec["distance"], rec["alive"], preset, start, tolerance)
    energy = system_energy(rec["energy"][:, -1]) / system_energy(rec["initial_energy"])

    def mean(x: np.ndarray) -> float:
        return float(np.mean(x)) if x.size else math.nan

    def median(x: np.ndarray) -> float:
        return float(np.median(x)) if x.size else math.nan

    summary = {
        "distance_start_m": mean(rec["initial_distance"]),
        "distance_final_m": scores["final_distance"],
        "distance_mean_m": mean(distance),
        "distance_median_m": median(distance),
        "distance_error_mean_m": scores["error"],
        "tracking_accuracy": scores["accuracy"],
        "tracking_tolerance_m": tolerance * POSITION_SCALE,
        "tracking_accuracy_after_arrival": accuracy_after_arrival(
            rec["distance"], rec["alive"], preset, tolerance),
        "arrival_step_mean": scores["arrival"],
        "arrived_fraction": scores["arrived_fraction"],
        "distance_error_median_m": median(np.abs(distance - preset)),
        "distance_error_p90_m": (float(np.quantile(np.abs(distance - preset), 0.9))
                                 if distance.size else math.nan),
        "velocity_difference_mean_ms": mean(velocity),
        "velocity_difference_median_ms": median(velocity),
        "consistency_all_alike": consistency["all_alike"],
        "consistency_partly_alike": consistency["partly_alike"],
        "consistency_all_different": consistency["all_different"],
        "energy_final_fraction": mean(energy),
        "energy_use_per_step_j": mean(energy_use(rec["energy"], rec["initial_energy"])),
        "return_mean": mean(rec["reward"].sum(1)),
    }
    return {"num_envs": int(num_envs), "num_steps": int(num_steps), "settle_steps": int(start),
            "num_agents": int(num_agents), "formation_steps": consistency["formation_steps"],
            **{name: _finite_or_none(value) for name, value in summary.items()}}


# ------------------------------------------------------------------------------ summaries
def jsonable(tree: Any) -> Any:
    """numpy arrays and scalars -> lists and floats (NaN -> None), recursively."""
    if isinstance(tree, Mapping):
        return {k: jsonable(v) for k, v in tree.items()}
    if isinstance(tree, np.ndarray | list | tuple):
        return [jsonable(v) for v in np.asarray(tree).tolist()] if np.ndim(tree) else \
            jsonable(np.asarray(tree).item())
    if isinstance(tree, float | np.floating):
        return _finite_or_none(float(tree))
    if isinstance(tree, np.integer):
        return int(tree)
    return tree


def policy_summary(records: list[dict[str, np.ndarray]], params: EnvParams,
                    settle_steps: int | None) -> dict[str, Any]:
    """Per-record summaries, their mean over records, pooled distributions, the energy curve
    and the consistency of three-AUV formations (Tables 3-4)."""
    members = [summarise(r, params, settle_steps) for r in records]
    pooled = {name: np.concatenate([r[name] for r in records]) for name in records[0]}
    start = members[0]["settle_steps"]
    window = {name: _window(pooled[name], start) for name in ("actions", "assignment", "alive")}
    initial = system_energy(pooled["initial_energy"])[:, None]
    return {
        "members": members,
        "mean": {k: float(np.mean([m[k] for m in members if m[k] is not None]))
                 if any(m[k] is not None for m in members) else None for k in members[0]},
        "distance": distance_distribution(pooled, start),
        "velocity_difference": velocity_distribution(pooled, start),
        "energy_fraction_curve": (system_energy(pooled["energy"]) / initial).mean(0),
        "consistency_size3": formation_consistency(window["actions"], window["assignment"],
                                                   window["alive"],
                                                   pooled["target_pos"].shape[2], size=3),
    }


def episodes_table(out: Mapping[str, Any]) -> str:
    """:func:`jaxauv.training.run_dir.evaluate_run`'s ``episodes.json`` as a fixed-width table:
    one row per policy, the mean over members of each metric."""
    columns = (("accuracy", "tracking_accuracy", ".3f"),
               ("from arrival", "tracking_accuracy_after_arrival", ".3f"),
               ("arrival step", "arrival_step_mean", ".0f"),
               ("|d-80| m", "distance_error_mean_m", ".1f"), ("dist m", "distance_mean_m", ".1f"),
               ("dv m/s", "velocity_difference_mean_ms", ".2f"),
               ("alike", "consistency_all_alike", ".2f"),
               ("energy left", "energy_final_fraction", ".3f"))
    rows = [("policy", *(label for label, _, _ in columns))]
    for name in ("learned", "scripted", "random"):
        if name in out:
            m = out[name]["mean"]
            rows.append((name, *("n/a" if m[key] is None else f"{m[key]:{fmt}}"
                                 for _, key, fmt in columns)))
    head = (f"{out['algo']} {out['scenario']} current={'on' if out['current'] else 'off'}: "
            f"{out['num_envs']} episodes per seed, window from step "
            f"{out['learned']['members'][0]['settle_steps']}")
    return "\n".join([head, *(" ".join(f"{cell:>12}" for cell in row) for row in rows)])
