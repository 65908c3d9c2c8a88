"""The compiled shooting integrator of the N-tube Cosserat model (docs/model.md §14).

Everything a solve repeats runs here, compiled by numba: the right-hand side of the
equilibrium equations (§14.2) in a twist-free (Bishop) frame, classic fourth-order Runge-Kutta
steps on each piece with its length as a parameter (so that a translation's derivative is
the derivative of the same discrete map), the tangent (variational) equations of any set of
directions through the same stages, the distal residuals of the shooting problem and their
Jacobian, the conjugate-point test along s (§14.5), Newton iterations, and the Hermite
interpolation of the centerline samples. Python (solver.py) only prepares the arrays, follows
branches and builds the result.

The state (``nx = 15 + 2 N`` values): R, the twist-free frame, row-major (9); p (3); m, the
internal moment in base-frame components (3); theta_i, each tube's angle against R (N);
theta_i', its twist rate (N). A tube that has ended keeps its last values (its derivatives
are 0 on the pieces it is absent from). Each piece [s0, s0 + len] is integrated in
t = (s - s0) / len in [0, 1]: x_t = len f(x, s), in ``steps`` equal steps.

Models: TORSION (unknowns (R^T m)_xy(0) and theta_i'(0), N + 2) and RIGID (theta_i = alpha_i
throughout; unknowns m(0), 3).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

TORSION, RIGID = 0, 1
NODE_WIDTH_FIXED = 14    # a stored node: R (9), p (3), u_x, u_y; then theta (N), theta' (N)

__all__ = ['TORSION', 'RIGID', 'state_size', 'unknown_count', 'integrate', 'newton', 'samples_from_nodes',
           'quaternion_of']


@njit(cache=True)
def state_size(nt):
    return 15 + 2 * nt


@njit(cache=True)
def unknown_count(model, nt):
    return 3 if model == RIGID else nt + 2


@njit(cache=True)
def _initial_state(model, nt, alpha, teff, gj, y, x):
    """The base state (docs/model.md §14.3): p = 0, R = I, m(0) from the unknowns, and each
    tube's angle through its transmission, theta_i(0) = alpha_i + T_i theta_i'(0).
    """
    for k in range(x.shape[0]):
        x[k] = 0.0
    x[0] = 1.0
    x[4] = 1.0
    x[8] = 1.0
    if model == RIGID:
        x[12] = y[0]
        x[13] = y[1]
        x[14] = y[2]
        for i in range(nt):
            x[15 + i] = alpha[i]
    else:
        x[12] = y[0]
        x[13] = y[1]
        mz = 0.0
        for i in range(nt):
            rate = y[2 + i]
            x[15 + i] = alpha[i] + teff[i] * rate
            x[15 + nt + i] = rate
            mz += gj[i] * rate
        x[14] = mz


@njit(cache=True)
def _stage(model, nt, x, dx, ndir, tau, ln, dln, nend, dnend, gw, dgw, kp, pres, sei, gj, phi, f, df, cs,
           sn, uxy):
    """f = len * (the s-derivative of x) at t = tau on one piece, and the same for every
    tangent direction (the exact linearisation, so that RK stages commute with it).

    Bending (§14.2): (u_x, u_y) = ((R^T m)_xy + sum_i EI_i kappa_i (cos, sin)(theta_i + phi_i)) / sum EI
    torsion: GJ_i theta_i'' = EI_i kappa_i (sin(theta_i + phi_i) u_x - cos(theta_i + phi_i) u_y)
    R' = R [u]x (u_z = 0), p' = R e_z, m' = -(R e_z) x n, n = n_end + g w (s1 - s).
    """
    m0 = x[12]
    m1 = x[13]
    m2 = x[14]
    ux, uy = _curvature(nt, x, kp, pres, phi, sei, cs, sn)
    uxy[0] = ux
    uxy[1] = uy
    t0 = x[2]
    t1 = x[5]
    t2 = x[8]
    arm = ln * (1.0 - tau)
    n0 = nend[0] + gw[0] * arm
    n1 = nend[1] + gw[1] * arm
    n2 = nend[2] + gw[2] * arm
    # g: the s-derivative; f = ln g
    g0 = -uy * t0
    g3 = -uy * t1
    g6 = -uy * t2
    g1 = ux * t0
    g4 = ux * t1
    g7 = ux * t2
    g2 = uy * x[0] - ux * x[1]
    g5 = uy * x[3] - ux * x[4]
    g8 = uy * x[6] - ux * x[7]
    gm0 = -(t1 * n2 - t2 * n1)
    gm1 = -(t2 * n0 - t0 * n2)
    gm2 = -(t0 * n1 - t1 * n0)
    f[0] = ln * g0
    f[1] = ln * g1
    f[2] = ln * g2
    f[3] = ln * g3
    f[4] = ln * g4
    f[5] = ln * g5
    f[6] = ln * g6
    f[7] = ln * g7
    f[8] = ln * g8
    f[9] = ln * t0
    f[10] = ln * t1
    f[11] = ln * t2
    f[12] = ln * gm0
    f[13] = ln * gm1
    f[14] = ln * gm2
    for i in range(nt):
        f[15 + i] = 0.0
        f[15 + nt + i] = 0.0
        if model == TORSION and pres[i] != 0.0:
            f[15 + i] = ln * x[15 + nt + i]
            if kp[i] != 0.0:
                f[15 + nt + i] = ln * kp[i] * (sn[i] * ux - cs[i] * uy) / gj[i]
    for j in range(ndir):
        d = dx[j]
        e = df[j]
        dl = dln[j]
        dmbx = d[0] * m0 + d[3] * m1 + d[6] * m2 + x[0] * d[12] + x[3] * d[13] + x[6] * d[14]
        dmby = d[1] * m0 + d[4] * m1 + d[7] * m2 + x[1] * d[12] + x[4] * d[13] + x[7] * d[14]
        dux = dmbx
        duy = dmby
        if model == TORSION:
            for i in range(nt):
                if pres[i] != 0.0 and kp[i] != 0.0:
                    dux -= kp[i] * sn[i] * d[15 + i]
                    duy += kp[i] * cs[i] * d[15 + i]
        dux /= sei
        duy /= sei
        dt0 = d[2]
        dt1 = d[5]
        dt2 = d[8]
        # dR' = dR [u]x + R [du]x
        e[0] = ln * (-uy * dt0 - duy * t0) + dl * g0
        e[3] = ln * (-uy * dt1 - duy * t1) + dl * g3
        e[6] = ln * (-uy * dt2 - duy * t2) + dl * g6
        e[1] = ln * (ux * dt0 + dux * t0) + dl * g1
        e[4] = ln * (ux * dt1 + dux * t1) + dl * g4
        e[7] = ln * (ux * dt2 + dux * t2) + dl * g7
        e[2] = ln * (uy * d[0] - ux * d[1] + duy * x[0] - dux * x[1]) + dl * g2
        e[5] = ln * (uy * d[3] - ux * d[4] + duy * x[3] - dux * x[4]) + dl * g5
        e[8] = ln * (uy * d[6] - ux * d[7] + duy * x[6] - dux * x[7]) + dl * g8
        e[9] = ln * dt0 + dl * t0
        e[10] = ln * dt1 + dl * t1
        e[11] = ln * dt2 + dl * t2
        da = (1.0 - tau) * dl
        dn0 = dnend[j, 0] + gw[0] * da + dgw[j, 0] * arm
        dn1 = dnend[j, 1] + gw[1] * da + dgw[j, 1] * arm
        dn2 = dnend[j, 2] + gw[2] * da + dgw[j, 2] * arm
        e[12] = -ln * (dt1 * n2 - dt2 * n1 + t1 * dn2 - t2 * dn1) + dl * gm0
        e[13] = -ln * (dt2 * n0 - dt0 * n2 + t2 * dn0 - t0 * dn2) + dl * gm1
        e[14] = -ln * (dt0 * n1 - dt1 * n0 + t0 * dn1 - t1 * dn0) + dl * gm2
        for i in range(nt):
            e[15 + i] = 0.0
            e[15 + nt + i] = 0.0
            if model == TORSION and pres[i] != 0.0:
                e[15 + i] = ln * d[15 + nt + i] + dl * x[15 + nt + i]
                if kp[i] != 0.0:
                    q = kp[i] / gj[i]
                    dth = d[15 + i]
                    e[15 + nt + i] = (ln * q * (cs[i] * dth * ux + sn[i] * dux + sn[i] * dth * uy
                                                - cs[i] * duy)
                                      + dl * q * (sn[i] * ux - cs[i] * uy))


@njit(cache=True)
def _det(a, n, work):
    """Determinant of the leading n x n block of a (copied to work), by Gaussian
    elimination with partial pivoting.
    """
    for r in range(n):
        for c in range(n):
            work[r, c] = a[r, c]
    det = 1.0
    for c in range(n):
        piv = c
        big = abs(work[c, c])
        for r in range(c + 1, n):
            v = abs(work[r, c])
            if v > big:
                big = v
                piv = r
        if big == 0.0:
            return 0.0
        if piv != c:
            for k in range(n):
                tmp = work[c, k]
                work[c, k] = work[piv, k]
                work[piv, k] = tmp
            det = -det
        p = work[c, c]
        det *= p
        for r in range(c + 1, n):
            fac = work[r, c] / p
            if fac != 0.0:
                for k in range(c, n):
                    work[r, k] -= fac * work[c, k]
    return det


@njit(cache=True)
def _config_rows(model, nt, x, dx, ny, ended_rows, ended, rows):
    """The configuration part of the base family (docs/model.md §14.5): for each unknown's
    direction, the frame's rotation vector dphi = vee(R^T dR) (x and y: the tangent's turn)
    and each present tube's material angle, d theta_i + dphi_z; a tube that has ended
    contributes its frozen torsion row d theta_i'(e_i) instead.
    """
    for j in range(ny):
        d = dx[j]
        # A = R^T dR, dphi = vee(antisymmetric part)
        a21 = x[2] * d[1] + x[5] * d[4] + x[8] * d[7]
        a12 = x[1] * d[2] + x[4] * d[5] + x[7] * d[8]
        a02 = x[0] * d[2] + x[3] * d[5] + x[6] * d[8]
        a20 = x[2] * d[0] + x[5] * d[3] + x[8] * d[6]
        a10 = x[1] * d[0] + x[4] * d[3] + x[7] * d[6]
        a01 = x[0] * d[1] + x[3] * d[4] + x[6] * d[7]
        phx = 0.5 * (a21 - a12)
        phy = 0.5 * (a02 - a20)
        phz = 0.5 * (a10 - a01)
        rows[0, j] = phx
        rows[1, j] = phy
        if model == RIGID:
            rows[2, j] = phz
        else:
            for i in range(nt):
                if ended[i]:
                    rows[2 + i, j] = ended_rows[i, j]
                else:
                    rows[2 + i, j] = d[15 + i] + phz


@njit(cache=True)
def integrate(model, nt, plen, psteps, psumei, pw, pk, ppres, pend, pstar, ktip, gj, phi, teff, alpha,
              force, moment, gravity, y, dinit, dlen, dforce, dmoment, dgravity, nstab, nodes, node_s,
              residual, dresidual, xend, dxend, capture, dcapture, stab):
    """Integrate base to tip once; fill the residual, its derivatives along ``ndir``
    tangent directions, the end state and the captured values.

    dinit (ndir, nx): each direction's base perturbation; dlen (ndir, P): its rate of each
    piece's length; dforce, dmoment (ndir, 3): its rate of the tip force and moment.
    The first ``nstab`` directions (the unknowns', or 0) are tested for conjugate points.
    capture: theta_1 and theta_N at the end of the piece pstar, where the outer tube ends
    (theta_N frozen there if the innermost ended before). stab: [no conjugate point on
    (0, L), the tip's pivots all positive, s of the first conjugate point or -1, det]. With
    store, every piece start and step end stores its node (R, p, u_x, u_y, theta, theta')
    in nodes and its s in node_s.
    Returns the number of nodes stored. (The direction count and whether to store are the
    arrays' sizes: a literal argument would compile a copy of this function of its own.)
    """
    ndir = dinit.shape[0]
    store = node_s.shape[0] > 0
    nx = 15 + 2 * nt
    npieces = plen.shape[0]
    ny = nstab
    x = np.empty(nx)
    _initial_state(model, nt, alpha, teff, gj, y, x)
    dx = np.empty((ndir, nx))
    for j in range(ndir):
        for k in range(nx):
            dx[j, k] = dinit[j, k]
    # The force at each piece's end: F + g * (weight per g beyond it) (dead loads, §14.2)
    beyond = 0.0
    nends = np.empty((npieces, 3))
    dnends = np.empty((npieces, ndir, 3))
    dbeyond = np.zeros(ndir)
    for p in range(npieces - 1, -1, -1):
        for a in range(3):
            nends[p, a] = force[a] + gravity[a] * beyond
        for j in range(ndir):
            for a in range(3):
                dnends[p, j, a] = dforce[j, a] + gravity[a] * dbeyond[j] + dgravity[j, a] * beyond
        beyond += pw[p] * plen[p]
        for j in range(ndir):
            dbeyond[j] += pw[p] * dlen[j, p]
    ks = np.empty((4, nx))
    xs = np.empty(nx)
    dks = np.empty((4, ndir, nx))
    dxs = np.empty((ndir, nx))
    dgw = np.empty((ndir, 3))
    cs = np.zeros(nt)
    sn = np.zeros(nt)
    uxy = np.zeros(2)
    gw = np.empty(3)
    dln = np.empty(ndir)
    ended = np.zeros(nt, dtype=np.bool_)
    ended_rows = np.zeros((nt, max(ny, 1)))
    nrow = 2 + nt if model == TORSION else 3
    rows = np.zeros((max(nrow, 1), max(ny, 1)))
    work = np.zeros((max(nrow, 1), max(nrow, 1)))
    stab[0] = 1.0
    stab[1] = 1.0
    stab[2] = -1.0
    nnode = 0
    s_here = 0.0
    for p in range(npieces):
        ln = plen[p]
        if store:   # each piece starts a node of its own: u jumps where a piece starts
            _store_node(model, nt, x, nnode, gj, pk[p], ppres[p], phi, psumei[p], nodes, cs, sn)
            node_s[nnode] = s_here
            nnode += 1
        steps = psteps[p]
        h = 1.0 / steps
        sei = psumei[p]
        kp = pk[p]
        pres = ppres[p]
        for a in range(3):
            gw[a] = gravity[a] * pw[p]
        nend = nends[p]
        dnend = dnends[p]
        for j in range(ndir):
            dln[j] = dlen[j, p]
            for a in range(3):
                dgw[j, a] = dgravity[j, a] * pw[p]
        for st in range(steps):
            tau = st * h
            for k in range(nx):
                xs[k] = x[k]
            for j in range(ndir):
                for k in range(nx):
                    dxs[j, k] = dx[j, k]
            for q in range(4):
                # classic RK4: stages at 0, 1/2, 1/2, 1 of the step
                at = tau if q == 0 else (tau + h if q == 3 else tau + 0.5 * h)
                _stage(model, nt, xs, dxs, ndir, at, ln, dln, nend, dnend, gw, dgw, kp, pres, sei, gj, phi,
                       ks[q], dks[q], cs, sn, uxy)
                if q < 3:
                    c = h if q == 2 else 0.5 * h
                    for k in range(nx):
                        xs[k] = x[k] + c * ks[q, k]
                    for j in range(ndir):
                        for k in range(nx):
                            dxs[j, k] = dx[j, k] + c * dks[q, j, k]
            w = h / 6.0
            for k in range(nx):
                x[k] += w * (ks[0, k] + 2.0 * ks[1, k] + 2.0 * ks[2, k] + ks[3, k])
            for j in range(ndir):
                for k in range(nx):
                    dx[j, k] += w * (dks[0, j, k] + 2.0 * dks[1, j, k] + 2.0 * dks[2, j, k] + dks[3, j, k])
            s_here_step = s_here + ln * (st + 1) * h
            if store:
                _store_node(model, nt, x, nnode, gj, kp, pres, phi, sei, nodes, cs, sn)
                node_s[nnode] = s_here_step
                nnode += 1
            if ny > 0 and stab[0] != 0.0 and (p < npieces - 1 or st < steps - 1):
                _config_rows(model, nt, x, dx, ny, ended_rows, ended, rows)
                if _det(rows, nrow, work) <= 0.0:
                    stab[0] = 0.0
                    stab[2] = s_here_step
        s_here += ln
        # The piece's end: tubes that end here leave their torsion rows (their torque-free
        # condition, §14.3) and are absent beyond.
        for i in range(nt):
            if pend[p, i] != 0 and i != ktip:
                residual[2 + i] = x[15 + nt + i]
                for j in range(ndir):
                    dresidual[j, 2 + i] = dx[j, 15 + nt + i]
                if ny > 0 and model == TORSION and p < npieces - 1:
                    # replacing a configuration row by a momentum row keeps the sign of the
                    # determinant iff that pivot of the Riccati matrix is positive (§14.5)
                    if stab[1] != 0.0:
                        _config_rows(model, nt, x, dx, ny, ended_rows, ended, rows)
                        before = _det(rows, nrow, work)
                        for j in range(ny):
                            ended_rows[i, j] = dx[j, 15 + nt + i]
                        ended[i] = True
                        _config_rows(model, nt, x, dx, ny, ended_rows, ended, rows)
                        after = _det(rows, nrow, work)
                        if before * after <= 0.0:
                            stab[1] = 0.0
                    else:
                        for j in range(ny):
                            ended_rows[i, j] = dx[j, 15 + nt + i]
                        ended[i] = True
        if p == pstar:
            capture[0] = x[15]
            capture[1] = x[15 + nt - 1]
            for j in range(ndir):
                dcapture[j, 0] = dx[j, 15]
                dcapture[j, 1] = dx[j, 15 + nt - 1]
    # The tip: n(L) = F by construction; (R^T (m - M))_xy = 0; the tip tube's torsion
    # GJ_k theta_k' = (R^T M)_z; the other tubes ending here torque-free.
    sei = psumei[npieces - 1]
    mm0 = x[12] - moment[0]
    mm1 = x[13] - moment[1]
    mm2 = x[14] - moment[2]
    rbx = (x[0] * mm0 + x[3] * mm1 + x[6] * mm2) / sei
    rby = (x[1] * mm0 + x[4] * mm1 + x[7] * mm2) / sei
    mbz = x[2] * moment[0] + x[5] * moment[1] + x[8] * moment[2]
    residual[0] = rbx
    residual[1] = rby
    if model == RIGID:
        residual[2] = (x[2] * mm0 + x[5] * mm1 + x[8] * mm2) / sei
    else:
        residual[2 + ktip] = x[15 + nt + ktip] - mbz / gj[ktip]
    for j in range(ndir):
        d = dx[j]
        dm0 = d[12] - dmoment[j, 0]
        dm1 = d[13] - dmoment[j, 1]
        dm2 = d[14] - dmoment[j, 2]
        dresidual[j, 0] = (d[0] * mm0 + d[3] * mm1 + d[6] * mm2 + x[0] * dm0 + x[3] * dm1 + x[6] * dm2) / sei
        dresidual[j, 1] = (d[1] * mm0 + d[4] * mm1 + d[7] * mm2 + x[1] * dm0 + x[4] * dm1 + x[7] * dm2) / sei
        if model == RIGID:
            dresidual[j, 2] = (d[2] * mm0 + d[5] * mm1 + d[8] * mm2
                               + x[2] * dm0 + x[5] * dm1 + x[8] * dm2) / sei
        else:
            dmbz = (d[2] * moment[0] + d[5] * moment[1] + d[8] * moment[2]
                    + x[2] * dmoment[j, 0] + x[5] * dmoment[j, 1] + x[8] * dmoment[j, 2])
            dresidual[j, 2 + ktip] = d[15 + nt + ktip] - dmbz / gj[ktip]
    for k in range(nx):
        xend[k] = x[k]
    for j in range(ndir):
        for k in range(nx):
            dxend[j, k] = dx[j, k]
    if ny > 0 and stab[0] != 0.0:
        # The tip's free end: replace the remaining configuration rows by the linearised
        # natural conditions one at a time (torsion rows of the tubes ending here, then the
        # bending rows); every pivot positive <=> the terminal form is positive (§14.5).
        _config_rows(model, nt, x, dx, ny, ended_rows, ended, rows)
        det_prev = _det(rows, nrow, work)
        if det_prev <= 0.0:
            stab[0] = 0.0
            stab[2] = s_here
        if model == TORSION:
            for i in range(nt - 1, -1, -1):
                if not ended[i]:
                    for j in range(ny):
                        rows[2 + i, j] = dresidual[j, 2 + i]
                    ended[i] = True
                    for j in range(ny):
                        ended_rows[i, j] = dresidual[j, 2 + i]
                    det_now = _det(rows, nrow, work)
                    if det_now * det_prev <= 0.0:
                        stab[1] = 0.0
                    det_prev = det_now
        for r in range(3 if model == RIGID else 2):
            for j in range(ny):
                rows[r, j] = dresidual[j, r]
            det_now = _det(rows, nrow, work)
            if det_now * det_prev <= 0.0:
                stab[1] = 0.0
            det_prev = det_now
        stab[3] = det_prev
    return nnode


@njit(cache=True)
def _curvature(nt, x, kp, pres, phi, sei, cs, sn):
    """(u_x, u_y) of the twist-free frame (docs/model.md §14.2): ((R^T m)_xy + sum_i EI_i kappa_i
    (cos, sin)(theta_i + phi_i)) / sum EI, the curved tubes' cos and sin left in cs, sn.
    """
    ux = x[0] * x[12] + x[3] * x[13] + x[6] * x[14]
    uy = x[1] * x[12] + x[4] * x[13] + x[7] * x[14]
    for i in range(nt):
        if pres[i] != 0.0 and kp[i] != 0.0:
            a = x[15 + i] + phi[i]
            c = math.cos(a)
            s = math.sin(a)
            cs[i] = c
            sn[i] = s
            ux += kp[i] * c
            uy += kp[i] * s
    return ux / sei, uy / sei


@njit(cache=True)
def _store_node(model, nt, x, n, gj, kp, pres, phi, sei, nodes, cs, sn):
    for k in range(12):
        nodes[n, k] = x[k]
    ux, uy = _curvature(nt, x, kp, pres, phi, sei, cs, sn)
    nodes[n, 12] = ux
    nodes[n, 13] = uy
    for i in range(nt):
        nodes[n, 14 + i] = x[15 + i]
        nodes[n, 14 + nt + i] = x[15 + nt + i]


@njit(cache=True)
def _solve_small(a, b, n, out):
    """out = a^-1 b for an n x n matrix (Gaussian elimination, partial pivoting); False if
    singular.
    """
    m = np.empty((n, n + 1))
    for r in range(n):
        for c in range(n):
            m[r, c] = a[r, c]
        m[r, n] = b[r]
    for c in range(n):
        piv = c
        big = abs(m[c, c])
        for r in range(c + 1, n):
            if abs(m[r, c]) > big:
                big = abs(m[r, c])
                piv = r
        if big == 0.0 or not math.isfinite(big):
            return False
        if piv != c:
            for k in range(n + 1):
                tmp = m[c, k]
                m[c, k] = m[piv, k]
                m[piv, k] = tmp
        for r in range(c + 1, n):
            fac = m[r, c] / m[c, c]
            for k in range(c, n + 1):
                m[r, k] -= fac * m[c, k]
    for r in range(n - 1, -1, -1):
        acc = m[r, n]
        for k in range(r + 1, n):
            acc -= m[r, k] * out[k]
        out[r] = acc / m[r, r]
    return True


@njit(cache=True, inline='always')   # one copy: inside solve_point (compile time)
def newton(model, nt, plen, psteps, psumei, pw, pk, ppres, pend, pstar, ktip, gj, phi, teff, alpha,
           force, moment, gravity, y, jac, have_jac, max_iterations, residual_tolerance, nodes, node_s,
           xend, capture, first):
    """Solve the N + 2 (rigid: 3) distal conditions for the base unknowns, in place in y.

    With have_jac, first chord iterations on jac (the previous solution's d residual / d y);
    if they stall, Newton's iterations with the exact Jacobian of the discrete map (the
    tangent equations of the unknowns' directions). jac is left holding the last exact
    Jacobian (when one was computed). Returns (converged, iterations, last residual norm).
    """
    nx = 15 + 2 * nt
    ny = 3 if model == RIGID else nt + 2
    npieces = plen.shape[0]
    residual = np.zeros(ny)
    step = np.zeros(ny)
    stab = np.zeros(4)
    none0 = np.zeros((0, nx))
    none_len = np.zeros((0, npieces))
    none3 = np.zeros((0, 3))
    none_r = np.zeros((0, ny))
    none_c = np.zeros((0, 2))
    dinit = np.zeros((ny, nx))
    unknown_directions(model, nt, teff, gj, dinit)
    dlen = np.zeros((ny, npieces))
    dres = np.zeros((ny, ny))
    dxend = np.empty((ny, nx))
    dcap = np.zeros((ny, 2))
    zero3 = np.zeros((ny, 3))
    untested = ny - ny        # no conjugate-point test inside Newton (not a literal: see integrate)
    b = np.empty((ny, ny))
    norm_prev = np.inf
    exact = not have_jac
    lam = 1.0
    y_prev = y.copy()
    for r in range(ny):
        first[r] = 0.0
    taken = False
    iterations = 0
    norm = np.inf
    for it in range(max_iterations):
        iterations = it + 1
        if exact:
            integrate(model, nt, plen, psteps, psumei, pw, pk, ppres, pend, pstar, ktip, gj, phi, teff,
                      alpha, force, moment, gravity, y, dinit, dlen, zero3, zero3, zero3, untested,
                      nodes, node_s, residual, dres, xend, dxend, capture, dcap, stab)
            for r in range(ny):
                for c in range(ny):
                    b[r, c] = dres[c, r]
                    jac[r, c] = b[r, c]
        else:
            integrate(model, nt, plen, psteps, psumei, pw, pk, ppres, pend, pstar, ktip, gj, phi, teff,
                      alpha, force, moment, gravity, y, none0, none_len, none3, none3, none3, untested,
                      nodes, node_s, residual, none_r, xend, none0, capture, none_c, stab)
        norm = 0.0
        for r in range(ny):
            v = abs(residual[r])
            if not math.isfinite(v):
                norm = np.inf
                break
            if v > norm:
                norm = v
        if norm <= residual_tolerance:
            return True, iterations, norm
        if norm >= norm_prev and norm_prev < np.inf:
            if not exact:
                exact = True          # the chord stalls: take the exact Jacobian from here
                continue
            if lam > 1.0 / 64.0:
                # Newton's step went too far (far from a root, as in a snap's search): back
                # along it until the residual falls
                lam *= 0.5
                for r in range(ny):
                    y[r] = y_prev[r] - lam * step[r]
                continue
            return False, iterations, norm
        if not exact and norm > 0.25 * norm_prev:
            exact = True              # the chord converges too slowly: exact from here
            norm_prev = norm
            continue
        if not exact and taken:
            # Broyden's update of the chord along the step just taken, s = -step: with
            # J step = r_prev, (r - r_prev - J s) = r, so J += r s^T / (s . s)
            ss = 0.0
            for r in range(ny):
                ss += step[r] * step[r]
            if ss > 0.0:
                for r in range(ny):
                    for c in range(ny):
                        jac[r, c] -= residual[r] * step[c] / ss
        norm_prev = norm
        ok = _solve_small(b if exact else jac, residual, ny, step)
        if not ok:
            return False, iterations, norm
        lam = 1.0
        for r in range(ny):
            y_prev[r] = y[r]
            y[r] -= step[r]
            if not taken:
                first[r] = -step[r]
        taken = True
    return False, iterations, norm


@njit(cache=True)
def unknown_directions(model, nt, teff, gj, dinit):
    """Each unknown's base perturbation in the first ny rows of dinit (its tangent
    direction's initial state): (R^T m)_xy(0), then theta_i'(0) with theta_i(0) moving by
    T_i and m_z(0) by GJ_i (rigid: m(0)).
    """
    ny = 3 if model == RIGID else nt + 2
    for r in range(ny):
        for k in range(dinit.shape[1]):
            dinit[r, k] = 0.0
    dinit[0, 12] = 1.0
    dinit[1, 13] = 1.0
    if model == RIGID:
        dinit[2, 14] = 1.0
    else:
        for i in range(nt):
            dinit[2 + i, 15 + i] = teff[i]
            dinit[2 + i, 15 + nt + i] = 1.0
            dinit[2 + i, 14] = gj[i]


@njit(cache=True)
def quaternion_of(r00, r01, r02, r10, r11, r12, r20, r21, r22, out, k):
    """(x, y, z, w), w >= 0, of a rotation matrix by Shepperd's method, normalised (the
    matrix is a rotation only to the integration's error).
    """
    tr = r00 + r11 + r22
    if tr >= r00 and tr >= r11 and tr >= r22:
        w = 0.5 * math.sqrt(max(1.0 + tr, 0.0))
        f = 0.25 / w
        qx = (r21 - r12) * f
        qy = (r02 - r20) * f
        qz = (r10 - r01) * f
    elif r00 >= r11 and r00 >= r22:
        qx = 0.5 * math.sqrt(max(1.0 + r00 - r11 - r22, 0.0))
        f = 0.25 / qx
        w = (r21 - r12) * f
        qy = (r01 + r10) * f
        qz = (r02 + r20) * f
    elif r11 >= r22:
        qy = 0.5 * math.sqrt(max(1.0 + r11 - r00 - r22, 0.0))
        f = 0.25 / qy
        w = (r02 - r20) * f
        qx = (r01 + r10) * f
        qz = (r12 + r21) * f
    else:
        qz = 0.5 * math.sqrt(max(1.0 + r22 - r00 - r11, 0.0))
        f = 0.25 / qz
        w = (r10 - r01) * f
        qx = (r02 + r20) * f
        qy = (r12 + r21) * f
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + w * w)
    if w < 0.0:
        norm = -norm
    out[k, 0] = qx / norm
    out[k, 1] = qy / norm
    out[k, 2] = qz / norm
    out[k, 3] = w / norm


@njit(cache=True)
def samples_from_nodes(nt, nodes, node_s, nnode, s_out, tube_ends, positions, quaternions, angles):
    """The centerline at the arc lengths s_out by cubic Hermite interpolation between the
    step ends (p with p' = R e_z; R with R' = R [u]x; theta with theta'), the frame turned
    into the outer tube's material frame R Rz(theta_1) (frozen beyond its end), quaternions
    normalised. angles (n, N): each tube's theta_i(s), NaN beyond its end.
    """
    j = 0
    rr = np.empty(9)
    for k in range(s_out.shape[0]):
        s = s_out[k]
        while j < nnode - 2 and node_s[j + 1] < s:
            j += 1
        s0 = node_s[j]
        s1 = node_s[j + 1]
        h = s1 - s0
        if h > 0.0:
            t = (s - s0) / h
        else:
            t = 0.0
        if t < 0.0:
            t = 0.0
        if t > 1.0:
            t = 1.0
        t2 = t * t
        t3 = t2 * t
        h00 = 2.0 * t3 - 3.0 * t2 + 1.0
        h10 = (t3 - 2.0 * t2 + t) * h
        h01 = -2.0 * t3 + 3.0 * t2
        h11 = (t3 - t2) * h
        a = nodes[j]
        b = nodes[j + 1]
        for c in range(3):
            # p' = R e_z: the third column
            positions[k, c] = h00 * a[9 + c] + h10 * a[3 * c + 2] + h01 * b[9 + c] + h11 * b[3 * c + 2]
        # R' = R [u]x with u = (u_x, u_y, 0)
        for r in range(3):
            for col in range(3):
                if col == 0:
                    da = -a[13] * a[3 * r + 2]
                    db = -b[13] * b[3 * r + 2]
                elif col == 1:
                    da = a[12] * a[3 * r + 2]
                    db = b[12] * b[3 * r + 2]
                else:
                    da = a[13] * a[3 * r] - a[12] * a[3 * r + 1]
                    db = b[13] * b[3 * r] - b[12] * b[3 * r + 1]
                rr[3 * r + col] = h00 * a[3 * r + col] + h10 * da + h01 * b[3 * r + col] + h11 * db
        for i in range(nt):
            if s <= tube_ends[i] * (1.0 + 1e-15) + 1e-15:
                angles[k, i] = (h00 * a[14 + i] + h10 * a[14 + nt + i] + h01 * b[14 + i]
                                + h11 * b[14 + nt + i])
            else:
                angles[k, i] = np.nan
        th = h00 * a[14] + h10 * a[14 + nt] + h01 * b[14] + h11 * b[14 + nt]
        if s > tube_ends[0]:
            th = nodes[nnode - 1, 14]   # frozen beyond the outer tube's end
        c = math.cos(th)
        sn = math.sin(th)
        # F = R Rz(th): columns c R0 + s R1, -s R0 + c R1, R2
        f00 = c * rr[0] + sn * rr[1]
        f10 = c * rr[3] + sn * rr[4]
        f20 = c * rr[6] + sn * rr[7]
        f01 = -sn * rr[0] + c * rr[1]
        f11 = -sn * rr[3] + c * rr[4]
        f21 = -sn * rr[6] + c * rr[7]
        quaternion_of(f00, f01, rr[2], f10, f11, rr[5], f20, f21, rr[8], quaternions, k)


@njit(cache=True)
def solve_point(model, nt, plen, psteps, psumei, pw, pk, ppres, pend, pstar, ktip, gj, phi, teff, alpha,
                force, moment, gravity, y, jac, have_jac, max_iterations, residual_tolerance,
                hom_init, hom_len, hom_force, hom_moment, hom_gravity, has_hom,
                nodes, node_s, xend, capture, info, predictor, dunknowns, first, scale):
    """One equilibrium near y (in place), with everything a solve reports about it.

    Newton (newton) on the fine steps psteps, the nodes stored at the converged unknowns;
    then one pass on half the steps with the tangent equations of the unknowns (and of the
    homotopy direction, with has_hom): its d residual / d y goes to jac (the next solve's
    chord), its conjugate-point test to info, its d y / d (homotopy) to predictor, and,
    compared with the fine pass at the same y, the step-doubling estimate of the fine pass's
    error (docs/model.md §14.4).
    info: [converged, iterations, residual, no conjugate point, terminal pivots positive,
    s of a conjugate point (-1: none), det of the shooting Jacobian, position error (m),
    angle error (rad), how far Newton went beyond its first step and that step's size (both
    max-norms of the unknowns times ``scale``)]. dunknowns (ny, 15 + 2N): the coarse pass's
    d (end state) / d y.
    """
    nx = 15 + 2 * nt
    ny = 3 if model == RIGID else nt + 2
    npieces = plen.shape[0]
    y_start = y.copy()
    converged, iterations, norm = newton(model, nt, plen, psteps, psumei, pw, pk, ppres, pend, pstar, ktip,
                                         gj, phi, teff, alpha, force, moment, gravity, y, jac, have_jac,
                                         max_iterations, residual_tolerance, nodes, node_s, xend, capture,
                                         first)
    for k in range(info.shape[0]):
        info[k] = 0.0
    info[0] = 1.0 if converged else 0.0
    info[1] = iterations
    info[2] = norm
    beyond = 0.0
    size = 0.0
    for r in range(ny):
        beyond = max(beyond, abs((y[r] - y_start[r] - first[r]) * scale[r]))
        size = max(size, abs(first[r] * scale[r]))
    info[9] = beyond
    info[10] = size
    if not converged:
        return
    coarse = np.empty(npieces, dtype=np.int64)
    for p in range(npieces):
        coarse[p] = psteps[p] // 2 if psteps[p] > 1 else 1
    ndir = ny + (1 if has_hom else 0)
    dinit = np.zeros((ndir, nx))
    unknown_directions(model, nt, teff, gj, dinit)
    dlen = np.zeros((ndir, npieces))
    dforce = np.zeros((ndir, 3))
    dmoment = np.zeros((ndir, 3))
    dgravity = np.zeros((ndir, 3))
    if has_hom:
        for k in range(nx):
            dinit[ny, k] = hom_init[k]
        for p in range(npieces):
            dlen[ny, p] = hom_len[p]
        for a in range(3):
            dforce[ny, a] = hom_force[a]
            dmoment[ny, a] = hom_moment[a]
            dgravity[ny, a] = hom_gravity[a]
    residual = np.zeros(ny)
    dres = np.zeros((ndir, ny))
    xc = np.empty(nx)
    dxc = np.empty((ndir, nx))
    capc = np.zeros(2)
    dcapc = np.zeros((ndir, 2))
    stab = np.zeros(4)
    no_nodes = np.zeros((0, nodes.shape[1]))
    no_s = np.zeros(0)
    integrate(model, nt, plen, coarse, psumei, pw, pk, ppres, pend, pstar, ktip, gj, phi, teff, alpha,
              force, moment, gravity, y, dinit, dlen, dforce, dmoment, dgravity, ny, no_nodes, no_s,
              residual, dres, xc, dxc, capc, dcapc, stab)
    for r in range(ny):
        for c in range(ny):
            jac[r, c] = dres[c, r]
    for j in range(ny):
        for k in range(nx):
            dunknowns[j, k] = dxc[j, k]
    info[3] = stab[0]
    info[4] = stab[1]
    info[5] = stab[2]
    info[6] = stab[3]
    rhs = np.empty(ny)
    if has_hom:
        for r in range(ny):
            rhs[r] = -dres[ny, r]
        if not _solve_small(jac, rhs, ny, predictor):
            for r in range(ny):
                predictor[r] = 0.0
    # Step doubling: the coarse pass's own solution is y + dy, dy = -B^-1 r_coarse(y); its
    # outputs differ from the fine pass's by about 15 times the fine pass's error (RK4).
    dy = np.zeros(ny)
    for r in range(ny):
        rhs[r] = -residual[r]
    if not _solve_small(jac, rhs, ny, dy):
        info[7] = np.inf
        info[8] = np.inf
        return
    perr = 0.0
    for a in range(3):
        v = xc[9 + a] - xend[9 + a]
        for j in range(ny):
            v += dxc[j, 9 + a] * dy[j]
        perr = max(perr, abs(v))
    aerr = 0.0
    for a in range(3):
        v = xc[3 * a + 2] - xend[3 * a + 2]
        for j in range(ny):
            v += dxc[j, 3 * a + 2] * dy[j]
        aerr = max(aerr, abs(v))
    for i in range(nt):
        v = xc[15 + i] - xend[15 + i]
        for j in range(ny):
            v += dxc[j, 15 + i] * dy[j]
        aerr = max(aerr, abs(v))
    v = (capc[1] - capc[0]) - (capture[1] - capture[0])
    for j in range(ny):
        v += (dcapc[j, 1] - dcapc[j, 0]) * dy[j]
    aerr = max(aerr, abs(v))
    info[7] = perr / 15.0
    info[8] = aerr / 15.0


@njit(cache=True)
def outputs(nt, nodes, node_s, nnode, s_out, tube_ends, xend, capture, alpha, tip, positions, quaternions,
            profiles, twist_profile, tip_material):
    """A solution's samples and its tip tube's frame in one call (docs/model.md §14.1, §14.4):
    positions, quaternions and each tube's theta_i(s) - alpha_i (profiles, NaN beyond its end)
    at s_out (samples_from_nodes); alpha(s), the innermost against the outermost, each frozen
    past its end, up to the outer tube's end and the distal twist beyond (twist_profile); the
    tip tube's material frame R(L) Rz(theta_k(L)) as a quaternion (tip_material (1, 4)).
    """
    if s_out.shape[0]:
        samples_from_nodes(nt, nodes, node_s, nnode, s_out, tube_ends, positions, quaternions, profiles)
    distal = capture[1] - capture[0]
    for k in range(s_out.shape[0]):
        s = s_out[k]
        if s <= tube_ends[0]:
            inner = profiles[k, nt - 1] if s <= tube_ends[nt - 1] else xend[15 + nt - 1]
            twist_profile[k] = inner - profiles[k, 0]
        else:
            twist_profile[k] = distal
        for i in range(nt):
            profiles[k, i] -= alpha[i]
    th = xend[15 + tip]
    c = math.cos(th)
    sn = math.sin(th)
    quaternion_of(c * xend[0] + sn * xend[1], -sn * xend[0] + c * xend[1], xend[2],
                  c * xend[3] + sn * xend[4], -sn * xend[3] + c * xend[4], xend[5],
                  c * xend[6] + sn * xend[7], -sn * xend[6] + c * xend[7], xend[8], tip_material, 0)
