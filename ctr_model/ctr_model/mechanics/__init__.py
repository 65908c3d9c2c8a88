"""The elastic model of the concentric-tube robot: plain numpy/scipy, no ROS.

The public API (what code outside ``ctr_model.mechanics`` imports, by these names only):
``solve`` and ``Solution``; ``sweep`` and ``Sweep``; ``TubeSet``, ``Tube``, ``TubeError``,
``TUBE_FIELDS``, ``DEFAULT_TRANSLATION_LIMITS``; ``Jacobian``; ``MODELS`` and the constants
``TIP_TOLERANCE`` and ``FLOAT_ROTATION_LIMIT``; the overlap and twist quantities the
simulated rig's contact model and the reading model use (``overlap``, ``Overlap``,
``branches``, ``Equilibrium``, ``jacobi_transfer``); ``in_plane_curvature`` and
``rigid_curvature``; ``rotation_of`` (a quaternion's rotation matrix) and
``quaternions_from_matrices``; the input checks ``finite_number``, ``finite_numbers`` and
``listed`` (the reading model checks its own inputs by the same rule); ``clear_caches``; the
general model's ``TubeStack`` (N tubes), ``JointJacobian`` (its derivatives) and
``GENERAL_TOLERANCE``.

Modules. Shared by every model family:

* ``tubes``: Tube, TubeSet, TubeError and the one rule for a number (docs/model.md §1, §2);
* ``checks``: the one-line checks of the inputs (rotations, tolerance, lists of numbers);
* ``se3``: SE(3) and quaternion primitives (docs/model.md §2, §8.5);
* ``chebyshev``: Chebyshev-Lobatto nodes, interpolation, differentiation, integration;
* ``solution``: Solution, what a solve returns;
* ``solver``: ``solve()``, which checks an input and hands it to its family.

The exact two-tube family (two tubes, torsion in closed form, no load) is the subpackage
``two_tube``; the general family (N tubes under a tip load and gravity, Cosserat rods,
docs/model.md §14) the subpackage ``cosserat`` (their docstrings list their modules).
docs/model.md holds the equations and conventions (cited as docs/model.md §N); README.md
(Python API) shows the calls.
"""
from .checks import FLOAT_ROTATION_LIMIT, TIP_TOLERANCE, finite_numbers, listed
from .cosserat.jacobian import JointJacobian
from .cosserat.accuracy import GENERAL_TOLERANCE
from .cosserat.stack import TubeStack
from .se3 import quaternions_from_matrices, rotation_of
from .solution import Solution
from .solver import solve
from .tubes import DEFAULT_TRANSLATION_LIMITS, TUBE_FIELDS, Tube, TubeError, TubeSet, finite_number
from .two_tube.caches import clear_caches
from .two_tube.jacobian import Jacobian
from .two_tube.models import MODELS, in_plane_curvature, rigid_curvature
from .two_tube.sweeps import Sweep, sweep
from .two_tube.torsion import Equilibrium, branches
from .two_tube.twist import Overlap, jacobi_transfer, overlap

__all__ = ['solve', 'Solution', 'sweep', 'Sweep', 'Tube', 'TubeSet', 'TubeError', 'TUBE_FIELDS',
           'DEFAULT_TRANSLATION_LIMITS', 'finite_number', 'finite_numbers', 'listed', 'Jacobian', 'MODELS',
           'TIP_TOLERANCE',
           'FLOAT_ROTATION_LIMIT', 'Overlap', 'overlap', 'branches', 'Equilibrium', 'jacobi_transfer',
           'in_plane_curvature', 'rigid_curvature', 'rotation_of', 'quaternions_from_matrices',
           'clear_caches', 'TubeStack', 'JointJacobian', 'GENERAL_TOLERANCE']
