"""What one solve returns: ``Solution`` (shared by the model families; docs/model.md §3)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .tubes import TubeSet

__all__ = ['Solution']


@dataclass(frozen=True, eq=False)
class Solution:
    """One solve: the prediction for one input (SI units; angles in rad).

    Attributes
    ----------
    model : str
        The model solved: ``'torsion'``, ``'rigid'`` or ``'in_plane'``.
    rotation : float
        The inner tube's base rotation psi (rad), as checked.
    translation : float
        The inner tube's translation d (m), as checked.
    distal_twist : float
        alpha(L) (rad), the relative twist at the end of the overlap: what the rig's disk
        reads (before its history, ``ctr_model.reading``).
    equilibria : tuple of Equilibrium
        Every equilibrium at this input, ascending by distal twist (rad) with its stability.
    branch : int
        Index into ``equilibria`` of the one followed (continuation from rotation 0, or from
        ``previous``).
    stability_number : float
        lambda = sqrt(c) times the curved overlap's length (dimensionless).
    stability_margin : float
        cos(lambda) - tau_eff sqrt(c) sin(lambda); > 0: one equilibrium for every input.
    s : numpy.ndarray
        (N,) arc lengths (m) of the centerline samples, base to tip (empty for samples=0).
    twist_profile : numpy.ndarray
        (N,) alpha(s) (rad) at ``s``.
    positions : numpy.ndarray
        (N, 3) centerline points (m) in the base frame.
    quaternions : numpy.ndarray
        (N, 4) frames along the centerline as unit quaternions (x, y, z, w), w >= 0.
    solve_time : float
        s of wall time the solve took.
    tubes : TubeSet
        The tubes solved.
    state : tuple
        The continuation state (distal value a_L and its grid interval) that ``previous=``
        reads; empty for the rigid and in-plane models.
    jacobian : Jacobian or None
        With ``solve(..., jacobian=True)``: d (tip pose, distal twist) / d (rotation,
        translation); else None.

    Examples
    --------
    >>> sol = solve(tubes, 1.5708, samples=101)
    >>> sol.distal_twist, sol.stable, sol.tip_position        # rad, bool, (3,) m
    """

    model: str
    rotation: float
    translation: float
    distal_twist: float
    equilibria: tuple
    branch: int
    stability_number: float
    stability_margin: float
    s: np.ndarray
    twist_profile: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray
    solve_time: float
    tubes: TubeSet = field(repr=False)
    state: tuple = field(default=(), repr=False)
    jacobian: object = field(default=None, repr=False)

    @property
    def stable(self) -> bool:
        """Whether the followed equilibrium is stable."""
        return bool(self.equilibria[self.branch].stable)

    @property
    def unique_for_all_inputs(self) -> bool:
        """Whether every input has one equilibrium (stability_margin > 0)."""
        return self.stability_margin > 0.0

    @property
    def tip_position(self) -> np.ndarray | None:
        """(3,) m, the last centerline point; None for samples=0."""
        return self.positions[-1] if len(self.positions) else None

    @property
    def tip_orientation(self) -> np.ndarray | None:
        """(4,) the tip frame's quaternion (x, y, z, w); None for samples=0."""
        return self.quaternions[-1] if len(self.quaternions) else None

    def as_dict(self) -> dict:
        """Plain JSON-ready values (lists and floats)."""
        return {
            'model': self.model,
            'rotation': self.rotation,
            'translation': self.translation,
            'distal_twist': self.distal_twist,
            'tip_position': None if self.tip_position is None else self.tip_position.tolist(),
            'tip_orientation': None if self.tip_orientation is None else self.tip_orientation.tolist(),
            'lambda': self.stability_number,
            'stability_margin': self.stability_margin,
            'unique_for_all_inputs': self.unique_for_all_inputs,
            'stable': self.stable,
            'equilibria': [{'distal_twist': e.distal_twist, 'stable': e.stable} for e in self.equilibria],
            'branch': self.branch,
            's': self.s.tolist(),
            'twist_profile': self.twist_profile.tolist(),
            'centerline': self.positions.tolist(),
            'orientations': self.quaternions.tolist(),
            'solve_time': self.solve_time,
            **({} if self.jacobian is None else {'jacobian': self.jacobian.as_dict()}),
        }
