"""Section kinematics in, loads out: the data the coupled rotor model exchanges with a structure.

Frames and signs (used by every module of the package):

* ``shaft_axis`` is the unit vector of the rotor axis pointing downwind (the direction in which
  the wind crosses the rotor). ``omega`` is the rotor speed about it [rad/s].
* Per blade and section: ``chord`` (unit, leading edge -> trailing edge), ``normal`` (unit, towards
  the suction side), both including pitch, aerodynamic twist and elastic torsion. The third axis is
  ``chord x normal``.
* Angle of attack ``alpha = atan2(V . normal, V . chord)`` of the relative air velocity ``V``
  projected on the section plane: a flow hitting the pressure side is a positive AoA.
* Induced velocities follow the sign convention of eqs 2.1-2.2 / 2.31: ``u_axial`` > 0 reduces the
  flow through the rotor (``V -= u_axial * shaft_axis``), ``u_tangential`` > 0 increases the in-plane
  relative speed (wake rotation against the blade motion).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from numba import njit


@dataclass(frozen=True)
class SectionKinematics:
    """Motion of every aerodynamic section of every blade at one instant (global frame)."""

    position: np.ndarray  # [nb, ns, 3] aerodynamic calculation point
    chord: np.ndarray  # [nb, ns, 3] unit, leading edge -> trailing edge
    normal: np.ndarray  # [nb, ns, 3] unit, towards the suction side
    velocity: np.ndarray  # [nb, ns, 3] structural velocity of the calculation point
    wind: np.ndarray  # [nb, ns, 3] free wind at the calculation point
    rotor_centre: np.ndarray  # [3]
    shaft_axis: np.ndarray  # [3] unit, downwind
    omega: float  # rotor speed about shaft_axis [rad/s]
    azimuth: np.ndarray  # [nb] blade azimuth [rad]
    # [nb, ns] pitch rate of the section [rad/s], nose up: the component of its angular
    # velocity about -(chord x normal) (the omega of the dynamic stall model's
    # non-circulatory terms); None: the sections do not rotate about their span axis
    pitch_rate: np.ndarray | None = None
    # free wind at any points [..., 3] -> [..., 3] at this instant (the far-wake polar grid
    # points); None: the grid interpolates the section winds
    free_wind: Callable[[np.ndarray], np.ndarray] | None = None


@dataclass(frozen=True)
class RotorFrame:
    """Rotor-plane directions at each section, derived from the kinematics."""

    radius: np.ndarray  # [nb, ns] distance from the rotor axis
    tangential: np.ndarray  # [nb, ns, 3] unit, direction of the blade motion due to rotation
    axial: np.ndarray  # [3] = shaft_axis


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (component-wise: np.cross is slow for small arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def section_pitch_rate(angular_velocity: np.ndarray, chord: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Nose-up pitch rate ``-omega . (chord x normal)`` [nb, ns] of sections rotating with
    ``angular_velocity[nb, ns, 3]`` (a nose-up rotation turns the chord towards -normal)."""
    return -np.sum(angular_velocity * cross(chord, normal), axis=-1)


def rotor_frame(kin: SectionKinematics) -> RotorFrame:
    """Radius and direction of rotation of each section (perpendicular to the blade axis)."""
    sense = 1.0 if kin.omega >= 0.0 else -1.0
    radius = np.empty(kin.position.shape[:2])
    tangential = np.empty(kin.position.shape)
    frame_kernel(kin.position, np.asarray(kin.rotor_centre, dtype=float),
                 np.asarray(kin.shaft_axis, dtype=float), sense, radius, tangential)
    return RotorFrame(radius=radius, tangential=tangential, axial=kin.shaft_axis)


@njit(cache=True, nogil=True, error_model="numpy")
def frame_kernel(position, centre, axial, sense, radius, tangential):
    """Fills ``radius[nb, ns]``, ``tangential[nb, ns, 3]``: in-plane distance from the rotor
    axis and ``sense axial x in_plane / radius`` (``sense`` the sign of the rotor speed)."""
    nb, ns, _ = position.shape
    a0, a1, a2 = axial[0], axial[1], axial[2]
    for b in range(nb):
        for s in range(ns):
            r0 = position[b, s, 0] - centre[0]
            r1 = position[b, s, 1] - centre[1]
            r2 = position[b, s, 2] - centre[2]
            along = r0 * a0 + r1 * a1 + r2 * a2
            p0, p1, p2 = r0 - along * a0, r1 - along * a1, r2 - along * a2
            rad = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
            radius[b, s] = rad
            scale = sense / (rad if rad > 1e-12 else 1e-12)
            tangential[b, s, 0] = (a1 * p2 - a2 * p1) * scale
            tangential[b, s, 1] = (a2 * p0 - a0 * p2) * scale
            tangential[b, s, 2] = (a0 * p1 - a1 * p0) * scale


