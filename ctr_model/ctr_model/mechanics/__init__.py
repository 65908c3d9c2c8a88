"""The mechanics of a two-tube concentric-tube robot: plain numpy/scipy, no ROS.

docs/model.md holds the equations and conventions (cited as docs/model.md §N); README.md
(Python API) shows the calls.
"""
from .accuracy import TIP_TOLERANCE
from .jacobian import Jacobian
from .models import MODELS, Solution, in_plane_curvature, rigid_curvature, solve
from .reading import (READING_KINDS, SCALINGS, MomentContact, ReadingModel, ReadingState, advance,
                      readings_along, relaxed_state)
from .reading_inverse import elastic_for_reading, reading_slope
from .reading_fit import (ReadingFit, default_thresholds, fit_moment_friction,
                          fit_prandtl_ishlinskii, fit_with_shear_modulus_scale)
from .sweep import Sweep, sweep
from .torsion import Equilibrium, Overlap, branches, overlap
from .tubes import TUBE_FIELDS, Tube, TubeError, TubeSet

__all__ = ['MODELS', 'Solution', 'solve', 'Sweep', 'sweep', 'Equilibrium', 'Overlap', 'overlap',
           'branches', 'Tube', 'TubeSet', 'TubeError', 'TUBE_FIELDS', 'in_plane_curvature',
           'rigid_curvature', 'Jacobian', 'TIP_TOLERANCE', 'READING_KINDS', 'SCALINGS',
           'MomentContact', 'ReadingModel', 'ReadingState', 'relaxed_state', 'advance',
           'readings_along', 'elastic_for_reading', 'reading_slope', 'ReadingFit',
           'default_thresholds', 'fit_prandtl_ishlinskii', 'fit_moment_friction',
           'fit_with_shear_modulus_scale']
