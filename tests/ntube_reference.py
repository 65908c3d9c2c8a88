"""An independent, slow reference solver for N concentric pre-curved tubes under tip and gravity loads.

For the tests only. It imports nothing from the project: plain numpy and scipy, written from the
Cosserat-rod equations of concentric-tube robots (Rucker, Jones & Webster, IEEE T-RO 2010; torsion and
transmission as in Dupont et al., IEEE T-RO 2010). Slow and plain on purpose: every equation appears
once, in the form it is derived in, and nothing is specialised. The one thing kept is each shot's
result, so a shot repeated at the same base unknowns and tolerances (the root finders ask for about a
third of theirs twice) is not integrated again: the integration is deterministic, so this changes
nothing but the time.

Units: SI throughout (m, rad, Pa, N, N m, kg/m^3, m/s^2); curvatures and twist rates in 1/m.

Conventions
-----------
* Tubes i = 0..N-1 in code (1..N in the text), outermost first. A tube is a mapping or any object with
  ``outer_diameter, wall_thickness, youngs_modulus, shear_modulus, precurvature, precurvature_angle,
  curved_length, straight_length, transmission_length`` and, for gravity, ``density``. Section:
  ID = OD - 2 t, I = pi/64 (OD^4 - ID^4), J = 2 I, A = pi/4 (OD^2 - ID^2); stiffnesses EI and GJ.
* Arc length s runs from the base plate (s = 0); the base frame sits at the plate with z distal.
  L1 = straight_length + curved_length of the outer tube. Joint inputs per tube: a rotation alpha_i
  (rad) and a translation d_i (m). Tube i ends at e_i = L1 + d_i (all flush at d = 0) and is present
  on [0, e_i] (e_i > 0 is required). Its curved section is (e_i - C_i, e_i]; any part of it behind the
  plate (s < 0) is held straight and ignored.
* Precurvature of tube i in its own material frame on its curved section: kappa_i (cos phi_i,
  sin phi_i, 0), zero elsewhere. A curvature about +x bends a tube towards -y. A negative kappa is the
  same tube turned by pi.
* The twist-free (Bishop) frame R(s): R(0) = I, R' = R [u]x with u = (u_x, u_y, 0), p' = R e_z.
  Tube i's material frame is R Rz(theta_i); u_iz = theta_i' is its twist rate.
* Transmission: theta_i(0) = alpha_i + T_eff_i u_iz(0), T_eff_i = transmission_length_i - d_i when
  transmission_length_i > 0, else 0 (rigid). The straight length between the actuator and the plate
  twists uniformly; the carriage advancing by d_i shortens it.
* Tip: L = max_i e_i; the tip tube k is the tube ending there (on a tie, the innermost of them).
* Loads: a dead tip force F and moment M (base-frame components, fixed in direction, M about the tip
  point) at s = L; optionally gravity, the distributed force f(s) = g sum_{i present at s} rho_i A_i.
* n(s), m(s): internal force and moment in base-frame components, exerted by the distal part on the
  proximal part. Equilibrium: n' = -f, m' = -p' x n, so n(s) = F + int_s^L f (known in closed form).

Models
------
``torsion``: bending   sum_i EI_i (u - Rz(theta_i) u*_i)_xy = (R^T m)_xy  (solved for u_x, u_y);
             torsion   GJ_i u_iz' = EI_i kappa_i (sin(theta_i + phi_i) u_x - cos(theta_i + phi_i) u_y);
             the moment about the tangent is the tubes' torsion, (R^T m)_z = sum_i GJ_i u_iz.
             Distal conditions: u_iz(e_i) = 0 for every tube ending before L; at L, n(L) = F (built
             in), (R^T (m - M))_xy = 0, GJ_k u_kz = (R^T M)_z for the tip tube, u_iz = 0 for any other
             tube ending at L. Base unknowns (N + 2): (R^T m)_xy(0) and u_iz(0) of every tube.
``rigid``:   torsionally rigid tubes, theta_i(s) = alpha_i, u_iz = 0. The torque about the tangent is
             then a reaction, not a twist rate, so the base unknowns are all three components of
             m(0) = (R^T m)(0) (the two bending ones and the torque: the limit G -> infinity of
             sum_i GJ_i u_iz(0)) and the distal conditions are all three of R(L)^T (m(L) - M) = 0.
             With no tip force and no gravity the torque is zero and only the two bending unknowns
             matter.

Why these equations (the derivation, in the twist-free frame)
-------------------------------------------------------------
Tube i's material frame R_i = R Rz(theta_i) has the curvature R_i^T R_i' = Rz(-theta_i) u + theta_i' e_z
(u_z = 0), so its strain energy per length is EI_i/2 |(Rz(-theta_i) u)_xy - u*_i|^2 + GJ_i/2 u_iz^2
= EI_i/2 |u_xy - Rz(theta_i) u*_i|^2 + GJ_i/2 u_iz^2 (rotations about z keep lengths in the xy plane).
The tubes share the centerline, hence R and u, and each carries its own elastic moment R_i K_i (u_i -
u*_i). Their sum is the internal moment, which gives the bending balance above in its xy part and
(R^T m)_z = sum GJ_i u_iz in its z part. Varying one theta_i with the centerline held (R and u do not
change: the Bishop frame depends on the centerline only) does no work against the loads, so the Euler-
Lagrange equation in theta_i alone is the torsion equation: (GJ_i theta_i')' = d/dtheta_i of
EI_i/2 |u - Rz(theta_i) u*_i|^2 = EI_i kappa_i (sin(theta_i + phi_i) u_x - cos(theta_i + phi_i) u_y);
its natural boundary conditions are zero torque at a free end and, with the transmission's energy
GJ_i/(2 T_eff) (theta_i(0) - alpha_i)^2, the transmission rule at the plate. The two descriptions of the
torque agree: d/ds (R^T m)_z = -(u x R^T m)_z (m' = -p' x n has no component along the tangent) and
-(u x sum EI_i (u - Rz u*_i))_z = sum EI_i kappa_i (u_x sin - u_y cos) = sum GJ_i u_iz'. Only tube 1's
straight_length matters (through L1); an inner tube's straight part reaches back through the plate.

Shooting: scipy ``solve_ivp`` DOP853 from 0 to L, split at every tube end and every start of a curved
section; the distal conditions are solved by ``scipy.optimize.root`` (hybr) from several starts at a
loose tolerance, each root then polished by Newton steps at the full tolerance, and every distinct
equilibrium is returned. The distal conditions are scaled to 1/m: moments are divided by sum_i EI_i,
the tip tube's torque condition by its GJ_k.

``energy_stability`` is a separate test of stability by the second variation of the total potential
energy, on its own discretisation (see ``discrete_equilibrium``).
"""
from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import eigh
from scipy.optimize import root

