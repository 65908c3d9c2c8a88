"""Every cache a solve fills, in one list, and ``clear_caches()`` (a cold start).

Per tube set and translation: the equilibria's grid (torsion.branches) and the pieces
(pieces.layout, which also holds its node counts and Jacobian plans); per layout: the
samples' plan (centerline.sample_plan), the Magnus chain's (magnus.plan) and the
collocation (spectral.collocation); per node count: the Chebyshev nodes (chebyshev.cheb_nodes).
"""
from __future__ import annotations

from ..chebyshev import cheb_nodes
from .centerline import sample_plan
from .magnus import plan as magnus_plan
from .pieces import layout
from .spectral import collocation
from .torsion import branches

__all__ = ['CACHES', 'clear_caches']

CACHES = (branches, layout, sample_plan, magnus_plan, collocation, cheb_nodes)


def clear_caches() -> None:
    """Forget every cached grid, layout and plan: the next solve starts cold."""
    for cached in CACHES:
        cached.cache_clear()
