"""The coupled rotor model: one call advances one time step for all blades (Fig. 3.1, 3.5).

Model ``bem``: unsteady BEM with tip loss (the HAWC2 baseline): far wake in BEM mode, no near
wake. Model ``nw``: coupled near and far wake (Pirrung 2014). The order inside one step follows
the HAWC2 NW call of thesis 3.5:

1. far wake (BEM) induction from the thrust coefficient of the previous step's converged
   velocity triangle ("The AOA and relative velocity used to compute the far wake induction are
   the values from the converged iteration in the previous time step", 3.4.1);
2. near wake induction, iterated with the dynamic bound circulation to convergence with the
   relaxation factor of 3.26-3.27 (re-estimated when rotor speed, wind or pitch change much);
3. dynamic lift, drag and moment from the unsteady airfoil model (shed vorticity / dynamic stall)
   for the loads on the structure. These do not feed back to the BEM induction (3.5 item 3): the
   thrust coefficient that drives the far wake uses the quasi-steady polar at alpha_QS.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numba import njit

from aeroelastic.aero.blade import BladeAero
from aeroelastic.aero.circulation import CirculationState, DynamicCirculation, mid_step_kernel
from aeroelastic.aero.circulation import step_kernel as circulation_step_kernel
from aeroelastic.aero.far_wake import FarWake, FarWakeInputs, FarWakeOptions
from aeroelastic.aero.kinematics import (
    SectionKinematics,
    SectionLoads,
    basis_kernel,
    forces_kernel,
    frame_kernel,
    rotor_frame,
    triangle_kernel,
    velocity_triangle,
)
from aeroelastic.aero.near_wake import (
    ITERATING,
    NearWake,
    NearWakeOptions,
    NearWakeState,
    copy_rows,
    advance_kernel,
    commit_kernel,
)
from aeroelastic.aero.polars import lookup_kernel
from aeroelastic.aero.records import record
from aeroelastic.aero.unsteady_airfoil import UnsteadyAirfoil, UnsteadyAirfoilOptions


@dataclass(frozen=True)
class RotorAeroOptions:
    """Aerodynamic model choice and the switches of every sub-model."""

    model: Literal["bem", "nw"] = "nw"
    air_density: float = 1.225
    near_wake: NearWakeOptions = field(default_factory=NearWakeOptions)
    far_wake: FarWakeOptions = field(default_factory=FarWakeOptions)
    airfoil: UnsteadyAirfoilOptions = field(default_factory=UnsteadyAirfoilOptions)
    # re-estimate the relaxation factor when rotor speed or wind change by more than this
    # fraction, or the mean section angle (pitch) by more than relaxation_update_deg
    relaxation_update_fraction: float = 0.05
    relaxation_update_deg: float = 1.0
    # the seed uses the largest factor of all sections for the whole blade (3.4.2); True uses
    # each section's own factor (ours: same converged result in fewer iterations)
    relaxation_per_section: bool = False

    def __post_init__(self):
        if self.model not in ("bem", "nw"):
            raise ValueError(f"aero.model must be 'bem' or 'nw', got {self.model!r}")
        if not self.air_density > 0:
            raise ValueError(f"aero.air_density must be > 0, got {self.air_density}")


@dataclass(frozen=True)
class RotorAeroState:
    """Everything the rotor model carries from one step to the next."""

    far_wake: object
    near_wake: object | None
    circulation: object
    airfoil: object
    w_near_axial: np.ndarray  # [nb, ns]
    w_near_tangential: np.ndarray
    thrust_coefficient: np.ndarray  # [nb, ns] quasi-steady C_T of the last converged step
    torque_coefficient: np.ndarray  # [nb, ns] quasi-steady C_Q (tangential induction)
    thrust_qs: np.ndarray  # [nb, ns] quasi-steady thrust per length (weights of eq. 3.5)
    inflow_angle: np.ndarray
    relaxation: np.ndarray  # scalar or [ns]
    relaxation_reference: np.ndarray  # [omega, mean v_inf, mean section angle]
    started: bool


class RotorAero:
    """Coupled near/far wake (``nw``) or unsteady BEM (``bem``) model of one rotor."""

    def __init__(self, blade: BladeAero, n_blades: int, options: RotorAeroOptions | None = None):
        self.blade = blade
        self.n_blades = int(n_blades)
        self.options = options or RotorAeroOptions()
        ns = blade.n_sections
        self.shape = (self.n_blades, ns)
        fw_opts = replace(self.options.far_wake, mode=self.options.model)
        self.far_wake = FarWake(blade.radius_calc, blade.rotor_radius, self.n_blades, fw_opts)
        self.circulation = DynamicCirculation(blade.chord)
        self.airfoil = UnsteadyAirfoil(blade.polars, blade.chord, self.options.airfoil)
        self.near_wake = (
            NearWake(blade.radius_calc, blade.radius_trail, self.n_blades, self.options.near_wake)
            if self.options.model == "nw"
            else None
        )
        # linear interpolation calculation points -> trailing points: weights of the section
        # below and above each trailing point [nv]
        self._trail_below, self._trail_weights = _interpolation_weights(blade.span_calc, blade.span_trail)
        self._fw_cache = None
        self._polar_table = blade.polars.table  # (lut, angle_offset, alpha_step, n_cells)
        # per-step work arrays: rotor frame (radius, tangential), packed TriangleBasis, v_inf;
        # quasi-steady cl, cd at the final triangle
        self._kinematics_buffers = (np.empty(self.shape), np.empty(self.shape + (3,)),
                                    np.empty((8,) + self.shape), np.empty(self.shape))
        self._coefficients_qs = np.empty((2,) + self.shape)
        # work arrays of the near-wake iteration: trial induction, gamma_dyn, dbeta, tan phi,
        # velocity triangle
        nv = blade.radius_trail.size
        self._iteration_buffers = (np.empty((2,) + self.shape), np.empty(self.shape),
                                   np.empty((self.n_blades, nv)),
                                   np.empty((self.n_blades, nv)), np.empty((7,) + self.shape))
        # weights of eq. 3.5: sectional thrust force (dT dr) or thrust per metre (dT)
        self._coupling_weight_width = (
            blade.section_width if self.options.far_wake.coupling_factor_weights == "section_force"
            else np.ones_like(blade.section_width)
        )

    # ------------------------------------------------------------------ state
    def initial_state(self, kin: SectionKinematics) -> RotorAeroState:
        """Start without induction (the far wake builds up by its dynamic inflow filters)."""
        zeros = np.zeros(self.shape)
        frame = rotor_frame(kin)
        tri = velocity_triangle(kin, frame, zeros, zeros)
        gamma_qs = self._gamma_qs(tri)
        return RotorAeroState(
            far_wake=self.far_wake.initial_state(),
            near_wake=self.near_wake.initial_state() if self.near_wake else None,
            circulation=self.circulation.initial_state(gamma_qs),
            airfoil=self.airfoil.initial_state(tri.alpha, tri.v_rel),
            w_near_axial=zeros,
            w_near_tangential=zeros,
            thrust_coefficient=zeros,
            torque_coefficient=zeros,
            thrust_qs=zeros,
            inflow_angle=tri.inflow_angle,
            relaxation=np.zeros(()),
            relaxation_reference=np.full(3, np.nan),
            started=False,
        )

    # ------------------------------------------------------------------ step
    def step(self, state: RotorAeroState, kin: SectionKinematics, dt: float):
        """Advance one time step; returns ``(SectionLoads, new_state)``."""
        radius, tangential, basis, v_inf = self._kinematics_buffers
        axial = np.asarray(kin.shaft_axis, dtype=float)
        sums = _kinematics_kernel(kin.position, np.asarray(kin.rotor_centre, dtype=float), axial,
                                  1.0 if kin.omega >= 0.0 else -1.0, kin.wind, kin.velocity,
                                  kin.chord, kin.normal, radius, tangential, basis, v_inf)
        u_ax, u_t, coupling_factor, fw_state = self._far_wake_step(state, kin, v_inf, dt)
        circ = state.circulation

        if self.near_wake is None:
            w_ax = w_t = np.zeros(self.shape)
            nw_state, relaxation, iterations = None, np.zeros(()), 0
            reference = state.relaxation_reference
            gamma_qs, v_circ = np.empty(self.shape), None  # eq. 3.8 at the final triangle
        else:
            relaxation, reference = self._relaxation(state, kin, sums, dt)
            nw, nw_state = self.near_wake, state.near_wake
            buffers = nw.buffers(nw_state)
            new = np.empty((2,) + self.shape)
            gamma_qs = np.empty(self.shape)
            w, gamma_dyn, dbeta, tan_phi, tri_iter = self._iteration_buffers
            iterations, status = _near_wake_kernel(
                basis, u_ax, u_t, state.w_near_axial, state.w_near_tangential, w,
                self._polar_table, self.blade.chord,
                circ.x.reshape(-1, 3), circ.gamma_qs, self.circulation._two_over_chord, dt,
                self._trail_below, self._trail_weights, self.near_wake.trail_r, nw_state.xy,
                nw.kernel_constants, nw.solver(relaxation), buffers, new, tri_iter, gamma_dyn,
                dbeta, tan_phi, gamma_qs)
            w_ax, w_t, nw_state = new[0], new[1], record(NearWakeState, buffers[0])
            # the circulation that was trailed (last evaluation of the iteration)
            v_circ = tri_iter[2]

        tri = np.empty((7,) + self.shape)  # VelocityTriangle fields
        coeff_qs = self._coefficients_qs
        circ_x = np.empty(self.shape + (3,))
        gamma = np.empty(self.shape)
        lut, angle_offset, alpha_step, n_cells = self._polar_table
        _triangle_circulation_kernel(
            basis, u_ax, u_t, w_ax, w_t, lut, angle_offset, alpha_step, n_cells, self.blade.chord,
            v_circ is None, gamma_qs, tri[2] if v_circ is None else v_circ, circ.x.reshape(-1, 3),
            circ.gamma_qs, self.circulation._two_over_chord, float(dt), tri, coeff_qs,
            circ_x.reshape(-1, 3), gamma)
        circ_state = record(CirculationState, circ_x, gamma_qs)
        alpha_qs, v_rel, inflow_angle = tri[3], tri[2], tri[4]
        air, air_state = self.airfoil.step(state.airfoil, alpha_qs, v_rel, dt,
                                           pitch_rate=kin.pitch_rate)
        rho = float(self.options.air_density)
        vectors = np.empty((2,) + self.shape + (3,))  # force, moment
        scalars = np.empty((8,) + self.shape)  # lift, drag, moment, thrust, tangential, T_qs, C_T, C_Q
        _section_loads_kernel(tri, kin.chord, kin.normal, self.blade.chord, air.cl, air.cd, air.cm,
                              air.alpha_eff, rho, axial, tangential, coeff_qs,
                              float(self.n_blades), v_inf, radius, vectors, scalars)
        force, moment = vectors
        lift, drag, pitching, thrust, tangential_force, thrust_qs, ct, cq = scalars

        loads = record(
            SectionLoads, force, moment, lift, drag, pitching, thrust, tangential_force, alpha_qs,
            air.alpha_eff, v_rel, inflow_angle, air.cl, air.cd, air.cm, u_ax, u_t, w_ax, w_t, gamma,
            coupling_factor.copy(), iterations)  # (coupling_factor [nb]: a copy)
        new_state = record(
            RotorAeroState, fw_state, nw_state, circ_state, air_state, w_ax, w_t, ct, cq, thrust_qs,
            inflow_angle, relaxation, reference, True)
        return loads, new_state

    # ------------------------------------------------------------------ helpers
    def _far_wake_step(self, state: RotorAeroState, kin: SectionKinematics, v_inf, dt: float):
        """``(u_axial, u_tangential, coupling_factor[nb], far-wake state)``: the far wake (BEM)
        update from the previous converged step (3.4.1: excluded from the
        iteration). A coupled structure calls :meth:`step` several times from the same
        committed state within one time step (Newton iterations): the far wake is evaluated at
        the first of these calls and reused, so it is once per time step, as in the seed."""
        cache = self._fw_cache
        if cache is not None and cache[0] is state and cache[1] == dt:
            return cache[2]
        fw = self.far_wake
        dT = state.thrust_qs * self._coupling_weight_width  # weights of eq. 3.5
        grid_wind = self._grid_point_wind(kin)
        if fw.compiled and grid_wind is None and isinstance(kin.omega, (int, float, np.floating)):
            u, coupling_factor, new = fw.advance(
                state.far_wake, state.thrust_coefficient, state.torque_coefficient,
                state.inflow_angle, v_inf, dT, state.w_near_axial, kin.omega, dt)
            result = (u[0], u[1], coupling_factor, new)
        else:
            out, new = fw.step(
                state.far_wake,
                FarWakeInputs(
                    ct_local=state.thrust_coefficient,
                    cq_local=state.torque_coefficient,
                    inflow_angle=state.inflow_angle,
                    v_inf=v_inf,
                    dT=dT,
                    w_near_axial=state.w_near_axial,
                    azimuth=kin.azimuth,
                    omega=kin.omega,
                    v_inf_grid=grid_wind,
                ),
                dt,
            )
            result = (out.u_axial, out.u_tangential, out.coupling_factor, new)
        self._fw_cache = (state, dt, result)
        return result

    def _grid_point_wind(self, kin: SectionKinematics):
        """Polar grid with a free-wind field: the wind normal to the rotor at the grid points
        (radius of each section, the grid's azimuths: blade 1's in-plane direction turned
        about the shaft axis by the azimuth difference, the sense of ``kin.azimuth``)."""
        grid = self.far_wake.grid
        if kin.free_wind is None or not hasattr(grid, "grid_azimuth"):
            return None
        axis = kin.shaft_axis
        rel = kin.position[0, -1] - kin.rotor_centre
        e0 = rel - (rel @ axis) * axis
        e0 /= np.linalg.norm(e0)
        e1 = np.cross(axis, e0)
        d = grid.grid_azimuth - float(kin.azimuth[0])
        radial = np.cos(d)[:, None] * e0 + np.sin(d)[:, None] * e1  # [n_az, 3]
        points = kin.rotor_centre + self.blade.radius_calc[None, :, None] * radial[:, None, :]
        return kin.free_wind(points) @ axis

    def _gamma_qs(self, tri) -> np.ndarray:
        """Quasi-steady bound circulation by Joukowski, eq. 3.8."""
        return 0.5 * tri.v_rel * self.blade.chord * self.blade.polars.lift_coefficient(tri.alpha)

    def _relaxation(self, state, kin, sums, dt):
        """Relaxation factor of eqs 3.26-3.27, re-estimated only when the operating point moved.

        The operating point is (rotor speed, mean wind, mean section angle theta = pitch + twist
        + torsion, from chord . axis = sin(theta)); ``sums``: of sin theta, -cos theta and the
        wind over all sections (:func:`_kinematics_kernel`).
        """
        theta = math.atan2(sums[0], sums[1])
        omega, wind = abs(float(kin.omega)), sums[2] / (self.shape[0] * self.shape[1])
        ref = state.relaxation_reference.tolist()
        opts = self.options
        if state.started and math.isfinite(ref[0] + ref[1] + ref[2]):  # scalars: cheap here
            frac = opts.relaxation_update_fraction
            moved = (abs(omega - ref[0]) > frac * max(abs(ref[0]), 1e-9)
                     or abs(wind - ref[1]) > frac * max(abs(ref[1]), 1e-9)
                     or abs(theta - ref[2]) > math.radians(opts.relaxation_update_deg))
            if not moved:
                return state.relaxation, state.relaxation_reference
        now = np.array([omega, wind, theta])
        fixed = opts.near_wake.relaxation
        if fixed is not None:
            return np.asarray(float(fixed)), now
        v_rel_ref = np.hypot(now[1], abs(kin.omega) * self.blade.radius_calc)
        r = self.near_wake.estimate_relaxation(
            chord=self.blade.chord,
            calc_r=self.blade.radius_calc,
            omega=max(abs(kin.omega), 1e-6),
            v_inf=now[1],
            dt=dt,
            half_step_ratio=self.circulation.half_step_ratio(v_rel_ref, dt),
            per_section=opts.relaxation_per_section,
        )
        return np.asarray(r, float), now


def _interpolation_weights(x_from: np.ndarray, x_to: np.ndarray):
    """``(below[n_to], w[n_to])``: ``f(x_to) = (1 - w) f[below] + w f[below + 1]``, linear
    interpolation, constant beyond the ends.

    Root and tip trailing points take the value of the nearest section: extrapolating next to
    the tip vortex (axial induction of several m/s) would make the helix angle erratic there.
    """
    n_from = x_from.size
    idx = np.clip(np.searchsorted(x_from, x_to) - 1, 0, n_from - 2)
    x0, x1 = x_from[idx], x_from[idx + 1]
    w1 = np.clip((x_to - x0) / (x1 - x0), 0.0, 1.0)
    return idx.astype(np.int64), w1


@njit(cache=True, nogil=True, error_model="numpy")
def _iteration_kernel(basis, u_ax, u_t, w, lut, angle_offset, alpha_step, n_cells, chord, circ_x,
                      circ_gamma_qs, two_over_chord, dt, below, weights, r_trail, tri, gamma_dyn,
                      dbeta, tan_phi, gamma_qs):
    """One circulation evaluation of the near-wake iteration for the trial near-wake induction
    ``w[2, nb, ns]`` (axial, tangential), all outputs filled: velocity triangle ``tri[7, nb,
    ns]``, quasi-steady circulation by Joukowski ``gamma_qs`` (eq. 3.8), the mid-step dynamic
    circulation ``gamma_dyn`` (3.4.1) and the trailing geometry at the trailing points: angle
    swept in the step ``dbeta = (v_ip / r) dt`` (paper II end of section 3) and ``tan_phi =
    v_oop / v_ip`` (helix angle = inflow angle)."""
    nb, ns = u_ax.shape
    nv = r_trail.size
    triangle_kernel(basis, u_ax + w[0], u_t + w[1], tri, False)  # (phi not needed here)
    cl = np.empty((1, nb, ns))
    lookup_kernel(lut, 0, 1, tri[3], angle_offset, alpha_step, n_cells, cl)
    for b in range(nb):
        for s in range(ns):
            gamma_qs[b, s] = 0.5 * tri[2, b, s] * chord[s] * cl[0, b, s]
    mid_step_kernel(circ_x, circ_gamma_qs, gamma_qs, tri[2], two_over_chord, dt, gamma_dyn)
    for b in range(nb):
        for v in range(nv):
            i, wt = below[v], weights[v]
            v_ip = (1.0 - wt) * tri[1, b, i] + wt * tri[1, b, i + 1]
            v_oop = (1.0 - wt) * tri[0, b, i] + wt * tri[0, b, i + 1]
            v_ip = 1e-6 if v_ip < 1e-6 else v_ip
            dbeta[b, v] = v_ip / r_trail[v] * dt
            tan_phi[b, v] = v_oop / v_ip


@njit(cache=True, nogil=True, error_model="numpy")
def _near_wake_kernel(basis, u_ax, u_t, w_ax_start, w_t_start, w, polar_table, chord, circ_x,
                      circ_gamma_qs, two_over_chord, dt, below, weights, r_trail, xy, geometry,
                      solver, buffers, new, tri, gamma_dyn, dbeta, tan_phi, gamma_qs):
    """The near-wake iteration of one step (3.4.1) in one call: circulation evaluations
    (:func:`_iteration_kernel`) alternating with :func:`near_wake.advance_kernel` from the start
    induction ``(w_ax_start, w_t_start)`` (trial induction in ``w[2, nb, ns]``), then the new
    near-wake state (:func:`near_wake.commit_kernel`). Returns ``(iterations, status)``; the
    outputs of the last evaluation stay in the arrays."""
    copy_rows(w_ax_start, w[0])
    copy_rows(w_t_start, w[1])
    lut, angle_offset, alpha_step, n_cells = polar_table
    iterations, status = 0, ITERATING
    while status == ITERATING:
        _iteration_kernel(basis, u_ax, u_t, w, lut, angle_offset, alpha_step, n_cells, chord,
                          circ_x, circ_gamma_qs, two_over_chord, dt, below, weights, r_trail, tri,
                          gamma_dyn, dbeta, tan_phi, gamma_qs)
        status = advance_kernel(iterations, gamma_dyn, dbeta, tan_phi, xy, geometry, solver,
                                buffers, w, new)
        iterations += 1
    commit_kernel(buffers)
    return iterations, status


@njit(cache=True, nogil=True, error_model="numpy")
def _kinematics_kernel(position, centre, axial, sense, wind, velocity, chord, normal, radius,
                       tangential, basis, v_inf):
    """Rotor frame (``radius``, ``tangential``), packed :class:`TriangleBasis` ``basis[8, nb,
    ns]`` and the free wind normal to the rotor ``v_inf[nb, ns]``, all filled. Returns the sums
    over all sections of ``basis[4]`` (chord . axis = sin theta), ``-basis[6]`` and ``v_inf``
    for the operating point of :meth:`RotorAero._relaxation`, in numpy's summation order
    (:func:`pairwise_sum`: a pitch ramp can hit the update threshold to the last bit)."""
    frame_kernel(position, centre, axial, sense, radius, tangential)
    basis_kernel(wind, velocity, chord, normal, axial, tangential, basis)
    nb, ns, _ = wind.shape
    for b in range(nb):
        for s in range(ns):
            v_inf[b, s] = wind[b, s, 0] * axial[0] + wind[b, s, 1] * axial[1] + wind[b, s, 2] * axial[2]
    n = nb * ns
    return (pairwise_sum(basis[4].reshape(n), 0, n), -pairwise_sum(basis[6].reshape(n), 0, n),
            pairwise_sum(v_inf.reshape(n), 0, n))


@njit(cache=True, nogil=True, error_model="numpy")
def pairwise_sum(a, start, n):
    """``a[start:start + n].sum()`` in numpy's order (``pairwise_sum`` of its ufunc loops:
    below 8 values in sequence, up to 128 eight running sums combined pairwise, beyond split
    in halves of multiples of 8 and added), so the result equals ``np.sum`` to the bit. The
    halving by an explicit stack (numba's cache of a recursive function crashes on loading)."""
    if n <= 128:
        return _block_sum(a, start, n)
    node_start = np.empty(64, np.int64)  # pending halves, depth <= log2(n)
    node_n = np.empty(64, np.int64)
    node_phase = np.zeros(64, np.int64)  # 0: left half next, 1: right half next, 2: add them
    partial = np.empty(64)
    node_start[0], node_n[0], top, n_partial = start, n, 1, 0
    while top > 0:
        i = top - 1
        m = node_n[i]
        if m <= 128:
            partial[n_partial] = _block_sum(a, node_start[i], m)
            n_partial += 1
            top -= 1
            continue
        half = m // 2
        half -= half % 8
        if node_phase[i] == 2:
            n_partial -= 1
            partial[n_partial - 1] = partial[n_partial - 1] + partial[n_partial]
            top -= 1
            continue
        first = node_phase[i] == 0
        node_phase[i] += 1
        node_start[top] = node_start[i] if first else node_start[i] + half
        node_n[top] = half if first else m - half
        node_phase[top] = 0
        top += 1
    return partial[0]


@njit(cache=True, nogil=True, error_model="numpy")
def _block_sum(a, start, n):
    """numpy's pairwise sum of at most 128 values."""
    if n < 8:
        res = 0.0
        for i in range(start, start + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[start], a[start + 1], a[start + 2], a[start + 3]
    r4, r5, r6, r7 = a[start + 4], a[start + 5], a[start + 6], a[start + 7]
    i = start + 8
    end8 = start + n - n % 8
    while i < end8:
        r0 += a[i]
        r1 += a[i + 1]
        r2 += a[i + 2]
        r3 += a[i + 3]
        r4 += a[i + 4]
        r5 += a[i + 5]
        r6 += a[i + 6]
        r7 += a[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < start + n:
        res += a[i]
        i += 1
    return res


@njit(cache=True, nogil=True, error_model="numpy")
def _triangle_circulation_kernel(basis, u_ax, u_t, w_ax, w_t, lut, angle_offset, alpha_step,
                                 n_cells, chord, joukowski, gamma_qs, v_circ, circ_x,
                                 circ_gamma_qs, two_over_chord, dt, tri, coeff_qs, circ_x_new,
                                 gamma):
    """Final velocity triangle ``tri[7, nb, ns]`` with the total induction, the quasi-steady
    ``coeff_qs[2]`` (cl, cd) there, and the step of the dynamic circulation (eq. 3.12, into
    ``circ_x_new``, ``gamma``) from ``gamma_qs`` at ``v_circ``; ``joukowski``: ``gamma_qs`` is
    first filled by eq. 3.8 at this triangle (``v_circ`` then its v_rel)."""
    triangle_kernel(basis, u_ax + w_ax, u_t + w_t, tri, True)
    lookup_kernel(lut, 0, 2, tri[3], angle_offset, alpha_step, n_cells, coeff_qs)
    if joukowski:
        nb, ns = u_ax.shape
        for b in range(nb):
            for s in range(ns):
                gamma_qs[b, s] = 0.5 * tri[2, b, s] * chord[s] * coeff_qs[0, b, s]
    circulation_step_kernel(circ_x, circ_gamma_qs, gamma_qs, v_circ, two_over_chord, dt,
                            circ_x_new, gamma)


@njit(cache=True, nogil=True, error_model="numpy")
def _section_loads_kernel(tri, chord_dir, normal, chord, cl, cd, cm, alpha_eff, rho, axial,
                          tangential, coeff_qs, n_blades, v_inf, radius, vectors, scalars):
    """Section forces (:func:`kinematics.section_forces`) into ``vectors[2]`` (force, moment)
    and ``scalars[:3]`` (lift, drag, moment), the rotor loads (:func:`_rotor_loads_kernel`)
    into ``scalars[3:8]``."""
    forces_kernel(tri[2], chord_dir, normal, chord, cl, cd, cm, alpha_eff, rho, vectors[0],
                  vectors[1], scalars[0], scalars[1], scalars[2])
    _rotor_loads_kernel(vectors[0], axial, tangential, tri[4], tri[2], chord, coeff_qs[0],
                        coeff_qs[1], rho, n_blades, v_inf, radius, scalars[3], scalars[4],
                        scalars[5], scalars[6], scalars[7])


@njit(cache=True, nogil=True, error_model="numpy")
def _rotor_loads_kernel(force, axial, tangential_dir, inflow_angle, v_rel, chord, cl_qs, cd_qs, rho,
                        n_blades, v_inf, radius, thrust, tangential, thrust_qs, ct, cq):
    """Fills the thrust and tangential force per length, and the quasi-steady thrust per length
    and the thrust and torque coefficients (eq. 2.8) for the next far-wake update."""
    nb, ns = v_rel.shape
    for b in range(nb):
        for s in range(ns):
            f0, f1, f2 = force[b, s, 0], force[b, s, 1], force[b, s, 2]
            thrust[b, s] = f0 * axial[0] + f1 * axial[1] + f2 * axial[2]
            tangential[b, s] = (f0 * tangential_dir[b, s, 0] + f1 * tangential_dir[b, s, 1]
                                + f2 * tangential_dir[b, s, 2])
            sin_phi, cos_phi = np.sin(inflow_angle[b, s]), np.cos(inflow_angle[b, s])
            v = v_rel[b, s]
            q_c = 0.5 * rho * chord[s] * (v * v)
            t_qs = q_c * (cl_qs[b, s] * cos_phi + cd_qs[b, s] * sin_phi)
            q_qs = q_c * (cl_qs[b, s] * sin_phi - cd_qs[b, s] * cos_phi)
            vi = v_inf[b, s] if v_inf[b, s] > 1e-6 else 1e-6
            norm = n_blades / (0.5 * rho * (vi * vi) * 2.0 * np.pi * radius[b, s])
            thrust_qs[b, s] = t_qs
            ct[b, s] = t_qs * norm
            cq[b, s] = q_qs * norm
