"""Pieces shared by the multi-agent algorithms, in one namespace: the interface
(:mod:`jaxauv.algos.interface`), networks and critic inputs (:mod:`jaxauv.algos.networks`), the
replay buffer (:mod:`jaxauv.algos.replay`), and gradient steps and exploration
(:mod:`jaxauv.algos.updates`).

Shapes: ``N`` agents, ``D`` observation size, ``A`` discrete actions, ``B`` batch, ``E`` parallel
environments.
"""

from jaxauv.algos.interface import (
    Algorithm,
    EnvSpec,
    HParams,
    PyTree,
    Transition,
    example_transition,
    hparams_of,
)
from jaxauv.algos.networks import (
    MLP,
    MeanFieldCritic,
    OwnActions,
    apply_actors,
    critic_actions,
    critic_observations,
    critic_state_dim,
    factored_mean_field,
    flat_critic,
    init_actors,
    init_stacked,
    needs_world_state,
    own_first,
    own_first_order,
    own_first_rows,
)
from jaxauv.algos.replay import (
    ReplayBuffer,
    buffer_add,
    buffer_gather,
    buffer_init,
    buffer_sample,
    finals_capacity,
    resample_top_half,
    store,
)
from jaxauv.algos.updates import (
    Stacking,
    UpdateFn,
    apply_updates,
    categorical_entropy,
    clip_by_network_norm,
    clip_per_network,
    explore_actions,
    gate_on_buffer,
    gumbel_softmax,
    linear_schedule,
    make_optimizer,
    soft_update,
)

__all__ = [
    "MLP", "Algorithm", "EnvSpec", "HParams", "MeanFieldCritic", "OwnActions", "PyTree",
    "ReplayBuffer", "Stacking", "Transition", "UpdateFn", "apply_actors", "apply_updates",
    "buffer_add", "buffer_gather", "buffer_init", "buffer_sample", "categorical_entropy",
    "clip_by_network_norm", "clip_per_network", "critic_actions", "critic_observations",
    "critic_state_dim", "example_transition", "explore_actions", "factored_mean_field",
    "finals_capacity", "flat_critic", "gate_on_buffer", "gumbel_softmax", "hparams_of",
    "init_actors", "init_stacked", "linear_schedule", "make_optimizer", "needs_world_state",
    "own_first", "own_first_order", "own_first_rows", "resample_top_half", "soft_update", "store",
]