RTOL = 1e-11
ATOL = 1e-13
LOOSE_RTOL = 1e-8     # the search from every start; each root found is then polished at rtol
MERGE = 1e-12         # m: breakpoints closer than this are one, tube ends closer than this tie
ACCEPT = 1e-10        # 1/m: largest distal-condition residual of an accepted equilibrium
SAME = 1e-6           # 1/m: base unknowns closer than this (max norm) are the same equilibrium


# ----------------------------------------------------------------------------------------- tubes

@dataclasses.dataclass(frozen=True)
class Tube:
    """One tube's parameters (SI) and section properties."""

    outer_diameter: float
    wall_thickness: float
    youngs_modulus: float
    shear_modulus: float
    precurvature: float
    precurvature_angle: float
    curved_length: float
    straight_length: float
    transmission_length: float
    density: float | None

    @classmethod
    def of(cls, tube) -> Tube:
        def get(name, default=...):
            if isinstance(tube, Mapping):
                value = tube.get(name, default)
            else:
                value = getattr(tube, name, default)
            if value is ...:
                raise ValueError(f'tube {tube!r} has no {name}')
            return None if value is None else float(value)

        made = cls(get('outer_diameter'), get('wall_thickness'), get('youngs_modulus'),
                   get('shear_modulus'), get('precurvature'), get('precurvature_angle', 0.0),
                   get('curved_length'), get('straight_length', 0.0), get('transmission_length', 0.0),
                   get('density', None))
        if not (made.outer_diameter > 0 and 0 < made.wall_thickness <= made.outer_diameter / 2):
            raise ValueError(f'bad tube section: {made}')
        if not (made.youngs_modulus > 0 and made.shear_modulus > 0):
            raise ValueError(f'moduli must be positive: {made}')
        if made.curved_length < 0 or made.straight_length < 0 or made.transmission_length < 0:
            raise ValueError(f'lengths must be >= 0: {made}')
        return made

    @property
    def inner_diameter(self) -> float:
        return self.outer_diameter - 2.0 * self.wall_thickness

    @property
    def second_moment(self) -> float:
        return math.pi / 64.0 * (self.outer_diameter ** 4 - self.inner_diameter ** 4)

    @property
    def area(self) -> float:
        return math.pi / 4.0 * (self.outer_diameter ** 2 - self.inner_diameter ** 2)

    @property
    def ei(self) -> float:
        return self.youngs_modulus * self.second_moment

    @property
    def gj(self) -> float:
        return self.shear_modulus * 2.0 * self.second_moment


def rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# --------------------------------------------------------------------------------------- problem

class Problem:
    """The geometry and loads of one configuration: which tube is where, and the loads."""

    def __init__(self, tubes, rotations, translations, wrench=None, gravity=None):
        self.tubes = [Tube.of(t) for t in tubes]
        n = self.n = len(self.tubes)
        if n < 1:
            raise ValueError('need at least one tube')
        self.alpha = np.asarray(rotations, dtype=float).reshape(-1)
        self.d = np.asarray(translations, dtype=float).reshape(-1)
        if self.alpha.size != n or self.d.size != n:
            raise ValueError(f'need {n} rotations and {n} translations')
        self.ei = np.array([t.ei for t in self.tubes])
        self.gj = np.array([t.gj for t in self.tubes])
        self.kappa = np.array([t.precurvature for t in self.tubes])
        self.phi = np.array([t.precurvature_angle for t in self.tubes])
        l1 = self.tubes[0].straight_length + self.tubes[0].curved_length
        self.ends = l1 + self.d
        if np.any(self.ends <= 0.0):
            raise ValueError(f'every tube must reach past the base plate: ends {self.ends}')
        self.length = float(self.ends.max())
        self.at_tip = [i for i in range(n) if self.length - self.ends[i] <= MERGE]
        self.tip_tube = max(self.at_tip)
        self.curve_starts = self.ends - np.array([t.curved_length for t in self.tubes])
        self.t_eff = np.array([(t.transmission_length - d) if t.transmission_length > 0 else 0.0
                               for t, d in zip(self.tubes, self.d)])
        if np.any(self.t_eff < 0.0):
            raise ValueError(f'a carriage advanced past its transmission length: {self.t_eff}')

        w = np.zeros(6) if wrench is None else np.asarray(wrench, dtype=float).reshape(-1)
        if w.size != 6:
            raise ValueError('wrench is (Fx, Fy, Fz, Mx, My, Mz) or (F, M), base frame, N and N m')
        self.force, self.moment = w[:3].copy(), w[3:].copy()
        self.gravity = np.zeros(3) if gravity is None else np.asarray(gravity, dtype=float).reshape(3)
        if np.any(self.gravity != 0.0):
            if any(t.density is None for t in self.tubes):
                raise ValueError('gravity needs every tube\'s density')
            self.line_mass = np.array([t.density * t.area for t in self.tubes])   # kg/m
        else:
            self.line_mass = np.zeros(n)

        cuts = [0.0, self.length, *self.ends, *[c for c in self.curve_starts if 0.0 < c < self.length]]
        merged = []
        for c in sorted(cuts):
            if not merged or c - merged[-1] > MERGE:
                merged.append(c)
        merged[-1] = self.length
        self.cuts = merged
        self.segments = []
        for a, b in zip(merged[:-1], merged[1:]):
            mid = 0.5 * (a + b)
            present = mid < self.ends
            curved = present & (mid > self.curve_starts)
            self.segments.append((a, b, present, curved))

    def force_on(self, a: float, b: float):
        """n(s) = n0 + n1 s on a segment (a, b) with a fixed set of tubes (affine there)."""
        distal = self.ends >= b - MERGE
        n0 = self.force + self.gravity * float(self.line_mass[distal] @ self.ends[distal])
        n1 = -self.gravity * float(self.line_mass[distal].sum())
        return n0, n1

    def force_at(self, s: float) -> np.ndarray:
        """n(s) = F + int_s^L f: the weight of every tube distal of s, plus the tip force (N)."""
        return self.force + self.gravity * float(self.line_mass @ np.maximum(self.ends - s, 0.0))

    def scaled(self, factor: float) -> Problem:
        """The same configuration with every load multiplied by ``factor``."""
        other = object.__new__(Problem)
        other.__dict__.update(self.__dict__)
        other.force, other.moment = self.force * factor, self.moment * factor
        other.gravity = self.gravity * factor
        return other


