"""The tube sets the mechanics tests share: the paper's rig and its variations (SI units)."""
from __future__ import annotations

import math
from dataclasses import replace

import worktree  # noqa: F401  (the working tree's packages first)
from ctr_model.mechanics import Tube, TubeSet

DEG = math.pi / 180.0


OUTER = Tube(outer_diameter=2.591e-3, wall_thickness=0.292e-3, youngs_modulus=7.0e10,
             shear_modulus=2.3e10, precurvature=1 / 0.236, curved_length=0.2)


INNER = Tube(outer_diameter=1.600e-3, wall_thickness=0.200e-3, youngs_modulus=7.0e10,
             shear_modulus=2.3e10, precurvature=1 / 0.294, curved_length=0.2)


PAPER = TubeSet(OUTER, INNER)


BISTABLE = TubeSet(replace(OUTER, precurvature=10.0), replace(INNER, precurvature=10.0))


TRANSMISSION = TubeSet(replace(OUTER, transmission_length=0.1), replace(INNER, transmission_length=0.3))


PARTIAL = TubeSet(replace(OUTER, precurvature=5.0, curved_length=0.15, straight_length=0.05,
                          precurvature_angle=0.3),
                  replace(INNER, precurvature=6.0, curved_length=0.12, straight_length=0.1,
                          precurvature_angle=-0.5))


CASES = {
    'paper': (PAPER, 0.0),
    'extension': (PAPER, 0.05),
    'retraction': (PAPER, -0.05),
    'transmission': (TRANSMISSION, 0.02),
    'partial curved sections': (PARTIAL, 0.03),
    'bistable': (BISTABLE, 0.0),
}
