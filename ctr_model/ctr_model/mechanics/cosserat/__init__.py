"""The general model family: N concentric tubes under a tip wrench and gravity, as
geometrically exact Cosserat rods (docs/model.md §14).

Modules:

* ``stack``: TubeStack, N tubes with their names, translation ranges and densities, and the
  constraints between tube ends (§14.1);
* ``layout``: the pieces between tube ends and curved starts, and their step counts (§14.4);
* ``accuracy``: the general path's tolerances (no numba, for the public API);
* ``kernel``: the numba-compiled shooting integrator: equations, tangents, Newton, the
  stability test along the arc, the samples (§14.2-§14.5);
* ``compile``: fills numba's cache (``python -m ctr_model.mechanics.cosserat.compile``);
* ``solver``: branches, folds and snaps (§14.6);
* ``jacobian``: JointJacobian, d tip pose / d every joint and the tip compliance (§14.7);
* ``api``: the general path's solve, which ``mechanics.solver.solve`` hands a checked input to.

Only ``stack``, ``accuracy`` and ``jacobian``'s class load without numba; the kernels load on
the first general-path solve.
"""
