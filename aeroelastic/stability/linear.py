"""Linearisation of the runaway's coupled time step, and its eigenvalues.

The map linearised
------------------
One step of :class:`aeroelastic.coupling.AeroelasticRotor` (Exudyn generalized-alpha, loads
updated before every Newton residual, aero stepped from its committed state), followed by a
rigid turn of the whole rotor back to the reference azimuth, as a map of the state vector of
:mod:`.state` (blade-local structure, accelerations and algorithmic accelerations, every aero
state). The rotor on its rigid support with uniform inflow, no gravity and no tilt is isotropic
(:func:`check_isotropic` refuses other cases), so this map does not depend on time, and the
blades are interchangeable: its Jacobian is block-circulant over the blades.

Why a Jacobian of the step rather than identification from free-decay simulations: it gives
every mode (aero states included) and its eigenvector from one operating point, and matched the
time simulation started from its least damped eigenvector to 0.1 % in growth rate; its cost is
one coupled step per state of one blade (about 1400 for the 20-element, 40-section bem rotor).

Generalized-alpha carries accelerations and algorithmic accelerations from step to step; the
Python binding has no setter for the latter, but :meth:`RotorSimulation.restart` restarts
exactly from both (:func:`exact_start`; a restart with recomputed accelerations, as
:meth:`AeroelasticRotor.restore` does, differs by 7e-5 of a step's change and moved the torque
balance of the small test rotor by 0.8 % in wind). Both are therefore states of the map.

Jacobian
--------
``coupled_jacobian``: finite differences of whole coupled steps, columns of blade 0 and of the
collective states only (the circulant structure gives the others); ``coupled_blocks``: the same
columns accumulated straight into the blade-pattern blocks (no full matrix: an ``nw`` rotor has
~8000 states per blade, 6560 of them near-wake, whose columns come from 4 ns coupled steps:
below). This is the one the modes come from (the matrix-free alternative,
ARPACK on coupled-step products, is :mod:`.harmonic`): a time simulation started from the least damped eigenvector of the small test rotor
grows at sigma = 0.2973 1/s at 2.5349 Hz (blade frame) against 0.2977 / 2.5349 from it.

``Linearizer.jacobian`` (by parts) is cheaper and serves as the Newton matrix of the operating
point: the converged coupled step is ``y' = S(y, F')`` (the structural step under end loads
``F'``, turned with the rotor during the Newton iteration) and ``(F', a') = L(a, y')`` (the aero
model stepped from ``a`` at the end kinematics; node loads by the coupling's lumping). With
``M = (I - S_F' L_F,y)^-1``::

    dy' = M (S_y dy + S_F' L_F,a da),    da' = L_a,y dy' + L_a,a da

``S_*`` by finite differences of structure-only Exudyn steps (a second model of the same
rotor), ``L_*`` by central differences of aero-only evaluations. It is not exact: the coupled
step evaluates the far wake once, with the kinematics of the first Newton iterate
(``RotorAero._far_wake_step``), the parts evaluate it at the converged state; on the small test
rotor its critical eigenvalue is off by 12 % in sigma (0.333 against 0.298 1/s).

Near-wake states
----------------
The states ``xy[c, t, b, s, v]`` (component, exponential term, blade, section, vortex) enter a
step only through their decayed values (``NearWake.decay_factors``): ``decayed = xy * decay`` is the
new state plus the new elements, and the old-wake induction ``w_old[c, b, s] = sum_{t, v}
decayed[c, t, b, s, v]`` (a plain sum for the tangential component too: the tan phi weight is
the new elements', ``_commit_kernel``) is added to the induction of every iteration. The decay
``exp(-dbeta / Phi f)`` depends on the wake geometry (``dbeta``, ``tan phi``, the convection
factor ``f(tan phi)``), which the first circulation evaluation fixes from the previous step's
induction (``w_near_axial``/``w_near_tangential``, states of their own) and the kinematics,
never from ``xy``; nothing else reads ``xy`` (the far wake takes ``w_near_axial``). So the
column of ``xy[c, t, b, s, v]`` is exactly ``decay[t, b, s, v]`` times the response to an extra
``w_old[c, b, s]``, plus its own decayed value: 2 ns steps give a blade's 4 ns nv columns (the
by-parts Jacobian's aero evaluations, and :func:`coupled_blocks` with whole coupled steps:
:class:`NearWakeBlock`). Against one coupled step per state (small test rotor, 10 sections):
the near-wake columns agree to a median 4e-6 (99 % of them within 7e-4); the worst, 100 %,
is a state with decay 1.8e-7, whose brute-force column is noise: its perturbation of
``w_old``, step x decay = 3e-13 m/s, lies below the near-wake iteration's tolerance (its
acceleration rows are 9.6e-5 at the step, 2.7e-9 at 100 steps, 1.2e-9 by injection); a
column of decay 0.25 agrees to 3e-4 at the step, 1e-6 at 1e4 steps. The extra induction is
therefore 100 states' steps (central differences), made by the state of each (c, s) that
decays least, perturbed by it over its decay (its own decayed value taken off).

Eigenvalues
-----------
Block-circulant ``J_{b,k} = C_{b-k}``: blade patterns ``x_k = x^ exp(2 pi i n k / nb)`` decouple.
``n = 0`` (with the collective states): the symmetric modes; ``n = 1``: the cyclic ones, whose
rotating-frame eigenvalue ``lambda`` is seen in the ground frame at ``lambda + i Omega``
(blade k lags by ``2 pi k / nb``): a forward whirl if ``Im(lambda) + Omega > 0``, else (its
conjugate) a backward whirl. This is the multi-blade (Coleman) transformation of the
isotropic rotor, done exactly; the whirl shares of every mode are then computed from its blade
motions with :func:`structures.multiblade.coleman_transform` / ``whirl_shares``.
``mu -> lambda = ln(mu) / dt``.
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg as sla

from aeroelastic.config import CaseConfig
from aeroelastic.coupling import AeroelasticRotor
from aeroelastic.stability.state import AeroCodec, RotorState, StateChart, rotate_state
from structures.config import SolverOptions
from structures.rotor import RotorSimulation, build_rotor

#: Newton tolerances of the linearisation's steps (the finite differences need the converged
#: map, not the runaway's iteration error)
LINEAR_NEWTON_TOLERANCE = 1e-9
LINEAR_NEAR_WAKE_TOLERANCE = 1e-9
#: extra old-wake induction of the near-wake columns of :func:`coupled_blocks`, in units of the
#: near-wake states' finite-difference step
NEAR_WAKE_INDUCTION_STEP = 100.0


def check_isotropic(case: CaseConfig, supports: tuple = ("rigid",)) -> None:
    """The method needs a rotor whose step does not depend on the azimuth (module docstring);
    a case that breaks this is refused, naming the key. ``supports``: the structure supports the
    caller handles (``"turbine"``: :mod:`.support`, multi-blade coordinates)."""
    st, w = case.structure, case.wind
    if getattr(st, "model", "beam") != "beam":
        raise ValueError(f"stability: structure.model = {st.model!r} is not supported (the "
                         "analysis charts the beam model's nodes); use structure.model = 'beam'")
    problems = []
    if getattr(st, "support", "rigid") not in supports:
        problems.append(f"structure.support = {st.support!r} (the tower and nacelle make the "
                        "step depend on the azimuth: aeroelastic.stability.support handles it "
                        "in multi-blade coordinates, this analysis does not)")
    if st.gravity:
        problems.append("structure.gravity = true (gravity loads depend on the azimuth)")
    if st.tilt_deg != 0.0:
        problems.append(f"structure.tilt_deg = {st.tilt_deg} (the inflow depends on the azimuth)")
    turb = getattr(w, "turbulence", None)
    if turb is not None and getattr(turb, "intensity", 0.0) > 0.0:
        problems.append("wind.turbulence.intensity > 0 (a stability analysis needs steady inflow)")
    if getattr(case.aero.far_wake, "induction", "annulus") != "annulus":
        problems.append("aero.far_wake.induction = 'polar_grid' (induction depends on the azimuth)")
    if problems:
        raise ValueError("stability: the rotor must be isotropic about its shaft: "
                         + "; ".join(problems))


def linearisation_case(case: CaseConfig, rpm: float, supports: tuple = ("rigid",)) -> CaseConfig:
    """The case with the rotor speed of the operating point and tight iteration tolerances."""
    check_isotropic(case, supports)
    sim = replace(case.simulation, initial_rpm=float(rpm),
                  newton_relative_tolerance=LINEAR_NEWTON_TOLERANCE)
    nw = replace(case.aero.near_wake, tolerance=LINEAR_NEAR_WAKE_TOLERANCE,
                 max_iterations=max(case.aero.near_wake.max_iterations, 2000))
    return replace(case, simulation=sim, aero=replace(case.aero, near_wake=nw))


class CoupledStep:
    """The coupled step of a case and its parts (structure only, aero only) as maps of
    :class:`RotorState`; every result is turned back to the start azimuth."""

    #: structure supports this step handles (:class:`.support.TurbineStep` adds the turbine)
    SUPPORTS = ("rigid",)

    def __init__(self, case: CaseConfig, rpm: float, wind: float):
        self.case = linearisation_case(case, rpm, self.SUPPORTS)
        self.wind = float(wind)
        self.rotor = AeroelasticRotor(self.case, wind_speed=lambda t: self.wind)
        self.dt = self.rotor.dt
        self.model = self.rotor.model
        self.structure = build_rotor(self.case.turbine.htc, self.case.structure, hub="free",
                                     rotor_speed_rpm=rpm, prestressed=False)
        sim_opts = self.rotor.sim.options
        self._ssim = RotorSimulation(self.structure, SolverOptions(
            dt=self.dt, spectral_radius=sim_opts.spectral_radius,
            newton_relative_tolerance=LINEAR_NEWTON_TOLERANCE,
            newton_absolute_tolerance=sim_opts.newton_absolute_tolerance,
            max_newton_iterations=100))
        self._end_loads = None
        self._psi0 = 0.0
        self.structure.mbs.SetPreNewtonResidualUserFunction(self._turning_loads)
        self.timing = {"structure": 0.0, "aero": 0.0, "coupled": 0.0}
        self.counts = {"structure": 0, "aero": 0, "coupled": 0}
        #: a :class:`aeroelastic.runaway.Interrupt` whose signal stops the next step (raised
        #: here, outside Exudyn's callbacks, where a KeyboardInterrupt would be swallowed)
        self.interrupt = None

    # ------------------------------------------------------------------ state access
    def initial_state(self) -> RotorState:
        """The model's start: centrifugal equilibrium at the case's speed, no induction,
        accelerations consistent with the node loads."""
        sd = self.model.mbs.systemData
        f, m = self.model.node_loads
        s = RotorState(np.array(sd.GetODE2Coordinates()), np.array(sd.GetODE2Coordinates_t()),
                       f.copy(), m.copy(), self.rotor.aero_state)
        return self.consistent(s)

    def consistent(self, s: RotorState) -> RotorState:
        """``s`` with accelerations (and algorithmic accelerations) consistent with its loads:
        what a fresh start (or :meth:`AeroelasticRotor.restore`) of the integrator computes."""
        sim, model = self.rotor.sim, self.model
        self._set(model, s.q, s.qt)
        model.set_node_loads(s.force, s.moment)
        ti = sim.settings.timeIntegration
        ti.generalizedAlpha.computeInitialAccelerations = True
        ti.numberOfSteps, ti.endTime = 1, ti.startTime + self.dt
        sim.solver.InitializeSolver(model.mbs, sim.settings)
        qtt = np.array(model.mbs.systemData.GetODE2Coordinates_tt())
        return s.replace(qtt=qtt, aalg=qtt.copy())

    @staticmethod
    def _set(model, q, qt):
        exu = model.exu
        sd = model.mbs.systemData
        ql, qtl = list(map(float, q)), list(map(float, qt))
        for conf in (exu.ConfigurationType.Initial, exu.ConfigurationType.Current):
            sd.SetODE2Coordinates(ql, configuration=conf)
            sd.SetODE2Coordinates_t(qtl, configuration=conf)

    def _start(self, sim, model, s: RotorState) -> None:
        exact_start(sim, model, s)

    def _read(self, sim, model, s: RotorState, aero) -> RotorState:
        sd = model.mbs.systemData
        f, m = model.node_loads
        return RotorState(np.array(sd.GetODE2Coordinates()), np.array(sd.GetODE2Coordinates_t()),
                          f.copy(), m.copy(), aero, np.array(sd.GetODE2Coordinates_tt()),
                          np.array(sim.solver.GetAAlgorithmic()))

    def _psi(self, q) -> float:
        return float(q[self.model._hub_index + 3])

    # ------------------------------------------------------------------ the coupled step
    def check_interrupt(self) -> None:
        if self.interrupt is not None and self.interrupt.pending:
            raise KeyboardInterrupt(self.interrupt.name)

    def start(self, s: RotorState) -> None:
        """Put the coupled rotor at ``s`` (exact restart; the loads as the Newton predictor's)."""
        self.check_interrupt()
        rot = self.rotor
        rot.aero._fw_cache = None
        self.model.set_node_loads(s.force, s.moment)
        self._start(rot.sim, self.model, s)
        rot.aero_state = s.aero
        rot._pending = None

    def step(self, s: RotorState) -> RotorState:
        """One coupled step (the runaway's), turned back to the start azimuth."""
        tic = time.perf_counter()
        self.start(s)
        self.rotor.step()
        out = self._read(self.rotor.sim, self.model, s, self.rotor.aero_state)
        out = rotate_state(self.model, out, self._psi(s.q) - self._psi(out.q))
        self.timing["coupled"] += time.perf_counter() - tic
        self.counts["coupled"] += 1
        return out

    # ------------------------------------------------------------------ its parts
    def _turning_loads(self, mbs, t, newton_it, disc_it):
        """End loads given at the start azimuth, turned with the rotor's current iterate."""
        f, m = self._end_loads
        R = _rot_x(self._psi(mbs.systemData.GetODE2Coordinates()) - self._psi0)
        self.structure.set_node_loads(f @ R.T, m @ R.T)

    def structure_step(self, s: RotorState, end_force, end_moment) -> RotorState:
        """Structure-only step from ``s`` under end loads given at the start azimuth (turned
        with the rotor during the iteration); the result turned back."""
        self.check_interrupt()
        tic = time.perf_counter()
        st = self.structure
        self._start(self._ssim, st, s)
        self._psi0 = self._psi(s.q)
        self._end_loads = (end_force, end_moment)
        self._ssim.step()
        out = self._read(self._ssim, st, s, s.aero)
        out = rotate_state(st, out, self._psi0 - self._psi(out.q))
        self.timing["structure"] += time.perf_counter() - tic
        self.counts["structure"] += 1
        return out

    def aero_loads(self, aero, q, qt):
        """Aero model stepped from ``aero`` with the kinematics of ``(q, qt)``: node loads
        ``(force, moment)`` (Exudyn frame) and the new aero state."""
        self.check_interrupt()
        tic = time.perf_counter()
        rot = self.rotor
        m = self.model
        sd = m.mbs.systemData
        sd.SetODE2Coordinates(list(map(float, q)))
        sd.SetODE2Coordinates_t(list(map(float, qt)))
        kin = m.kinematics(rot.stations)
        skin = rot.section_kinematics(0.0, kin)
        rot.aero._fw_cache = None
        loads, new = rot.aero.step(aero, skin, self.dt)
        f, mo = m.nodal_loads(rot.stations, loads.force, loads.moment, kin)
        self.timing["aero"] += time.perf_counter() - tic
        self.counts["aero"] += 1
        return f, mo, new, loads

    def close(self):
        self.rotor.close()
        self._ssim.close()


def exact_start(sim: RotorSimulation, model, s: RotorState, time: float = 0.0) -> None:
    """Exact restart of generalized-alpha at ``s``: :meth:`RotorSimulation.restart` from
    coordinates, velocities, accelerations and algorithmic accelerations (two steps restarted
    this way equal two uninterrupted steps to round-off; a restart with recomputed
    accelerations, as :meth:`AeroelasticRotor.restore` does, differs by 7e-5 of a step's
    change and moved the torque balance of the small test rotor by 0.8 % in wind)."""
    sim.restart({"time": float(time), "q": s.q, "q_t": s.qt, "q_tt": s.qtt,
                 "a_algorithmic": s.aalg, "node_force": s.force, "node_moment": s.moment})


def _rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


# ============================================================================ Jacobian
@dataclass
class Linearisation:
    """Jacobian of the step about ``reference`` in the coordinates of ``chart``."""

    chart: StateChart
    reference: RotorState
    jacobian: np.ndarray  # [n, n] full (all blades)
    dt: float
    rotor_speed: float  # rad/s
    wind: float
    wall_time: float
    counts: dict
    blocks: tuple | None = None  # (symmetric, cyclic) blade-pattern blocks, when no full matrix


@dataclass
class SymmetricJacobian:
    """Symmetric block (all blades alike, with the collective states) of the Jacobian by parts,
    on the chart's symmetric coordinates ``[blade (n_blade), collective]`` listed in ``kept``;
    states left out (``near_wake``, blade-0 indices) are represented by their own ``decay``."""

    chart: StateChart
    reference: RotorState
    matrix: np.ndarray  # [len(kept), len(kept)]
    kept: np.ndarray
    near_wake: np.ndarray
    decay: np.ndarray | None
    wall_time: float
    counts: dict


class Linearizer:
    """Finite-difference Jacobian of :class:`CoupledStep` by parts (module docstring)."""

    def __init__(self, step: CoupledStep):
        self.step = step
        self.model = step.model
        self.codec = None

    def chart(self, reference: RotorState) -> StateChart:
        if self.codec is None:
            self.codec = AeroCodec(reference.aero, self.model.n_blades)
        return StateChart(self.model, reference, self.codec)

    def jacobian(self, reference: RotorState, symmetric: bool = False,
                 near_wake: bool = True):
        """The Jacobian by parts (module docstring). ``symmetric=True``: only its symmetric
        block (:class:`SymmetricJacobian`, assembled from the parts' symmetric blocks without
        the full matrix); ``near_wake=False`` (with ``symmetric``) leaves the near-wake states
        out of it but for their own decay (the Newton preconditioner of an ``nw`` operating
        point: its full symmetric block would have ~8000 rows)."""
        tic = time.perf_counter()
        counts0 = dict(self.step.counts)
        ch = self.chart(reference)
        st, ref = self.step, reference
        nb, m = ch.nb, ch.n_blade
        seg = ch.segments()
        h = ch.step_sizes()
        if not near_wake and not symmetric:
            raise ValueError("near_wake=False needs symmetric=True")
        sp = _Spaces(ch, near_wake=near_wake)
        nn = ch.nn
        frames = ch.frames

        def loads_local(f, mo):
            d = np.concatenate([f - ref.force, mo - ref.moment], axis=-1)  # [nb, nn, 6]
            d = np.concatenate([np.einsum("kji,knj->kni", frames, d[..., :3]),
                                np.einsum("kji,knj->kni", frames, d[..., 3:])], axis=-1)
            return d.reshape(-1)

        def pert(j, size):
            x = np.zeros(ch.size)
            x[j] = size
            return ch.state(x)

        # ---- structure: y' = S(y, F') with F' the end loads
        base = ch.local(st.structure_step(ref, ref.force, ref.moment))[sp.Y]
        colsY = sp.cols(sp.Y_blade, sp.Y_coll)
        S_y = np.empty((sp.nY, colsY.size))
        for i, j in enumerate(colsY):
            out = st.structure_step(pert(j, h[j]), ref.force, ref.moment)
            S_y[:, i] = (ch.local(out)[sp.Y] - base) / h[j]
        fscale = max(float(np.max(np.abs(ref.force))), 1.0)
        mscale = max(float(np.max(np.abs(ref.moment))), 1.0)
        hF = np.tile(np.r_[np.full(3, 1e-6 * fscale), np.full(3, 1e-6 * mscale)], nn)
        S_E = np.empty((sp.nY, nn * 6))
        for i in range(nn * 6):
            d = np.zeros((nb, nn, 6))
            d[0].reshape(-1)[i] = hF[i]
            g = np.einsum("kij,knj->kni", frames, d[..., :3]), np.einsum("kij,knj->kni", frames, d[..., 3:])
            out = st.structure_step(ref, ref.force + g[0], ref.moment + g[1])
            S_E[:, i] = (ch.local(out)[sp.Y] - base) / hF[i]

        # ---- aero: (F', a') = L(a, y')
        f0, m0, a0, _ = st.aero_loads(ref.aero, ref.q, ref.qt)
        Fb = loads_local(f0, m0)
        Ab = ch.local(ref.replace(aero=a0), structure=False)[sp.A]
        L_Fy = np.zeros((nb * nn * 6, colsY.size))
        L_ay = np.zeros((sp.nA, colsY.size))
        n_kin_c = 3 if ch.gen_index is not None else 1  # rotor speed (generator twist, speed)
        struct_cols = set(int(c) for c in np.r_[np.arange(m)[seg["struct"]],
                                                 nb * m + np.arange(n_kin_c)])
        for i, j in enumerate(colsY):
            if int(j) not in struct_cols:
                continue  # accelerations: the aero model does not see them
            out = []
            for sgn in (1.0, -1.0):
                p = pert(j, sgn * h[j])
                f, mo, new, _ = st.aero_loads(ref.aero, p.q, p.qt)
                out.append((loads_local(f, mo),
                            ch.local(ref.replace(aero=new), structure=False)[sp.A]))
            L_Fy[:, i] = (out[0][0] - out[1][0]) / (2 * h[j])
            L_ay[:, i] = (out[0][1] - out[1][1]) / (2 * h[j])
        colsA = sp.cols(sp.A_blade, sp.A_coll)
        L_Fa, L_aa = self._aero_columns(ch, sp, colsA, h, Fb, Ab, loads_local, pert)
        if symmetric:
            return self._symmetric(ch, sp, reference, tic, counts0, S_y, S_E, L_Fy, L_ay,
                                   L_Fa, L_aa)

        # ---- expand by the circulant structure and assemble in (Y, A) order
        Sy, SE, LFy, Lay, LFa, Laa = _project(sp.expand, sp, nn, S_y, S_E, L_Fy, L_ay, L_Fa, L_aa)
        Mi = np.eye(sp.nY) - SE @ LFy
        Yrows = np.linalg.solve(Mi, np.hstack([Sy, SE @ LFa]))
        Arows = Lay @ Yrows
        Arows[:, sp.nY:] += Laa
        order = np.r_[sp.Y, sp.A]
        J = np.zeros((ch.size, ch.size))
        J[np.ix_(order, order)] = np.vstack([Yrows, Arows])
        counts = {k: st.counts[k] - counts0.get(k, 0) for k in st.counts}
        return Linearisation(ch, reference, J, st.dt, ch.omega, st.wind,
                             time.perf_counter() - tic, counts)

    def _symmetric(self, ch, sp, reference, tic, counts0, S_y, S_E, L_Fy, L_ay, L_Fa, L_aa):
        st, nn = self.step, ch.nn
        Sy, SE, LFy, Lay, LFa, Laa = _project(sp.symmetric, sp, nn, S_y, S_E, L_Fy, L_ay, L_Fa,
                                              L_aa)
        nY = Sy.shape[0]
        Mi = np.eye(nY) - SE @ LFy
        Yrows = np.linalg.solve(Mi, np.hstack([Sy, SE @ LFa]))
        Arows = Lay @ Yrows
        Arows[:, nY:] += Laa
        m = ch.n_blade
        kept = np.r_[sp.Y_blade, sp.A_blade, m + sp.Y_coll - ch.nb * m, m + sp.A_coll - ch.nb * m]
        order = np.r_[np.arange(len(sp.Y_blade)), nY + np.arange(len(sp.A_blade)),
                      len(sp.Y_blade) + np.arange(sp.cY), nY + len(sp.A_blade) + np.arange(sp.cA)]
        J = np.vstack([Yrows, Arows])[np.ix_(order, order)]
        decay = None
        if sp.near_wake_blade.size:
            decay = np.tile(_near_wake_decay(st, reference)[:, 0].ravel(), 2)  # xy[c, t, s, v]
        counts = {k: st.counts[k] - counts0.get(k, 0) for k in st.counts}
        return SymmetricJacobian(ch, reference, J, kept.astype(int), sp.near_wake_blade, decay,
                                 time.perf_counter() - tic, counts)

    def _aero_columns(self, ch, sp, cols, h, Fb, Ab, loads_local, pert):
        """d(F', a')/da for the aero columns; near-wake states by their decay (module doc)."""
        st = self.step
        ref = ch.ref
        nF = Fb.size
        L_F = np.empty((nF, cols.size))
        L_a = np.empty((sp.nA, cols.size))

        def column(j, size):
            """Central difference: the dynamic stall model clips its separation states, and at
            a clip a small oscillation sees the mean of the two one-sided slopes."""
            out = []
            for sgn in (1.0, -1.0):
                p = pert(j, sgn * size)
                f, mo, new, _ = st.aero_loads(p.aero, ref.q, ref.qt)
                out.append((loads_local(f, mo),
                            ch.local(ref.replace(aero=new), structure=False)[sp.A]))
            return ((out[0][0] - out[1][0]) / (2 * size), (out[0][1] - out[1][1]) / (2 * size))

        nw_slice = ch.codec.blade_slices().get("near_wake.xy")
        seg = ch.segments()
        if nw_slice is None:
            for i, j in enumerate(cols):
                L_F[:, i], L_a[:, i] = column(j, h[j])
            return L_F, L_a
        nw0 = seg["aero"].start + nw_slice.start  # first near-wake index in blade 0
        nw1 = seg["aero"].start + nw_slice.stop
        for i, j in enumerate(cols):
            if not nw0 <= j < nw1:
                L_F[:, i], L_a[:, i] = column(j, h[j])
        if sp.near_wake_blade.size:  # left out (Linearizer.jacobian(near_wake=False))
            return L_F, L_a
        decay = _near_wake_decay(st, ref)  # [T, nb, ns, nv]
        T, _, ns, nv = decay.shape
        d0 = decay[:, 0]
        # blade-0 chart index of xy[c, t, 0, s, v] (xy moved blade-first, then raveled)
        lin_idx = np.arange(2 * T * ns * nv).reshape(2, T, ns, nv) + nw0
        pos_in_cols = {int(j): i for i, j in enumerate(cols)}
        pos_in_A = {int(j): i for i, j in enumerate(sp.A)}
        for c in range(2):
            for s_ in range(ns):
                t, v = np.unravel_index(np.argmax(d0[:, s_, :]), (T, nv))
                j = int(lin_idx[c, t, s_, v])
                dval = float(d0[t, s_, v])
                cF, ca = column(j, h[j])
                ca[pos_in_A[j]] -= dval  # its own decayed value
                rF, ra = cF / dval, ca / dval  # per unit extra induction w_old[c, 0, s]
                for tt in range(T):
                    for vv in range(nv):
                        jj = int(lin_idx[c, tt, s_, vv])
                        dd = d0[tt, s_, vv]
                        i = pos_in_cols[jj]
                        L_F[:, i] = rF * dd
                        L_a[:, i] = ra * dd
                        L_a[pos_in_A[jj], i] += dd
        return L_F, L_a


def _project(f, sp, nn, S_y, S_E, L_Fy, L_ay, L_Fa, L_aa):
    """The six by-parts blocks through ``f`` (``_Spaces.expand``: every blade, or
    ``_Spaces.symmetric``: the symmetric pattern), each with its row and column spaces."""
    nYb, nAb = len(sp.Y_blade), len(sp.A_blade)
    return (f(S_y, sp.mY, sp.cY, nYb), f(S_E, sp.mY, sp.cY, nn * 6), f(L_Fy, nn * 6, 0, nYb),
            f(L_ay, sp.mA, sp.cA, nYb), f(L_Fa, nn * 6, 0, nAb), f(L_aa, sp.mA, sp.cA, nAb))


class _Spaces:
    """Index bookkeeping: the structural space Y (positions, velocities, accelerations) and
    the aero space A inside the chart vector, and the circulant expansion."""

    def __init__(self, ch: StateChart, near_wake: bool = True):
        nb, m = ch.nb, ch.n_blade
        seg = ch.segments()
        self.nb = nb
        b = np.arange(m)
        self.Y_blade = np.r_[b[seg["struct"]], b[seg["accel"]]]
        self.A_blade = b[seg["aero"]]
        nw = ch.codec.blade_slices().get("near_wake.xy")
        #: blade-0 indices of the near-wake states left out (near_wake=False)
        self.near_wake_blade = np.zeros(0, int)
        if nw is not None and not near_wake:
            self.near_wake_blade = seg["aero"].start + np.arange(nw.start, nw.stop)
            self.A_blade = np.setdiff1d(self.A_blade, self.near_wake_blade)
        c = np.arange(ch.n_collective)
        self.Y_coll = nb * m + c[seg["struct_c"]]
        self.A_coll = nb * m + c[seg["aero_c"]]
        self.mY, self.cY = self.Y_blade.size, self.Y_coll.size
        self.mA, self.cA = self.A_blade.size, self.A_coll.size
        self.Y = np.r_[np.concatenate([self.Y_blade + k * m for k in range(nb)]), self.Y_coll]
        self.A = np.r_[np.concatenate([self.A_blade + k * m for k in range(nb)]), self.A_coll]
        self.nY, self.nA = self.Y.size, self.A.size

    @staticmethod
    def cols(blade0, coll):
        return np.r_[blade0, coll].astype(int)

    def symmetric(self, data, m_out, c_out, m_in):
        """Symmetric block ``[[sum_k C_k, J_0c], [nb J_c0, J_cc]]`` (blade-mean coordinates,
        then collective) from the responses to blade-0 and collective columns (:meth:`expand`)."""
        nb = self.nb
        d0 = data[:, :m_in]
        top = np.hstack([d0[:nb * m_out].reshape(nb, m_out, m_in).sum(axis=0),
                         data[:m_out, m_in:]])
        bot = np.hstack([nb * d0[nb * m_out:], data[nb * m_out:, m_in:]])
        return np.vstack([top, bot])

    def expand(self, data, m_out, c_out, m_in):
        """Full block-circulant matrix from the responses ``data[nb m_out + c_out, m_in + c_in]``
        to blade-0 columns (first ``m_in``) and collective columns (the rest)."""
        nb = self.nb
        rows = nb * m_out + c_out
        c_in = data.shape[1] - m_in
        out = np.empty((rows, nb * m_in + c_in))
        d0 = data[:, :m_in]
        blades = d0[:nb * m_out].reshape(nb, m_out, m_in)
        for k in range(nb):
            out[:nb * m_out, k * m_in:(k + 1) * m_in] = np.roll(blades, k, axis=0).reshape(nb * m_out, m_in)
            out[nb * m_out:, k * m_in:(k + 1) * m_in] = d0[nb * m_out:]
        out[:, nb * m_in:] = data[:, m_in:]
        return out


def _near_wake_decay(step: CoupledStep, ref: RotorState) -> np.ndarray:
    """``decay[T, nb, ns, nv]`` of the near-wake states in the step from ``ref`` (the wake
    geometry of a step is fixed by its first circulation evaluation, at the previous step's
    induction: ``NearWake.solve``)."""
    nw = step.rotor.aero.near_wake
    step.aero_loads(ref.aero, ref.q, ref.qt)
    # the same for the axial and tangential component
    return nw.decay_factors(*nw.step_geometry(ref.aero.near_wake.xy.shape[2]))


def central_step_difference(step: CoupledStep, ch: StateChart, j: int, size: float) -> np.ndarray:
    """``(P(x + size e_j) - P(x - size e_j)) / (2 size)``: central difference of the coupled
    step along chart coordinate ``j`` (chart-local result)."""
    out = []
    for sgn in (1.0, -1.0):
        x = np.zeros(ch.size)
        x[j] = sgn * size
        out.append(ch.local(step.step(ch.state(x))))
    return (out[0] - out[1]) / (2.0 * size)


def coupled_jacobian(lz: Linearizer, reference: RotorState) -> Linearisation:
    """The Jacobian by finite differences of whole coupled steps (blade-0 and collective
    columns, the others by the circulant structure): the reference for :meth:`Linearizer.
    jacobian` (slower: every column is a coupled step with its aero iterations)."""
    tic = time.perf_counter()
    st = lz.step
    ch = lz.chart(reference)
    nb, m = ch.nb, ch.n_blade
    h = ch.step_sizes()
    base = ch.local(st.step(reference))
    cols = np.r_[np.arange(m), nb * m + np.arange(ch.n_collective)]
    data = np.empty((ch.size, cols.size))
    for i, j in enumerate(cols):
        x = np.zeros(ch.size)
        x[j] = h[j]
        data[:, i] = (ch.local(st.step(ch.state(x))) - base) / h[j]
    sp = _Spaces(ch)
    J = sp.expand(data, m, ch.n_collective, m)
    return Linearisation(ch, reference, J, st.dt, ch.omega, st.wind, time.perf_counter() - tic, {})


def near_wake_chart_indices(ch: StateChart) -> np.ndarray | None:
    """Blade-0 chart index of ``xy[c, t, 0, s, v]`` as ``[2, T, ns, nv]`` (the codec moves the
    blade axis first, then ravels), or None without a near wake."""
    sl = ch.codec.blade_slices().get("near_wake.xy")
    if sl is None:
        return None
    shape = next(s for p, s, _ in ch.codec.blade_fields if p == "near_wake.xy")
    c, T, _, ns, nv = shape
    return ch.segments()["aero"].start + sl.start + np.arange(c * T * ns * nv).reshape(c, T, ns, nv)


@dataclass
class NearWakeBlock:
    """A blade-pattern block whose near-wake columns are not stored: the column of the state
    ``xy[c, t, 0, s, v]`` (block position ``nw_index[j]``) is ``decay[j] (response[:, group[j]]
    + e_j)``, ``group = c ns + s`` (module docstring). ``rest``: the columns of all other states
    (block positions ``rest_index``)."""

    rest: np.ndarray  # [n, n_rest]
    rest_index: np.ndarray
    nw_index: np.ndarray  # [n_nw]
    group: np.ndarray  # [n_nw]
    decay: np.ndarray  # [n_nw]
    response: np.ndarray  # [n, n_groups] per unit extra old-wake induction

    @property
    def shape(self):
        n = self.rest.shape[0]
        return (n, n)

    @property
    def dtype(self):
        return np.result_type(self.rest.dtype, self.response.dtype)

    def dense(self) -> np.ndarray:
        n = self.shape[0]
        out = np.zeros((n, n), self.dtype)
        out[:, self.rest_index] = self.rest
        out[:, self.nw_index] = self.response[:, self.group] * self.decay
        out[self.nw_index, self.nw_index] += self.decay
        return out

    def _weights(self, scale=None):
        """Sparse ``P[g, j] = decay_j scale_j`` for the states ``j`` of group ``g``."""
        import scipy.sparse as sp

        w = self.decay if scale is None else self.decay * scale
        return sp.csr_matrix((w, (self.group, np.arange(self.group.size))),
                             shape=(self.response.shape[1], self.group.size))

    def matvec(self, x: np.ndarray) -> np.ndarray:
        """``A x`` (``x`` a vector or ``[n, k]``)."""
        if getattr(self, "_P", None) is None:
            self._P = self._weights()
        xn = x[self.nw_index]
        y = _mul(self.rest, x[self.rest_index]) + _mul(self.response, self._P @ xn)
        y[self.nw_index] += self.decay.reshape((-1,) + (1,) * (x.ndim - 1)) * xn
        return y

    def shifted_solver(self, mu0: complex):
        """``b -> (A - mu0 I)^-1 b`` by one LU of the bordered system of the other states and
        the ``n_groups`` old-wake inductions (the near-wake states eliminated exactly: their own
        block is diagonal plus rank ``n_groups``)."""
        R, N = self.rest_index, self.nw_index
        nR, G = R.size, self.response.shape[1]
        A = self.rest[R].astype(complex)
        A[np.arange(nR), np.arange(nR)] -= mu0
        inv = 1.0 / (self.decay - mu0)  # d real, mu0 off the real axis
        W = self._weights(inv)  # [G, n_nw]: the old-wake induction of (diag(d) - mu0)^-1 b_N
        if getattr(self, "_parts", None) is None:  # the same for every shift
            self._parts = (np.ascontiguousarray(self.rest[N]), self.response[R], self.response[N])
        C, UR, UN = self._parts
        K = np.block([[A, UR], [np.asarray(W @ C), np.eye(G) + W @ UN]])
        lu = sla.lu_factor(K, overwrite_a=True, check_finite=False)

        def solve(b):
            b = np.asarray(b, complex)
            sol = sla.lu_solve(lu, np.r_[b[R], W @ b[N]], check_finite=False)
            xR, z = sol[:nR], sol[nR:]
            x = np.empty(self.shape[0], complex)
            x[R] = xR
            x[N] = (b[N] - _mul(C, xR) - _mul(UN, z)) * inv
            return x

        return solve


def _mul(A, X):
    """``A @ X`` without casting a real ``A`` to complex (numpy would copy it every time): one
    pass over ``A`` with the real and imaginary parts as columns."""
    if np.isrealobj(A) and np.iscomplexobj(X):
        Xc = np.ascontiguousarray(X, complex)
        flat = Xc.view(np.float64).reshape(X.shape[0], -1)  # [re, im] interleaved
        return np.ascontiguousarray(A @ flat).view(complex).reshape((A.shape[0],) + X.shape[1:])
    return A @ X


def coupled_blocks(lz: Linearizer, reference: RotorState,
                   near_wake: str = "induction") -> Linearisation:
    """:func:`coupled_jacobian`'s blade-pattern blocks, accumulated column by column without the
    full matrix: ``sym = [[sum_k C_k, J_0c], [nb J_c0, J_cc]]``, ``cyc = sum_k C_k w^-k``.

    Near-wake states (``nw``: 6560 of a blade's ~8000 states): ``near_wake = "induction"``
    (default) gives their columns from ``4 ns`` coupled steps with an extra old-wake induction
    ``w_old[c, 0, s]`` (:class:`NearWakeBlock`; exact, module docstring); ``"columns"`` takes
    one coupled step per state like every other column (dense blocks)."""
    if near_wake not in ("induction", "columns"):
        raise ValueError(f"near_wake must be 'induction' or 'columns', got {near_wake!r}")
    tic = time.perf_counter()
    st = lz.step
    ch = lz.chart(reference)
    nb, m, c = ch.nb, ch.n_blade, ch.n_collective
    h = ch.step_sizes()
    nw_idx = near_wake_chart_indices(ch) if near_wake == "induction" else None
    w = np.exp(-2j * np.pi * np.arange(nb) / nb)
    base = ch.local(st.step(reference))
    if nw_idx is not None:  # the decay of the step's (last, converged) near-wake solution
        nw = st.rotor.aero.near_wake
        decay4 = nw.decay_factors(*nw.step_geometry(nb))[:, 0]  # [T, ns, nv], blade 0
    cols = np.r_[np.arange(m), nb * m + np.arange(c)]
    if nw_idx is not None:
        cols = cols[~np.isin(cols, nw_idx)]
    blade_cols = cols[cols < m]
    sym = np.empty((m + c, cols.size), order="F")  # filled by columns
    cyc = np.empty((m, blade_cols.size), complex, order="F")

    def project(y):
        yb = y[:nb * m].reshape(nb, m)
        return np.r_[yb.sum(axis=0), nb * y[nb * m:]], w @ yb

    for i, j in enumerate(cols):
        x = np.zeros(ch.size)
        x[j] = h[j]
        y = (ch.local(st.step(ch.state(x))) - base) / h[j]
        if j < m:
            sym[:, i], cyc[:, i] = project(y)
        else:
            sym[:m, i] = y[:m]
            sym[m:, i] = y[nb * m:]
    counts = {"coupled_steps": 1 + cols.size}
    if nw_idx is None:
        return Linearisation(ch, reference, None, st.dt, ch.omega, st.wind,
                             time.perf_counter() - tic, counts, blocks=(sym, cyc))
    _, T, ns, nv = nw_idx.shape
    # central differences, 100 x the near-wake states' own step: a column of a state whose
    # decay is small is far above the noise of the iterations this way (module docstring)
    hw = NEAR_WAKE_INDUCTION_STEP * float(h[nw_idx[0, 0, 0, 0]])
    n_groups = 2 * ns
    Us = np.empty((m + c, n_groups))
    Uc = np.empty((m, n_groups), complex)
    for cc in range(2):
        for s in range(ns):
            # the extra old-wake induction hw by the state of this group that decays least,
            # perturbed by hw / decay; its own decayed value (hw) taken off
            t, v = np.unravel_index(np.argmax(decay4[:, s, :]), (T, nv))
            j = int(nw_idx[cc, t, s, v])
            size = hw / float(decay4[t, s, v])
            y = central_step_difference(st, ch, j, size) * (size / hw)
            y[j] -= 1.0
            Us[:, cc * ns + s], Uc[:, cc * ns + s] = project(y)
    counts["coupled_steps"] += 2 * n_groups
    index = nw_idx.ravel()
    group = np.broadcast_to((np.arange(2)[:, None] * ns + np.arange(ns)[None, :])[:, None, :, None],
                            nw_idx.shape).ravel()
    decay = np.broadcast_to(decay4[None], nw_idx.shape).ravel()
    sym_pos = np.where(cols < m, cols, cols - nb * m + m)  # chart index -> block position
    blocks = (NearWakeBlock(sym, sym_pos, index, group, decay, Us),
              NearWakeBlock(cyc, blade_cols, index, group, decay, Uc))
    return Linearisation(ch, reference, None, st.dt, ch.omega, st.wind,
                         time.perf_counter() - tic, counts, blocks=blocks)
