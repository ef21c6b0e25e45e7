"""Compiled structural part of :class:`.state.StateChart` (both directions): per node the
same formulas as the vectorised rotation helpers of :mod:`structures.rotations`, in one loop
(the numpy version, ~40 array operations on ``[nb, nn, 3, 3]`` arrays, cost ~0.7 ms per
coupled step of the linearisation; results equal to round-off)."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from structures.kinematics_kernel import rotvec_matrix_into as _rotvec
from structures.kinematics_kernel import rxyz_matrix_into as _rxyz


@njit(cache=True, nogil=True)
def chart_structure(q, qt, idx, ref_pos, ref_ang, p_ref, R_ref, v_ref, w_ref, frames, d_omega,
                    out):
    """``out[nb, nn, 12]``: position, rotation-vector (``R R_ref^T``), velocity (less the rigid
    spin ``d_omega e_x x p_ref``) and angular-velocity (less ``d_omega e_x``) perturbations of
    every node in its blade's frame ``frames[k]`` (columns: the local axes)."""
    nb, nn = idx.shape[0], idx.shape[1]
    R = np.empty((3, 3))
    E = np.empty((3, 3))
    g = np.empty((4, 3))
    for k in range(nb):
        for n in range(nn):
            a = ref_ang[k, n, 0] + q[idx[k, n, 3]]
            b = ref_ang[k, n, 1] + q[idx[k, n, 4]]
            c = ref_ang[k, n, 2] + q[idx[k, n, 5]]
            _rxyz(a, b, c, R)
            ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
            da, db, dc = qt[idx[k, n, 3]], qt[idx[k, n, 4]], qt[idx[k, n, 5]]
            w0 = da + sb * dc
            w1 = ca * db - sa * cb * dc
            w2 = sa * db + ca * cb * dc
            for i in range(3):  # E = R R_ref^T
                for j in range(3):
                    E[i, j] = R[i, 0] * R_ref[k, n, j, 0] + R[i, 1] * R_ref[k, n, j, 1] \
                        + R[i, 2] * R_ref[k, n, j, 2]
            tr = min(max((E[0, 0] + E[1, 1] + E[2, 2] - 1.0) * 0.5, -1.0), 1.0)
            th = math.acos(tr)
            sn = math.sin(th)
            fac = 1.0 + th ** 2 / 6.0 if sn < 1e-8 else th / sn
            g[1, 0] = 0.5 * (E[2, 1] - E[1, 2]) * fac
            g[1, 1] = 0.5 * (E[0, 2] - E[2, 0]) * fac
            g[1, 2] = 0.5 * (E[1, 0] - E[0, 1]) * fac
            for i in range(3):
                g[0, i] = (ref_pos[k, n, i] + q[idx[k, n, i]]) - p_ref[k, n, i]
            # spin velocity d_omega e_x x p_ref = d_omega (0, -p_z, p_y)
            g[2, 0] = qt[idx[k, n, 0]] - v_ref[k, n, 0] - d_omega * 0.0
            g[2, 1] = qt[idx[k, n, 1]] - v_ref[k, n, 1] - d_omega * (-p_ref[k, n, 2])
            g[2, 2] = qt[idx[k, n, 2]] - v_ref[k, n, 2] - d_omega * p_ref[k, n, 1]
            g[3, 0] = w0 - w_ref[k, n, 0] - d_omega
            g[3, 1] = w1 - w_ref[k, n, 1] - d_omega * 0.0
            g[3, 2] = w2 - w_ref[k, n, 2] - d_omega * 0.0
            for m in range(4):
                for i in range(3):
                    out[k, n, 3 * m + i] = frames[k, 0, i] * g[m, 0] + frames[k, 1, i] * g[m, 1] \
                        + frames[k, 2, i] * g[m, 2]


@njit(cache=True, nogil=True)
def chart_structure_inverse(st, idx, ref_pos, ref_ang, p_ref, R_ref, v_ref, w_ref, ang_ref,
                            frames, d_omega, q, qt):
    """Inverse of :func:`chart_structure`: node coordinates and velocities written into ``q``
    and ``qt`` from the local perturbations ``st[nb, nn, 12]`` (Rxyz angles on the branch of
    the reference's, rates from the angular velocity)."""
    nb, nn = idx.shape[0], idx.shape[1]
    G = np.empty((4, 3))
    E = np.empty((3, 3))
    R = np.empty((3, 3))
    for k in range(nb):
        for n in range(nn):
            for m in range(4):  # local -> global
                for i in range(3):
                    G[m, i] = frames[k, i, 0] * st[k, n, 3 * m] + frames[k, i, 1] * st[k, n, 3 * m + 1] \
                        + frames[k, i, 2] * st[k, n, 3 * m + 2]
            r0, r1, r2 = G[1, 0], G[1, 1], G[1, 2]
            _rotvec(r0, r1, r2, E)
            for i in range(3):  # R = E R_ref
                for j in range(3):
                    R[i, j] = E[i, 0] * R_ref[k, n, 0, j] + E[i, 1] * R_ref[k, n, 1, j] \
                        + E[i, 2] * R_ref[k, n, 2, j]
            b = math.asin(min(max(R[0, 2], -1.0), 1.0))
            a = math.atan2(-R[1, 2], R[2, 2])
            c = math.atan2(-R[0, 1], R[0, 0])
            ang = (a, b, c)
            for i in range(3):  # branch of the reference: ref + angle(exp(i (x - ref)))
                d = ang[i] - ang_ref[k, n, i]
                ang_i = ang_ref[k, n, i] + math.atan2(math.sin(d), math.cos(d))
                q[idx[k, n, 3 + i]] = ang_i - ref_ang[k, n, i]
                if i == 0:
                    a = ang_i
                elif i == 1:
                    b = ang_i
            for i in range(3):
                q[idx[k, n, i]] = p_ref[k, n, i] + G[0, i] - ref_pos[k, n, i]
            qt[idx[k, n, 0]] = v_ref[k, n, 0] + G[2, 0] + d_omega * 0.0
            qt[idx[k, n, 1]] = v_ref[k, n, 1] + G[2, 1] + d_omega * (-p_ref[k, n, 2])
            qt[idx[k, n, 2]] = v_ref[k, n, 2] + G[2, 2] + d_omega * p_ref[k, n, 1]
            w0 = w_ref[k, n, 0] + G[3, 0] + d_omega
            w1 = w_ref[k, n, 1] + G[3, 1]
            w2 = w_ref[k, n, 2] + G[3, 2]
            # w = e_x da + (0, ca, sa) db + (sb, -sa cb, ca cb) dc, solved for the rates
            ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
            dc = (-sa * w1 + ca * w2) / cb
            db = ca * w1 + sa * w2
            da = w0 - sb * dc
            qt[idx[k, n, 3]] = da
            qt[idx[k, n, 4]] = db
            qt[idx[k, n, 5]] = dc
