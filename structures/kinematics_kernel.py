"""Compiled section kinematics: the nodes' Rxyz coordinates to the stations' beam-axis point,
velocity, angular velocity, c2 point and section frame (:meth:`RotorModel._interp`).

One numba loop over blades and stations does what the numpy version did in ~40 array
operations on ``[nb, ns, 3, 3]`` arrays (~0.6 ms per call, called before every Newton
residual): the same formulas in the same order (node rotation ``Rx(a) Ry(b) Rz(c)``, angular
velocity ``e_x da + Rx(a) e_y db + Rx(a) Ry(b) e_z dc``, the deformation rotation
``D = R R_ref^T`` interpolated along the geodesic ``D0 exp(xi log(D0^T D1))``), results equal
to round-off.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, inline="always")
def rotvec_matrix_into(r0, r1, r2, E):
    """Rodrigues: ``E = I + k1 S + k2 S S`` of the rotation vector ``r``, ``S = skew(r)``."""
    t = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    if t < 1e-8:
        k1 = 1.0 - t ** 2 / 6.0
        k2 = 0.5 - t ** 2 / 24.0
    else:
        k1 = math.sin(t) / t
        k2 = (1.0 - math.cos(t)) / t ** 2
    S00, S01, S02 = 0.0, -r2, r1
    S10, S11, S12 = r2, 0.0, -r0
    S20, S21, S22 = -r1, r0, 0.0
    E[0, 0] = 1.0 + k1 * S00 + k2 * (S00 * S00 + S01 * S10 + S02 * S20)
    E[0, 1] = k1 * S01 + k2 * (S00 * S01 + S01 * S11 + S02 * S21)
    E[0, 2] = k1 * S02 + k2 * (S00 * S02 + S01 * S12 + S02 * S22)
    E[1, 0] = k1 * S10 + k2 * (S10 * S00 + S11 * S10 + S12 * S20)
    E[1, 1] = 1.0 + k1 * S11 + k2 * (S10 * S01 + S11 * S11 + S12 * S21)
    E[1, 2] = k1 * S12 + k2 * (S10 * S02 + S11 * S12 + S12 * S22)
    E[2, 0] = k1 * S20 + k2 * (S20 * S00 + S21 * S10 + S22 * S20)
    E[2, 1] = k1 * S21 + k2 * (S20 * S01 + S21 * S11 + S22 * S21)
    E[2, 2] = 1.0 + k1 * S22 + k2 * (S20 * S02 + S21 * S12 + S22 * S22)


@njit(cache=True, nogil=True, inline="always")
def rxyz_matrix_into(a, b, c, R):
    """``R = Rx(a) Ry(b) Rz(c)`` written into ``R`` (Exudyn's Rxyz node rotation)."""
    ca, sa, cb, sb, cc, sc = math.cos(a), math.sin(a), math.cos(b), math.sin(b), math.cos(c), math.sin(c)
    R[0, 0] = cb * cc
    R[0, 1] = -cb * sc
    R[0, 2] = sb
    R[1, 0] = ca * sc + sa * sb * cc
    R[1, 1] = ca * cc - sa * sb * sc
    R[1, 2] = -sa * cb
    R[2, 0] = sa * sc - ca * sb * cc
    R[2, 1] = sa * cc + ca * sb * sc
    R[2, 2] = ca * cb


@njit(cache=True, nogil=True)
def interpolate_sections(q, qt, idx, ref_pos, ref_ang, ref_rot_T, element, xi, c2_arm,
                         ref_frame, axis, vel, omega, c2, frame):
    """Fill ``axis, vel (of the c2 point), omega, c2 [nb, ns, 3]`` and ``frame [nb, ns, 3, 3]``
    (Exudyn frame) from the coordinates ``q``, velocities ``qt`` and the node index ``idx[nb,
    nn, 6]``; ``c2_arm = ref_c2 - ref_axis`` of the stations."""
    nb, nn = idx.shape[0], idx.shape[1]
    ns = element.size
    pos = np.empty((nn, 3))
    v = np.empty((nn, 3))
    w = np.empty((nn, 3))
    D = np.empty((nn, 3, 3))
    R = np.empty((3, 3))
    rel = np.empty((3, 3))
    E = np.empty((3, 3))
    Dm = np.empty((3, 3))
    for k in range(nb):
        for n in range(nn):
            for i in range(3):
                pos[n, i] = ref_pos[k, n, i] + q[idx[k, n, i]]
                v[n, i] = qt[idx[k, n, i]]
            a = ref_ang[k, n, 0] + q[idx[k, n, 3]]
            b = ref_ang[k, n, 1] + q[idx[k, n, 4]]
            c = ref_ang[k, n, 2] + q[idx[k, n, 5]]
            da, db, dc = qt[idx[k, n, 3]], qt[idx[k, n, 4]], qt[idx[k, n, 5]]
            ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
            w[n, 0] = da + sb * dc
            w[n, 1] = ca * db - sa * cb * dc
            w[n, 2] = sa * db + ca * cb * dc
            rxyz_matrix_into(a, b, c, R)
            for i in range(3):  # D = R R_ref^T
                for j in range(3):
                    D[n, i, j] = R[i, 0] * ref_rot_T[k, n, 0, j] + R[i, 1] * ref_rot_T[k, n, 1, j] \
                        + R[i, 2] * ref_rot_T[k, n, 2, j]
        for s in range(ns):
            e = element[s]
            x1 = xi[s]
            x0 = 1.0 - x1
            for i in range(3):
                axis[k, s, i] = x0 * pos[e, i] + x1 * pos[e + 1, i]
                vel[k, s, i] = x0 * v[e, i] + x1 * v[e + 1, i]
                omega[k, s, i] = x0 * w[e, i] + x1 * w[e + 1, i]
            for i in range(3):  # rel = D0^T D1
                for j in range(3):
                    rel[i, j] = D[e, 0, i] * D[e + 1, 0, j] + D[e, 1, i] * D[e + 1, 1, j] \
                        + D[e, 2, i] * D[e + 1, 2, j]
            # matrix -> rotation vector (angle < pi), scaled by xi
            tr = min(max((rel[0, 0] + rel[1, 1] + rel[2, 2] - 1.0) * 0.5, -1.0), 1.0)
            th = math.acos(tr)
            sn = math.sin(th)
            fac = 1.0 + th ** 2 / 6.0 if sn < 1e-8 else th / sn
            r0 = 0.5 * (rel[2, 1] - rel[1, 2]) * fac * x1
            r1 = 0.5 * (rel[0, 2] - rel[2, 0]) * fac * x1
            r2 = 0.5 * (rel[1, 0] - rel[0, 1]) * fac * x1
            rotvec_matrix_into(r0, r1, r2, E)  # Rodrigues
            for i in range(3):  # Dm = D0 E
                for j in range(3):
                    Dm[i, j] = D[e, i, 0] * E[0, j] + D[e, i, 1] * E[1, j] + D[e, i, 2] * E[2, j]
            for i in range(3):
                c2[k, s, i] = axis[k, s, i] + (Dm[i, 0] * c2_arm[k, s, 0] + Dm[i, 1] * c2_arm[k, s, 1]
                                               + Dm[i, 2] * c2_arm[k, s, 2])
                for j in range(3):
                    frame[k, s, i, j] = Dm[i, 0] * ref_frame[k, s, 0, j] + Dm[i, 1] * ref_frame[k, s, 1, j] \
                        + Dm[i, 2] * ref_frame[k, s, 2, j]
            # velocity of the c2 point: axis velocity + omega x (c2 - axis)
            d0 = c2[k, s, 0] - axis[k, s, 0]
            d1 = c2[k, s, 1] - axis[k, s, 1]
            d2 = c2[k, s, 2] - axis[k, s, 2]
            o0, o1, o2 = omega[k, s, 0], omega[k, s, 1], omega[k, s, 2]
            vel[k, s, 0] += o1 * d2 - o2 * d1
            vel[k, s, 1] += o2 * d0 - o0 * d2
            vel[k, s, 2] += o0 * d1 - o1 * d0


@njit(cache=True, nogil=True)
def ground_kinematics(q, qt, idx, ref_pos, ref_ang, ref_rot_T, element, xi, c2_arm, ref_frame,
                      R_ground, rotor_centre, hub_index, position, frame, velocity, omega,
                      axis_position, hub_rotation):
    """:func:`interpolate_sections` turned into the ground frame (``x_ground = rotor_centre +
    R_ground x`` for points, ``R_ground v`` for vectors and frames), filling ``position`` (c2
    point), ``velocity`` (of the c2 point), ``omega``, ``axis_position [nb, ns, 3]`` and
    ``frame [nb, ns, 3, 3]``; the products in numpy's order (``c2 @ R_ground.T``,
    ``R_ground @ frame``) so that an axis-aligned ``R_ground`` gives the same bits. Also the
    hub node's rotation ``hub_rotation [3, 3]`` (model frame) from its Rxyz coordinates at
    ``q[hub_index + 3:hub_index + 6]``."""
    nb, ns = idx.shape[0], element.size
    rxyz_matrix_into(q[hub_index + 3], q[hub_index + 4], q[hub_index + 5], hub_rotation)
    axis = np.empty((nb, ns, 3))
    vel = np.empty((nb, ns, 3))
    w = np.empty((nb, ns, 3))
    c2 = np.empty((nb, ns, 3))
    fr = np.empty((nb, ns, 3, 3))
    interpolate_sections(q, qt, idx, ref_pos, ref_ang, ref_rot_T, element, xi, c2_arm,
                         ref_frame, axis, vel, w, c2, fr)
    R = R_ground
    for k in range(nb):
        for s in range(ns):
            for i in range(3):
                position[k, s, i] = rotor_centre[i] + (c2[k, s, 0] * R[i, 0] + c2[k, s, 1] * R[i, 1]
                                                       + c2[k, s, 2] * R[i, 2])
                axis_position[k, s, i] = rotor_centre[i] + (
                    axis[k, s, 0] * R[i, 0] + axis[k, s, 1] * R[i, 1] + axis[k, s, 2] * R[i, 2])
                velocity[k, s, i] = vel[k, s, 0] * R[i, 0] + vel[k, s, 1] * R[i, 1] \
                    + vel[k, s, 2] * R[i, 2]
                omega[k, s, i] = w[k, s, 0] * R[i, 0] + w[k, s, 1] * R[i, 1] + w[k, s, 2] * R[i, 2]
                for j in range(3):
                    frame[k, s, i, j] = R[i, 0] * fr[k, s, 0, j] + R[i, 1] * fr[k, s, 1, j] \
                        + R[i, 2] * fr[k, s, 2, j]


@njit(cache=True, nogil=True)
def lump_loads(force, moment, has_moment, width, offset, position, frame, axis_position,
               element, xi, R_ground, node_force, node_moment):
    """Consistent node loads of per-length station loads (:meth:`RotorModel.nodal_loads`):
    strip ``F = width force`` at ``p = position + frame[:, 0] offset_c + frame[:, 1]
    offset_n``, moment ``M = (p - axis) x F (+ width moment)``, node ``i`` of the element
    gets ``N_i F`` and ``N_i M`` (linear shape functions: ``1 - xi`` and ``xi``); the node
    sums (ground frame) turned into the Exudyn frame, ``node_force = sum @ R_ground``.
    Fills ``node_force``, ``node_moment [nb, nn, 3]``."""
    nb, nn, ns = node_force.shape[0], node_force.shape[1], element.size
    fg = np.zeros((nn, 3))
    mg = np.zeros((nn, 3))
    R = R_ground
    for k in range(nb):
        fg[:] = 0.0
        mg[:] = 0.0
        for s in range(ns):
            wd = width[s]
            f0, f1, f2 = force[k, s, 0] * wd, force[k, s, 1] * wd, force[k, s, 2] * wd
            o0, o1 = offset[s, 0], offset[s, 1]
            a0 = position[k, s, 0] + frame[k, s, 0, 0] * o0 + frame[k, s, 0, 1] * o1 - axis_position[k, s, 0]
            a1 = position[k, s, 1] + frame[k, s, 1, 0] * o0 + frame[k, s, 1, 1] * o1 - axis_position[k, s, 1]
            a2 = position[k, s, 2] + frame[k, s, 2, 0] * o0 + frame[k, s, 2, 1] * o1 - axis_position[k, s, 2]
            m0 = a1 * f2 - a2 * f1
            m1 = a2 * f0 - a0 * f2
            m2 = a0 * f1 - a1 * f0
            if has_moment:
                m0 += moment[k, s, 0] * wd
                m1 += moment[k, s, 1] * wd
                m2 += moment[k, s, 2] * wd
            e = element[s]
            for node, w in ((e, 1.0 - xi[s]), (e + 1, xi[s])):  # the element's two nodes
                fg[node, 0] += w * f0
                fg[node, 1] += w * f1
                fg[node, 2] += w * f2
                mg[node, 0] += w * m0
                mg[node, 1] += w * m1
                mg[node, 2] += w * m2
        for n in range(nn):
            for j in range(3):
                node_force[k, n, j] = fg[n, 0] * R[0, j] + fg[n, 1] * R[1, j] + fg[n, 2] * R[2, j]
                node_moment[k, n, j] = mg[n, 0] * R[0, j] + mg[n, 1] * R[1, j] + mg[n, 2] * R[2, j]
