"""The exact path's per-tube quantities and its outer-tube turn (docs/model.md §14.8).

The exact family solves the relative twist alpha of two unloaded tubes. What the general
path reports for every tube follows from it in closed form: with zero total torque,
theta_1' = -g2/(g1 + g2) alpha', theta_1(0) = Lt1 theta_1'(0) and theta_2 = theta_1 + alpha;
the base moment is 0 (m = 0 all along, §14.8). A stack's outer rotation is a rigid turn of
the whole robot about z, which leaves every tube's twist against the twist-free frame as it is.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .twist import overlap, twist_state

__all__ = ['exact_extras', 'exact_tube_twists', 'turned']


def _pair(solution):
    tubes = solution.tubes
    return tubes if hasattr(tubes, 'outer') else tubes.two_tube_set()


def _torsion(solution, pair) -> tuple:
    """(share, alpha(0), theta_1(0), theta_1 at its end, alpha'(0), psi) of a torsion solve."""
    ov = overlap(pair, solution.translation)
    a0, rate = (float(v) for v in twist_state(ov, solution.state[0], 0.0))
    share = ov.torque_share_outer
    alpha0 = a0 - ov.phase
    start = -share * pair.outer.transmission_length * rate        # theta_1(0)
    end = start - share * (solution.distal_twist - alpha0)         # theta_1 at its end
    psi = solution.rotation - (solution.rotations[0] if solution.rotations else 0.0)
    return share, alpha0, start, end, rate, psi


def exact_tube_twists(solution) -> np.ndarray:
    """tube_twists (2,) of an exact-path Solution alone (what ``exact_extras`` gives, without
    the profiles and the tip frame: the model node publishes it with every prediction).
    """
    if solution.model == 'torsion':
        _, _, _, end, _, psi = _torsion(solution, _pair(solution))
        twists = np.array([end, end + solution.distal_twist - psi])
    else:
        twists = np.zeros(2)
    twists.setflags(write=False)
    return twists


def exact_extras(solution) -> dict:
    """tube_twists (2,), profiles (samples, 2), rates (2,), tip_material (4,) of an exact-path
    Solution (TubeSet or two-tube TubeStack), computed from its closed form.
    """
    pair = _pair(solution)
    d = solution.translation
    n = len(solution.s)
    l1 = pair.outer.length
    alpha = solution.twist_profile
    if solution.model == 'torsion':
        share, alpha0, start, end, rate, psi = _torsion(solution, pair)
        theta1 = start - share * (alpha - alpha0)
        twists = np.array([end, end + solution.distal_twist - psi])
        inner = theta1 + alpha - psi
        rates = np.array([-share * rate, (1.0 - share) * rate])
    else:   # rigid and in-plane: no twist along the tubes
        theta1 = inner = np.zeros(n)
        twists = np.zeros(2)
        rates = np.zeros(2)
    profiles = np.empty((n, 2))
    if n:
        profiles[:, 0] = np.where(solution.s <= l1, theta1, np.nan)
        profiles[:, 1] = np.where(solution.s <= l1 + d, inner, np.nan)
    q = solution.tip_orientation
    # the tip tube: the inner where it reaches the outer's end or beyond (a tie: the innermost)
    tip_material = q if q is None or d < 0.0 else _turned_about_z(q, solution.distal_twist)
    for a in (twists, profiles, rates) + (() if tip_material is None else (tip_material,)):
        a.setflags(write=False)
    return {'tube_twists': twists, 'profiles': profiles, 'rates': rates, 'tip_material': tip_material}


def turned(solution, tubes, rotations, translations, wrench, gravity):
    """An exact-path Solution of a two-tube stack (or a call with a zero load): the robot turned
    rigidly about z by the outer tube's rotation rotations[0], every joint recorded.
    """
    turn = rotations[0]
    positions, quaternions, rotation = solution.positions, solution.quaternions, solution.rotation
    if turn:
        c, s = math.cos(turn), math.sin(turn)
        positions = positions @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        half = 0.5 * turn
        x2, y2, z2, w2 = quaternions.T
        sz, cz = math.sin(half), math.cos(half)
        quaternions = np.stack([cz * x2 - sz * y2, cz * y2 + sz * x2, cz * z2 + sz * w2, cz * w2 - sz * z2],
                               axis=1)   # (0, 0, sin, cos) * q
        quaternions[quaternions[:, 3] < 0.0] *= -1.0
        rotation = rotation + turn
        for a in (positions, quaternions):
            a.setflags(write=False)
    return replace(solution, tubes=tubes, rotation=rotation, positions=positions, quaternions=quaternions,
                   rotations=tuple(rotations), translations=tuple(translations), wrench=wrench,
                   gravity=gravity, _extras={})


def _turned_about_z(q: np.ndarray, angle: float) -> np.ndarray:
    """q * (0, 0, sin(angle/2), cos(angle/2)): the frame turned about its own z, w >= 0."""
    x, y, z, w = q
    s, c = math.sin(0.5 * angle), math.cos(0.5 * angle)
    out = np.array([x * c + y * s, y * c - x * s, z * c + w * s, w * c - z * s])
    return out if out[3] >= 0.0 else -out
