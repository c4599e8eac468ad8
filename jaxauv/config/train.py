"""A training run's configuration: :class:`TrainConfig`, the members it sweeps
(:class:`SweepConfig`) and the hierarchy it may train under (:class:`HierarchyConfig`)."""

from __future__ import annotations

import dataclasses
import math

from jaxauv.config.algo import DEFAULT_REWARD_SCALE, TUNABLE_KNOBS, AlgoConfig
from jaxauv.env.checks import check_positive, fail
from jaxauv.env.scenarios import SCENARIOS
from jaxauv.env.types import OBSERVATION_LAYOUTS
from jaxauv.hierarchy import HSARLConfig, LinkParams

#: the layout version of ``TrainConfig.to_dict`` (``config.json``); a change of layout raises it
CONFIG_FORMAT = 1

@dataclasses.dataclass(frozen=True)
class SweepConfig:
    """Members of one vmapped program: ``seeds x len(lr) x len(tau) x`` every knob's values, or
    ``seeds x`` a list of ``configurations``.

    Attributes:
        seeds: independent seeds per configuration.
        seed: the first seed number: members train on seeds ``seed .. seed + seeds - 1``
            (seed ``s`` trains from ``fold_in(PRNGKey(0), s)`` and is evaluated on
            :func:`jaxauv.evaluation.metrics.evaluation_key` of ``s``, whatever else the member varies).
        lr: learning rates to sweep; empty = ``AlgoConfig.lr`` only.
        tau: soft-update coefficients to sweep; empty = ``AlgoConfig.tau`` only.
        knobs: further values to sweep, ``((name, (value, ...)), ...)``: names from the
            algorithm's :data:`TUNABLE_KNOBS` (traced leaves, no recompile per value).
        configurations: instead of the axes above, the configurations to train, each
            ``((name, value), ...)`` over ``lr``, ``tau`` and knobs (a name left out takes the
            ``AlgoConfig`` value): the points a tuning's edge extension adds, which need not
            form a product.
    """

    seeds: int = 1
    seed: int = 0
    lr: tuple[float, ...] = ()
    tau: tuple[float, ...] = ()
    knobs: tuple[tuple[str, tuple[float, ...]], ...] = ()
    configurations: tuple[tuple[tuple[str, float], ...], ...] = ()

    @property
    def num_configurations(self) -> int:
        """Hyperparameter configurations (members per seed)."""
        if self.configurations:
            return len(self.configurations)
        return math.prod([max(len(self.lr), 1), max(len(self.tau), 1),
                          *(len(values) for _, values in self.knobs)])

    @property
    def swept_knobs(self) -> tuple[str, ...]:
        """The knobs (besides lr and tau) whose values the members set, in first-named order."""
        names = [name for name, _ in self.knobs]
        names += [name for point in self.configurations for name, _ in point
                  if name not in ("lr", "tau")]
        return tuple(dict.fromkeys(names))

    def validate(self) -> SweepConfig:
        check_positive("SweepConfig", self, ("seeds",), integer=True)
        if not (isinstance(self.seed, int) and not isinstance(self.seed, bool)
                and self.seed >= 0):
            fail("SweepConfig", "seed", self.seed, "must be an integer >= 0")
        # an axis's values and the listed configurations' values of it, checked alike
        values = {name: (*getattr(self, name), *(v for point in self.configurations
                                                 for n, v in point if n == name))
                  for name in ("lr", "tau")}
        for name in ("lr", "tau"):
            for value in values[name]:
                if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                    fail("SweepConfig", name, values[name], "every value must be > 0")
        if any(t > 1 for t in values["tau"]):
            fail("SweepConfig", "tau", values["tau"], "every value must be in (0, 1]")
        names = [name for name, _ in self.knobs]
        if len(set(names)) != len(names):
            fail("SweepConfig", "knobs", names, "each knob may appear once")
        for name, values in self.knobs:
            if not values or not all(isinstance(v, int | float) and math.isfinite(v)
                                     for v in values):
                fail("SweepConfig", "knobs", (name, values), "needs one or more finite values")
        if self.configurations and (self.lr or self.tau or self.knobs):
            fail("SweepConfig", "configurations", self.configurations,
                 "are given instead of the lr, tau and knobs axes, not beside them")
        for point in self.configurations:
            names = [name for name, _ in point]
            if not names or len(set(names)) != len(names):
                fail("SweepConfig", "configurations", point, "name each value once, at least one")
            if not all(isinstance(v, int | float) and math.isfinite(v) for _, v in point):
                fail("SweepConfig", "configurations", point, "every value must be finite")
        return self


