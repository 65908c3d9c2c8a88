"""How accurate the general path is asked to be (docs/model.md §14.4); no numba here, so
that the public API can name these without loading the compiler.
"""
from __future__ import annotations

__all__ = ['GENERAL_TOLERANCE', 'GENERAL_MIN_TOLERANCE', 'RESIDUAL_TOLERANCE']

GENERAL_TOLERANCE = 1e-6
"""m and rad: the general path's default bound on the tip position's, the tip tangent's and
every tube's distal twist's integration error."""
GENERAL_MIN_TOLERANCE = 1e-10
"""m and rad: below this the step-doubling estimate meets rounding (about 2e-11 on the
tests' tube sets), not the steps' error."""
RESIDUAL_TOLERANCE = 1e-11
"""1/m: Newton's bound on the distal conditions, scaled to curvatures."""
