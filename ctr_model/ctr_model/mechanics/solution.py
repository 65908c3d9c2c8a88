"""What one solve returns: ``Solution`` (shared by the model families; docs/model.md §3)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .tubes import TubeSet

__all__ = ['Solution']

_ZERO3 = np.zeros(3)
_ZERO3.flags.writeable = False


@dataclass(frozen=True, eq=False)
class Solution:
    """One solve: the prediction for one input (SI units; angles in rad).

    Attributes
    ----------
    model : str
        The model solved: ``'torsion'``, ``'rigid'`` or ``'in_plane'``.
    rotation : float
        The innermost tube's base rotation (rad), as checked: for two tubes psi.
    translation : float
        The innermost tube's translation d (m), as checked.
    distal_twist : float
        alpha(L) (rad), the relative twist of the innermost against the outermost tube where
        the outer tube ends (docs/model.md §14.1): for two tubes what the rig's disk reads
        (before its history, ``ctr_model.reading``).
    equilibria : tuple of Equilibrium
        Every equilibrium at this input, ascending by distal twist (rad) with its stability.
    branch : int
        Index into ``equilibria`` of the one followed (continuation from rotation 0, or from
        ``previous``).
    stability_number : float or None
        lambda = sqrt(c) times the curved overlap's length (dimensionless); a two-tube
        quantity (docs/model.md §7.1): None for N tubes.
    stability_margin : float or None
        cos(lambda) - tau_eff sqrt(c) sin(lambda); > 0: one equilibrium for every input of the
        unloaded two tubes; None for N tubes.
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
    jacobian : Jacobian, JointJacobian or None
        With ``solve(..., jacobian=True)``: on the exact path of a TubeSet d (tip pose, distal
        twist) / d (rotation, translation) (``Jacobian``); otherwise d (tip pose, twists) /
        d (every joint) and the tip compliance (``JointJacobian``); else None.
    path : str
        Which answered: ``'exact'`` (two unloaded tubes, docs/model.md §3-§8) or
        ``'general'`` (N tubes or a load, §14).
    rotations, translations : tuple
        Every tube's rotation (rad) and translation (m), outermost first (empty for a TubeSet
        on the exact path: the outer is fixed at 0).
    wrench : tuple or None
        The tip wrench (fx, fy, fz, mx, my, mz), N and N m, base frame, as given.
    gravity : tuple or None
        The gravity vector (m/s^2) as given.
    snapped : bool
        The followed branch ended between ``previous``'s input (or rotation 0) and this one
        and the tubes snapped to another equilibrium.
    tube_twists, tube_twist_profiles, base_force, base_moment, tip_material_orientation
        Properties: each tube's twist at its end (N,) and along the samples (n, N), the
        internal force and moment at the base plate, the tip tube's material frame.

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
    path: str = 'exact'
    rotations: tuple = ()
    translations: tuple = ()
    wrench: tuple | None = None
    gravity: tuple | None = None
    general: object = field(default=None, repr=False)   # the general path's GeneralResult
    snapped: bool = False
    _extras: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def stable(self) -> bool:
        """Whether the followed equilibrium is stable."""
        return bool(self.equilibria[self.branch].stable)

    @property
    def unique_for_all_inputs(self) -> bool | None:
        """Whether every input has one equilibrium (stability_margin > 0); None for N tubes."""
        return None if self.stability_margin is None else self.stability_margin > 0.0

    @property
    def tube_twists(self) -> np.ndarray:
        """(N,) rad: each tube's twist at its distal end, theta_i(e_i) - alpha_i, against the
        frame carried without twist from the base plate (docs/model.md §14.1).
        """
        if self.general is not None:
            return self.general.tube_twists
        twists = self._extras.get('tube_twists')
        if twists is None:   # alone: cheaper than every extra (the model node's every prediction)
            from .two_tube.extras import exact_tube_twists
            twists = self._extras['tube_twists'] = exact_tube_twists(self)
        return twists

    @property
    def tube_twist_profiles(self) -> np.ndarray:
        """(samples, N) rad: theta_i(s) - alpha_i at the samples, NaN beyond tube i's end."""
        return self.general.tube_twist_profiles if self.general is not None else self._exact('profiles')

    @property
    def base_force(self) -> np.ndarray:
        """(3,) N: the internal force at the base plate, base frame (0 without a load)."""
        return self.general.base_force if self.general is not None else _ZERO3

    @property
    def base_moment(self) -> np.ndarray:
        """(3,) N m: the internal moment at the base plate, base frame (0 without a load)."""
        return self.general.base_moment if self.general is not None else _ZERO3

    @property
    def tip_material_orientation(self) -> np.ndarray | None:
        """(4,) x, y, z, w: the tip tube's material frame at the tip (the tube that reaches
        furthest; with flush tips, the innermost); None for samples=0 on the exact path.
        """
        if self.general is not None:
            return self.general.tip_material_orientation
        return self._exact('tip_material')

    @property
    def base_twist_rates(self) -> np.ndarray:
        """(N,) rad/m: each tube's twist rate theta_i'(0) at the base plate."""
        if self.general is not None:
            return self.general.base_twist_rates
        return self._exact('rates')

    def _exact(self, name: str):
        if name not in self._extras:
            from .two_tube.extras import exact_extras
            self._extras.update(exact_extras(self))
        return self._extras[name]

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
            'path': self.path,
            'snapped': self.snapped,
            'tube_twists': self.tube_twists.tolist(),
            'tip_material_orientation': (None if self.tip_material_orientation is None
                                         else self.tip_material_orientation.tolist()),
            'base_force': self.base_force.tolist(),
            'base_moment': self.base_moment.tolist(),
            **({} if not self.rotations else {'rotations': list(self.rotations),
                                              'translations': list(self.translations)}),
            **({} if self.wrench is None else {'wrench': list(self.wrench)}),
            **({} if self.gravity is None else {'gravity': list(self.gravity)}),
            **({} if self.jacobian is None else {'jacobian': self.jacobian.as_dict()}),
        }
