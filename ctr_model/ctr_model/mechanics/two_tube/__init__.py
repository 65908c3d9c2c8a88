"""The exact two-tube family: two pre-curved tubes, torsion along the overlap solved in closed
form, no external load (docs/model.md §3-§8, §13). ``mechanics.solver.solve`` hands it a
checked input (``models.solve_exact``).

Modules, in the order a solve uses them:

* ``twist``: the twist problem's coefficients (``twist_coefficients``, ``overlap``) and the
  one elliptic closed form (its faces ``elliptic``, ``input_for_scalar``, ``closed_form_nodes``,
  ``closed_form_batch``), the shooting function and
  the Jacobi field;
* ``torsion``: every equilibrium (the roots of the shooting function), their stability and
  the branch a continuous input follows (``branches``);
* ``models``: the three models (``ModelKind``), the rigid and in-plane curvatures and
  ``solve_exact``;
* ``pieces``: the robot cut where the curvature jumps (``Layout``, cached);
* ``accuracy``: node and step counts from the tip tolerance;
* ``spectral``: the twist at the curved overlap's Chebyshev nodes and the frame collocated there;
* ``magnus``: the Magnus chain along a long curved overlap;
* ``centerline``: one solve's centerline, piece by piece;
* ``tips``: tip poses for a batch (sweeps);
* ``sweeps``: ``sweep()``, every input of a sweep at once;
* ``jacobian_plan`` and ``jacobian``: d (tip pose, distal twist) / d (rotation, translation);
* ``caches``: every cache a solve fills, and ``clear_caches``.

Shared with the rest of ``ctr_model.mechanics``: ``tubes``, ``checks``, ``se3``, ``chebyshev``
and ``solution``. Code outside ``ctr_model.mechanics`` imports none of these modules: it uses
the names ``ctr_model.mechanics`` exports.
"""