@dataclass(frozen=True)
class VelocityTriangle:
    """Eqs 2.1-2.4 in vector form, for all blades and sections."""

    v_oop: np.ndarray  # [nb, ns] relative flow through the rotor plane (along shaft_axis)
    v_ip: np.ndarray  # [nb, ns] in-plane relative speed perpendicular to the blade (eq. 2.2)
    v_rel: np.ndarray  # [nb, ns] relative speed in the section plane
    alpha: np.ndarray  # [nb, ns] quasi-steady angle of attack (eq. 2.4)
    inflow_angle: np.ndarray  # [nb, ns] phi, eq. 2.3
    v_chord: np.ndarray  # [nb, ns] relative velocity along the chord (LE -> TE)
    v_normal: np.ndarray  # [nb, ns] relative velocity along the normal (to the suction side)
    packed: np.ndarray  # [7, nb, ns] the fields above in this order (they are views of it)


@dataclass(frozen=True)
class TriangleBasis:
    """Projections that stay fixed within a time step: the velocity triangle for any induction
    is then a few [nb, ns] operations (the near-wake iteration evaluates it many times)."""

    air_chord: np.ndarray  # (wind - structural velocity) . chord
    air_normal: np.ndarray
    air_oop: np.ndarray  # . shaft axis
    air_ip: np.ndarray  # - . tangential
    axial_chord: np.ndarray  # shaft axis . chord
    axial_normal: np.ndarray
    tangential_chord: np.ndarray
    tangential_normal: np.ndarray
    packed: np.ndarray  # [8, nb, ns] the fields above in this order (they are views of it)


def triangle_basis(kin: SectionKinematics, frame: RotorFrame) -> TriangleBasis:
    p = np.empty((8,) + kin.wind.shape[:2])
    basis_kernel(kin.wind, kin.velocity, kin.chord, kin.normal,
                 np.asarray(frame.axial, dtype=float), frame.tangential, p)
    return TriangleBasis(*p, packed=p)


@njit(cache=True, nogil=True, error_model="numpy")
def basis_kernel(wind, velocity, chord, normal, axial, tangential, out):
    """The projections of :class:`TriangleBasis`, packed ``out[8, nb, ns]`` (filled)."""
    nb, ns, _ = wind.shape
    for b in range(nb):
        for s in range(ns):
            air_c = air_n = air_o = air_t = ax_c = ax_n = t_c = t_n = 0.0
            for i in range(3):
                air = wind[b, s, i] - velocity[b, s, i]
                c, n, t = chord[b, s, i], normal[b, s, i], tangential[b, s, i]
                air_c += air * c
                air_n += air * n
                air_o += air * axial[i]
                air_t += air * t
                ax_c += c * axial[i]
                ax_n += n * axial[i]
                t_c += t * c
                t_n += t * n
            out[0, b, s] = air_c
            out[1, b, s] = air_n
            out[2, b, s] = air_o
            out[3, b, s] = -air_t
            out[4, b, s] = ax_c
            out[5, b, s] = ax_n
            out[6, b, s] = t_c
            out[7, b, s] = t_n


def triangle_from_basis(b: TriangleBasis, u_axial: np.ndarray, u_tangential: np.ndarray) -> VelocityTriangle:
    """Eqs 2.1-2.4 with induced velocities ``u_axial``, ``u_tangential`` [nb, ns]: the relative
    air velocity is ``air - u_axial * shaft_axis - u_tangential * tangential``."""
    out = np.empty((7,) + b.packed.shape[1:])
    triangle_kernel(b.packed, np.asarray(u_axial, dtype=float), np.asarray(u_tangential, dtype=float), out,
                    True)
    return VelocityTriangle(*out, packed=out)


@njit(cache=True, nogil=True, error_model="numpy")
def triangle_kernel(basis, u_axial, u_tangential, out, with_inflow_angle):
    """Velocity triangle ``out[7, nb, ns]`` (the fields of :class:`VelocityTriangle` in order)
    from the packed basis ``[8, nb, ns]`` and the induced velocities ``[nb, ns]``;
    ``with_inflow_angle`` False leaves ``out[4]`` (phi) as it was."""
    nb, ns = out.shape[1], out.shape[2]
    for b in range(nb):
        for s in range(ns):
            ua, ut = u_axial[b, s], u_tangential[b, s]
            v_c = basis[0, b, s] - ua * basis[4, b, s] - ut * basis[6, b, s]
            v_n = basis[1, b, s] - ua * basis[5, b, s] - ut * basis[7, b, s]
            v_oop = basis[2, b, s] - ua
            v_ip = basis[3, b, s] + ut
            out[0, b, s] = v_oop
            out[1, b, s] = v_ip
            out[2, b, s] = np.hypot(v_c, v_n)
            out[3, b, s] = np.arctan2(v_n, v_c)
            if with_inflow_angle:
                out[4, b, s] = np.arctan2(v_oop, v_ip)
            out[5, b, s] = v_c
            out[6, b, s] = v_n