# ------------------------------------------------------------------------------------- shooting
# state y = [p (3), R row-major (9), m (3), theta (N), u_z (N)]

class _Segment:
    """The right-hand side on one segment, where the set of tubes and their curvatures is fixed."""

    def __init__(self, problem: Problem, a, b, present, curved, model: str):
        self.problem = problem
        self.model = model
        self.n = problem.n
        self.idx = np.flatnonzero(present)
        self.ei_sum = float(problem.ei[self.idx].sum())
        self.ei = problem.ei[self.idx]
        self.ei_kappa = np.where(curved, problem.ei * problem.kappa, 0.0)[self.idx]   # EI_i kappa_i(s)
        self.gj = problem.gj[self.idx]
        self.phi = problem.phi[self.idx]
        self.n0, self.n1 = problem.force_on(a, b)

    def curvature(self, y):
        """u_x, u_y of the twist-free frame from the bending balance, and each present tube's angle."""
        r = y[3:12].reshape(3, 3)
        mu = r.T @ y[12:15]                                   # (R^T m)
        theta = y[15 + self.idx]
        ang = theta + self.phi
        ux = (mu[0] + self.ei_kappa @ np.cos(ang)) / self.ei_sum
        uy = (mu[1] + self.ei_kappa @ np.sin(ang)) / self.ei_sum
        return ux, uy, ang

    def __call__(self, s, y):
        n = self.n
        r = y[3:12].reshape(3, 3)
        ux, uy, ang = self.curvature(y)
        dy = np.zeros_like(y)
        t = r[:, 2]
        dy[0:3] = t                                           # p' = R e_z
        dr = np.empty((3, 3))                                 # R' = R [u]x, u = (ux, uy, 0)
        dr[:, 0] = -uy * t
        dr[:, 1] = ux * t
        dr[:, 2] = uy * r[:, 0] - ux * r[:, 1]
        dy[3:12] = dr.reshape(9)
        f = self.n0 + self.n1 * s                             # n(s) = F + int_s^L f
        dy[12:15] = -np.array([t[1] * f[2] - t[2] * f[1], t[2] * f[0] - t[0] * f[2],
                               t[0] * f[1] - t[1] * f[0]])   # m' = -p' x n
        if self.model == 'torsion':
            uz = y[15 + n + self.idx]
            dy[15 + self.idx] = uz                            # theta_i' = u_iz
            dy[15 + n + self.idx] = self.ei_kappa * (np.sin(ang) * ux - np.cos(ang) * uy) / self.gj
        return dy


