"""Colcon smoke test: the paper's rig reproduces the facts of docs/model.md §10.

The full suite is tests/ at the repository root.
"""
import math

from ctr_model.mechanics import Tube, TubeSet, solve


def test_facts():
    outer = Tube(2.591e-3, 0.292e-3, 7.0e10, 2.3e10, 1 / 0.236, 0.2)
    inner = Tube(1.6e-3, 0.2e-3, 7.0e10, 2.3e10, 1 / 0.294, 0.2)
    sol = solve(TubeSet(outer, inner), math.radians(90))
    assert abs(math.degrees(sol.distal_twist) - 66.4169) < 5e-5
    assert abs(sol.stability_number - 0.9366) < 5e-5