def velocity_triangle(
    kin: SectionKinematics,
    frame: RotorFrame,
    u_axial: np.ndarray,
    u_tangential: np.ndarray,
) -> VelocityTriangle:
    """Relative velocity, AoA and inflow angle with the given induced velocities [nb, ns]."""
    return triangle_from_basis(triangle_basis(kin, frame), u_axial, u_tangential)


def flow_direction(tri: VelocityTriangle, kin: SectionKinematics) -> np.ndarray:
    """Unit relative velocity projected on the section plane [nb, ns, 3]."""
    inv = 1.0 / np.maximum(tri.v_rel, 1e-12)
    return (tri.v_chord * inv)[..., None] * kin.chord + (tri.v_normal * inv)[..., None] * kin.normal


@dataclass(frozen=True)
class SectionLoads:
    """Aerodynamic loads per unit length and the model's diagnostics, per blade and section."""

    force: np.ndarray  # [nb, ns, 3] global frame [N/m]
    moment: np.ndarray  # [nb, ns, 3] global frame [Nm/m], about the aerodynamic centre
    lift: np.ndarray  # [nb, ns] [N/m]
    drag: np.ndarray  # [nb, ns] [N/m]
    pitching_moment: np.ndarray  # [nb, ns] [Nm/m], positive nose up
    thrust: np.ndarray  # [nb, ns] force along shaft_axis [N/m]
    tangential_force: np.ndarray  # [nb, ns] force along the direction of rotation [N/m]
    alpha_qs: np.ndarray
    alpha_eff: np.ndarray
    v_rel: np.ndarray
    inflow_angle: np.ndarray
    cl: np.ndarray
    cd: np.ndarray
    cm: np.ndarray
    u_far_axial: np.ndarray
    u_far_tangential: np.ndarray
    w_near_axial: np.ndarray
    w_near_tangential: np.ndarray
    circulation: np.ndarray
    coupling_factor: np.ndarray  # [nb]
    iterations: int

    @property
    def induction_axial(self) -> np.ndarray:
        return self.u_far_axial + self.w_near_axial

    @property
    def induction_tangential(self) -> np.ndarray:
        return self.u_far_tangential + self.w_near_tangential


def section_forces(
    tri: VelocityTriangle,
    kin: SectionKinematics,
    chord_length: np.ndarray,
    cl: np.ndarray,
    cd: np.ndarray,
    cm: np.ndarray,
    alpha_eff: np.ndarray,
    air_density: float,
):
    """Lift, drag and moment per unit length (eq. 2.5) as global vectors.

    The unsteady coefficients act relative to the effective inflow direction: the quasi-steady
    relative velocity turned by (alpha_eff - alpha_qs) in the section plane (the shed vorticity
    changes the direction of the forces, thesis 2.1.3). The effective flow makes the angle
    alpha_eff with the chord, so drag is along ``cos(a) chord + sin(a) normal`` and lift along
    ``-sin(a) chord + cos(a) normal`` (a = alpha_eff).
    """
    vectors = np.empty((2,) + kin.chord.shape)
    scalars = np.empty((3,) + tri.v_rel.shape)
    forces_kernel(tri.v_rel, kin.chord, kin.normal, np.asarray(chord_length, dtype=float),
                  cl, cd, cm, alpha_eff, float(air_density), vectors[0], vectors[1], scalars[0],
                  scalars[1], scalars[2])
    return vectors[0], vectors[1], scalars[0], scalars[1], scalars[2]


@njit(cache=True, nogil=True, error_model="numpy")
def forces_kernel(v_rel, chord, normal, chord_length, cl, cd, cm, alpha_eff, air_density, force,
                  moment_vec, lift, drag, moment):
    """Fills ``(force, moment_vec, lift, drag, moment)`` of :func:`section_forces`."""
    nb, ns = v_rel.shape
    half_rho = 0.5 * air_density
    for b in range(nb):
        for s in range(ns):
            v = v_rel[b, s]
            q = half_rho * (v * v) * chord_length[s]
            ca, sa = np.cos(alpha_eff[b, s]), np.sin(alpha_eff[b, s])
            lf = q * cl[b, s]
            dr = q * cd[b, s]
            mo = q * chord_length[s] * cm[b, s]
            lift[b, s], drag[b, s], moment[b, s] = lf, dr, mo
            f_c = dr * ca - lf * sa
            f_n = dr * sa + lf * ca
            c0, c1, c2 = chord[b, s, 0], chord[b, s, 1], chord[b, s, 2]
            n0, n1, n2 = normal[b, s, 0], normal[b, s, 1], normal[b, s, 2]
            force[b, s, 0] = f_c * c0 + f_n * n0
            force[b, s, 1] = f_c * c1 + f_n * n1
            force[b, s, 2] = f_c * c2 + f_n * n2
            # nose up = rotation about -span, span = chord x normal
            moment_vec[b, s, 0] = -mo * (c1 * n2 - c2 * n1)
            moment_vec[b, s, 1] = -mo * (c2 * n0 - c0 * n2)
            moment_vec[b, s, 2] = -mo * (c0 * n1 - c1 * n0)
