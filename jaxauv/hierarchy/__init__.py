"""HSARL: hierarchical control, the SDN beacon framework and an acoustic link model (paper Sec. IV).

Three layers, as data (N AUVs, M targets, one formation per target):

* **USV-GC**, the global controller: a surface vessel at ``LinkParams.gc_pos`` (default the
  origin, above the targets' start area). It holds the *global view* (a status record of every
  AUV and an estimate of every target, each with a timestamp), computes the formation plan with
  the environment's assignment rule (ASMA, Sec. V-A) and designates one LC-AUV per formation.
* **LC-AUVs**, local controllers: *role* j (the controller of formation j) runs on the host AUV
  ``lc_host[j]``. The GC elects as host the member of formation j with the most remaining battery
  in its view (the paper's LC-AUVs carry "high-performance batteries"), ties to the lower index;
  hosts change only at a re-plan. A role holds the *local view*: records of its members and
  target estimates. (Simplification: the role's memory persists across a host change, as if the
  new host received it with the dispatch.)
* **ET-AUVs** act on their own observations only; what they know of targets their sonar does not
  hear comes from their LC (piggybacked on its beacons), see :func:`augment_observations`.

Beacon framework (Sec. IV-B), every ``beacon_interval`` decision steps:

* Phase 1 (view update): the GC sends SYN to each LC host; on receipt the LC replies to the GC
  with its local view (member records + target estimates), then sends SYN to each member; each
  member replies with its status record (ID, position, velocity, energy, held assignment and
  plan version) and its current sonar detections. The LC's reply is sent before this round's
  member replies arrive, so the global view of members lags the local one by a round (a
  pipelined synchronisation: every reply is triggered by exactly one request).
* Phase 2 (task dispatch): when the set of AUVs the GC believes alive differs from the one its
  plan was made for, it re-plans (a new plan version) and sends DISPATCH (the plan, plus its
  records of the formation's members) instead of SYN; an LC whose members report an older plan
  version sends them DISPATCH (their target) instead of SYN. Replies are the Phase-1 replies, so
  they update the views too, and they acknowledge the version: a dispatch is repeated each round
  until acknowledged (a lost dispatch delays a plan, it does not lose it).
* Failure detection: a failed AUV is silent (it neither sends nor receives). A controller
  presumes a direct subordinate failed after ``failure_timeout`` requests in a row without a
  reply (the GC judges LC hosts, an LC its members; the GC learns of members from its LCs).

Acoustic link (one message): it leaves at ``send`` and arrives at
``send + 8 bytes / bit_rate + distance / sound_speed + processing_delay``; it is lost with
probability ``loss_prob``, when ``distance > max_range`` (at sending) or when the receiver is dead
on arrival. A sender's messages of one burst go back to back (the transmission times add up:
the bandwidth limit), and members' replies to an LC are time-slotted by member rank (TDMA) so
they don't collide. Defaults: ``bit_rate`` 2400 bit/s (mid-frequency acoustic modems deliver
~0.1-15 kbit/s: WHOI Micro-Modem 80-5400 bit/s, Teledyne Benthos ATM-900 140-15360 bit/s,
EvoLogics S2C R 18/34 up to 13.9 kbit/s), ``max_range`` 3500 m (such modems reach 1-6 km;
3.5 km covers the 3 km wide domain), ``sound_speed`` 1500 m/s, ``processing_delay`` 0.1 s,
``loss_prob`` 0.1 (packet error rates of 1-30% are typical at these ranges).
Message sizes (bytes, see the constants below): a header of 8 (source, destination, type,
sequence, plan version, CRC-16), 16 per AUV record, 14 per target estimate, 1 per assignment.

Time model: messages live in fixed-shape in-flight slots (arrival time + payload; ``inf`` = none),
one per directed link: GC->role ``[M]`` (stage A), role->member ``[M, N]`` (B), member->role
``[M, N]`` (C), role->GC ``[M]`` (D); a newer message on a link supersedes one still in flight
there. A wrapper step covers ``[t, t + decision_dt)``: it delivers, in causal order A, B, C, D,
every message arriving before ``t + decision_dt`` (a delivery triggers the replies and forwards
at its arrival time, so a whole chain can complete in one step or spread over several), using the
vehicles' state at ``t`` (records are dead-reckoned to their send time). Views are therefore
stale and, under losses, incomplete. At reset all views are synchronised (the launch handshake,
which also gives the GC the targets' initial positions and every vehicle's specification).

Faults (parameters, so failure scenarios share one compiled program): a schedule of
``(auv, step)`` pairs (the AUV fails at the start of that decision step; ``HSARLParams.fault_step``),
``HSARLParams.num_failures`` AUVs drawn at every reset to fail at steps drawn uniformly from
``HSARLParams.failure_window`` (the resilience evaluation's "k failures at random times"),
and/or a per-step hazard (``HSARLParams.fault_hazard``, each alive AUV independently, the
lowest indices first when more would fail) with at most ``HSARLConfig.max_failures`` random
failures per episode. Failed AUVs get ``alive=False`` in the env
state (no thrust, zero reward, not heard). The GC then re-plans over the AUVs it believes alive
with :func:`reassign`; a dead AUV's assignment is meaningless (it keeps the last one it held).
"""

from jaxauv.hierarchy.link import (
    ASSIGN_BYTES,
    DISPATCH,
    HEADER_BYTES,
    RECORD_BYTES,
    SYN,
    TARGET_BYTES,
    UNKNOWN,
    HSARLState,
    Link,
    Records,
    TargetView,
    link_delay,
    merge,
    merge_newest,
    status,
    transmission_time,
    transmit,
)
from jaxauv.hierarchy.params import (
    CRITIC_SCOPES,
    NEVER_STEP,
    HSARLConfig,
    HSARLParams,
    LinkParams,
    fault_steps,
)
from jaxauv.hierarchy.planning import (
    alive_assign,
    assignment_scores,
    augment_observations,
    coverage,
    critic_mask,
    elect_hosts,
    gc_belief,
    reassign,
    silent_hosts,
    sonar_estimates,
    tracking_state,
)
from jaxauv.hierarchy.wrapper import HSARLWrapper

__all__ = [
    "ASSIGN_BYTES", "CRITIC_SCOPES", "DISPATCH", "HEADER_BYTES", "NEVER_STEP", "RECORD_BYTES",
    "SYN", "TARGET_BYTES", "UNKNOWN", "HSARLConfig", "HSARLParams", "HSARLState", "HSARLWrapper",
    "Link", "LinkParams", "Records", "TargetView", "alive_assign", "assignment_scores",
    "augment_observations", "coverage", "critic_mask", "elect_hosts", "fault_steps", "gc_belief",
    "link_delay", "merge", "merge_newest", "reassign", "silent_hosts", "sonar_estimates", "status",
    "tracking_state", "transmission_time", "transmit",
]
