"""The torsion model's equilibria: every root of input_for, its stability, and the branch a
continuous input follows (docs/model.md §6.3, §6.4, §7).

twist.py gives the shooting function input_for(a_L) (the input that holds the distal value
a_L). Every equilibrium for an input is a root of that one scalar function; ``Branches``
samples it once per tube set and translation, finds the roots from the samples, decides
stability from the run of the function a root lies on, and follows a branch by walking
along the runs, snapping at folds as a quasi-static rig does. The names of twist.py that
callers reach through this module (overlap, Overlap, twist_state) are imported here.
"""
from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..tubes import TubeSet
from .twist import TWO_PI, Overlap, input_for, input_for_scalar, jacobi_positive, overlap, twist_state

__all__ = ['Overlap', 'overlap', 'twist_state', 'Branches', 'branches', 'Equilibrium']


@dataclass(frozen=True)
class Equilibrium:
    """One equilibrium: distal twist alpha(L) (rad) and whether it is stable."""

    distal_twist: float
    stable: bool


class Branches:
    """All equilibria of one tube set at one translation, as runs of ``input_for``.

    input_for(a) - a is 2 pi periodic; it is sampled once on a periodic grid. Between
    folds (where d input/d a = 0) input_for is monotone; each monotone run is one branch
    of equilibria. Increasing runs are stable when the Jacobi field stays positive
    (the number of unstable modes only changes at folds), decreasing runs are unstable.
    """

    GRID = 1024
    BRACKET_CELLS = 1 << 20   # grid cells searched at once by brackets()

    def __init__(self, ov: Overlap):
        self.ov = ov
        n = self.GRID
        self.h = TWO_PI / n
        self.a0 = -math.pi
        grid = self.a0 + self.h * np.arange(n + 1)
        values = input_for(ov, grid)
        self.offset = values[:n] - grid[:n]              # periodic part, one period
        self.amplitude = float(np.max(np.abs(self.offset)))
        self.rising = np.diff(values) > 0.0              # interval j -> j+1
        self.period_values = values                      # input_for on one period, n + 1 points
        if np.all(self.rising):
            self.starts = None                           # one run: unique for every input
        else:
            self.starts = np.flatnonzero(self.rising != np.roll(self.rising, 1))
        stable_pts = jacobi_positive(ov, grid[:n])
        self.stable_interval = self.rising & (stable_pts | np.roll(stable_pts, -1))
        self.unique = self.starts is None
        if self.unique:
            self._inverse_cubics(values)

    def _inverse_cubics(self, values):
        """Per grid interval, the cubic a(v) through the four nearest grid points.

        For a monotone input_for the inverse is smooth: the cubic's value is a first guess
        within about h^4 of the root and its slope is d a_L / d input to about h^3, so one
        Newton step with it reaches the float's resolution.
        """
        n, h = self.GRID, self.h
        v = np.concatenate([[values[n - 1] - TWO_PI], values, [values[1] + TWO_PI]])  # j = -1 .. n + 1
        a = self.a0 + h * np.arange(-1, n + 2)
        j = np.arange(n)
        z = [v[j + i] - v[j + 1] for i in range(4)]     # the four abscissae, relative to v_j
        y = [a[j + i] for i in range(4)]
        # Newton's divided differences, then expanded to powers of z
        d1 = [(y[i + 1] - y[i]) / (z[i + 1] - z[i]) for i in range(3)]
        d2 = [(d1[i + 1] - d1[i]) / (z[i + 2] - z[i]) for i in range(2)]
        d3 = (d2[1] - d2[0]) / (z[3] - z[0])
        z0, z1, z2 = z[0], z[1], z[2]
        coef = np.stack([y[0] - d1[0] * z0 + d2[0] * z0 * z1 - d3 * z0 * z1 * z2,
                         d1[0] - d2[0] * (z0 + z1) + d3 * (z0 * z1 + z0 * z2 + z1 * z2),
                         d2[0] - d3 * (z0 + z1 + z2),
                         d3], 1)
        self._cubic = coef.tolist()
        self._cubic_array = coef
        self._pv = values[:n].tolist()
        self._pv_array = values[:n].copy()

    def invert_many(self, target) -> tuple[np.ndarray, np.ndarray]:
        """invert for an array of targets: the roots and their interval indices.

        Cubic guess, a Newton step with its slope, a secant step; inputs whose last step
        was not at the float's resolution are refined by regula falsi in their interval.
        """
        target = np.asarray(target, dtype=float)
        turns = np.floor((target - self._pv[0]) / TWO_PI)
        local = target - TWO_PI * turns
        j = np.clip(np.searchsorted(self._pv_array, local, side='right') - 1, 0, self.GRID - 1)
        c = self._cubic_array[j]
        z = local - self._pv_array[j]
        a0 = c[:, 0] + z * (c[:, 1] + z * (c[:, 2] + z * c[:, 3]))
        slope = c[:, 1] + z * (2.0 * c[:, 2] + 3.0 * z * c[:, 3])
        f0 = input_for(self.ov, a0) - local
        a1 = a0 - f0 * slope
        f1 = input_for(self.ov, a1) - local
        denom = f1 - f0
        step = np.where(denom != 0.0, f1 * (a1 - a0) / np.where(denom != 0.0, denom, 1.0), 0.0)
        a2 = a1 - step
        bad = np.abs(step) > 1e-12 * (1.0 + np.abs(a2))
        jj = j + self.GRID * turns.astype(np.int64)
        if np.any(bad):
            a2[bad] = self.refine(local[bad] + TWO_PI * turns[bad], jj[bad]) - TWO_PI * turns[bad]
        jj = np.floor((a2 - self.a0) / self.h).astype(np.int64) + self.GRID * turns.astype(np.int64)
        return a2 + TWO_PI * turns, jj

    def invert(self, target: float) -> tuple[float, int]:
        """The one root of input_for(a) = target (unique case) and its interval index."""
        turns = math.floor((target - self._pv[0]) / TWO_PI)
        local = target - TWO_PI * turns
        j = bisect_right(self._pv, local) - 1
        j = min(max(j, 0), self.GRID - 1)
        c0, c1, c2, c3 = self._cubic[j]
        z = local - self._pv[j]
        a0 = c0 + z * (c1 + z * (c2 + z * c3))
        slope = c1 + z * (2.0 * c2 + 3.0 * z * c3)
        f0 = input_for_scalar(self.ov, a0) - local
        a1 = a0 - f0 * slope
        if abs(a1 - a0) > 1e-9:  # a poor guess (steep input_for): a secant step, then check
            f1 = input_for_scalar(self.ov, a1) - local
            a2 = a1 - f1 * (a1 - a0) / (f1 - f0) if f1 != f0 else a1
            if abs(a2 - a1) > 1e-9:
                jj = j + self.GRID * turns
                a = self._refine_one(target, jj)
                return a, jj
            a1 = a2
        jj = int(math.floor((a1 - self.a0) / self.h))
        return a1 + TWO_PI * turns, jj + self.GRID * turns

    # -- the grid, extended periodically over all integers j ---------------------------
    def point(self, j):
        j = np.asarray(j)
        return self.a0 + self.h * j

    def value(self, j):
        j = np.asarray(j)
        return self.point(j) + self.offset[np.mod(j, self.GRID)]

    def interval_of(self, a: float) -> int:
        return int(math.floor((a - self.a0) / self.h))

    def run_of(self, j: int) -> tuple[float, float]:
        """Interval indices (first, last) of the run holding interval j (+-inf: unbounded)."""
        if self.starts is None:
            return -math.inf, math.inf
        n = self.GRID
        r = j % n
        base = j - r
        starts = self.starts
        i = np.searchsorted(starts, r, side='right') - 1
        first = base + (starts[i] if i >= 0 else starts[-1] - n)
        nxt = np.searchsorted(starts, r, side='right')
        last = base + (starts[nxt] if nxt < len(starts) else starts[0] + n) - 1
        return int(first), int(last)

    # -- roots -----------------------------------------------------------------------
    def _window(self, target):
        target = np.atleast_1d(np.asarray(target, dtype=float))
        lo = np.floor((target - self.amplitude - self.a0) / self.h).astype(np.int64) - 2
        hi = np.ceil((target + self.amplitude - self.a0) / self.h).astype(np.int64) + 2
        return target, lo, hi

    def brackets(self, target):
        """For each target input (shifted), the intervals j whose ends bracket a root.

        Returns (target index, interval j) arrays, sorted by target then j. Targets go in
        chunks of at most BRACKET_CELLS grid cells, so a wide window (a long transmission
        on a stiff pair) over a long sweep stays small in memory.
        """
        target, lo, hi = self._window(target)
        width = int(np.max(hi - lo)) + 1
        chunk = max(1, self.BRACKET_CELLS // width)
        found_rows, found_j = [], []
        for start in range(0, target.size, chunk):
            part = slice(start, start + chunk)
            j = lo[part, None] + np.arange(width)[None, :]
            f = self.value(j) - target[part, None]
            valid = j[:, 1:] <= hi[part, None]
            f0, f1 = f[:, :-1], f[:, 1:]
            # Half-open intervals [a_j, a_j+1): a root on a grid point belongs to one interval only.
            hit = valid & ((f0 == 0.0) | ((f0 < 0.0) & (f1 > 0.0)) | ((f0 > 0.0) & (f1 < 0.0)))
            rows, cols = np.nonzero(hit)
            found_rows.append(rows + start)
            found_j.append(j[rows, cols])
        if len(found_rows) == 1:
            return found_rows[0], found_j[0]
        return np.concatenate(found_rows), np.concatenate(found_j)

    def refine(self, target, j, iterations=60):
        """Roots a in interval j of input_for(a) = target (Illinois regula falsi, vectorised)."""
        target = np.asarray(target, dtype=float)
        a_lo = self.point(j).astype(float)
        a_hi = a_lo + self.h
        f_lo = input_for(self.ov, a_lo) - target
        f_hi = input_for(self.ov, a_hi) - target
        exact = f_lo == 0.0
        f_tol = 2e-16 * (1.0 + np.abs(target))
        for _ in range(iterations):
            denom = f_hi - f_lo
            safe = np.where(denom != 0.0, denom, 1.0)
            a_new = np.where(denom != 0.0, a_hi - f_hi * (a_hi - a_lo) / safe, 0.5 * (a_lo + a_hi))
            f_new = input_for(self.ov, a_new) - target
            keep = np.sign(f_new) == np.sign(f_hi)
            # Illinois: when the same end is retained, halve its value so it moves next time.
            f_lo = np.where(keep, 0.5 * f_lo, f_hi)
            a_lo = np.where(keep, a_lo, a_hi)
            a_hi, f_hi = a_new, f_new
            if np.all((np.abs(a_hi - a_lo) <= 1e-15 * (1.0 + np.abs(a_hi))) | (np.abs(f_new) <= f_tol)):
                break
        return np.where(exact, self.point(j), a_hi)

    def roots(self, target: float):
        """All roots (ascending) with their interval indices, for one shifted input."""
        if self.unique:
            # Monotone everywhere: one root, found by bisection on one period's grid values.
            turns = math.floor((target - self.period_values[0]) / TWO_PI)
            local = target - TWO_PI * turns
            jj = int(np.searchsorted(self.period_values, local, side='right')) - 1 + self.GRID * turns
            j = np.array([jj])
            return np.array([self._refine_one(target, jj)]), j
        _, j = self.brackets(target)
        if j.size == 0:
            return np.empty(0), j
        return np.array([self._refine_one(target, int(jj)) for jj in j]), j

    def _refine_one(self, target: float, j: int) -> float:
        """One root in interval j: secant steps kept inside the bracket (floats, no numpy)."""
        ov = self.ov
        a_lo = self.a0 + self.h * j
        a_hi = a_lo + self.h
        f_lo = input_for_scalar(ov, a_lo) - target
        if f_lo == 0.0:
            return a_lo
        f_hi = input_for_scalar(ov, a_hi) - target
        a, f = a_hi, f_hi
        a_old, f_old = a_lo, f_lo
        for _ in range(60):
            a_new = a - f * (a - a_old) / (f - f_old) if f != f_old else 0.5 * (a_lo + a_hi)
            if not a_lo < a_new < a_hi:
                a_new = 0.5 * (a_lo + a_hi)  # the secant left the bracket: bisect
            f_new = input_for_scalar(ov, a_new) - target
            if f_new == 0.0:
                return a_new
            if (f_new > 0.0) == (f_lo > 0.0):
                a_lo, f_lo = a_new, f_new
            else:
                a_hi, f_hi = a_new, f_new
            step = abs(a_new - a)
            a_old, f_old, a, f = a, f, a_new, f_new
            if step <= 4e-16 * (1.0 + abs(a)) or a_hi - a_lo <= 4e-16 * (1.0 + abs(a)):
                break
        return a

    def root_in_run(self, target: float, run: tuple) -> tuple[float, int] | None:
        a, j = self.roots(target)
        inside = (j >= run[0]) & (j <= run[1])
        if not np.any(inside):
            return None
        i = int(np.flatnonzero(inside)[0])
        return float(a[i]), int(j[i])

    def is_stable(self, j) -> np.ndarray:
        return self.stable_interval[np.mod(np.asarray(j), self.GRID)]

    def start(self, target: float) -> tuple[float, int]:
        """The equilibrium a rig starts in at this input: stable, with a_L nearest the input."""
        return self.start_near(target, target)

    def follow(self, a_from: float, t_from: float, t_to: float, j_from: int | None = None,
               max_snaps: int = 64):
        """The equilibrium reached from (a_from at input t_from) by moving the input to t_to.

        Walks along the run that holds a_from; where the run ends (a fold) before t_to,
        the tubes snap to the nearest stable equilibrium of another run at the fold's
        input and go on from there. Returns (a, interval j, snapped count).
        """
        j = self.interval_of(a_from) if j_from is None else int(j_from)
        if not (self.is_stable(j) or self.unique):
            a_from, j = self.start_near(t_from, a_from)
        snaps = 0
        t = t_from
        while True:
            run = self.run_of(j)
            found = self.root_in_run(t_to, run)
            if found is not None:
                return found[0], found[1], snaps
            if snaps >= max_snaps:
                break
            direction = 1.0 if t_to > t else -1.0
            # The fold: the run's extreme end in the direction of travel.
            end_j = run[1] + 1 if self.rising[run[1] % self.GRID] == (direction > 0) else run[0]
            t_fold = float(self.value(end_j))
            a_fold = float(self.point(end_j))
            a, jj = self.roots(t_fold + direction * 1e-9)
            other = (jj < run[0]) | (jj > run[1])
            stable = other & self.is_stable(jj)
            pool = np.flatnonzero(stable) if np.any(stable) else np.flatnonzero(other)
            if pool.size == 0:
                break
            i = pool[np.argmin(np.abs(a[pool] - a_fold))]
            j = int(jj[i])
            t = t_fold
            snaps += 1
        a, j = self.start_near(t_to, a_from)
        return a, j, snaps

    def start_near(self, target: float, a_near: float) -> tuple[float, int]:
        """The stable equilibrium at this input nearest the distal value ``a_near``."""
        a, j = self.roots(target)
        stable = self.is_stable(j)
        pool = np.flatnonzero(stable) if np.any(stable) else np.arange(a.size)
        i = pool[np.argmin(np.abs(a[pool] - a_near))]
        return float(a[i]), int(j[i])


@lru_cache(maxsize=128)
def branches(tubes: TubeSet, translation: float) -> Branches:
    """Cached: the branches depend only on the tubes and the translation, not the input."""
    return Branches(overlap(tubes, translation))