class Shooter:
    """Integrates the state from the base plate to the tip for given base unknowns."""

    def __init__(self, problem: Problem, model: str = 'torsion'):
        if model not in ('torsion', 'rigid'):
            raise ValueError(f'model is torsion or rigid, not {model!r}')
        self.problem = problem
        self.model = model
        self.rhs = [(a, b, _Segment(problem, a, b, present, curved, model))
                    for a, b, present, curved in problem.segments]
        self.scale = float(problem.ei.sum())                  # N m^2: moments -> 1/m
        self.size = problem.n + 2 if model == 'torsion' else 3
        self._shots = {}                                      # (x, rtol, atol) -> states, of every plain shot

    # x: scaled unknowns in 1/m. torsion: [(R^T m)_x/EIs, (R^T m)_y/EIs, u_1z..u_Nz]; rigid: m(0)/EIs.
    def to_si(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        si = x.copy()
        si[:2] *= self.scale
        if self.model == 'rigid':
            si[2] *= self.scale
        return si

    def from_si(self, unknowns) -> np.ndarray:
        x = np.asarray(unknowns, dtype=float).copy()
        if x.size != self.size:
            raise ValueError(f'{self.model} model has {self.size} base unknowns, got {x.size}')
        x[:2] /= self.scale
        if self.model == 'rigid':
            x[2] /= self.scale
        return x

    def initial_state(self, x) -> np.ndarray:
        pr, n = self.problem, self.problem.n
        y = np.zeros(15 + 2 * n)
        y[3:12] = np.eye(3).reshape(9)
        if self.model == 'torsion':
            uz = np.asarray(x[2:], dtype=float)
            y[12:15] = [x[0] * self.scale, x[1] * self.scale, float(pr.gj @ uz)]
            y[15:15 + n] = pr.alpha + pr.t_eff * uz
            y[15 + n:] = uz
        else:
            y[12:15] = np.asarray(x[:3], dtype=float) * self.scale
            y[15:15 + n] = pr.alpha
        return y

    def shoot(self, x, rtol=RTOL, atol=ATOL, dense=False):
        """The state at every cut, and (dense) the pieces of dense output [(a, b, OdeSolution)]."""
        key = (np.asarray(x, dtype=float).tobytes(), rtol, atol)
        if not dense and key in self._shots:                  # the same shot again: its states
            return [y.copy() for y in self._shots[key]], []
        y = self.initial_state(x)
        states, pieces = [y], []
        for a, b, fun in self.rhs:
            sol = solve_ivp(fun, (a, b), y, method='DOP853', rtol=rtol, atol=atol, dense_output=dense)
            if sol.status != 0:
                raise RuntimeError(f'integration failed on [{a}, {b}]: {sol.message}')
            y = sol.y[:, -1]
            states.append(y)
            if dense:
                pieces.append((a, b, sol.sol))
        if not dense:
            self._shots[key] = [y.copy() for y in states]
        return states, pieces

    def residual_of_tip(self, y) -> np.ndarray:
        pr, n = self.problem, self.problem.n
        r = y[3:12].reshape(3, 3)
        excess = r.T @ (y[12:15] - pr.moment)                 # R^T (m - M) at L
        if self.model == 'rigid':
            return excess / self.scale
        uz = y[15 + n:]                                       # frozen past each tube's end
        out = np.empty(n + 2)
        out[:2] = excess[:2] / self.scale
        for i in range(n):
            if i == pr.tip_tube:
                out[2 + i] = uz[i] - (r.T @ pr.moment)[2] / pr.gj[i]
            else:
                out[2 + i] = uz[i]
        return out

    def residual(self, x, rtol=RTOL, atol=ATOL) -> np.ndarray:
        states, _ = self.shoot(x, rtol, atol)
        return self.residual_of_tip(states[-1])

    def jacobian(self, x, rtol=RTOL, atol=ATOL, step=None, central=True) -> np.ndarray:
        """Differences of the residual (step in 1/m, well above the integration noise)."""
        if step is None:
            step = 1e-4 if rtol >= 1e-9 else 1e-5
        x = np.asarray(x, dtype=float)
        jac = np.empty((self.size, self.size))
        here = None if central else self.residual(x, rtol, atol)
        for j in range(self.size):
            h = step * max(1.0, abs(x[j]))
            xp, xm = x.copy(), x.copy()
            xp[j] += h
            xm[j] -= h
            if central:
                jac[:, j] = (self.residual(xp, rtol, atol) - self.residual(xm, rtol, atol)) / (2 * h)
            else:
                jac[:, j] = (self.residual(xp, rtol, atol) - here) / h
        return jac

    def loose_root(self, x0, rtol=LOOSE_RTOL, atol=ATOL):
        """A root from x0 by hybr at a loose tolerance (None if it fails): the search phase."""
        fun = lambda x: self.residual(x, rtol, atol)
        try:
            sol = root(fun, np.asarray(x0, dtype=float), method='hybr',
                       jac=lambda x: self.jacobian(x, rtol, atol, central=False),
                       options={'xtol': 1e-10, 'maxfev': 40})
        except (RuntimeError, FloatingPointError, ValueError, np.linalg.LinAlgError):
            return None
        x = sol.x
        if not np.all(np.isfinite(x)) or np.max(np.abs(fun(x))) > 1e-5:
            return None
        return x

    def find_root(self, x0, rtol=RTOL, atol=ATOL):
        """A root from x0: hybr at the loose tolerance, then Newton at ``rtol``. None if none found."""
        x = self.loose_root(x0, max(rtol, LOOSE_RTOL), atol)
        return None if x is None else self.polish(x, rtol, atol)

    def polish(self, x, rtol=RTOL, atol=ATOL, iterations=8):
        x = np.asarray(x, dtype=float)
        res = self.residual(x, rtol, atol)
        jac = self.jacobian(x, rtol, atol)
        for _ in range(iterations):
            if np.max(np.abs(res)) < 1e-13:
                break
            try:
                step = np.linalg.solve(jac, res)
            except np.linalg.LinAlgError:
                return None
            trial = x - step
            trial_res = self.residual(trial, rtol, atol)
            if np.max(np.abs(trial_res)) >= np.max(np.abs(res)):
                jac = self.jacobian(x, rtol, atol)            # refresh once, then give up
                step = np.linalg.solve(jac, res)
                trial = x - step
                trial_res = self.residual(trial, rtol, atol)
                if np.max(np.abs(trial_res)) >= np.max(np.abs(res)):
                    break
            x, res = trial, trial_res
        if np.max(np.abs(res)) > ACCEPT:
            return None
        return x


# ------------------------------------------------------------------------------------- results

@dataclasses.dataclass
class Equilibrium:
    """One equilibrium. Arrays in SI; tube indices 0-based, outermost 0.

    model: 'torsion' or 'rigid'. unknowns: the base unknowns, torsion ((R^T m)_x, (R^T m)_y at s = 0 in
    N m, then u_iz(0) of every tube in 1/m), rigid (m(0), N m). residual: the distal conditions at the
    solution, in 1/m (moments / sum EI, the tip tube's torque / GJ_k); max_residual its max norm.
    s: sample arc lengths (m); positions (n, 3); rotations (n, 3, 3) the centerline frame (outer tube's
    material frame R Rz(theta_1) up to e_1, beyond e_1 carried on without twist: R Rz(theta_1(e_1)));
    bishop (n, 3, 3) the twist-free frame R; angles (n, N) theta_i against R (nan where tube i is
    absent). tip_position p(L); tip_tangent R(L) e_z; tip_orientation the centerline frame at L;
    tip_material_orientation the tip tube's material frame R(L) Rz(theta_k(L)). tube_twists
    theta_i(e_i) - alpha_i (rad). distal_twist theta_N(min(e_N, e_1)) - theta_1(e_1) (rad): the innermost
    against the outermost at the outer tube's end, or at the innermost's own end if that comes first.
    base_force n(0) (N), base_moment m(0) (N m), base-frame components. ends e_i and length L (m).
    found_from: how many of the starts reached this equilibrium; start_spread (m): the largest distance
    between the tip positions those starts converged to (each polished on its own).
    """

    model: str
    unknowns: np.ndarray
    residual: np.ndarray
    max_residual: float
    s: np.ndarray
    positions: np.ndarray
    rotations: np.ndarray
    bishop: np.ndarray
    angles: np.ndarray
    tip_position: np.ndarray
    tip_tangent: np.ndarray
    tip_orientation: np.ndarray
    tip_material_orientation: np.ndarray
    tip_tube: int
    tube_twists: np.ndarray
    distal_twist: float
    base_force: np.ndarray
    base_moment: np.ndarray
    ends: np.ndarray
    length: float
    found_from: int = 1
    start_spread: float = 0.0
    state_at: object = dataclasses.field(repr=False, compare=False, default=None)


def _state_function(pieces):
    """s -> the state y(s) from the dense output (at a cut, the piece ending there)."""
    def state_at(s):
        for a, b, sol in pieces:
            if s <= b + MERGE:
                return sol(min(max(s, a), b))
        a, b, sol = pieces[-1]
        return sol(b)
    return state_at


def _equilibrium(shooter: Shooter, x, samples, rtol, atol) -> Equilibrium:
    pr, n = shooter.problem, shooter.problem.n
    states, pieces = shooter.shoot(x, rtol, atol, dense=True)
    state_at = _state_function(pieces)
    y_tip = states[-1]
    if np.ndim(samples) == 0:
        s = np.linspace(0.0, pr.length, int(samples))
    else:
        s = np.asarray(samples, dtype=float).reshape(-1)
        if np.any(s < 0.0) or np.any(s > pr.length + MERGE):
            raise ValueError(f'samples must lie in [0, L = {pr.length}]')
    ys = np.array([state_at(si) for si in s]) if s.size else np.zeros((0, y_tip.size))
    bishop = ys[:, 3:12].reshape(-1, 3, 3)
    theta = ys[:, 15:15 + n]
    angles = np.where(s[:, None] <= pr.ends[None, :] + MERGE, theta, np.nan)
    rotations = np.array([b @ rot_z(t) for b, t in zip(bishop, theta[:, 0])]).reshape(-1, 3, 3)

    r_tip = y_tip[3:12].reshape(3, 3)
    theta_tip = y_tip[15:15 + n]                              # theta_i(e_i): frozen past each end
    cut_index = {c: j for j, c in enumerate(pr.cuts)}
    e1 = min(pr.cuts, key=lambda c: abs(c - pr.ends[0]))
    theta_inner = states[cut_index[e1]][15 + n - 1] if pr.ends[-1] >= pr.ends[0] else theta_tip[-1]
    res = shooter.residual_of_tip(y_tip)
    m0 = states[0][12:15]
    return Equilibrium(
        model=shooter.model, unknowns=shooter.to_si(x), residual=res, max_residual=float(np.max(np.abs(res))),
        s=s, positions=ys[:, 0:3], rotations=rotations, bishop=bishop, angles=angles,
        tip_position=y_tip[0:3].copy(), tip_tangent=r_tip[:, 2].copy(),
        tip_orientation=r_tip @ rot_z(theta_tip[0]),
        tip_material_orientation=r_tip @ rot_z(theta_tip[pr.tip_tube]), tip_tube=pr.tip_tube,
        tube_twists=theta_tip - pr.alpha, distal_twist=float(theta_inner - theta_tip[0]),
        base_force=pr.force_at(0.0), base_moment=m0.copy(), ends=pr.ends.copy(), length=pr.length,
        state_at=state_at)


def twist_starts(problem: Problem, base_moment_xy, base_torque=0.0, grid=None) -> list[np.ndarray]:
    """Scaled starting unknowns for the torsion model: a grid of relative distal twists.

    For each tube j > 1 a change delta_j of its angle relative to the outer tube between the plate and
    the end of their overlap; a parabolic profile with zero slope at that end gives a relative rate
    2 delta_j / overlap at the plate, shared between the tubes so that sum_i GJ_i u_iz(0) is the
    given base torque. grid: the delta values (rad), by default 0, +-pi/3, +-2pi/3, +-pi for two tubes,
    0, +-pi/2, +-pi for three and 0, +-pi/2 (and +-pi one tube at a time) for four or more.
    """
    n = problem.n
    scale = float(problem.ei.sum())
    if grid is None:
        if n <= 2:
            grid = [0.0, math.pi / 3, -math.pi / 3, 2 * math.pi / 3, -2 * math.pi / 3, math.pi, -math.pi]
        elif n == 3:
            grid = [0.0, math.pi / 2, -math.pi / 2, math.pi, -math.pi]
        else:
            grid = [0.0, math.pi / 2, -math.pi / 2]
    combos = list(itertools.product(grid, repeat=n - 1))
    if n >= 4 and len(grid) == 3:
        for j in range(n - 1):
            for sign in (1.0, -1.0):
                c = [0.0] * (n - 1)
                c[j] = sign * math.pi
                combos.append(tuple(c))
    starts = []
    for combo in combos:
        rel = np.zeros(n)
        for j in range(1, n):
            overlap = min(problem.ends[0], problem.ends[j])
            rel[j] = 2.0 * combo[j - 1] / overlap
        u1 = (base_torque - float(problem.gj[1:] @ rel[1:])) / float(problem.gj.sum())
        uz = u1 + rel
        starts.append(np.concatenate([np.asarray(base_moment_xy, dtype=float) / scale, uz]))
    return starts


def _rigid_root(problem: Problem, rtol, atol):
    """The rigid model's scaled base unknowns, by load continuation if the direct solve fails."""
    shooter = Shooter(problem, 'rigid')
    x = shooter.find_root(np.zeros(3), rtol, atol)
    if x is not None:
        return x
    x = np.zeros(3)
    for factor in np.linspace(0.1, 1.0, 10):
        x = Shooter(problem.scaled(factor), 'rigid').find_root(x, rtol, atol)
        if x is None:
            return None
    return x


def _same(x, y, tol) -> bool:
    return bool(np.max(np.abs(x - y)) <= tol * (1.0 + np.max(np.abs(x))))


def reference_solve(tubes, rotations, translations, wrench=None, gravity=None, model='torsion',
                    rtol=RTOL, atol=ATOL, starts=None, samples=101, picks=None) -> list[Equilibrium]:
    """Every distinct equilibrium found from several starts, sorted by distal twist.

    tubes: outermost first (mappings or objects, see the module docstring). rotations alpha_i (rad) and
    translations d_i (m): one per tube, outermost first. wrench: (Fx, Fy, Fz, Mx, My, Mz) or (F, M) at
    the tip, base-frame components, N and N m, dead (fixed in direction), M about the tip point.
    gravity: (gx, gy, gz) in m/s^2, base frame (needs each tube's density). model: 'torsion' or
    'rigid'. rtol, atol: DOP853's tolerances for the final solutions. starts: base unknowns to start
    from, in the units of ``Equilibrium.unknowns``; by default the rigid model's base moment with a grid
    of relative twists (``twist_starts``). samples: a number of evenly spaced arc lengths from 0 to L,
    or the arc lengths themselves (m). picks: indices into that default list of starts to keep only
    those (a shorter search; the same starts, so the same roots from them); None keeps every start.
    """
    problem = Problem(tubes, rotations, translations, wrench, gravity)
    shooter = Shooter(problem, model)
    if starts is not None:
        xs = [shooter.from_si(x) for x in starts]
    else:
        rigid = _rigid_root(problem, rtol, atol)
        if rigid is None:
            rigid = np.zeros(3)
        if model == 'rigid':
            xs = [rigid]
        else:
            scale = float(problem.ei.sum())
            xs = twist_starts(problem, rigid[:2] * scale, rigid[2] * scale)
        if picks is not None:
            xs = [xs[k] for k in picks]
    groups = []                                               # [(root, [tips of every start reaching it])]
    for x0 in xs:
        x = shooter.loose_root(x0, max(rtol, LOOSE_RTOL), atol)   # search at the loose tolerance,
        x = None if x is None else shooter.polish(x, rtol, atol)  # then every root polished at rtol
        if x is None:
            continue
        tip = shooter.shoot(x, rtol, atol)[0][-1][0:3]
        for rep, tips in groups:
            if _same(x, rep, SAME):
                tips.append(tip)
                break
        else:
            groups.append((x, [tip]))
    eqs = []
    for x, tips in groups:
        eq = _equilibrium(shooter, x, samples, rtol, atol)
        eq.found_from = len(tips)
        eq.start_spread = max(float(np.linalg.norm(a - b)) for a in tips for b in tips)
        eqs.append(eq)
    eqs.sort(key=lambda e: e.distal_twist)
    return eqs


# --------------------------------------------------------------------------- energy (stability)
# A separate discretisation of the same rod: M elements (nodes at every tube end and curved-section
# start), on element j a constant twist-free curvature w_j = (w_x, w_y, 0), so R_{j+1} = R_j exp(h_j [w_j]),
# and the element's chord p_{j+1} - p_j = h_j R_j exp(h_j/2 [w_j]) e_z (midpoint rule); tube angles
# theta_i at the nodes, linear on each element. Total potential energy
#   U = sum_j h_j sum_i EI_i/2 |w_j - Rz(theta_bar_ij) u*_ij|^2           bending (theta_bar: midpoint)
#     + sum_j sum_i GJ_i/2 (theta_i,j+1 - theta_i,j)^2 / h_j                torsion
#     + sum_i GJ_i / (2 T_eff_i) (theta_i,0 - alpha_i)^2                    transmission springs
#     - F . p_M - sum_j h_j f_j . (p_j + p_j+1) / 2                          dead tip force, gravity
# The load potential is -sum_j N_j . (p_j+1 - p_j), N_j the load carried by element j. Degrees of
# freedom: every w_j and every theta_i,j with the tube present (theta_i,0 only when T_eff_i > 0; in the
# rigid model no angles: theta_i = alpha_i). The gradient is written out below; the Hessian is the
# complex-step derivative of that gradient (exact to rounding), so a wrong gradient shows up as an
# asymmetric Hessian.

def _series_coefficients(a2):
    """sin a / a, (1 - cos a) / a^2, (a - sin a) / a^3 for a^2 = a2 (complex-safe, exact at 0)."""
    small = np.abs(a2) < 1e-2
    c1 = 1 - a2 / 6 + a2 ** 2 / 120 - a2 ** 3 / 5040 + a2 ** 4 / 362880 - a2 ** 5 / 39916800
    c2 = 0.5 - a2 / 24 + a2 ** 2 / 720 - a2 ** 3 / 40320 + a2 ** 4 / 3628800 - a2 ** 5 / 479001600
    c3 = (1 / 6 - a2 / 120 + a2 ** 2 / 5040 - a2 ** 3 / 362880 + a2 ** 4 / 39916800
          - a2 ** 5 / 6227020800)
    if not np.all(small):
        big = ~small
        a = np.sqrt(a2[big] + 0j) if np.iscomplexobj(a2) else np.sqrt(a2[big])
        c1[big] = np.sin(a) / a
        c2[big] = (1 - np.cos(a)) / a ** 2
        c3[big] = (a - np.sin(a)) / a ** 3
    return c1, c2, c3


def _hat(v):
    """[v]x for v of shape (..., 3)."""
    z = np.zeros_like(v[..., 0])
    return np.stack([np.stack([z, -v[..., 2], v[..., 1]], -1),
                     np.stack([v[..., 2], z, -v[..., 0]], -1),
                     np.stack([-v[..., 1], v[..., 0], z], -1)], -2)


def _exp_and_jr(phi):
    """exp([phi]x) and the right Jacobian Jr(phi) (d exp(phi) = exp(phi) [Jr(phi) d phi]x)."""
    a2 = np.sum(phi * phi, axis=-1)
    c1, c2, c3 = _series_coefficients(a2)
    k = _hat(phi)
    k2 = k @ k
    eye = np.eye(3)
    e = eye + c1[..., None, None] * k + c2[..., None, None] * k2
    jr = eye - c2[..., None, None] * k + c3[..., None, None] * k2
    return e, jr


class DiscreteRod:
    """The discrete rod of ``energy_stability``: energy, gradient and Hessian in its own coordinates."""

    def __init__(self, problem: Problem, model='torsion', elements=200):
        self.problem = pr = problem
        self.model = model
        nodes = [0.0]
        bounds = [0.0, pr.length, *pr.ends, *[c for c in pr.curve_starts if 0.0 < c < pr.length]]
        bounds = sorted(bounds)
        clean = []
        for b in bounds:
            if not clean or b - clean[-1] > MERGE:
                clean.append(b)
        clean[-1] = pr.length
        target = pr.length / elements
        for a, b in zip(clean[:-1], clean[1:]):
            k = max(1, int(math.ceil((b - a) / target - 1e-9)))
            nodes.extend(list(np.linspace(a, b, k + 1)[1:]))
        self.s = np.array(nodes)
        self.h = np.diff(self.s)
        self.m = m = self.h.size
        mid = 0.5 * (self.s[:-1] + self.s[1:])
        n = pr.n
        self.present = mid[:, None] < pr.ends[None, :]                                  # (M, N)
        curved = self.present & (mid[:, None] > pr.curve_starts[None, :])
        self.kappa = np.where(curved, pr.kappa[None, :], 0.0)                           # (M, N)
        self.last_node = self.present.sum(axis=0)                                       # node index of e_i
        # load carried by element j: F + its own half weight + the weight of every element distal to it
        weight = self.h * (self.present * pr.line_mass[None, :]).sum(axis=1)            # kg per element
        distal = np.concatenate([np.cumsum(weight[::-1])[::-1][1:], [0.0]])
        self.carried = pr.force[None, :] + pr.gravity[None, :] * (distal + 0.5 * weight)[:, None]  # (M, 3)
        # angle degrees of freedom
        self.theta_dofs = []                                   # (tube, node) pairs
        if model == 'torsion':
            for i in range(n):
                first = 0 if pr.t_eff[i] > 0 else 1
                self.theta_dofs.extend((i, j) for j in range(first, self.last_node[i] + 1))
        self.size = 2 * m + len(self.theta_dofs)
        self.theta_tube = np.array([i for i, _ in self.theta_dofs], dtype=int)
        self.theta_node = np.array([j for _, j in self.theta_dofs], dtype=int)

    # ---- coordinates
    def unpack(self, q):
        """q (B, size) -> w (B, M, 3) with w_z = 0 and theta (B, N, M + 1)."""
        pr = self.problem
        bsz = q.shape[0]
        w = np.zeros((bsz, self.m, 3), dtype=q.dtype)
        w[:, :, :2] = q[:, :2 * self.m].reshape(bsz, self.m, 2)
        theta = np.broadcast_to(pr.alpha[None, :, None], (bsz, pr.n, self.m + 1)).astype(q.dtype)
        if self.theta_dofs:
            theta[:, self.theta_tube, self.theta_node] = q[:, 2 * self.m:]
        return w, theta

    def pack(self, w, theta):
        q = np.concatenate([w[:, :2].reshape(-1), theta[self.theta_tube, self.theta_node]])
        return q

    def initial(self, eq: Equilibrium):
        """Coordinates sampled from a shooting solution (only a starting point for Newton)."""
        pr, n = self.problem, self.problem.n
        mid = 0.5 * (self.s[:-1] + self.s[1:])
        w = np.zeros((self.m, 3))
        shooter = Shooter(pr, self.model)
        segs = shooter.rhs
        for j, sm in enumerate(mid):
            y = eq.state_at(sm)
            fun = next(f for a, b, f in segs if a - MERGE <= sm <= b + MERGE)
            ux, uy, _ = fun.curvature(y)
            w[j, :2] = ux, uy
        theta = np.zeros((n, self.m + 1))
        for j, sj in enumerate(self.s):
            theta[:, j] = eq.state_at(sj)[15:15 + n]
        return self.pack(w, theta)

    # ---- the chain of frames
    def chain(self, w):
        """R_j (B, M + 1, 3, 3), the element chords (B, M, 3) and the pieces the gradient needs."""
        h = self.h[None, :, None]
        e_full, jr_full = _exp_and_jr(h * w)
        e_half, jr_half = _exp_and_jr(0.5 * h * w)
        bsz = w.shape[0]
        r = np.empty((bsz, self.m + 1, 3, 3), dtype=w.dtype)
        r[:, 0] = np.eye(3)
        for j in range(self.m):
            r[:, j + 1] = r[:, j] @ e_full[:, j]
        half_t = e_half[..., :, 2]                                                  # exp(h/2 [w]) e_z
        chords = self.h[None, :, None] * np.einsum('bjik,bjk->bji', r[:, :-1], half_t)
        return r, chords, jr_full, e_half, jr_half

    def positions(self, q):
        w, _ = self.unpack(np.atleast_2d(q))
        _, chords, *_ = self.chain(w)
        return np.concatenate([np.zeros((chords.shape[0], 1, 3)), np.cumsum(chords, axis=1)], axis=1)

    # ---- energy and gradient
    def energy(self, q):
        pr = self.problem
        q = np.atleast_2d(q)
        w, theta = self.unpack(q)
        tbar = 0.5 * (theta[:, :, :-1] + theta[:, :, 1:]).transpose(0, 2, 1)       # (B, M, N)
        ang = tbar + pr.phi[None, None, :]
        ex = w[:, :, 0, None] - self.kappa[None] * np.cos(ang)
        ey = w[:, :, 1, None] - self.kappa[None] * np.sin(ang)
        bend = 0.5 * np.sum(self.h[None, :, None] * self.present[None] * pr.ei[None, None, :]
                            * (ex * ex + ey * ey), axis=(1, 2))
        dth = (theta[:, :, 1:] - theta[:, :, :-1]).transpose(0, 2, 1)
        tors = 0.5 * np.sum(self.present[None] * pr.gj[None, None, :] * dth * dth / self.h[None, :, None],
                            axis=(1, 2))
        spring = self.spring_energy(theta)
        _, chords, *_ = self.chain(w)
        load = -np.sum(self.carried[None] * chords, axis=(1, 2))
        return bend + (tors + spring if self.model == 'torsion' else 0.0) + load

    def spring_energy(self, theta):
        pr = self.problem
        out = 0.0
        for i in range(pr.n):
            if pr.t_eff[i] > 0:
                out = out + 0.5 * pr.gj[i] / pr.t_eff[i] * (theta[:, i, 0] - pr.alpha[i]) ** 2
        return out

    def gradient(self, q, internal=True, load=True):
        """dE/dq (B, size); ``internal`` the elastic part, ``load`` the load potential's part."""
        pr, m = self.problem, self.m
        q = np.atleast_2d(q)
        w, theta = self.unpack(q)
        bsz = q.shape[0]
        gw = np.zeros((bsz, m, 2), dtype=q.dtype)
        gth = np.zeros_like(theta)
        if internal:
            tbar = 0.5 * (theta[:, :, :-1] + theta[:, :, 1:]).transpose(0, 2, 1)
            ang = tbar + pr.phi[None, None, :]
            c, s = np.cos(ang), np.sin(ang)
            wgt = self.h[None, :, None] * self.present[None] * pr.ei[None, None, :]    # h EI on element
            gw[:, :, 0] = np.sum(wgt * (w[:, :, 0, None] - self.kappa[None] * c), axis=2)
            gw[:, :, 1] = np.sum(wgt * (w[:, :, 1, None] - self.kappa[None] * s), axis=2)
            if self.model == 'torsion':
                # d bend / d theta_bar = h EI kappa (w_x sin - w_y cos); half to each node of the element
                gbar = (wgt * self.kappa[None] * (w[:, :, 0, None] * s - w[:, :, 1, None] * c))
                gbar = gbar.transpose(0, 2, 1)                                        # (B, N, M)
                gth[:, :, :-1] += 0.5 * gbar
                gth[:, :, 1:] += 0.5 * gbar
                tau = (self.present.T[None] * pr.gj[None, :, None]
                       * (theta[:, :, 1:] - theta[:, :, :-1]) / self.h[None, None, :])
                gth[:, :, 1:] += tau
                gth[:, :, :-1] -= tau
                for i in range(pr.n):
                    if pr.t_eff[i] > 0:
                        gth[:, i, 0] += pr.gj[i] / pr.t_eff[i] * (theta[:, i, 0] - pr.alpha[i])
        if load:
            r, chords, jr_full, e_half, jr_half = self.chain(w)
            carried = self.carried[None]
            torque = np.cross(chords, np.broadcast_to(carried, chords.shape))           # chord_k x N_k
            after = np.cumsum(torque[:, ::-1], axis=1)[:, ::-1]
            moment_after = np.concatenate([after[:, 1:], np.zeros_like(after[:, :1])], axis=1)  # sum k > j
            h = self.h[None, :, None]
            for c in range(2):
                # rotating element j's end (and everything distal) by R_{j+1} xi, xi = h Jr(h w) e_c
                xi = h * jr_full[..., :, c]
                axis = np.einsum('bjik,bjk->bji', r[:, 1:], xi)
                term1 = -np.sum(axis * moment_after, axis=2)
                # the element's own chord: h R_j exp(h/2 [w]) [(h/2) Jr(h w / 2) e_c]x e_z
                v = 0.5 * h * jr_half[..., :, c]
                v_cross_z = np.stack([v[..., 1], -v[..., 0], np.zeros_like(v[..., 0])], axis=-1)
                d_chord = h * np.einsum('bjik,bjk->bji', r[:, :-1],
                                        np.einsum('bjik,bjk->bji', e_half, v_cross_z))
                term2 = -np.sum(carried * d_chord, axis=2)
                gw[:, :, c] += term1 + term2
        out = np.concatenate([gw.reshape(bsz, -1), gth[:, self.theta_tube, self.theta_node]], axis=1)
        return out

    def metric(self):
        """The diagonal of the norm int (sum_i EI_i |dw|^2 + sum_i GJ_i dtheta_i^2 / L^2) ds in q."""
        pr = self.problem
        ei_sum = (self.present * pr.ei[None, :]).sum(axis=1) * self.h                  # per element
        node_len = np.zeros(self.m + 1)
        node_len[:-1] += 0.5 * self.h
        node_len[1:] += 0.5 * self.h
        theta_part = pr.gj[self.theta_tube] * node_len[self.theta_node] / pr.length ** 2
        return np.concatenate([np.repeat(ei_sum, 2), theta_part])

    def hessian(self, q, chunk=128):
        """Complex-step derivative of the gradient, column by column (in batches)."""
        q = np.asarray(q, dtype=float)
        size = self.size
        hess = np.zeros((size, size))
        step = 1e-30
        for lo in range(0, size, chunk):
            cols = np.arange(lo, min(size, lo + chunk))
            batch = np.tile(q.astype(complex), (cols.size, 1))
            batch[np.arange(cols.size), cols] += 1j * step
            internal = self.gradient(batch, internal=True, load=False).imag / step
            hess[:, cols] += internal.T
        wcols = np.arange(2 * self.m)                             # the load depends on w only
        for lo in range(0, wcols.size, chunk):
            cols = wcols[lo:lo + chunk]
            batch = np.tile(q.astype(complex), (cols.size, 1))
            batch[np.arange(cols.size), cols] += 1j * step
            loadpart = self.gradient(batch, internal=False, load=True).imag / step
            hess[:, cols] += loadpart.T
        return hess


@dataclasses.dataclass
class DiscreteEquilibrium:
    """The discrete rod's equilibrium near a shooting solution, and its second variation.

    q: coordinates; tip_position (m); tube_twists theta_i at e_i minus alpha_i (rad; zero in the rigid
    model); gradient_norm the max norm of dE/dq at the end; iterations of Newton; smallest_eigenvalue of
    the Hessian H against the norm int (sum_i EI_i |dw|^2 + sum_i GJ_i dtheta_i^2 / L^2) ds, i.e. of
    B^-1/2 H B^-1/2 with B that norm's diagonal in q (dimensionless; it tends to a limit as the elements
    shrink, and by Sylvester's law of inertia it has the sign of H's smallest); asymmetry
    max |H - H^T| / max |H| of that scaled Hessian (a wrong gradient would make it large); elements M.
    """

    q: np.ndarray
    tip_position: np.ndarray
    tube_twists: np.ndarray
    gradient_norm: float
    iterations: int
    smallest_eigenvalue: float
    asymmetry: float
    elements: int


def discrete_equilibrium(tubes, rotations, translations, equilibrium: Equilibrium, wrench=None,
                         gravity=None, elements=200, max_iterations=30) -> DiscreteEquilibrium:
    """Re-solve the discrete rod's equilibrium (dE/dq = 0, Newton) from a shooting equilibrium.

    Same configuration arguments as ``reference_solve``; the model is ``equilibrium.model``. A dead tip
    moment is not conservative in three dimensions, so it has no potential: a nonzero M is refused.
    Newton on the gradient (not a minimisation) so that it converges to saddles as well as minima.
    """
    problem = Problem(tubes, rotations, translations, wrench, gravity)
    if np.any(problem.moment != 0.0):
        raise ValueError('the energy test needs M = 0: a dead moment has no potential')
    rod = DiscreteRod(problem, equilibrium.model, elements)
    q = rod.initial(equilibrium)
    iterations = 0
    hess = rod.hessian(q)
    for iterations in range(1, max_iterations + 1):
        step = np.linalg.solve(0.5 * (hess + hess.T), rod.gradient(q)[0])
        q = q - step
        hess = rod.hessian(q)
        if np.max(np.abs(step)) < 1e-11:
            break
    g = rod.gradient(q)[0]
    scale = 1.0 / np.sqrt(rod.metric())
    hess = scale[:, None] * hess * scale[None, :]
    asym = float(np.max(np.abs(hess - hess.T)) / np.max(np.abs(hess)))
    smallest = float(eigh(0.5 * (hess + hess.T), eigvals_only=True, subset_by_index=[0, 0], driver='evr')[0])
    tip = rod.positions(q)[0, -1]
    _, theta = rod.unpack(q[None])
    twists = theta[0, np.arange(problem.n), rod.last_node] - problem.alpha
    return DiscreteEquilibrium(q=q, tip_position=tip, tube_twists=twists,
                               gradient_norm=float(np.max(np.abs(g))), iterations=iterations,
                               smallest_eigenvalue=smallest, asymmetry=asym, elements=rod.m)


def energy_stability(tubes, rotations, translations, equilibrium: Equilibrium, wrench=None, gravity=None,
                     elements=200) -> tuple[bool, float]:
    """(stable, smallest eigenvalue) by the discretised second variation of the total potential energy.

    Stable iff the Hessian of the discrete energy at its equilibrium (the one next to ``equilibrium``)
    is positive definite. The eigenvalue is the Hessian's smallest against a fixed norm (see
    ``DiscreteEquilibrium``): dimensionless, converging as the elements shrink, of the Hessian's sign.
    Only for M = 0 (a dead moment is not conservative); gravity and the tip force are included.
    """
    disc = discrete_equilibrium(tubes, rotations, translations, equilibrium, wrench, gravity, elements)
    return disc.smallest_eigenvalue > 0.0, disc.smallest_eigenvalue
