"""The general model family: N concentric tubes under a tip wrench and gravity, as
geometrically exact Cosserat rods (docs/model.md §14).

Modules: stack (TubeStack: N tubes, their names and joint ranges), layout (the pieces
between tube ends and curved starts), kernel (the compiled shooting integrator: equations,
tangents, Newton, stability, samples), solver (branch following, folds and snapping).
solve() in ctr_model.mechanics dispatches here for every case but two unloaded tubes.
"""