@dataclasses.dataclass(frozen=True)
class HierarchyConfig:
    """Train (and evaluate) under the HSARL hierarchy (paper Sec. IV, :mod:`jaxauv.hierarchy`).

    With ``enabled`` the trained environment is :class:`jaxauv.hierarchy.HSARLWrapper` around the
    tracking task: the USV global controller plans the formations, LC-AUVs relay beacons over a
    lossy acoustic link, AUVs act on the assignment they last received and observe the target
    estimates their LC sent (4 values per target appended to the observation), and AUVs may
    fail. The critic scope (``AlgoConfig.critic_scope``) follows the formation each step held.

    Attributes:
        enabled: run under HSARL (off: the plain tracking task, every AUV knows its target).
        beacon_interval: decision steps between beacon rounds (``HSARLConfig.beacon_interval``).
        link_loss: probability that one acoustic message is lost, in [0, 1]
            (``LinkParams.loss_prob``).
        bit_rate: acoustic modem bit rate in bit/s, > 0 (``LinkParams.bit_rate``).
        failures: AUVs that fail in every episode, drawn at random (0 .. N-1).
        failure_window: ``(low, high)`` decision steps the failure times are drawn from;
            ``None``: the middle two thirds of the episode, ``[T/6, 5T/6)``.
    """

    enabled: bool = False
    beacon_interval: int = HSARLConfig.beacon_interval
    link_loss: float = LinkParams.loss_prob
    bit_rate: float = LinkParams.bit_rate
    failures: int = 0
    failure_window: tuple[int, int] | None = None

    def validate(self, num_agents: int, episode_length: int) -> HierarchyConfig:
        """Raise ``ValueError`` naming a bad field; return ``self``."""
        check_positive("HierarchyConfig", self, ("beacon_interval",), integer=True)
        check_positive("HierarchyConfig", self, ("bit_rate",), integer=False)
        if not (isinstance(self.link_loss, int | float) and 0 <= self.link_loss <= 1):
            fail("HierarchyConfig", "link_loss", self.link_loss, "must be in [0, 1]")
        if not (isinstance(self.failures, int) and not isinstance(self.failures, bool)
                and 0 <= self.failures < num_agents):
            fail("HierarchyConfig", "failures", self.failures,
                  f"must be an integer in [0, {num_agents}) (N = {num_agents} AUVs; one survives)")
        window = self.failure_window
        if window is not None and not (
                len(window) == 2 and all(isinstance(v, int) for v in window)
                and 0 <= window[0] < window[1] <= episode_length):
            fail("HierarchyConfig", "failure_window", window,
                  f"must be None or decision steps (low, high), 0 <= low < high <= "
                  f"episode_length={episode_length}")
        if not self.enabled and (self.failures or window is not None):
            fail("HierarchyConfig", "failures", self.failures,
                  "failures happen under HSARL only: set enabled=True (--hsarl)")
        return self


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """A training run (one program; a sweep vmaps it over its members).

    Attributes:
        algo: :class:`AlgoConfig`.
        sweep: :class:`SweepConfig`.
        scenario: ``"4v2"``, ``"6v3"`` or ``"12v4"``.
        current: ocean current on (the environment's default current model) or off.
        episode_length: decisions per episode (Table 2: 600).
        num_envs: parallel environments per member.
        total_steps: vectorised environment steps per member (transitions = ``total_steps *
            num_envs``).
        update_every: vectorised environment steps per training iteration (Table 2: 2000).
        updates_per_iter: gradient updates (each: D1 critic, D2 critic, actor, targets) per
            iteration, once the buffer holds ``min_buffer`` transitions.
        chunks: the run is cut into this many jitted chunks (progress, checkpoints, resume).
        reshape_weight: weight of the reshaping term (Eq. 29-30): 1 on, 0 off.
        precision_weight: weight of the precision term (not in the paper:
            :func:`jaxauv.env.reward.precision_reward`, a 5 m wide bump at 80 m); 0 = the paper's
            reward.
        observation: the observation layout, ``"egocentric"`` or ``"paper"`` (Sec. III-C as
            written; see :mod:`jaxauv.env.observation`).
        start_distance: ``(low, high)`` horizontal start distance of the AUVs from the targets
            in m (training and evaluation); ``None``: the paper's ~1 km
            (``EnvParams.start_distance_range``, 900-1100 m).
        reward_scale: rewards are multiplied by this before learning (keeps Q targets O(10)).
        eval_envs: environments of the greedy evaluation episode at the end of the run.
        curve_envs: episodes of the learning curve's greedy evaluation after every chunk
            (:mod:`jaxauv.evaluation.curves`): the first ``curve_envs`` of the final evaluation's episodes,
            so the scripted controller's level on them is known; 0 records no curve.
        hsarl: :class:`HierarchyConfig`: train under the HSARL hierarchy (off by default).
        num_currents: with ``current``, the number of distinct ocean realisations the
            ``num_envs`` training environments of a member share (``None``: one per environment;
            otherwise a divisor of ``num_envs``, see :class:`jaxauv.env.VecEnv`). The RANS solver
            then runs ``num_currents`` times per step instead of ``num_envs``; the realisations
            are redrawn every episode. Ignored without current; evaluation always gives every
            environment its own ocean.
    """

    algo: AlgoConfig = dataclasses.field(default_factory=AlgoConfig)
    sweep: SweepConfig = dataclasses.field(default_factory=SweepConfig)
    scenario: str = "4v2"
    current: bool = False
    episode_length: int = 600
    num_envs: int = 1
    total_steps: int = 3_000_000
    update_every: int = 2000
    updates_per_iter: int = 1
    chunks: int = 10
    reshape_weight: float = 1.0
    precision_weight: float = 0.0
    observation: str = "egocentric"
    start_distance: tuple[float, float] | None = None
    reward_scale: float = DEFAULT_REWARD_SCALE
    eval_envs: int = 16
    curve_envs: int = 4
    num_currents: int | None = None
    hsarl: HierarchyConfig = dataclasses.field(default_factory=HierarchyConfig)

    @property
    def num_iterations(self) -> int:
        """Training iterations (each ``update_every`` vectorised steps)."""
        return self.total_steps // self.update_every

    @property
    def iterations_per_chunk(self) -> int:
        return self.num_iterations // self.chunks

    @property
    def num_members(self) -> int:
        return self.sweep.seeds * self.sweep.num_configurations

    def validate(self) -> TrainConfig:
        """Raise ``ValueError`` naming a bad field; return ``self``."""
        self.algo.validate()
        self.sweep.validate()
        swept = [*self.sweep.knobs,
                 *((name, (value,)) for point in self.sweep.configurations
                   for name, value in point if name not in ("lr", "tau"))]
        for name, values in swept:
            if name not in TUNABLE_KNOBS[self.algo.name]:
                fail("SweepConfig", "knobs", name,
                      f"{self.algo.name} sweeps {TUNABLE_KNOBS[self.algo.name]} besides lr, tau")
            for value in values:  # the same bounds as the AlgoConfig field
                dataclasses.replace(self.algo, **{name: value}).validate()
        if self.scenario not in SCENARIOS:
            fail("TrainConfig", "scenario", self.scenario, f"must be one of {sorted(SCENARIOS)}")
        if self.algo.name == "dsbm" and SCENARIOS[self.scenario][0] < 3:
            fail("TrainConfig", "scenario", self.scenario, "DSBM needs at least 3 AUVs")
        check_positive("TrainConfig", self, ("episode_length", "num_envs", "total_steps",
                                        "update_every", "updates_per_iter", "chunks",
                                        "eval_envs"), integer=True)
        check_positive("TrainConfig", self, ("reward_scale",), integer=False)
        if not (isinstance(self.curve_envs, int) and not isinstance(self.curve_envs, bool)
                and 0 <= self.curve_envs <= self.eval_envs):
            fail("TrainConfig", "curve_envs", self.curve_envs,
                  f"must be an integer in [0, eval_envs={self.eval_envs}]")
        if self.num_currents is not None and (
                not isinstance(self.num_currents, int) or isinstance(self.num_currents, bool)
                or self.num_currents < 1 or self.num_envs % self.num_currents):
            fail("TrainConfig", "num_currents", self.num_currents,
                  f"must be None or a positive divisor of num_envs={self.num_envs}")
        if self.update_every > self.total_steps:
            fail("TrainConfig", "update_every", self.update_every,
                  f"must be <= total_steps={self.total_steps}")
        if self.num_iterations % self.chunks:
            fail("TrainConfig", "chunks", self.chunks,
                  f"must divide the number of iterations total_steps // update_every = "
                  f"{self.num_iterations}")
        if self.algo.on_policy and (self.update_every * self.num_envs) % self.algo.num_minibatches:
            fail("TrainConfig", "update_every", self.update_every,
                  f"times num_envs={self.num_envs} (the rollout size) must be divisible by "
                  f"algo.num_minibatches={self.algo.num_minibatches}")
        if not self.algo.on_policy and self.num_envs > self.algo.buffer_size:
            fail("TrainConfig", "num_envs", self.num_envs,
                  f"must be <= algo.buffer_size={self.algo.buffer_size}")
        for name in ("reshape_weight", "precision_weight"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                fail("TrainConfig", name, value, "must be >= 0")
        if self.start_distance is not None and not (
                len(self.start_distance) == 2
                and all(isinstance(v, int | float) and math.isfinite(v) for v in self.start_distance)
                and 0 <= self.start_distance[0] <= self.start_distance[1]):
            fail("TrainConfig", "start_distance", self.start_distance,
                  "must be None or (low, high) in m with 0 <= low <= high")
        if self.observation not in OBSERVATION_LAYOUTS:
            fail("TrainConfig", "observation", self.observation,
                  f"must be one of {OBSERVATION_LAYOUTS}")
        if not isinstance(self.hsarl, HierarchyConfig):
            fail("TrainConfig", "hsarl", self.hsarl, "must be a HierarchyConfig")
        self.hsarl.validate(SCENARIOS[self.scenario][0], self.episode_length)
        return self

    def to_dict(self) -> dict:
        """The config as JSON-able data, with its layout version (``"format"``)."""
        return {**dataclasses.asdict(self), "format": CONFIG_FORMAT}

    @staticmethod
    def from_dict(data: dict) -> TrainConfig:
        """Read :meth:`to_dict`'s data (a run's ``config.json``). Raises ``ValueError`` for
        another layout version than :data:`CONFIG_FORMAT` or an unknown field."""
        data = dict(data)
        version = data.pop("format", None)
        if version != CONFIG_FORMAT:
            raise ValueError(f"config format {version!r} is not supported: this version of "
                             f"jaxauv reads format {CONFIG_FORMAT}")
        sweep = dict(data.pop("sweep"))
        sweep["knobs"] = tuple((name, tuple(values)) for name, values in sweep.get("knobs", ()))
        sweep["configurations"] = tuple(tuple((name, value) for name, value in point)
                                        for point in sweep.get("configurations", ()))
        sweep = SweepConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in sweep.items()})
        if data.get("start_distance") is not None:
            data["start_distance"] = tuple(data["start_distance"])
        hsarl = dict(data.pop("hsarl"))
        if hsarl.get("failure_window") is not None:
            hsarl["failure_window"] = tuple(hsarl["failure_window"])
        try:
            return TrainConfig(algo=AlgoConfig(**data.pop("algo")), sweep=sweep,
                               hsarl=HierarchyConfig(**hsarl), **data)
        except TypeError as error:  # a field this version does not know
            raise ValueError(f"config has a field this version does not know: {error}") from None
