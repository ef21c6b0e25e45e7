"""Runaway operating point: the wind at which a rotor speed is a steady state of the coupled step.

At rotor speed Omega, pitch 0, no generator torque: find the wind V and the state x (flexible
blades deflected, every aero state settled) with ``P(x; V) = x`` and the rotor speed of x equal
to Omega, where P is the coupled step turned back to the start azimuth (:mod:`.linear`). A
fixed point of P is a steady state of the runaway at that speed: zero aerodynamic torque
(the rotor does not accelerate), steady deflections, settled dynamic inflow, shed vorticity,
near and far wake.

Method (measured against settling by simulation: the dynamic inflow and the lightly damped
edgewise modes settle with time constants of 20-50 s, i.e. thousands of coupled steps):

1. start: the model's centrifugal equilibrium at Omega; the aero model alone stepped with the
   blades frozen (large steps to settle the far wake filters, then steps of dt for the
   dt-dependent near wake and shed vorticity; the near-wake relaxation factor re-estimated for
   each), with a secant on V for zero aerodynamic torque;
2. Newton-Krylov on ``P(x; V) - x = 0`` in the symmetric (all blades alike) subspace, with V in
   place of the rotor-speed unknown: each Newton step by right-preconditioned GMRES whose
   products are directional finite differences of one coupled step, preconditioned by the
   symmetric block of the Jacobian by parts (:meth:`.linear.Linearizer.jacobian`, assembled
   without the full matrix; near-wake states left out of it but for their own decay), which is
   computed once and reused at the next rotor speed. The chord iteration with that Jacobian
   alone converged linearly (rate ~0.5: it is 12 % off in the critical eigenvalue, see
   :mod:`.linear`) and needed 20 iterations and 4 Jacobians; GMRES needs 10-30 products per
   Newton step and Newton 5-8 steps (base rotor, 18 rpm: 12 s instead of 43 s, same machine,
   loaded).

3. when a Newton step lowers the residual no more (even halved 5 times): ``relax_steps`` (300)
   plain coupled steps from the iterate at its wind, the rotor speed held (the state spun back
   to Omega after each step), then Newton again from the last of them (at most
   ``max_relaxations`` times). Why: the coupled step is not smooth in some states, and the
   model's own settling passes the kinks where a Newton step with finite-difference
   derivatives taken on one side of them does not. Measured (base rotor, nw, 20 rpm continued
   from 19, where Newton alone stalled at residual 965 after 3 steps): the largest
   components were the dynamic-stall separation point ``airfoil.separation`` of a mid-span
   section and the sectional coupling factor of section 37. Stepping the model from that
   iterate, the separation point went 0.992 -> 1.000 (onto the ``min(1, .)`` of the static
   separation function ``f_st``: the fixed point lies on the kink) and the coupling factor of
   section 37 0.943 -> 0.970 in 290 steps (its lag tau_1, ~2.5 s; the clip [0.5, 1] of the
   seed, 3.2.1, is active at the fixed point only at the tip section 39, k = 0.5, where it is
   flat; 0.514 at section 38), the residual falling monotonically 367 -> 46: a fixed point exists, the
   model settles onto it. After 379 plain steps in two relaxations Newton converged (6.750
   m/s). Cold starts fail the same way from further away: the presettle, with the blades
   frozen undeformed, gives 7.48 m/s against 6.75 at 20 rpm, the first Newton step overshoots
   to 5.56 m/s and stalls; two relaxations (600 steps, a structural transient) put it where
   Newton converges. A relaxation that diverges (base nw, 24 rpm: residual 6e5 -> 1.9e7 in 300
   steps, the symmetric dynamics unstable there) fails the speed at once, so that the
   continuation (:func:`continued_operating_point`) halves its rpm step. Where Newton alone
   converges the path is the old one, unchanged.

An operating point that does not converge raises :class:`OperatingPointError` naming the rotor
speed and the largest residual components by state group (:func:`residual_groups`), with the
last iterate.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from aeroelastic.stability.linear import CoupledStep, Linearisation, Linearizer
from aeroelastic.stability.state import RotorState


class OperatingPointError(RuntimeError):
    """No torque balance found; ``state``/``wind``: the last iterate (if any)."""

    def __init__(self, message: str, state: RotorState | None = None, wind: float | None = None):
        super().__init__(message)
        self.state, self.wind = state, wind


def newton_converged(rpm, norm, tolerance, it, max_iterations, state, wind) -> bool:
    """Whether the torque-balance Newton iterate of ``rpm`` has converged; raises
    :class:`OperatingPointError` where it must stop (blown up, out of iterations)."""
    if not np.isfinite(norm):
        raise OperatingPointError(f"operating point at {rpm:.2f} rpm: the step blew up")
    if norm < tolerance:
        return True
    if it == max_iterations:
        raise OperatingPointError(
            f"operating point at {rpm:.2f} rpm: no torque balance after {max_iterations} "
            f"Newton iterations (residual {norm:.3g}, wind {wind:.3f} m/s)", state, wind)
    return False


#: residual (in finite-difference steps) at which a Newton step that lowers it no more is the
#: noise of the converged coupled step (near wake: ~0.2), not a failure
NOISE_RESIDUAL = 1.0
#: a relaxation whose residual ends above this many times its start diverges (stopped early
#: at RELAX_BLOWUP times)
RELAX_DIVERGENCE = 20.0
RELAX_BLOWUP = 1000.0


@dataclass
class OperatingPoint:
    rpm: float
    wind: float  # m/s
    state: RotorState
    residual: float  # max |P(x) - x| / finite-difference step at the end
    rotor_acceleration: float  # rad/s^2 of the last step (torque balance)
    iterations: int
    jacobians: int
    wall_time: float
    tip_flap: float = math.nan  # m, blade 1 steady tip deflection
    tip_torsion: float = math.nan  # rad, nose up positive
    tip_speed_ratio: float = math.nan
    krylov_products: int = 0  # GMRES products (one coupled step each)
    coupled_steps: int = 0
    relaxations: int = 0  # Newton stalled: relaxations by plain coupled steps
    relaxation_steps: int = 0  # their coupled steps


def aero_torque(loads, blade) -> float:
    return float(np.sum(loads.tangential_force * blade.radius_calc * blade.section_width))


def presettle(step: CoupledStep, state: RotorState, wind0: float, big_dt: float = 0.25,
              n_big: int = 240, n_small: int = 150, secant: int = 4):
    """Aero model alone, blades frozen: settle the aero states and find V with zero torque."""
    rot = step.rotor
    aero = rot.aero
    kin = step.model.kinematics(rot.stations)
    blade = rot.blade

    def settle(a, v):
        step.wind = v
        skin = rot.section_kinematics(0.0, kin)
        loads = None
        for i in range(n_big + n_small):
            dt = big_dt if i < n_big else step.dt
            if i in (0, n_big) and a.near_wake is not None:  # relaxation for this dt
                a = replace(a, relaxation_reference=np.full(3, np.nan))
            aero._fw_cache = None
            loads, a = aero.step(a, skin, dt)
        return a, aero_torque(loads, blade)

    v = [wind0]
    a, q0 = settle(state.aero, wind0)
    qs = [q0]
    if secant > 0:
        v.append(wind0 * 1.03)
        a, q1 = settle(a, v[-1])
        qs.append(q1)
    for _ in range(secant):
        if qs[-1] == qs[-2]:
            break
        vn = v[-1] - qs[-1] * (v[-1] - v[-2]) / (qs[-1] - qs[-2])
        vn = float(np.clip(vn, 0.5 * v[-1], 1.5 * v[-1]))
        a, qn = settle(a, vn)
        v.append(vn)
        qs.append(qn)
        if abs(vn - v[-2]) < 1e-4:
            break
    step.wind = v[-1]
    f, m, _, _ = step.aero_loads(a, state.q, state.qt)
    return step.consistent(RotorState(state.q, state.qt, f, m, a)), v[-1]


def _sym_project(ch, x):
    """Blade-mean block and collective block of a full chart vector."""
    nb, m = ch.nb, ch.n_blade
    blades = x[:nb * m].reshape(nb, m)
    return np.r_[blades.mean(axis=0), x[nb * m:]], float(np.max(np.ptp(blades, axis=0)))


def residual_groups(ch, r: np.ndarray, scale: np.ndarray, top: int = 4) -> list:
    """The largest components of a symmetric residual ``r / scale`` by state group:
    ``[(group, max |r / scale|, index in the group)]``, largest first (structure, accelerations,
    each aero field of the blade, the collective states and far-wake fields)."""
    seg = ch.segments()
    groups = [("structure", seg["struct"]), ("accelerations", seg["accel"])]
    a0 = seg["aero"].start
    groups += [(p, slice(a0 + s.start, a0 + s.stop)) for p, s in ch.codec.blade_slices().items()]
    m = ch.n_blade
    groups.append(("rotor speed, hub and generator", slice(m, m + ch.n_struct_collective)))
    i = m + ch.n_struct_collective
    for (p, _), n in zip(ch.codec.collective_fields, ch.codec.collective_sizes):
        groups.append((p, slice(i, i + n)))
        i += n
    out = []
    for name, sl in groups:
        v = np.abs(r[sl] / scale[sl])
        if v.size:
            j = int(np.argmax(v))
            out.append((name, float(v[j]), j))
    out.sort(key=lambda g: -g[1])
    return out[:top]


def _groups_text(groups) -> str:
    return ", ".join(f"{n}[{j}] {v:.3g}" for n, v, j in groups)


def _sym_expand(ch, z):
    nb, m = ch.nb, ch.n_blade
    return np.r_[np.tile(z[:m], nb), z[m:]]


def symmetric_block(lin: Linearisation) -> np.ndarray:
    """``[[sum_j C_j, J_0c], [nb J_c0, J_cc]]`` of the block-circulant Jacobian."""
    ch = lin.chart
    J = lin.jacobian
    nb, m = ch.nb, ch.n_blade
    c = ch.collective_block
    C = sum(J[ch.blade_block(j), ch.blade_block(0)] for j in range(nb))
    top = np.hstack([C, J[ch.blade_block(0), c]])
    bot = np.hstack([nb * J[c, ch.blade_block(0)], J[c, c]])
    return np.vstack([top, bot])


class _NewtonMatrix:
    """Preconditioner of the Newton-Krylov solve: the symmetric block of the Jacobian by parts
    (:meth:`Linearizer.jacobian` with ``symmetric=True``) minus the identity, the unknown
    column replaced by the finite-difference response to the wind (``hold = "rpm"``), in
    units of the finite-difference steps ``scale``, LU-factorised; near-wake states left out
    of it by ``1 / (decay - 1)``."""

    def __init__(self, sj, scale: np.ndarray, unknown: int, column: np.ndarray | None):
        self.sj = sj
        ch = sj.chart
        n = ch.n_blade + ch.n_collective
        kept = sj.kept
        A = sj.matrix - np.eye(kept.size)
        if column is not None:  # the wind in place of the rotor-speed unknown
            A[:, int(np.flatnonzero(kept == unknown)[0])] = column[kept]
        s = scale[kept]
        self.lu = sla.lu_factor(A * (s[None, :] / s[:, None]))
        self.kept, self.n = kept, n
        self.nw = np.r_[sj.near_wake, np.zeros(0, int)]
        self.nw_factor = None if sj.decay is None else 1.0 / (sj.decay - 1.0)

    def solve(self, b: np.ndarray) -> np.ndarray:
        x = np.zeros_like(b)
        x[self.kept] = sla.lu_solve(self.lu, b[self.kept])
        if self.nw_factor is not None:
            x[self.nw] = b[self.nw] * self.nw_factor
        return x


def find_operating_point(step: CoupledStep, rpm: float, *, start: RotorState | None = None,
                         wind0: float | None = None, linearizer: Linearizer | None = None,
                         lin=None, max_iterations: int = 30,
                         tolerance: float = 0.05, quiet: bool = True, hold: str = "rpm",
                         krylov_tolerance: float = 1e-3, max_krylov: int = 60,
                         relax_steps: int = 300, max_relaxations: int = 6):
    """Newton-Krylov on the fixed point (module docstring). Returns ``(OperatingPoint, the
    preconditioner's by-parts symmetric Jacobian)``; ``start``/``wind0``/``lin`` continue from a
    neighbouring speed (``lin``: its returned Jacobian, reused as preconditioner).

    ``hold = "rpm"``: the rotor speed is given, the wind found; ``"wind"``: the wind ``wind0`` is
    given and the rotor speed found (``rpm`` is the first guess): the runaway's start.

    Each Newton step solves ``(J - I) dz = -r`` in the symmetric subspace by GMRES (relative
    tolerance ``krylov_tolerance``), its products by directional finite differences of one
    coupled step each, preconditioned by the by-parts Jacobian (recomputed once when the
    solve fails or the residual stops falling); a step that does not lower the residual is
    halved (up to 5 times), and when that fails too the model relaxes by ``relax_steps``
    plain coupled steps, the rotor speed held (module docstring, item 3), up to
    ``max_relaxations`` times."""
    if hold not in ("rpm", "wind"):
        raise ValueError(f"hold must be 'rpm' or 'wind', got {hold!r}")
    if hold == "wind" and wind0 is None:
        raise ValueError("hold='wind' needs wind0")
    tic = time.perf_counter()
    linz = linearizer or Linearizer(step)
    omega = rpm * math.pi / 30.0
    R = step.rotor.blade.rotor_radius
    steps0 = step.counts["coupled"]
    if start is None:
        s0 = step.initial_state()
        wind0 = wind0 or omega * R / 18.0
        state, wind = presettle(step, s0, wind0, secant=4 if hold == "rpm" else 0)
    else:
        state, wind = spun(linz, start, omega), float(wind0)  # the new speed, rigidly
    step.wind = wind
    nw_model = step.case.aero.model == "nw"
    sj = lin if getattr(lin, "kept", None) is not None else None
    pre = None
    n_jac = 0
    krylov = 0

    stepped = [None]  # P(x) of the last residual evaluation

    def residual(st_, wind_):
        try:
            ch_, r_, n_, asym_, stepped[0] = _residual(step, linz, st_, wind_)
        finally:
            step.wind = wind
        return ch_, r_, n_, asym_

    ch, r, norm, asym = residual(state, wind)
    if ch is None:
        raise OperatingPointError(f"operating point at {rpm:.2f} rpm: the first step failed: {asym}")
    it = 0
    n_relax = relax_total = 0
    while True:
        if not quiet:
            print(f"  op {rpm:.2f} rpm it {it}: V = {wind:.5f} m/s, residual {norm:.3g}, "
                  f"d omega {r[ch.n_blade]:.3g} rad/s, blade asymmetry {asym:.2g}; largest: "
                  + _groups_text(residual_groups(ch, r, _sym_project(ch, ch.step_sizes())[0])),
                  flush=True)
        if newton_converged(rpm, norm, tolerance, it, max_iterations, state, wind):
            break
        unknown = ch.n_blade  # the rotor-speed slot: the wind in it for hold = "rpm"
        scale, _ = _sym_project(ch, ch.step_sizes())
        dv = 1e-4 * wind
        if hold == "rpm":
            scale[unknown] = dv

        def jvp(z):
            zs = float(np.max(np.abs(z)))
            if zs == 0.0:
                return np.zeros_like(z)
            dz = scale * (z / zs)
            x = dz.copy()
            if hold == "rpm":
                x[unknown] = 0.0
            step.wind = wind + (dz[unknown] if hold == "rpm" else 0.0)
            try:
                rp, _ = _sym_project(ch, ch.local(step.step(ch.state(_sym_expand(ch, x)))))
            finally:
                step.wind = wind
            return (rp - x - r) / scale * zs

        n = r.size
        for attempt in range(2):
            if pre is None:
                if sj is None or attempt > 0:
                    sj = linz.jacobian(state, symmetric=True, near_wake=not nw_model)
                    n_jac += 1
                col = None
                if hold == "rpm":
                    step.wind = wind + dv
                    rv, _ = _sym_project(ch, ch.local(step.step(state)))
                    step.wind = wind
                    col = (rv - r) / dv  # d residual / d wind
                pre = _NewtonMatrix(sj, scale, unknown, col)
            # right-preconditioned: GMRES minimises the true residual
            AM = spla.LinearOperator((n, n), matvec=lambda y: jvp(pre.solve(y)), dtype=float)
            count = [0, 1.0]

            def progress(res):
                count[0] += 1
                count[1] = float(res)

            y, info = spla.gmres(AM, -r / scale, rtol=krylov_tolerance, restart=max_krylov,
                                 maxiter=1, callback=progress, callback_type="pr_norm")
            z = pre.solve(y)
            krylov += count[0]
            if not quiet:
                print(f"    GMRES: {count[0]} products, info {info}, preconditioner {n_jac}", flush=True)
            if info == 0 or count[1] < 0.1:  # converged, or near the finite-difference noise
                break
            pre = None  # a fresh preconditioner at this state, once
        dz = scale * z
        lam = 1.0
        for _ in range(6):
            x = lam * dz
            dwind = float(x[unknown]) if hold == "rpm" else 0.0
            if hold == "rpm":
                x[unknown] = 0.0
            trial = ch.state(_sym_expand(ch, x))
            ch_t, r_t, norm_t, asym_t = residual(trial, wind + dwind)
            if norm_t < norm:
                break
            lam *= 0.5
        else:
            if norm < NOISE_RESIDUAL:  # at the noise of the converged steps: done
                break
            if n_relax >= max_relaxations:
                raise OperatingPointError(
                    f"operating point at {rpm:.2f} rpm: the Newton step does not lower the "
                    f"residual {norm:.3g} (wind {wind:.3f} m/s) after {n_relax} relaxations by "
                    "plain coupled steps; largest: "
                    + _groups_text(residual_groups(ch, r, _sym_project(ch, ch.step_sizes())[0])),
                    state, wind)
            # Newton stalls (a kink of a non-smooth state): let the model settle by itself
            try:
                trial, ch_t, r_t, norm_t, k, diverged = relax(
                    step, linz, state, wind, relax_steps, omega if hold == "rpm" else None,
                    tolerance)
            finally:
                step.wind = wind
            if ch_t is None:
                raise OperatingPointError(f"operating point at {rpm:.2f} rpm: a plain coupled "
                                          "step failed", state, wind)
            if diverged and norm_t >= norm:
                raise OperatingPointError(
                    f"operating point at {rpm:.2f} rpm: the Newton step does not lower the "
                    f"residual {norm:.3g} (wind {wind:.3f} m/s), and plain coupled steps from "
                    f"there diverge (the symmetric dynamics unstable about it); largest: "
                    + _groups_text(residual_groups(ch, r, _sym_project(ch, ch.step_sizes())[0])),
                    state, wind)
            n_relax += 1
            relax_total += k
            asym_t, dwind = asym, 0.0
            pre = None  # the wind column at the new state
            if not quiet:
                print(f"    Newton stalls: {k} plain coupled steps, residual {norm:.3g} -> "
                      f"{norm_t:.3g}", flush=True)
        state, wind = trial, wind + dwind
        ch, r, norm, asym = ch_t, r_t, norm_t, asym_t
        step.wind = wind
        it += 1
    omega = ch.omega
    rpm = omega * 30.0 / math.pi
    op = OperatingPoint(rpm=rpm, wind=wind, state=state, residual=norm,
                        rotor_acceleration=float(r[ch.n_blade]) / step.dt, iterations=it,
                        jacobians=n_jac, wall_time=time.perf_counter() - tic,
                        krylov_products=krylov, relaxations=n_relax, relaxation_steps=relax_total,
                        coupled_steps=step.counts["coupled"] - steps0)
    d = step.rotor.deflections(_kinematics(step, state))
    op.tip_flap, op.tip_torsion = float(d.flap[0, -1]), float(d.torsion[0, -1])
    op.tip_speed_ratio = omega * R / wind
    return op, sj


def operating_point_solver(case, rpm: float, wind: float):
    """The coupled step, its linearizer and the torque-balance solver of ``case``'s
    ``structure.support``: ``(CoupledStep, Linearizer, find_operating_point)`` on the rigid
    support, ``(TurbineStep, TurbineLinearizer, find_turbine_operating_point)`` on the whole
    turbine (:mod:`.support`); the solvers take the same arguments (``start``, ``wind0``,
    ``linearizer``, ``lin``, ``hold``, ...)."""
    if getattr(case.structure, "support", "rigid") == "turbine":
        from aeroelastic.stability.support import (TurbineLinearizer, TurbineStep,
                                                   find_turbine_operating_point)

        step = TurbineStep(case, rpm, wind)
        return step, TurbineLinearizer(step), find_turbine_operating_point
    step = CoupledStep(case, rpm, wind)
    return step, Linearizer(step), find_operating_point


def continued_operating_point(step: CoupledStep, rpm: float, base: OperatingPoint, *,
                              linearizer: Linearizer, lin=None,
                              previous: OperatingPoint | None = None, min_step: float = 0.25,
                              max_step: float = 1.0, quiet: bool = True,
                              find=find_operating_point, **kw):
    """The operating point at ``rpm`` continued from ``base`` (a neighbouring speed's): the
    state spun to the new speed, the wind predicted by the secant through ``previous`` and
    ``base`` (if given), in rpm steps of at most ``max_step``. Where a Newton solve fails, the
    rpm step is halved (down to ``min_step`` rpm) and the intermediate speeds solved first,
    each continued from the last (the secant through the last two). Returns
    ``(OperatingPoint, by-parts Jacobian)`` as :func:`find_operating_point` (or ``find``: the
    turbine's solver, :func:`.support.find_turbine_operating_point`); raises
    :class:`OperatingPointError` naming ``rpm``."""
    cur, prev = base, previous
    at = base.rpm
    h = math.copysign(min(abs(rpm - at), max_step), rpm - at)
    while True:
        r_try = rpm if abs(rpm - at) <= abs(h) * (1 + 1e-9) else at + h
        wind = cur.wind
        if prev is not None and abs(cur.rpm - prev.rpm) > 1e-9:
            wind += (cur.wind - prev.wind) / (cur.rpm - prev.rpm) * (r_try - cur.rpm)
        try:
            op, lin = find(step, r_try, start=cur.state, wind0=wind, linearizer=linearizer,
                           lin=lin, quiet=quiet, **kw)
        except OperatingPointError as exc:
            h *= 0.5
            if abs(h) < min_step:
                raise OperatingPointError(
                    f"operating point at {rpm:.2f} rpm: continuation from {base.rpm:.2f} rpm "
                    f"stops at {r_try:.3f} rpm (rpm step {2 * h:.3g}): {exc}",
                    exc.state, exc.wind) from exc
            if not quiet:
                print(f"  continuation: {r_try:.3f} rpm failed, rpm step halved to {h:.3g}",
                      flush=True)
            continue
        if r_try == rpm:
            return op, lin
        prev, cur, at = cur, op, r_try
        h = math.copysign(min(2.0 * abs(h), max_step), h)  # the step that worked, doubled


def _residual(step: CoupledStep, linz: Linearizer, state: RotorState, wind: float):
    """One coupled step from ``state`` at ``wind``: ``(chart, symmetric residual P(x) - x, its
    largest component in finite-difference steps, blade asymmetry, P(x))``; a state the
    structure's Newton cannot step from gives ``(None, None, inf, message, None)``."""
    step.wind = wind
    try:
        ch = linz.chart(state)
        out = step.step(state)
        r_full = ch.local(out)
    except Exception as exc:  # a trial state the structure's Newton cannot step from
        return None, None, math.inf, str(exc), None
    r, asym = _sym_project(ch, r_full)
    return ch, r, float(np.max(np.abs(r / _sym_project(ch, ch.step_sizes())[0]))), asym, out


def spun(linz: Linearizer, state: RotorState, omega: float) -> RotorState:
    """``state`` spun rigidly to the rotor speed ``omega`` (rad/s)."""
    ch = linz.chart(state)
    x = np.zeros(ch.size)
    x[ch.collective_block.start] = omega - ch.omega
    return ch.state(x)


def relax(step: CoupledStep, linz: Linearizer, state: RotorState, wind: float, n_steps: int,
          omega: float | None = None, tolerance: float = 0.0):
    """Plain coupled steps from ``state`` at ``wind``: the model settling by itself, which
    passes the kinks of its non-smooth states (module docstring, item 3); with ``omega`` the
    rotor speed held (the state spun back to it before each step). Stops after ``n_steps``
    steps, when the residual is below ``tolerance`` or above :data:`RELAX_BLOWUP` times its
    start. It diverges (the symmetric dynamics unstable there) if it ends above
    :data:`RELAX_DIVERGENCE` times its start (the lightly damped structure makes the residual
    of a settling relaxation oscillate: up to 9 times its start measured). Returns the last
    state (diverged: the one of the lowest residual), its chart, symmetric residual
    and largest component (finite-difference steps), the number of steps, and whether it
    diverged (chart ``None`` if the first step failed)."""
    s = state
    out = (state, None, None, math.inf, 0)
    best, start = out, None
    for k in range(1, n_steps + 1):
        if omega is not None:
            s = spun(linz, s, omega)
        ch, r, norm, _, nxt = _residual(step, linz, s, wind)
        if ch is None or not np.isfinite(norm):
            return (*best, True) if best[1] is not None else (*out, True)
        out = (s, ch, r, norm, k)
        start = norm if start is None else start
        if norm < best[3]:
            best = out
        if norm < tolerance:
            break
        if norm > RELAX_BLOWUP * start:
            return (*best, True)
        s = nxt
    if out[3] > RELAX_DIVERGENCE * start:
        return (*best, True)
    return (*out, False)


def _kinematics(step, state):
    m = step.model
    sd = m.mbs.systemData
    sd.SetODE2Coordinates(list(map(float, state.q)))
    sd.SetODE2Coordinates_t(list(map(float, state.qt)))
    return m.kinematics(step.rotor.stations)
