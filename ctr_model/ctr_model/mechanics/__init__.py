"""The mechanics of a two-tube concentric-tube robot: plain numpy/scipy, no ROS.

See ../shared/MODEL.md for the equations and conventions and README.md (Python API) for the calls.
"""
from .centerline import TIP_TOLERANCE
from .jacobian import Jacobian
from .models import MODELS, Solution, in_plane_curvature, rigid_curvature, solve
from .sweep import Sweep, sweep
from .torsion import Equilibrium, Overlap, branches, overlap
from .tubes import TUBE_FIELDS, Tube, TubeError, TubeSet

__all__ = ['MODELS', 'Solution', 'solve', 'Sweep', 'sweep', 'Equilibrium', 'Overlap', 'overlap',
           'branches', 'Tube', 'TubeSet', 'TubeError', 'TUBE_FIELDS', 'in_plane_curvature',
           'rigid_curvature', 'Jacobian', 'TIP_TOLERANCE']
