"""Target assignment rules: which target each AUV's formation tracks.

``balanced_nearest`` is the simple geometric rule (an ablation baseline for ASMA): a greedy
global matching by distance under balanced formation sizes. ASMA (:mod:`jaxauv.env.asma`) is the
paper's rule (Eq. 8-14, Algorithm 2).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def balanced_nearest(distances: jnp.ndarray) -> jnp.ndarray:
    """Greedy nearest assignment with formation sizes ``floor(N/M)`` or ``ceil(N/M)``.

    Repeatedly takes the closest (unassigned AUV, target with room) pair; a target has room while
    it holds fewer than ``floor(N/M)`` AUVs, or exactly that many while fewer than ``N mod M``
    targets have grown to ``ceil(N/M)``. Every target therefore gets at least one AUV.

    Args:
        distances: ``[N, M]`` AUV-target distances in m, ``N >= M``.
    Returns:
        int32 ``[N]``: target index of each AUV.
    """
    n, m = distances.shape
    if n < m:
        raise ValueError(f"balanced_nearest needs N >= M, got N={n}, M={m}")
    base, extra = n // m, n % m

    def body(_, carry):
        assigned, counts = carry
        full = (counts > base) | ((counts == base) & (jnp.sum(counts > base) >= extra))
        blocked = (assigned >= 0)[:, None] | full[None, :]
        flat = jnp.argmin(jnp.where(blocked, jnp.inf, distances))
        i, j = flat // m, flat % m
        return assigned.at[i].set(j), counts.at[j].add(1)

    init = (jnp.full((n,), -1, jnp.int32), jnp.zeros((m,), jnp.int32))
    assigned, _ = jax.lax.fori_loop(0, n, body, init)
    return assigned
