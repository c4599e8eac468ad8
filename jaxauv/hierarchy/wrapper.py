"""The HSARL wrapper around the tracking task: beacon rounds, dispatches, failures and the
observations its AUVs act on (the protocol is described in :mod:`jaxauv.hierarchy`)."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxauv.env.checks import fail, is_int
from jaxauv.env.interface import Wrapper, stack_name
from jaxauv.env.tracking import TrackingEnv
from jaxauv.env.types import EnvParams, EnvState
from jaxauv.hierarchy.link import (
    ASSIGN_BYTES,
    DISPATCH,
    HEADER_BYTES,
    RECORD_BYTES,
    SYN,
    TARGET_BYTES,
    UNKNOWN,
    HSARLState,
    TargetView,
    empty_link,
    exclusive_cumsum,
    merge,
    merge_newest,
    post,
    status,
    transmission_time,
    transmit,
)
from jaxauv.hierarchy.params import NEVER_STEP, HSARLConfig, HSARLParams, LinkParams, fault_steps
from jaxauv.hierarchy.planning import (
    augment_observations,
    coverage,
    critic_mask,
    elect_hosts,
    gc_belief,
    reassign,
    silent_hosts,
    sonar_estimates,
)

# --- The wrapper ------------------------------------------------------------------------------------


class HSARLWrapper(Wrapper):
    """The tracking environment run under HSARL: faults, beacon rounds, re-plans, stale views.

    ``reset(key, params) -> (obs [N, obs_dim], (env_state, hsarl_state))``;
    ``step(key, state, actions, params) -> (obs, state, reward [N], done, info)``, with
    ``obs_dim = env.obs_dim + 4 M`` (see :func:`augment_observations`). ``params`` is
    :class:`HSARLParams` or a bare :class:`EnvParams` (then the wrapper's ``link`` and no random
    faults). The assignment each AUV acts on (``env_state.assignment``, used by the reward) is the
    one it last received. Pure, jittable and vmappable. It wraps a :class:`TrackingEnv` directly
    (it reads and writes the env state) and goes under the other wrappers: auto-reset, logging
    and :class:`jaxauv.env.wrappers.VecEnv`, with or without shared currents. Its static
    configuration is ``hsarl_config``; ``env_config`` stays the tracking task's.

    ``info`` adds (this step): ``messages_sent``, ``messages_delivered``, ``messages_lost``,
    ``bytes_sent``, ``gc_staleness_mean`` / ``gc_staleness_max`` (s, the GC's records of alive
    AUVs), ``lc_staleness_mean`` / ``lc_staleness_max`` (s, each alive AUV's record at its LC),
    ``num_alive``, ``coverage`` (every target held by an alive AUV), ``replanned``, ``plan``
    (the GC's), ``lc_hosts``, ``critic_mask`` ``[N, N]``.
    """

    supports_shared_current = True

    def __init__(self, env: TrackingEnv, config: HSARLConfig = HSARLConfig(),
                 link: LinkParams | None = None):
        if not isinstance(env, TrackingEnv):
            raise ValueError(f"HSARLWrapper wraps a TrackingEnv directly (it reads the env "
                             f"state), got {stack_name(env)}: put the other wrappers around it")
        super().__init__(env)
        config.validate()
        if config.max_failures > env.num_agents:
            fail("HSARLConfig", "max_failures", config.max_failures,
                  f"must be <= num_agents={env.num_agents}")
        self.hsarl_config = config
        self.link = (link if link is not None else LinkParams()).validate()
        self.obs_dim = env.obs_dim + 4 * env.num_targets
        self.layout = env.layout  # its blocks keep their offsets; the augmentation follows them

    def __repr__(self) -> str:
        return f"HSARLWrapper({self.env!r}, {self.hsarl_config})"

    def env_params(self, params: HSARLParams | EnvParams) -> EnvParams:
        return self._split(params)[0]

    def default_params(self, env_params: EnvParams, link: LinkParams | None = None,
                       fault_schedule: Any = (), fault_hazard: float = 0.0,
                       num_failures: int = 0,
                       failure_window: tuple[int, int] | None = None) -> HSARLParams:
        """Validated ``HSARLParams``: the env's, ``link`` (default: the wrapper's), scheduled
        failures ``((auv, step), ...)``, a random-failure hazard, and ``num_failures`` AUVs
        drawn per episode to fail at a step drawn from ``failure_window`` (default: the middle
        two thirds of the episode, ``[T/6, 5T/6)``)."""
        steps = fault_steps(self.num_agents, fault_schedule)
        scheduled = int(np.sum(steps != NEVER_STEP))
        if scheduled + self.hsarl_config.max_failures > self.num_agents:
            fail("HSARLConfig", "max_failures", self.hsarl_config.max_failures,
                  f"with {scheduled} scheduled failure(s) at most "
                  f"{self.num_agents - scheduled} (num_agents={self.num_agents})")
        if not is_int(num_failures) or not 0 <= num_failures < self.num_agents:
            fail("HSARLParams", "num_failures", num_failures,
                  f"must be an integer in [0, num_agents={self.num_agents}) (one AUV survives)")
        if failure_window is None:
            length = self.env.env_config.episode_length
            failure_window = (length // 6, max(5 * length // 6, length // 6 + 1))
        return HSARLParams(env=env_params, fault_step=jnp.asarray(steps),
                           link=self.link if link is None else link,
                           fault_hazard=jnp.float32(fault_hazard),
                           num_failures=jnp.int32(num_failures),
                           failure_window=jnp.asarray(failure_window, jnp.int32)).validate()

    def _split(self, params: HSARLParams | EnvParams):
        if isinstance(params, HSARLParams):
            return params.env, params.link, params.fault_hazard, params.fault_step
        never = jnp.full((self.num_agents,), NEVER_STEP, jnp.int32)
        return params, self.link, jnp.float32(0.0), never

    # ---------------------------------------------------------------------------------- reset
    def reset(self, key: jax.Array, params: HSARLParams | EnvParams):
        """Start an episode with synchronised views (the launch handshake)."""
        return self._start(self.env.reset(key, self.env_params(params)), key, params)

    def reset_in_current(self, key: jax.Array, params: HSARLParams | EnvParams, current):
        return self._start(self.env.reset_in_current(key, self.env_params(params), current), key,
                           params)

    def _draw_failures(self, key: jax.Array, params: HSARLParams | EnvParams) -> jax.Array:
        """int32 ``[N]``: this episode's failure step per AUV (``params.num_failures`` AUVs)."""
        never = jnp.full((self.num_agents,), NEVER_STEP, jnp.int32)
        if not isinstance(params, HSARLParams):
            return never
        # its own stream: the wrapped env sees the same reset key as without HSARL
        k_who, k_when = jax.random.split(jax.random.fold_in(key, 0x4641494C))
        rank = jnp.argsort(jnp.argsort(jax.random.uniform(k_who, (self.num_agents,))))
        low, high = params.failure_window[0], params.failure_window[1]
        when = jax.random.randint(k_when, (self.num_agents,), low, high, jnp.int32)
        return jnp.where(rank < params.num_failures, when, never)

    def _start(self, env_start, key, params):
        obs, es = env_start
        n, m = self.num_agents, self.num_targets
        zero_n = jnp.zeros((n,), jnp.int32)
        records = status(es, zero_n, 0.0, 0.0)
        targets = TargetView(pos=es.target_pos, vel=es.target_vel,
                             stamp=jnp.zeros((m,), jnp.float32))
        all_alive = jnp.ones((n,), bool)
        hosts = elect_hosts(es.assignment, all_alive, es.energy, jnp.zeros((m,), jnp.int32))
        detected, estimates = sonar_estimates(obs, es, self.env.layout)
        knowledge = merge(jax.tree.map(lambda x: jnp.broadcast_to(x, (n,) + x.shape), targets),
                          estimates, detected)
        broadcast_m = lambda x: jnp.broadcast_to(x, (m,) + x.shape)  # noqa: E731
        hs = HSARLState(
            gc_records=records, gc_targets=targets, gc_plan=es.assignment, gc_hosts=hosts,
            gc_version=jnp.zeros((), jnp.int32), plan_alive=all_alive,
            gc_missed=jnp.zeros((m,), jnp.int32),
            gc_dead_at=jnp.full((n,), UNKNOWN, jnp.float32), role_acked=jnp.zeros((m,), jnp.int32),
            role_records=jax.tree.map(broadcast_m, records),
            role_targets=jax.tree.map(broadcast_m, targets),
            role_plan=broadcast_m(es.assignment), role_version=jnp.zeros((m,), jnp.int32),
            role_missed=jnp.zeros((m, n), jnp.int32), lc_host=hosts, auv_targets=knowledge,
            auv_version=zero_n, own_detected=detected,
            link_a=empty_link((m,), n, n, m), link_b=empty_link((m, n), 0, 1, m),
            link_c=empty_link((m, n), 1, 0, m), link_d=empty_link((m,), n, 0, m),
            failures=jnp.zeros((), jnp.int32), fail_at=self._draw_failures(key, params))
        obs = augment_observations(obs, es.auv_pos, knowledge, 0.0, self.hsarl_config.age_scale)
        return obs, (es, hs)

    # ----------------------------------------------------------------------------------- step
    def step(self, key: jax.Array, state: tuple[EnvState, HSARLState], actions: jax.Array,
             params: HSARLParams | EnvParams):
        """One decision step: faults at ``t``, the channel over ``[t, t + dt)``, physics, views."""
        return self._step(key, state, actions, params, self.env.step)

    def step_in_current(self, key: jax.Array, state: tuple[EnvState, HSARLState],
                        actions: jax.Array, params: HSARLParams | EnvParams, next_current):
        def env_step(k, es, a, p):
            return self.env.step_in_current(k, es, a, p, next_current)
        return self._step(key, state, actions, params, env_step)

    def _step(self, key, state, actions, params, env_step):
        env_params, link, hazard, fault_step = self._split(params)
        es, hs = state
        k_fault, k_comm, k_env = jax.random.split(key, 3)
        dt = self.env.env_config.decision_dt
        t = es.step.astype(jnp.float32) * dt
        es, hs = self._apply_faults(k_fault, es, hs, hazard, fault_step)
        es, hs, comm = self._communicate(k_comm, es, hs, link, t, t + dt)
        obs, es, reward, done, info = env_step(k_env, es, actions, env_params)
        hs = self._observe(hs, es, obs, t + dt)
        obs = augment_observations(obs, es.auv_pos, hs.auv_targets, t + dt,
                                   self.hsarl_config.age_scale)
        info = {**info, **comm, **self._view_metrics(es, hs, t + dt),
                "critic_mask": critic_mask(jnp.where(es.alive, es.assignment, -1),
                                           self.hsarl_config.critic_scope)}
        return obs, (es, hs), reward, done, info

    def _apply_faults(self, key, es: EnvState, hs: HSARLState, hazard, fault_step):
        """Scheduled and drawn failures at their step, then hazard ones up to ``max_failures``."""
        scheduled = es.step >= jnp.minimum(fault_step, hs.fail_at)
        alive = es.alive & ~scheduled
        candidates = alive & (jax.random.uniform(key, alive.shape) < hazard)
        room = self.hsarl_config.max_failures - hs.failures
        random_fail = candidates & (jnp.cumsum(candidates) <= room)
        return (es.replace(alive=alive & ~random_fail),
                hs.replace(failures=hs.failures + jnp.sum(random_fail, dtype=jnp.int32)))

    def _gc_round(self, key, es: EnvState, hs: HSARLState, link: LinkParams, t):
        """Beacon round start: re-plan if the believed-alive set changed, then SYN / DISPATCH."""
        n, m = self.num_agents, self.num_targets
        timeout = self.hsarl_config.failure_timeout
        # Date the verdict on a silent host: after a re-plan it is no longer polled as a host, and
        # only a status newer than the verdict (a reply via an LC) may revive it.
        hs = hs.replace(gc_dead_at=jnp.where(silent_hosts(hs, timeout), t, hs.gc_dead_at))
        belief = gc_belief(hs, timeout)

        def replan(hs):
            plan = reassign(self.env.env_config.assignment, hs.gc_records, hs.gc_targets, es,
                            belief, hs.gc_plan)
            hosts = elect_hosts(plan, belief, hs.gc_records.energy, hs.gc_hosts)
            # A new host has not been asked anything yet: restart its silence count.
            return hs.replace(gc_plan=plan, gc_hosts=hosts, gc_version=hs.gc_version + 1,
                              plan_alive=belief,
                              gc_missed=jnp.where(hosts == hs.gc_hosts, hs.gc_missed, 0))

        replanned = jnp.any(belief != hs.plan_alive)
        hs = jax.lax.cond(replanned, replan, lambda h: h, hs)
        dispatch = hs.role_acked != hs.gc_version
        members = hs.gc_plan[None] == jnp.arange(m)[:, None]  # [M, N]
        size = jnp.where(dispatch,
                         HEADER_BYTES + ASSIGN_BYTES * (n + m)
                         + RECORD_BYTES * jnp.sum(members, axis=1) + TARGET_BYTES * m,
                         HEADER_BYTES + TARGET_BYTES * m)
        send = t + exclusive_cumsum(transmission_time(size, link))  # one burst from the GC
        dest = hs.gc_hosts
        in_flight, arrival, stats = transmit(key, link, jnp.ones((m,), bool), send,
                                             jnp.broadcast_to(link.gc_pos, (m, 3)),
                                             es.auv_pos[dest], size)
        records = jax.tree.map(lambda x: jnp.broadcast_to(x, (m,) + x.shape), hs.gc_records)
        records = records.replace(stamp=jnp.where(members, records.stamp, UNKNOWN))
        targets = jax.tree.map(lambda x: jnp.broadcast_to(x, (m,) + x.shape), hs.gc_targets)
        link_a = post(hs.link_a, in_flight, arrival, kind=jnp.where(dispatch, DISPATCH, SYN),
                       auv=dest, version=jnp.full((m,), hs.gc_version),
                       plan=jnp.broadcast_to(hs.gc_plan, (m, n)), records=records,
                       targets=targets)
        hs = hs.replace(link_a=link_a, gc_missed=hs.gc_missed + 1)
        return hs, stats, replanned

    def _communicate(self, key, es: EnvState, hs: HSARLState, link: LinkParams, t, t_end):
        """Beacon traffic over ``[t, t_end)``: stages A (GC->LC), B (LC->members), C, D."""
        n, m = self.num_agents, self.num_targets
        k_a, k_b, k_c, k_d = jax.random.split(key, 4)
        roles = jnp.arange(m)
        auvs = jnp.arange(n)
        stats = jnp.zeros(3, jnp.float32)  # sent, lost, bytes
        delivered = jnp.zeros((), jnp.float32)
        lost_dead = jnp.zeros((), jnp.float32)

        def no_round(hs):
            return hs, jnp.zeros(3, jnp.float32), jnp.asarray(False)

        round_due = es.step % self.hsarl_config.beacon_interval == 0
        hs, round_stats, replanned = jax.lax.cond(
            round_due, lambda h: self._gc_round(k_a, es, h, link, t), no_round, hs)
        stats = stats + round_stats

        # Stage A delivery at the LC hosts: adopt dispatches, then reply to the GC (D) and beacon
        # the members (B) in one burst.
        a = hs.link_a
        due = a.arrival < t_end
        got = due & es.alive[a.auv]
        delivered += jnp.sum(got)
        lost_dead += jnp.sum(due & ~got)
        dispatched = got & (a.kind == DISPATCH)
        role_plan = jnp.where(dispatched[:, None], a.plan, hs.role_plan)
        hs = hs.replace(
            lc_host=jnp.where(got, a.auv, hs.lc_host), role_plan=role_plan,
            role_version=jnp.where(dispatched, a.version, hs.role_version),
            role_records=merge(hs.role_records, a.records, dispatched[:, None]),
            role_targets=merge(hs.role_targets, a.targets, got[:, None]),
            link_a=a.replace(arrival=jnp.where(due, jnp.inf, a.arrival)))
        es, hs = self._hosts_adopt(es, hs)
        hs, st_d, tx_d = self._send_d(k_d, es, hs, link, got, a.arrival)
        members = (role_plan == roles[:, None]) & (auvs[None] != hs.lc_host[:, None])
        hs, st_b = self._send_b(k_b, es, hs, link, got[:, None] & members,
                                a.arrival[:, None] + tx_d[:, None])
        stats = stats + st_d + st_b

        # Stage B delivery at the members: adopt the newest dispatch, learn targets, reply (C).
        b = hs.link_b
        due = b.arrival < t_end
        got = due & es.alive[None]
        delivered += jnp.sum(got)
        lost_dead += jnp.sum(due & ~got)
        version = jnp.where(got & (b.kind == DISPATCH), b.version, -1)
        newest = jnp.argmax(version, axis=0)
        adopt = jnp.max(version, axis=0) > hs.auv_version
        es = es.replace(assignment=jnp.where(adopt, b.plan[newest, auvs, 0], es.assignment))
        hs = hs.replace(auv_version=jnp.where(adopt, jnp.max(version, axis=0), hs.auv_version),
                        auv_targets=merge_newest(hs.auv_targets, b.targets, got[..., None], 0),
                        link_b=b.replace(arrival=jnp.where(due, jnp.inf, b.arrival)))
        hs, st_c = self._send_c(k_c, es, hs, link, got, b.arrival, t)
        stats = stats + st_c

        # Stage C delivery at the LC hosts: member records and their detections.
        c = hs.link_c
        due = c.arrival < t_end
        got = due & es.alive[hs.lc_host][:, None]
        delivered += jnp.sum(got)
        lost_dead += jnp.sum(due & ~got)
        hs = hs.replace(
            role_records=merge(hs.role_records, jax.tree.map(lambda x: x[:, :, 0], c.records),
                               got),
            role_targets=merge_newest(hs.role_targets, c.targets, got[..., None], 1),
            role_missed=jnp.where(got, 0, hs.role_missed),
            link_c=c.replace(arrival=jnp.where(due, jnp.inf, c.arrival)))

        # Stage D delivery at the GC (always alive): local views, plan acknowledgements.
        d = hs.link_d
        got = d.arrival < t_end
        delivered += jnp.sum(got)
        hs = hs.replace(
            gc_records=merge_newest(hs.gc_records, d.records, got[:, None], 0),
            gc_targets=merge_newest(hs.gc_targets, d.targets, got[:, None], 0),
            role_acked=jnp.where(got, d.version, hs.role_acked),
            gc_missed=jnp.where(got & (d.auv == hs.gc_hosts), 0, hs.gc_missed),
            link_d=d.replace(arrival=jnp.where(got, jnp.inf, d.arrival)))
        comm = {"messages_sent": stats[0].astype(jnp.int32),
                "messages_lost": (stats[1] + lost_dead).astype(jnp.int32),
                "messages_delivered": delivered.astype(jnp.int32),
                "bytes_sent": stats[2], "replanned": replanned,
                "plan": hs.gc_plan, "lc_hosts": hs.lc_host}
        return es, hs, comm

    def _hosts_adopt(self, es: EnvState, hs: HSARLState):
        """An LC host takes its own target from its role's plan when that plan is newer."""
        n = self.num_agents
        hosted = (hs.lc_host[:, None] == jnp.arange(n)[None]) & es.alive[hs.lc_host][:, None]
        version = jnp.where(hosted, hs.role_version[:, None], -1)  # [M, N]
        role = jnp.argmax(version, axis=0)
        adopt = jnp.max(version, axis=0) > hs.auv_version
        own = hs.role_plan[role, jnp.arange(n)]
        return (es.replace(assignment=jnp.where(adopt, own, es.assignment)),
                hs.replace(auv_version=jnp.where(adopt, jnp.max(version, axis=0),
                                                 hs.auv_version)))

    def _send_d(self, key, es, hs: HSARLState, link, trigger, when):
        """LC -> GC replies with the local view (member records carry the LC's belief)."""
        m = self.num_targets
        members = hs.role_plan == jnp.arange(m)[:, None]
        belief = hs.role_records.alive & (hs.role_missed < self.hsarl_config.failure_timeout)
        records = hs.role_records.replace(
            alive=belief, stamp=jnp.where(members, hs.role_records.stamp, UNKNOWN))
        size = HEADER_BYTES + RECORD_BYTES * jnp.sum(members, axis=1) + TARGET_BYTES * m
        host = hs.lc_host
        in_flight, arrival, stats = transmit(key, link, trigger, when, es.auv_pos[host],
                                             jnp.broadcast_to(link.gc_pos, (m, 3)), size)
        link_d = post(hs.link_d, in_flight, arrival, auv=host, version=hs.role_version,
                       records=records, targets=hs.role_targets)
        return hs.replace(link_d=link_d), stats, jnp.where(trigger, transmission_time(size, link),
                                                           0.0)

    def _send_b(self, key, es, hs: HSARLState, link, mask, start):
        """LC -> member SYN (with the LC's target estimates) or DISPATCH (plus its target)."""
        n, m = self.num_agents, self.num_targets
        dispatch = hs.role_records.version < hs.role_version[:, None]  # member reported older
        size = HEADER_BYTES + TARGET_BYTES * m + jnp.where(dispatch, ASSIGN_BYTES, 0.0)
        tx = jnp.where(mask, transmission_time(size, link), 0.0)
        send = start + exclusive_cumsum(tx, axis=1)  # members in index order, back to back
        src = jnp.broadcast_to(es.auv_pos[hs.lc_host][:, None], (m, n, 3))
        dst = jnp.broadcast_to(es.auv_pos[None], (m, n, 3))
        in_flight, arrival, stats = transmit(key, link, mask, send, src, dst, size)
        targets = jax.tree.map(lambda x: jnp.broadcast_to(x[:, None], (m, n) + x.shape[1:]),
                               hs.role_targets)
        link_b = post(hs.link_b, in_flight, arrival, kind=jnp.where(dispatch, DISPATCH, SYN),
                       auv=jnp.broadcast_to(jnp.arange(n)[None], (m, n)),
                       version=jnp.broadcast_to(hs.role_version[:, None], (m, n)),
                       plan=hs.role_plan[..., None], targets=targets)
        return hs.replace(link_b=link_b, role_missed=hs.role_missed + mask), stats

    def _send_c(self, key, es, hs: HSARLState, link, trigger, when, t):
        """Member -> LC status replies with current detections, TDMA-slotted by member rank."""
        n, m = self.num_agents, self.num_targets
        members = (hs.role_plan == jnp.arange(m)[:, None]) & (jnp.arange(n)[None]
                                                              != hs.lc_host[:, None])
        rank = exclusive_cumsum(members.astype(jnp.float32), axis=1)
        slot = transmission_time(HEADER_BYTES + RECORD_BYTES + TARGET_BYTES * m, link)
        send = jnp.where(trigger, when + rank * slot, t)  # `when` includes the processing
        records = status(es, hs.auv_version, t, send)  # [M, N]
        detections = hs.auv_targets.replace(
            stamp=jnp.where(hs.own_detected, hs.auv_targets.stamp, UNKNOWN))
        size = HEADER_BYTES + RECORD_BYTES + TARGET_BYTES * jnp.sum(hs.own_detected, axis=1)
        size = jnp.broadcast_to(size[None], (m, n))
        in_flight, arrival, stats = transmit(key, link, trigger, send,
                                             jnp.broadcast_to(es.auv_pos[None], (m, n, 3)),
                                             jnp.broadcast_to(es.auv_pos[hs.lc_host][:, None],
                                                              (m, n, 3)), size)
        link_c = post(hs.link_c, in_flight, arrival,
                       records=jax.tree.map(lambda x: x[:, :, None], records),
                       targets=jax.tree.map(lambda x: jnp.broadcast_to(x[None], (m,) + x.shape),
                                            detections))
        return hs.replace(link_c=link_c), stats

    def _observe(self, hs: HSARLState, es: EnvState, obs, now):
        """After physics: own detections into each AUV's knowledge; LC hosts refresh their view."""
        n, m = self.num_agents, self.num_targets
        detected, estimates = sonar_estimates(obs, es, self.env.layout)
        estimates = estimates.replace(stamp=jnp.full((n, m), now, jnp.float32))
        knowledge = merge(hs.auv_targets, estimates, detected)
        host_alive = es.alive[hs.lc_host]
        is_host = (hs.lc_host[:, None] == jnp.arange(n)[None]) & host_alive[:, None]
        own = jax.tree.map(lambda x: jnp.broadcast_to(x[None], (m,) + x.shape),
                           status(es, hs.auv_version, now, now))
        role_targets = merge(hs.role_targets, jax.tree.map(lambda x: x[hs.lc_host], knowledge),
                             host_alive[:, None])
        # The host knows its role's view: newest over the roles it hosts.
        knowledge = merge_newest(knowledge, jax.tree.map(
            lambda x: jnp.broadcast_to(x[:, None], (m, n) + x.shape[1:]), role_targets),
            jnp.broadcast_to(is_host[..., None], (m, n, m)), 0)
        return hs.replace(role_records=merge(hs.role_records, own, is_host),
                          role_targets=role_targets, auv_targets=knowledge,
                          own_detected=detected)

    def _view_metrics(self, es: EnvState, hs: HSARLState, now) -> dict:
        """Staleness (s) of the views of alive AUVs, alive count, coverage."""
        alive = es.alive
        count = jnp.maximum(jnp.sum(alive), 1)
        gc_age = jnp.where(alive, now - hs.gc_records.stamp, 0.0)
        lc_age = jnp.where(alive, now - hs.role_records.stamp[es.assignment,
                                                             jnp.arange(self.num_agents)], 0.0)
        return {"gc_staleness_mean": jnp.sum(gc_age) / count, "gc_staleness_max": jnp.max(gc_age),
                "lc_staleness_mean": jnp.sum(lc_age) / count, "lc_staleness_max": jnp.max(lc_age),
                "num_alive": jnp.sum(alive, dtype=jnp.int32),
                "coverage": jnp.all(coverage(es.assignment, alive, self.num_targets))}
