"""Beddoes' near wake model with Pirrung's modifications (thesis 2.2.1, 3.3, 3.4; papers I-III).

The induction at a blade due to the vorticity trailed from the same blade during roughly the
last quarter revolution is computed with Beddoes' indicial algorithm: the decay of the induction
of a trailed element as the blade moves away from it (Biot-Savart, eq. 2.22-2.24) is approximated
by exponentials in the angle ``beta`` the blade has travelled since the element was trailed,

    dw / dw0 ~ 1.359 exp(-beta / Phi) - 0.359 exp(-4 beta / Phi)                      (2.24)

so that the induction of every (section ``s``, vortex ``v``) pair is carried by two states X, Y
updated once per time step (2.26-2.27 original, 3.15 integrated trailing functions).

Geometry: ``calc_r[ns]`` calculation points, ``trail_r[nv]`` vortex trailing points,
``nv = ns + 1``, root and tip included. ``h = trail_r[v] - calc_r[s]`` (negative when the vortex
is trailed inboard of the section) and ``r = trail_r[v]``, so ``h/r < 1`` always.

Switches (:class:`NearWakeOptions`), each Pirrung modification can be turned off:

- ``trailing_functions``: ``"integrated"`` (3.14-3.15, paper I 2.2) or ``"beddoes"`` (original
  2.27 with the straight-element ``D_w`` of 2.28 split by 2.29-2.30).
- ``root_correction`` (3.16-3.17): limit the steady induction to that of a quarter circle.
- ``convection_correction`` (3.22-3.23, paper II eqs. 34-36): ``Phi -> Phi f(h/r, tan phi)``.
- ``one_exponential`` (3.24-3.25): ``A* exp(-beta / Phi*)`` instead of the two exponentials.
- ``iterate`` / ``relaxation`` (3.4.1, 3.26-3.27, paper III 5): iteration of circulation and
  induction with relaxation ``w_i = r w_{i-1} + (1 - r) w_i``.
- additions: ``phi_model`` (below), ``wake_geometry_per_iteration`` (below),
  ``root_correction_after_convection`` (:class:`NearWakeOptions`).

Sign convention (all aero modules): the axial induction ``w_axial`` is positive when it
*reduces* the axial flow through the rotor (``v_oop = v_inf - u_FW - w_axial``), the tangential
induction ``w_tangential`` is positive when it *increases* the in-plane relative speed
(``v_ip = Omega r + u_t + w_tangential``). The trailed strength of vortex ``v`` is
``dGamma_v = Gamma_{v-1} - Gamma_v`` (zero circulation outside the blade), so a lifting blade
(``Gamma > 0``) gets positive axial induction at mid span. The tangential contribution of each
new element is ``tan(phi)`` times its axial one (paper III 2.1; ratio of 2.30 to 2.29).

Phi, ``phi_model`` (the seed's rules differ for vortices trailed inboard of the section,
``h/r < 0``). Default ``"optimal"``: Phi_opt of eqs. 3.20-3.21 at tan phi = 0 for every pair
(Wang and Coton's optimisation, 3.3.4; solved numerically at initialisation, ~0.3 s for
40 x 41 pairs), so that the root-corrected steady induction of every trailed vortex equals the
exact quarter-circle integral of eq. 3.18; with the convection correction on top, Phi* = Phi_opt
f, which is eq. 3.22 with the Phi that f was fitted to. Evidence (steady induction of one
vortex of constant strength with the root correction, against the quarter-circle integral;
``trailing-functions`` validation case, ``phi_comparison``): ``"madsen_rasmussen"`` (paper I
eq. 3 and text: eq. 2.25a with ``1 + h/2r`` replaced by 0.75 for ``h/2r < -0.25``, the
default before issue 14) over-predicts by 5-15 % for -1 < h/r < -0.1 and by 20-38 % below
h/r = -2, and eq. 2.25a under-predicts by 2-7 % for 0 < h/r < 0.3 (errors that add up for
the two neighbours of a section, whose inductions have opposite signs); the elliptic wing of
4.1 (lifting line: 1.5 m/s) gets 1.4996 m/s at mid span with ``"optimal"``, 1.4949 m/s
(the seed's number) with ``"madsen_rasmussen"``, which remains the switch to reproduce the
seed's results. ``"optimal_inboard"``: Phi_opt only for h/r < 0, eq. 2.25a outboard: exact
for inboard vortices but, mixed with the outboard under-prediction, it makes the elliptic
wing's downwash asymmetric by up to 0.15 m/s (comparison only). ``"beddoes"``: 2.25a for all
``h/r < 1`` (Phi = 0 at h/r = -2). ``"as_printed"``: eq. 2.25b as printed in the seed,
``(1 - h/r) / (1.5 + ln(1 - h/(2r)))``, which tends to 2/3 for ``h -> 0-`` while Phi_opt ->
0.788 |h/r|; it overestimates the steady induction of a vortex next to a section by orders of
magnitude, so the printed formula cannot be the one behind the seed's results.

Hot path: the decay factors ``exp(-dbeta/Phi)`` (and ``E4 = E1**4``), the convection factor f,
the new-element coefficients and the decayed old induction depend on ``dbeta`` and ``tan phi``
only, not on the trailed strengths. :meth:`NearWake.solve` evaluates them once per time step,
from the wake geometry returned for the step's start induction (the previous step's converged
induction); each iteration is then one batched matrix-vector product ``[2, nb, ns, nv] @
[nb, nv]``. ``wake_geometry_per_iteration=True`` re-evaluates them in every iteration.
All of it runs in numba kernels that fill work arrays kept by the model (:meth:`NearWake.buffers`):
the geometry (``_geometry_kernel``: ``_convection_kernel``, ``_step_kernel``), one pass of the
iteration after each circulation evaluation (:func:`advance_kernel`: induction, relaxation,
convergence rule) and the new state (:func:`commit_kernel`). :meth:`NearWake.solve` alternates
a Python ``circulation_fn`` with :func:`advance_kernel`; the rotor model runs the same
alternation with its compiled circulation evaluation in one compiled call per step. The ~3 nb
ns nv exponentials per step go through the vectorisable
:func:`aeroelastic.aero.fast_exp.exp_inplace` (2 ulp).
Evidence for the default (NREL-5MW-like blade, 3 blades x 40 full-cosine sections, flat plate,
dt = 0.02 s, pitch step of 2 deg in 0.1 s, iterated to 1e-5 m/s): the two choices give the
same steady induction (difference below the tolerance); in the transient the axial induction
differs by < 5e-4 m/s between 4 m and 55 m radius, by up to 0.11 m/s at the root-most and
0.017 m/s at the tip-most section (whose induction changes by 0.23 and 2.4 m/s per step
there), i.e. a lag of the wake geometry of one step; the tangential induction of the two
tip-most sections differs by up to 0.6 m/s, because tan phi at the tip trailing point
(extrapolated from those sections, which sit next to the tip vortex) swings within the step.
Per iteration the geometry update costs about as much as the whole per-step kernel.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Callable

import numpy as np
from numba import njit

from aeroelastic.aero.fast_exp import exp_inplace

# -- constants ---------------------------------------------------------------------------------
#: Beddoes' two-term approximation, eq. 2.24: (amplitude, decay-rate multiplier).
BEDDOES_TERMS = ((1.359, 1.0), (-0.359, 4.0))
#: One-exponential approximation, eq. 3.25.
A_STAR = (1.359 - 0.359 / 4.0) ** 2 / (1.359 - 0.359 / 16.0)
PHI_STAR_FACTOR = (1.359 - 0.359 / 16.0) / (1.359 - 0.359 / 4.0)

#: Convection correction parameters a_{i,j} (paper II eq. 36), rows b1, b2, a2 (eq. 35a-c).
CONVECTION_A_OUTBOARD = np.array(  # 0 < h/r < 1
    [
        [1.9223, -1.2524, -0.8313, 0.0055, 6.1569],
        [14.0826, -11.0331, -0.3656, 0.0034, 8.8199],
        [-0.2441, -0.0639, 2.8980, 0.0441, 3.3352],
    ]
)
CONVECTION_A_INBOARD = np.array(  # h/r < 0
    [
        [0.0748, 0.3217, 0.2720, 0.2596, 2.5328],
        [0.2464, 1.3197, 2.5445, 1.2137, 0.3018],
        [1.1736, 0.0529, 1.4179, -1.5000, -0.0018],
    ]
)
#: Lower bound on the convection factor f (keeps Phi* > 0 far outside the fitted range).
CONVECTION_FACTOR_MIN = 1e-3

#: Decay factors exp(-dbeta/Phi) below exp(-_ARG_FLOOR) are set to exactly zero (and all
#: others lowered by that amount, <= 4.3e-18): keeps subnormal numbers out of the hot path.
_ARG_FLOOR = 40.0
_EXP_FLOOR = float(np.exp(-_ARG_FLOOR))

TRAILING_FUNCTIONS = ("integrated", "beddoes")
PHI_MODELS = ("optimal", "madsen_rasmussen", "optimal_inboard", "beddoes", "as_printed")


class NearWakeInputError(ValueError):
    """Bad geometry, options or input arrays for the near wake model (names the argument)."""


# -- geometric factor Phi and trailing functions ----------------------------------------------
def _check_h_over_r(x: np.ndarray, where: str) -> None:
    if np.any(~np.isfinite(x)) or np.any(x >= 1.0) or np.any(x == 0.0):
        raise NearWakeInputError(f"{where}: h/r must be finite, non-zero and < 1")


def phi_geometric(h_over_r, model: str = "optimal") -> np.ndarray:
    """Geometric decay factor Phi of eq. 2.24 for the trailing-point/section pairs ``h_over_r``.

    ``model`` (module docstring, with the evidence for the default): ``"optimal"``: Phi_opt of
    eqs. 3.20-3.21 without convection for all h/r (Wang and Coton's optimisation, 3.3.4);
    ``"madsen_rasmussen"``: eq. 2.25a, for h/r < 0 with ``1 + h/2r`` replaced by 0.75 where
    ``h/2r < -0.25`` (paper I eq. 3 and text; reproduces the seed's numbers);
    ``"optimal_inboard"``: Phi_opt for h/r < 0, eq. 2.25a for h/r > 0; ``"beddoes"``: eq.
    2.25a for all h/r < 1; ``"as_printed"``: eqs. 2.25a/b exactly as printed in the seed.
    """
    x = np.asarray(h_over_r, dtype=float)
    _check_h_over_r(x, "phi_geometric")
    if model not in PHI_MODELS:
        raise NearWakeInputError(f"phi_geometric: model={model!r} not in {PHI_MODELS}")
    if model == "optimal":
        return optimal_phi(x, 0.0)
    log_term = np.log(1.0 - x)
    outboard = np.pi / 4.0 * np.abs((1.0 + 0.5 * x) * log_term)  # eq. 2.25a
    if model == "beddoes":
        return outboard
    if model == "optimal_inboard":
        inboard = x < 0.0
        inner = np.ones_like(x)
        inner[inboard] = optimal_phi(x[inboard], 0.0)
        return np.where(inboard, inner, outboard)
    if model == "madsen_rasmussen":
        inner = np.pi / 4.0 * np.abs(np.maximum(1.0 + 0.5 * x, 0.75) * log_term)
    else:  # as printed, eq. 2.25b
        inner = (1.0 - x) / (1.5 + np.log(1.0 - 0.5 * x))
    return np.where(x > 0.0, outboard, inner)


def beddoes_decay(beta, phi) -> np.ndarray:
    """Right-hand side of eq. 2.24: ``1.359 exp(-beta/Phi) - 0.359 exp(-4 beta/Phi)``."""
    beta = np.asarray(beta, dtype=float)
    phi = np.asarray(phi, dtype=float)
    return sum(a * np.exp(-m * beta / phi) for a, m in BEDDOES_TERMS)


def beddoes_decay_integral(beta, phi, terms=BEDDOES_TERMS) -> np.ndarray:
    """``int_0^beta`` of the exponential approximation (eq. 3.14 bracket, times Phi)."""
    beta = np.asarray(beta, dtype=float)
    phi = np.asarray(phi, dtype=float)
    return sum(a / m * phi * -np.expm1(-m * beta / phi) for a, m in terms)


def exact_decay(beta, h_over_r, tan_phi=0.0, component: str = "axial") -> np.ndarray:
    """Biot-Savart decay ``dw/dw0`` of a helical vortex arc: eq. 3.18 (axial), 3.19 (tangential).

    Normalised to 1 at ``beta = 0`` for either sign of h: the printed ``(h/r)^2`` is
    ``(h/r)|h/r|`` for the axial and ``-(h/r)|h/r|`` for the tangential component (the sign of
    ``dw0 = dGamma r dbeta / (4 pi h|h|)``, eq. 2.23). ``tan_phi = v_h / (Omega r)``.
    """
    beta = np.asarray(beta, dtype=float)
    x = np.asarray(h_over_r, dtype=float)
    t = np.asarray(tan_phi, dtype=float)
    q = 1.0 - x
    vers = 2.0 * np.sin(0.5 * beta) ** 2  # 1 - cos(beta), no cancellation for small beta
    den = (x * x + 2.0 * q * vers + (t * beta) ** 2) ** 1.5  # = 1 + q^2 - 2 q cos(beta) + ...
    if component == "axial":
        num = x * np.abs(x) * (x + q * vers)  # 1 - q cos(beta)
    elif component == "tangential":
        num = -x * np.abs(x) * (vers - x - beta * np.sin(beta))  # q - cos(beta) - beta sin(beta)
    else:
        raise NearWakeInputError(f"exact_decay: component={component!r} not 'axial'|'tangential'")
    return num / den


@lru_cache(maxsize=None)
def _gauss_legendre(n: int):
    return np.polynomial.legendre.leggauss(n)


def exact_decay_integral(h_over_r, tan_phi=0.0, component: str = "axial", upper: float = np.pi / 2,
                         n_panels: int = 48, order: int = 10) -> np.ndarray:
    """``int_0^upper dw/dw0 dbeta`` of eq. 3.18/3.19 (eq. 3.20 left side), vectorised.

    Composite Gauss-Legendre on panels graded geometrically from ``beta ~ 1e-3 min(|h/r|, 1)``
    (the decay length near the lifting line) to ``upper``.
    """
    x = np.asarray(h_over_r, dtype=float)
    t = np.asarray(tan_phi, dtype=float)
    x, t = np.broadcast_arrays(x, t)
    scale = np.minimum(np.abs(x), 1.0)[..., None]
    beta_min = 1e-3 * scale * upper
    grading = np.linspace(0.0, 1.0, n_panels)
    edges = np.concatenate(
        [np.zeros_like(beta_min), beta_min * (upper / beta_min) ** grading], axis=-1
    )  # [..., n_panels + 1]
    nodes, weights = _gauss_legendre(order)
    a, b = edges[..., :-1, None], edges[..., 1:, None]
    beta = 0.5 * (b - a) * nodes + 0.5 * (b + a)  # [..., n_panels, order]
    vals = exact_decay(beta, x[..., None, None], t[..., None, None], component)
    return np.sum(0.5 * (b - a) * weights * vals, axis=(-2, -1))


@lru_cache(maxsize=None)
def _phi_peak(upper: float) -> float:
    """Phi where the two-term quarter-circle integral is largest (it exceeds ``upper`` there)."""
    phis = np.geomspace(0.1, 1e4, 4000) * upper
    return float(phis[np.argmax(beddoes_decay_integral(upper, phis))])


def optimal_phi(h_over_r, tan_phi=0.0, component: str = "axial", upper: float = np.pi / 2) -> np.ndarray:
    """Phi_opt solving eqs. 3.20-3.21: the quarter-circle integrals of the exact decay and of
    the two-term approximation are equal. NaN where no solution exists (target beyond the
    maximum of the approximation's integral, e.g. tangential at h/r -> 1, thesis 3.3.4)."""
    target = exact_decay_integral(h_over_r, tan_phi, component, upper)
    peak = _phi_peak(upper)
    g_peak = float(beddoes_decay_integral(upper, peak))
    lo = np.full(target.shape, np.log(1e-14))
    hi = np.full(target.shape, np.log(peak))
    for _ in range(80):  # bisection in log(Phi) on the rising branch
        mid = 0.5 * (lo + hi)
        below = beddoes_decay_integral(upper, np.exp(mid)) < target
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    phi = np.exp(0.5 * (lo + hi))
    return np.where((target > 0.0) & (target < g_peak), phi, np.nan)


def root_correction_factor(phi) -> np.ndarray:
    """Root correction C = D_w,pi/2 / D_w,inf (eq. 3.16) for the two-term functions."""
    phi = np.asarray(phi, dtype=float)
    return beddoes_decay_integral(np.pi / 2, phi) / beddoes_decay_integral(np.inf, phi)


def convection_parameters(h_over_r):
    """``b1, b2, a2`` of the convection correction (paper II eqs. 35-36), arrays like h/r."""
    x = np.asarray(h_over_r, dtype=float)
    out = []
    for row in range(3):
        vals = []
        for A in (CONVECTION_A_OUTBOARD, CONVECTION_A_INBOARD):
            a = A[row]
            with np.errstate(over="ignore"):
                vals.append(a[0] + a[1] * np.exp(a[2] * x) + a[3] * np.exp(a[4] * x))
        out.append(np.where(x > 0.0, vals[0], vals[1]))
    return tuple(out)


def convection_factor(h_over_r, tan_phi) -> np.ndarray:
    """Convection correction f(h/r, tan phi) of eq. 3.23 (Phi* = Phi f, eq. 3.22).

    ``|tan phi|`` is used: the added distance ``(v_h beta / Omega r)^2`` of eq. 3.18 is even in
    the convection speed. Clipped below at :data:`CONVECTION_FACTOR_MIN`.
    """
    b1, b2, a2 = convection_parameters(h_over_r)
    t = np.abs(np.asarray(tan_phi, dtype=float))
    f = 1.1 * np.exp(-b1 * t) + a2 * np.exp(-b2 * t) - 0.1 - a2
    return np.maximum(f, CONVECTION_FACTOR_MIN)


# -- compiled kernels (numba) ------------------------------------------------------------------
@njit(cache=True, nogil=True, error_model="numpy")
def _convection_kernel(f, tan_phi, neg_b1, neg_b2, a2, conv_offset, rc_after_convection,
                       neg_half_pi_over_phi_geo, inv_root_correction, work):
    """Convection factor ``f[nb, ns, nv]`` of eq. 3.23 (clipped at CONVECTION_FACTOR_MIN) for
    ``tan_phi[nb, nv]``; with ``rc_after_convection`` times ``C(Phi f) / C(Phi)`` (3.16).
    ``work``: float64 buffer of at least ``4 nb ns nv``."""
    nb, ns, nv = f.shape
    n = nb * ns * nv
    e = work[: 2 * n]
    i = 0
    for b in range(nb):
        for s in range(ns):
            for v in range(nv):
                t = abs(tan_phi[b, v])
                e[i] = t * neg_b1[s, v]  # -b1 |tan phi|
                e[n + i] = t * neg_b2[s, v]
                i += 1
    exp_inplace(e, work[2 * n:])
    ff = f.reshape(n)
    i = 0
    for b in range(nb):
        for s in range(ns):
            for v in range(nv):
                x = e[i] * 1.1 - conv_offset[s, v] + e[n + i] * a2[s, v]
                ff[i] = CONVECTION_FACTOR_MIN if x < CONVECTION_FACTOR_MIN else x
                i += 1
    if rc_after_convection:  # C of eq. 3.16 evaluated with Phi* = Phi f
        q = work[:n]
        i = 0
        for b in range(nb):
            for s in range(ns):
                for v in range(nv):
                    q[i] = neg_half_pi_over_phi_geo[s, v] / ff[i]  # -pi / (2 Phi*)
                    i += 1
        exp_inplace(q, work[n: 2 * n])
        i = 0
        for b in range(nb):
            for s in range(ns):
                for v in range(nv):
                    q4 = q[i] * q[i]
                    q4 *= q4  # exp(-2 pi / Phi*)
                    c = (1.359 / 1.26925) * (1.0 - q[i]) - (0.359 / 4 / 1.26925) * (1.0 - q4)
                    ff[i] *= c * inv_root_correction[s, v]
                    i += 1


@njit(cache=True, nogil=True, error_model="numpy")
def _step_kernel(xy, dbeta, tan_phi, neg_inv_phi, neg_d, convection, f, integrated,
                 trail_r, inv_4pi_h, h2, amp, decayed, k, k2, w_old, work):
    """Geometry part of one step of the trailing algorithm (eq. 3.15 or 2.27), see
    :class:`_StepKernel`: fills ``decayed``, ``k``, ``k2``, ``w_old``. ``f[nb, ns, nv]``: the
    convection factor (:func:`_convection_kernel`) if ``convection``. ``work``: float64 buffer
    of at least ``2 nb ns nv``."""
    n_terms = xy.shape[1]
    nb, nv = dbeta.shape
    ns = neg_inv_phi.shape[0]
    n = nb * ns * nv
    decay = work[:n]  # exp(-dbeta / Phi*)
    i = 0
    for b in range(nb):
        for s in range(ns):
            for v in range(nv):
                arg = dbeta[b, v] * neg_inv_phi[s, v]
                if convection:
                    arg /= f[b, s, v]  # Phi* = Phi f (3.22)
                # below exp(-40) exactly 0: subnormal floats are ~20x slower
                decay[i] = -_ARG_FLOOR if arg < -_ARG_FLOOR else arg
                i += 1
    exp_inplace(decay, work[n:])
    i = 0
    for b in range(nb):
        for s in range(ns):
            acc0 = 0.0
            acc1 = 0.0
            for v in range(nv):
                d1 = decay[i] - _EXP_FLOOR
                d4 = d1 * d1
                d4 *= d4  # exp(-4 dbeta / Phi*)
                t = tan_phi[b, v]
                if integrated:  # eq. 3.15 (3.17 corrected D); D* = D f: D is proportional to Phi
                    k0 = (d1 - 1.0) * neg_d[0, s, v]
                    k1 = (d4 - 1.0) * neg_d[1, s, v] if n_terms > 1 else 0.0
                    if convection:
                        k0 *= f[b, s, v]
                        k1 *= f[b, s, v]
                else:  # Beddoes: straight element (2.28) split at half step (2.27), cos phi (2.29)
                    sec = np.sqrt(1.0 + t * t)
                    ds = trail_r[v] * dbeta[b, v] * sec  # helical element length
                    g = ds * inv_4pi_h[s, v] / (np.sqrt(ds * ds + h2[s, v]) * sec)
                    k0 = g * np.sqrt(d1) * amp[0]  # exp(-dbeta / 2 Phi)
                    k1 = g * (d1 * d1) * amp[1] if n_terms > 1 else 0.0  # exp(-2 dbeta / Phi)
                k[0, b, s, v] = k0
                if n_terms > 1:
                    k[1, b, s, v] = k1
                    ksum = k0 + k1
                else:
                    ksum = k0
                k2[0, b, s, v] = ksum
                k2[1, b, s, v] = ksum * t
                for c in range(2):
                    x = xy[c, 0, b, s, v] * d1
                    decayed[c, 0, b, s, v] = x
                    if n_terms > 1:
                        y = xy[c, 1, b, s, v] * d4
                        decayed[c, 1, b, s, v] = y
                        x += y
                    if c == 0:
                        acc0 += x
                    else:
                        acc1 += x
                i += 1
            w_old[0, b, s] = acc0
            w_old[1, b, s] = acc1


@njit(cache=True, nogil=True, error_model="numpy")
def _trailed_into(gamma, dg):
    """``dg[nb, nv] = Gamma_{v-1} - Gamma_v`` (zero circulation outside the blade)."""
    nb, ns = gamma.shape
    for b in range(nb):
        prev = 0.0
        for v in range(ns):
            dg[b, v] = prev - gamma[b, v]
            prev = gamma[b, v]
        dg[b, ns] = prev


@njit(cache=True, nogil=True, error_model="numpy")
def _trailed_kernel(gamma):
    """``dGamma[nb, nv]``: ``Gamma_{v-1} - Gamma_v`` (zero circulation outside the blade)."""
    dg = np.empty((gamma.shape[0], gamma.shape[1] + 1))
    _trailed_into(gamma, dg)
    return dg


@njit(cache=True, nogil=True, error_model="numpy")
def _induce_kernel(k2, w_old, dgamma, w):
    """Induction ``w[2, nb, ns]`` (filled): ``w_old`` plus the new elements of strengths
    ``dgamma[nb, nv]``."""
    _, nb, ns, nv = k2.shape
    for b in range(nb):
        for s in range(ns):
            a0 = 0.0
            a1 = 0.0
            for v in range(nv):
                a0 += k2[0, b, s, v] * dgamma[b, v]
                a1 += k2[1, b, s, v] * dgamma[b, v]
            w[0, b, s] = w_old[0, b, s] + a0
            w[1, b, s] = w_old[1, b, s] + a1


@njit(cache=True, nogil=True, error_model="numpy")
def _commit_kernel(decayed, k, tan_phi, dgamma):
    """Add the new elements of strengths ``dgamma[nb, nv]`` to ``decayed`` (in place):
    tangential = tan phi times axial."""
    n_terms, nb, ns, nv = k.shape
    for b in range(nb):
        for s in range(ns):
            for term in range(n_terms):
                for v in range(nv):
                    kk = k[term, b, s, v]
                    decayed[0, term, b, s, v] += kk * dgamma[b, v]
                    decayed[1, term, b, s, v] += kk * (dgamma[b, v] * tan_phi[b, v])


@njit(cache=True, nogil=True, error_model="numpy")
def _relax_kernel(w, new, gain):
    """``max |new - w|``, and ``w <- w + (new - w) gain`` in place, gain per section ``[ns]``
    (eq. 3.26's relaxation ``w_i = r w_{i-1} + (1 - r) w_new``); NaN propagates into the
    maximum."""
    c_n, nb, ns = w.shape
    biggest = 0.0
    for c in range(c_n):
        for b in range(nb):
            for s in range(ns):
                d = new[c, b, s] - w[c, b, s]
                a = abs(d)
                if a > biggest or a != a:
                    biggest = a
                w[c, b, s] = w[c, b, s] + d * gain[s]
    return biggest


@njit(cache=True, nogil=True, error_model="numpy")
def copy_rows(src, dst):
    """``dst[:, :] = src`` for 2-D arrays of one shape (a loop: numba's slice assignment
    compiles its broadcast error message, seconds of compile time)."""
    for i in range(src.shape[0]):
        for j in range(src.shape[1]):
            dst[i, j] = src[i, j]


@njit(cache=True, nogil=True, error_model="numpy")
def _geometry_kernel(xy, dbeta, tan_phi, geometry, buffers):
    """Everything of one step that depends on the wake geometry ``dbeta``, ``tan_phi[nb, nv]``
    only (see :class:`NearWakeBuffers`): convection factor (if on), decayed old states and
    their induction, new-element coefficients."""
    (convection, rc_after_convection, integrated, neg_inv_phi, neg_d, neg_b1, neg_b2, a2,
     conv_offset, neg_half_pi_over_phi_geo, inv_root_correction, trail_r, inv_4pi_h, h2,
     amp) = geometry
    decayed, k, k2, w_old, tan, dg, f, work, _ = buffers
    if convection:
        _convection_kernel(f, tan_phi, neg_b1, neg_b2, a2, conv_offset, rc_after_convection,
                           neg_half_pi_over_phi_geo, inv_root_correction, work)
    _step_kernel(xy, dbeta, tan_phi, neg_inv_phi, neg_d, convection, f, integrated, trail_r,
                 inv_4pi_h, h2, amp, decayed, k, k2, w_old, work)
    copy_rows(tan_phi, tan)


#: Status of :func:`advance_kernel`: iterate on, converged, stopped at ``max_iterations``.
ITERATING, CONVERGED, STOPPED = 0, 1, 2


@njit(cache=True, nogil=True, error_model="numpy")
def advance_kernel(iteration, gamma, dbeta, tan_phi, xy, geometry, solver, buffers, w, new):
    """One pass of the iteration of circulation and induction (3.4.1) after the circulation
    evaluation number ``iteration`` (0 first) for the trial induction ``w[2, nb, ns]``: wake
    geometry (at the first evaluation, or at each if ``wake_geometry_per_iteration``), the
    induction ``new[2, nb, ns]`` of the trailed strengths of ``gamma[nb, ns]``, relaxation
    ``w <- r w + (1 - r) new`` (in place) and the convergence rule ``max |new - w| < tol``.
    Returns ITERATING (evaluate the circulation at ``w`` again), CONVERGED or STOPPED. The one
    implementation of the iteration: :meth:`NearWake.solve` and compiled drivers (the rotor
    model's) alternate a circulation evaluation and this call."""
    iterate, per_iteration, tolerance, max_iterations, gain = solver
    if iteration == 0:  # the step's wake geometry (kept for NearWake.step_geometry)
        first_geometry = buffers[8]
        copy_rows(dbeta, first_geometry[0])
        copy_rows(tan_phi, first_geometry[1])
    if iteration == 0 or per_iteration:
        _geometry_kernel(xy, dbeta, tan_phi, geometry, buffers)
    k2, w_old, dg = buffers[2], buffers[3], buffers[5]
    _trailed_into(gamma, dg)
    _induce_kernel(k2, w_old, dg, new)
    if not iterate:  # one explicit pass
        return CONVERGED
    if _relax_kernel(w, new, gain) < tolerance:
        return CONVERGED
    if iteration + 1 >= max_iterations:
        return STOPPED
    return ITERATING


@njit(cache=True, nogil=True, error_model="numpy")
def commit_kernel(buffers):
    """The new state in ``buffers``' decayed states: add the elements trailed with the strengths
    of the last :func:`advance_kernel` call."""
    decayed, k, _, _, tan, dg, _, _, _ = buffers
    _commit_kernel(decayed, k, tan, dg)


# -- options, state, solution ------------------------------------------------------------------
@dataclass(frozen=True)
class NearWakeOptions:
    """Switches of the near wake model (see module docstring).

    ``root_correction_after_convection``: evaluate C of eq. 3.16 with the convection-corrected
    ``Phi* = Phi f`` in every step instead of with Phi at initialisation (the seed, 3.17 and
    3.22, applies C at initialisation and f on top). With C at initialisation the steady
    induction is ``g(Phi) f`` instead of ``g(Phi f)`` (``g`` the quarter-circle integral of
    2.24), which underestimates the induction of vortices with a large helix angle at large
    h/r (e.g. -41 % at h/r = 0.8, tan phi = 0.8 against eq. 3.18); off by default (seed).
    ``tolerance`` [m/s]: the iteration stops when the largest change of the unrelaxed induction
    between two iterations, ``max |w_new - w_{i-1}|`` (axial and tangential), is below it.
    Default 1e-4 by evidence (issue 14; ``scripts/nw_tolerance.py
    cases/nrel5mw/runaway_quick.toml OUT --set aero.model=nw``, loaded 2-core machine): critical
    rotor speed 21.784 rpm at 1e-4 and 21.775 rpm at 1e-8 (-0.04 %, onset 0.26 s earlier, same
    symmetric mode at 3.64 Hz) for 4.6 against 30.3 near-wake iterations per aero evaluation;
    the tip flap of the two runs differs by at most 5e-6 m before the onset. On a tiny case
    accelerating through flutter (10 sections, 6 elements) 1e-4 / 1e-6 / 1e-8 gave 21.181172 /
    21.181170 / 21.181170 rpm for 5.3 / 8.8 / 12.4 iterations.
    ``relaxation``: fixed factor ``r`` in [0, 1); None uses the factor passed to
    :meth:`NearWake.solve` or the last :meth:`NearWake.estimate_relaxation` result.
    """

    trailing_functions: str = "integrated"
    root_correction: bool = True
    convection_correction: bool = True
    one_exponential: bool = False
    iterate: bool = True
    relaxation: float | None = None
    tolerance: float = 1e-4  # m/s; the seed leaves it open ("sufficiently close", 3.4.1); evidence above
    max_iterations: int = 100
    phi_model: str = "optimal"  # see the module docstring (issue 14: evidence)
    wake_geometry_per_iteration: bool = False
    root_correction_after_convection: bool = False

    def __post_init__(self):
        if self.trailing_functions not in TRAILING_FUNCTIONS:
            raise NearWakeInputError(
                f"NearWakeOptions.trailing_functions={self.trailing_functions!r} not in {TRAILING_FUNCTIONS}"
            )
        if self.phi_model not in PHI_MODELS:
            raise NearWakeInputError(f"NearWakeOptions.phi_model={self.phi_model!r} not in {PHI_MODELS}")
        if self.relaxation is not None and not 0.0 <= self.relaxation < 1.0:
            raise NearWakeInputError(f"NearWakeOptions.relaxation={self.relaxation} must be in [0, 1)")
        if not self.tolerance > 0.0:
            raise NearWakeInputError(f"NearWakeOptions.tolerance={self.tolerance} must be > 0")
        if int(self.max_iterations) != self.max_iterations or self.max_iterations < 1:
            raise NearWakeInputError(f"NearWakeOptions.max_iterations={self.max_iterations} must be an integer >= 1")


@dataclass(frozen=True)
class NearWakeState:
    """Decaying induction components of every (blade, section, vortex) pair (eqs. 2.27 / 3.15).

    ``xy[2, n_terms, nb, ns, nv]`` float64: axis 0 is (axial, tangential), axis 1 the
    exponential term (X slow, Y fast; one term for the one-exponential model), then blade,
    section, vortex. One array so that a step is a few fused numpy operations.
    """

    xy: np.ndarray

    @property
    def x_axial(self) -> np.ndarray:
        return self.xy[0, 0]

    @property
    def y_axial(self) -> np.ndarray:
        return self.xy[0, 1] if self.xy.shape[1] > 1 else np.zeros_like(self.xy[0, 0])

    @property
    def x_tangential(self) -> np.ndarray:
        return self.xy[1, 0]

    @property
    def y_tangential(self) -> np.ndarray:
        return self.xy[1, 1] if self.xy.shape[1] > 1 else np.zeros_like(self.xy[1, 0])

    def induction(self):
        """``(w_axial[nb,ns], w_tangential[nb,ns])`` held by this state (eq. 3.15a summed over v)."""
        w = self.xy.sum(axis=(1, 4))
        return w[0], w[1]


@dataclass(frozen=True)
class NearWakeSolution:
    """Result of :meth:`NearWake.solve` for one time step (nothing committed by the model).

    ``w_axial``, ``w_tangential`` ``[nb, ns]``: induction of ``state`` (the trailed strengths of
    the last circulation evaluation); ``gamma[nb, ns]``: that circulation; ``converged``: the
    residual fell below ``tolerance`` within ``max_iterations``."""

    w_axial: np.ndarray
    w_tangential: np.ndarray
    gamma: np.ndarray
    state: NearWakeState
    iterations: int
    converged: bool
    relaxation: float


# -- the model ---------------------------------------------------------------------------------
class NearWake:
    """Near wake trailed-vorticity model for ``n_blades`` identical blades (shapes in module doc).

    Attributes precomputed at init (geometry only, ``[ns, nv]``): ``h``, ``h_over_r``,
    ``phi_geometric`` (eq. 2.25), ``root_correction`` C (3.16, ones if off), ``phi`` (model Phi:
    root corrected, times 3.25's factor for one exponential), ``d_x``, ``d_y`` (3.14 / 3.17; for
    one exponential ``d_x = A* r Phi* / (4 pi h|h|)`` and ``d_y = 0``).
    """

    def __init__(self, calc_r, trail_r, n_blades: int, options: NearWakeOptions | None = None):
        self.options = options = options if options is not None else NearWakeOptions()
        calc_r = np.asarray(calc_r, dtype=float)
        trail_r = np.asarray(trail_r, dtype=float)
        if calc_r.ndim != 1 or calc_r.size < 1:
            raise NearWakeInputError(f"NearWake: calc_r must be 1-D with ns >= 1, got shape {calc_r.shape}")
        if trail_r.shape != (calc_r.size + 1,):
            raise NearWakeInputError(
                f"NearWake: trail_r must have shape (ns+1,) = ({calc_r.size + 1},), got {trail_r.shape}"
            )
        if not (np.all(np.isfinite(calc_r)) and np.all(np.isfinite(trail_r))) or trail_r[0] <= 0.0:
            raise NearWakeInputError("NearWake: radii must be finite and > 0 (trail_r[0] > 0)")
        bad = np.flatnonzero(~((trail_r[:-1] < calc_r) & (calc_r < trail_r[1:])))
        if bad.size:
            i = int(bad[0])
            raise NearWakeInputError(
                f"NearWake: need trail_r[i] < calc_r[i] < trail_r[i+1]; violated at i={i}: "
                f"{trail_r[i]} < {calc_r[i]} < {trail_r[i + 1]}"
            )
        if int(n_blades) != n_blades or n_blades < 1:
            raise NearWakeInputError(f"NearWake: n_blades={n_blades} must be an integer >= 1")
        self.calc_r = calc_r
        self.trail_r = trail_r
        self.n_blades = nb = int(n_blades)
        self.ns, self.nv = ns, nv = calc_r.size, trail_r.size

        # geometry [ns, nv]
        self.h = trail_r[None, :] - calc_r[:, None]
        self.h_over_r = self.h / trail_r[None, :]
        self._dw0 = trail_r[None, :] / (4.0 * np.pi * self.h * np.abs(self.h))  # eq. 2.23 / dbeta
        with np.errstate(divide="ignore", invalid="ignore"):
            self.phi_geometric = phi_geometric(self.h_over_r, options.phi_model)
            self.root_correction = (
                root_correction_factor(self.phi_geometric) if options.root_correction else np.ones((ns, nv))
            )
        phi_c = self.phi_geometric * self.root_correction  # eq. 3.17
        bad = np.argwhere(~(np.isfinite(phi_c) & (phi_c > 0.0)))
        if bad.size:
            s, v = (int(k) for k in bad[0])
            raise NearWakeInputError(
                f"NearWake: Phi={phi_c[s, v]} not positive at section {s}, vortex {v} "
                f"(h/r={self.h_over_r[s, v]:.4g}, phi_model={options.phi_model!r})"
            )
        if options.one_exponential:  # eq. 3.25
            self.terms = ((A_STAR, 1.0),)
            self.phi = phi_c * PHI_STAR_FACTOR
        else:
            self.terms = BEDDOES_TERMS
            self.phi = phi_c
        self.n_terms = len(self.terms)
        # integrated new-element coefficients D_k = a_k / m_k r Phi / (4 pi h|h|)  [T, ns, nv]
        self._d = np.stack([a / m * self._dw0 * self.phi for a, m in self.terms])
        self.d_x = self._d[0]
        self.d_y = self._d[1] if self.n_terms > 1 else np.zeros((ns, nv))
        self._neg_inv_phi = -1.0 / self.phi
        self._neg_d = np.ascontiguousarray(-self._d)  # [T, ns, nv]
        self._rc_after_convection = options.root_correction and options.root_correction_after_convection
        self._neg_half_pi_over_phi_geo = -0.5 * np.pi / self.phi_geometric
        self._inv_root_correction = 1.0 / self.root_correction
        b1, b2, a2 = convection_parameters(self.h_over_r)
        self._neg_b1, self._neg_b2 = -b1, -b2
        self._a2 = a2
        self._conv_offset = 0.1 + a2  # f = 1.1 e^{-b1 t} + a2 e^{-b2 t} - (0.1 + a2)
        # Beddoes' straight element (2.28): 1 / (4 pi h), h^2; amplitudes [T, 1, 1, 1]
        self._inv_4pi_h = 1.0 / (4.0 * np.pi * self.h)
        self._h2 = self.h * self.h
        self._amp = np.array([a for a, _ in self.terms] + [0.0])  # [T + 1]
        # constants of _geometry_kernel, and its work arrays per blade count (buffers())
        self.kernel_constants = (
            bool(options.convection_correction), bool(self._rc_after_convection),
            options.trailing_functions == "integrated", self._neg_inv_phi, self._neg_d,
            self._neg_b1, self._neg_b2, self._a2, self._conv_offset,
            self._neg_half_pi_over_phi_geo, self._inv_root_correction, self.trail_r,
            self._inv_4pi_h, self._h2, self._amp)
        self._scratch = {}
        # linear interpolation calc points -> trailing points (ends extrapolated)
        self._to_trail = self._interpolation_matrix(calc_r, trail_r)
        self.relaxation_estimate: float | None = None
        self._checked_relaxation = None  # the last relaxation argument found valid
        self._gain = np.ones(ns)
        self._relaxation_used = 0.0

    # -- small helpers -------------------------------------------------------------------
    @staticmethod
    def _interpolation_matrix(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
        n = src.size
        P = np.zeros((dst.size, n))
        if n == 1:
            P[:, 0] = 1.0
            return P
        idx = np.clip(np.searchsorted(src, dst) - 1, 0, n - 2)
        w = (dst - src[idx]) / (src[idx + 1] - src[idx])
        P[np.arange(dst.size), idx] = 1.0 - w
        P[np.arange(dst.size), idx + 1] = w
        return P

    def to_trailing_points(self, values) -> np.ndarray:
        """Interpolate ``values[..., ns]`` linearly in r to the trailing points ``[..., nv]``
        (linear extrapolation to root and tip; constant for ns = 1)."""
        return np.asarray(values, dtype=float) @ self._to_trail.T

    def angle_increment(self, v_inplane_trail, dt: float) -> np.ndarray:
        """``dbeta = (v_y / r) dt`` at the trailing points (paper II end of section 3).

        ``v_inplane_trail[nb, nv]``: in-plane relative velocity perpendicular to the blade at the
        trailing points (rotation, tangential induction, blade motion)."""
        return np.asarray(v_inplane_trail, dtype=float) * (dt / self.trail_r)

    def trailed_strength(self, gamma) -> np.ndarray:
        """``dGamma[nb, nv]``: ``Gamma_{v-1} - Gamma_v`` with zero outside the blade, so the root
        and tip vortices carry the full circulation of the nearest section (3.3.6)."""
        gamma = np.asarray(gamma, dtype=float)
        flat = np.ascontiguousarray(gamma.reshape(-1, gamma.shape[-1]))
        return _trailed_kernel(flat).reshape(gamma.shape[:-1] + (gamma.shape[-1] + 1,))

    def initial_state(self) -> NearWakeState:
        """No trailed wake."""
        return NearWakeState(np.zeros((2, self.n_terms, self.n_blades, self.ns, self.nv)))

    def steady_state(self, dgamma, tan_phi=0.0) -> NearWakeState:
        """State after an infinitely long wake of constant strength ``dgamma[nb, nv]``
        (integrated functions: ``X = D_X dGamma``, ``Y = D_Y dGamma``, Phi corrected at ``tan_phi``)."""
        dgamma, _, tan_phi = self._inputs(dgamma, 0.0, tan_phi)
        f = self._convection(np.ascontiguousarray(tan_phi))
        d = self._d[:, None] if f is None else self._d[:, None] * f  # [T, nb, ns, nv]
        dg = np.stack([dgamma, dgamma * tan_phi])[:, None, :, None, :]
        return NearWakeState(d * dg)

    def _inputs(self, dgamma, dbeta, tan_phi):
        shape = (self.n_blades, self.nv)
        out = []
        for name, val in (("dgamma", dgamma), ("dbeta", dbeta), ("tan_phi", tan_phi)):
            arr = np.asarray(val, dtype=float)
            if arr.shape != shape:
                try:
                    arr = np.broadcast_to(arr, shape)
                except ValueError:
                    raise NearWakeInputError(
                        f"NearWake: {name} must be [nb, nv] = {list(shape)}, got shape {arr.shape}"
                    ) from None
            out.append(arr)
        return out

    def _geometry_inputs(self, dbeta, tan_phi):
        """``dbeta``, ``tan_phi`` as float ``[nb, nv]`` (broadcast and checked if not already)."""
        shape = (self.n_blades, self.nv)
        if (isinstance(dbeta, np.ndarray) and isinstance(tan_phi, np.ndarray)
                and dbeta.shape == shape == tan_phi.shape
                and dbeta.dtype == np.float64 == tan_phi.dtype):
            return dbeta, tan_phi
        _, dbeta, tan_phi = self._inputs(0.0, dbeta, tan_phi)
        return dbeta, tan_phi

    def _gamma(self, gamma) -> np.ndarray:
        gamma = np.asarray(gamma, dtype=float)
        if gamma.shape != (self.n_blades, self.ns):
            raise NearWakeInputError(
                f"NearWake.solve: circulation_fn must return gamma [nb, ns] = {[self.n_blades, self.ns]}, "
                f"got shape {gamma.shape}"
            )
        return gamma

    def _check_state(self, state: NearWakeState) -> None:
        want = (2, self.n_terms, self.n_blades, self.ns, self.nv)
        if state.xy.shape != want:
            raise NearWakeInputError(f"NearWake: state.xy must have shape {want}, got {state.xy.shape}")

    def _convection(self, tan_phi: np.ndarray):
        """Multiplier of the model Phi ``[nb, ns, nv]`` for the helix angle ``tan_phi[nb, nv]``,
        or None if off: f (eq. 3.23); with ``root_correction_after_convection``
        ``f C(Phi f) / C(Phi)``."""
        if not self.options.convection_correction:
            return None
        nb = tan_phi.shape[0]
        f = np.empty((nb, self.ns, self.nv))
        _convection_kernel(f, tan_phi, self._neg_b1, self._neg_b2, self._a2, self._conv_offset,
                           self._rc_after_convection, self._neg_half_pi_over_phi_geo,
                           self._inv_root_correction, np.empty(4 * f.size))
        return f

    # -- the compiled pieces of a step ---------------------------------------------------
    def buffers(self, state: NearWakeState) -> tuple:
        """Work arrays of one step from ``state`` for the kernels (:func:`advance_kernel`):
        ``(decayed[2, T, nb, ns, nv], k[T, nb, ns, nv], k2[2, nb, ns, nv], w_old[2, nb, ns],
        tan_phi[nb, nv], dgamma[nb, nv], f[nb, ns, nv], work, first_geometry[2, nb, nv])``:
        the decayed old states (new, they become the next state), the new-element
        coefficients (summed over terms in ``k2``, the tangential ones times tan phi), the
        induction of the decayed states, the wake geometry's tan phi, the last trailed
        strengths, the convection factor, scratch, and the (dbeta, tan phi) of the step's
        first circulation evaluation. All but ``decayed`` are kept by the model (one
        allocation per blade count)."""
        nb = state.xy.shape[2]
        scratch = self._scratch.get(nb)
        if scratch is None:
            n_terms, ns, nv = self.n_terms, self.ns, self.nv
            scratch = (np.empty((n_terms, nb, ns, nv)), np.empty((2, nb, ns, nv)),
                       np.empty((2, nb, ns)), np.empty((nb, nv)), np.empty((nb, nv)),
                       np.empty((nb, ns, nv)), np.empty(4 * nb * ns * nv), np.empty((2, nb, nv)))
            self._scratch[nb] = scratch
        return (np.empty(state.xy.shape),) + scratch

    def solver(self, relaxation=None) -> tuple:
        """``(iterate, per_iteration, tolerance, max_iterations, gain[ns])`` of
        :func:`advance_kernel`, ``gain = 1 - r``. Relaxation factor ``r``: the argument, else
        ``options.relaxation``, else the last :meth:`estimate_relaxation` result (needed only
        when iterating; ``NearWakeInputError`` if none is available)."""
        opts = self.options
        if opts.iterate:
            r = relaxation if relaxation is not None else opts.relaxation
            if r is None:
                r = self.relaxation_estimate
            if r is None:
                raise NearWakeInputError(
                    "NearWake.solve: no relaxation factor; pass relaxation=, set NearWakeOptions.relaxation "
                    "or call estimate_relaxation() first"
                )
            if r is not self._checked_relaxation:  # a rotor model passes the same array each step
                r_arr = np.asarray(r, dtype=float)
                if r_arr.ndim > 1 or r_arr.size not in (1, self.ns) or not np.all((r_arr >= 0.0) & (r_arr < 1.0)):
                    raise NearWakeInputError(
                        f"NearWake.solve: relaxation must be a number or [ns] array in [0, 1), got {r}"
                    )
                self._checked_relaxation = r
                self._gain = np.ascontiguousarray(np.broadcast_to(1.0 - r_arr, (self.ns,)))
                self._relaxation_used = float(np.max(r_arr))
                self._solver_args = (True, opts.wake_geometry_per_iteration,
                                     float(opts.tolerance), int(opts.max_iterations), self._gain)
            return self._solver_args
        return (opts.iterate, opts.wake_geometry_per_iteration, float(opts.tolerance),
                int(opts.max_iterations), self._gain)

    def solution(self, buffers: tuple, gamma: np.ndarray, new: np.ndarray, iterations: int,
                 status: int) -> NearWakeSolution:
        """The :class:`NearWakeSolution` of a finished iteration (:func:`commit_kernel` done):
        induction ``new[2, nb, ns]`` of the last circulation ``gamma``."""
        relaxation = self._relaxation_used if self.options.iterate else 0.0
        return NearWakeSolution(new[0], new[1], gamma, NearWakeState(buffers[0]), iterations,
                                status == CONVERGED, relaxation)

    def _geometry(self, state: NearWakeState, dbeta, tan_phi) -> tuple:
        """:meth:`buffers` filled with the geometry part of one step (:func:`_geometry_kernel`)."""
        buffers = self.buffers(state)
        _geometry_kernel(state.xy, np.ascontiguousarray(dbeta), np.ascontiguousarray(tan_phi),
                         self.kernel_constants, buffers)
        return buffers

    def step_geometry(self, n_blades: int | None = None):
        """``(dbeta[nb, nv], tan_phi[nb, nv])`` of the last step solved by this model (its
        first circulation evaluation: the wake geometry of the step, :meth:`solve`), copies."""
        g = self._scratch[self.n_blades if n_blades is None else n_blades][-1]
        return g[0].copy(), g[1].copy()

    def decay_factors(self, dbeta, tan_phi) -> np.ndarray:
        """``[T, nb, ns, nv]``: the factor by which the step with wake geometry ``dbeta``,
        ``tan_phi[nb, nv]`` multiplies each decaying state (eqs. 2.26-2.27 / 3.15)."""
        dbeta = np.ascontiguousarray(dbeta, dtype=float)
        ones = NearWakeState(np.ones((2, self.n_terms, dbeta.shape[0], self.ns, self.nv)))
        return self._geometry(ones, dbeta, tan_phi)[0][0]

    def induction(self, state: NearWakeState, dgamma, dbeta, tan_phi):
        """One step of the trailing algorithm (3.15 or 2.27), not committed.

        ``dgamma[nb,nv]`` trailed strengths (:meth:`trailed_strength`), ``dbeta[nb,nv]`` angle
        travelled during the step at the trailing points, ``tan_phi[nb,nv]`` helix angle of the
        trailed vortices. Returns ``(w_axial[nb,ns], w_tangential[nb,ns], new_state)``.
        """
        self._check_state(state)
        dgamma, dbeta, tan_phi = (np.ascontiguousarray(x) for x in self._inputs(dgamma, dbeta, tan_phi))
        buffers = self._geometry(state, dbeta, tan_phi)
        decayed, k, k2, w_old, tan = buffers[:5]
        w = np.empty((2,) + w_old.shape[1:])
        _induce_kernel(k2, w_old, dgamma, w)
        _commit_kernel(decayed, k, tan, dgamma)
        return w[0], w[1], NearWakeState(decayed)

    # -- iteration of circulation and induction (3.4.1) ----------------------------------
    def solve(self, state: NearWakeState, circulation_fn: Callable, w_start, dt: float,
              relaxation: float | None = None) -> NearWakeSolution:
        """Iterate bound circulation and near wake induction to equilibrium (thesis 3.4.1).

        ``circulation_fn(w_axial, w_tangential) -> (gamma[nb,ns], dbeta[nb,nv], tan_phi[nb,nv])``
        evaluates the velocity triangle, polars and dynamic circulation (mid-step circulation,
        :meth:`DynamicCirculation.mid_step`) for a trial induction. ``w_start`` is the previous
        step's ``(w_axial, w_tangential)``. Each iteration: circulation from the last iterate,
        induction of the trailed vortices, relaxation ``w_i = r w_{i-1} + (1 - r) w_i``.
        Without iteration (``options.iterate=False``) one pass with ``w_start`` (original
        explicit scheme). ``dbeta`` and ``tan_phi`` of the first evaluation (i.e. of ``w_start``)
        fix the wake geometry of the step unless ``options.wake_geometry_per_iteration``.
        Relaxation factor: ``relaxation`` argument, else ``options.relaxation``, else the last
        :meth:`estimate_relaxation` result; ``NearWakeInputError`` if none is available.
        ``dt`` is not used by the trailing algorithm itself (it enters through ``dbeta``).
        The iteration itself is :func:`advance_kernel` (compiled drivers call it likewise).
        """
        self._check_state(state)
        solver = self.solver(relaxation)
        buffers = self.buffers(state)
        w = np.stack([np.asarray(w_start[0], dtype=float), np.asarray(w_start[1], dtype=float)])
        new = np.empty_like(w)
        iterations, status = 0, ITERATING
        while status == ITERATING:
            gamma, dbeta, tan_phi = circulation_fn(w[0].copy(), w[1].copy())
            gamma = np.ascontiguousarray(self._gamma(gamma))
            dbeta, tan_phi = self._geometry_inputs(dbeta, tan_phi)
            status = advance_kernel(iterations, gamma, np.ascontiguousarray(dbeta),
                                    np.ascontiguousarray(tan_phi), state.xy,
                                    self.kernel_constants, solver, buffers, w, new)
            iterations += 1
        commit_kernel(buffers)
        return self.solution(buffers, gamma, new, iterations, status)

    # -- relaxation factor (3.26-3.27, paper III 5.2) ------------------------------------
    def single_vortex_coefficients(self, dbeta) -> np.ndarray:
        """Induction per unit strength of the element trailed in one step from no prior wake,
        ``[ns, nv]``, no convection (``D_X (1 - e^{-dbeta/Phi}) + D_Y (1 - e^{-4 dbeta/Phi})``
        for the integrated functions, the straight element of 2.27-2.28 for Beddoes')."""
        db = np.full((1, self.nv), float(dbeta))
        zero = NearWakeState(np.zeros((2, self.n_terms, 1, self.ns, self.nv)))
        return self._geometry(zero, db, np.zeros((1, self.nv)))[2][0, 0].copy()

    def relaxation_gradient(self, chord, calc_r, omega: float, v_inf: float, dt: float,
                            half_step_ratio=1.0, aoa=None, lift_slope: float = 2.0 * np.pi,
                            w_prev=0.0):
        """Per section ``(dw_i/dw_{i-1}[ns], r[ns])`` of eqs. 3.27 and 3.26 (r clipped at 0).

        Single section with its two own vortices, ``C_L = lift_slope alpha``, no prior wake,
        axial induction only, ``dbeta = Omega dt``. ``alpha`` defaults to the inflow angle
        ``arctan((v_inf - w)/(Omega r))`` of paper III eq. 29. Eq. 3.27's ``B_1 - B_2`` is
        written for ``D ~ 1/h^2`` (paper I eq. 11) with the sign in ``(-1)^v``; with this
        module's ``D ~ 1/(h|h|)`` it is ``-(|K_in| + |K_out|)``, which makes the gradient
        negative as stated in the seed. The bracket's second term equals ``Omega r / v_rel``.
        """
        chord = np.asarray(chord, dtype=float)
        calc_r = np.asarray(calc_r, dtype=float)
        if chord.shape != (self.ns,) or calc_r.shape != (self.ns,):
            raise NearWakeInputError(
                f"estimate_relaxation: chord and calc_r must be [ns]={self.ns}, got {chord.shape}, {calc_r.shape}"
            )
        if not np.allclose(calc_r, self.calc_r):
            raise NearWakeInputError("estimate_relaxation: calc_r differs from the model's calculation points")
        if not dt > 0.0:
            raise NearWakeInputError(f"estimate_relaxation: dt={dt} must be > 0")
        if omega == 0.0:
            return np.zeros(self.ns), np.zeros(self.ns)
        k = self.single_vortex_coefficients(abs(omega) * dt)
        idx = np.arange(self.ns)
        b_diff = -(np.abs(k[idx, idx]) + np.abs(k[idx, idx + 1]))  # B_1 - B_2
        v_oop = v_inf - np.asarray(w_prev, dtype=float)
        v_ip = abs(omega) * calc_r
        v_rel = np.hypot(v_oop, v_ip)
        alpha = np.arctan2(v_oop, v_ip) if aoa is None else np.asarray(aoa, dtype=float)
        bracket = alpha * v_oop / v_rel + v_ip / v_rel
        grad = np.asarray(half_step_ratio, dtype=float) * 0.5 * lift_slope * chord * b_diff * bracket
        r = np.maximum(-(1.0 + grad) / (1.0 - grad), 0.0)
        return grad, r

    def estimate_relaxation(self, chord, calc_r, omega: float, v_inf: float, dt: float,
                            half_step_ratio=1.0, aoa=None, lift_slope: float = 2.0 * np.pi,
                            margin: float = 0.0, per_section: bool = False):
        """Relaxation factor of eqs. 3.26-3.27 with ``w_{i-1} = 0``, max over sections (and
        blades, if ``half_step_ratio`` is ``[nb, ns]``), plus ``margin``; clipped to [0, 0.99].
        Stored as ``self.relaxation_estimate`` for :meth:`solve`. Cheap (O(ns)): re-estimate
        when rotor speed, induction or pitch change much (thesis 3.4.2).

        ``per_section=True`` (an addition, not in the seed): return the ``[ns]`` factors of
        eq. 3.26 themselves (max over blades) instead of their maximum; :meth:`solve` accepts
        them and relaxes each section with its own factor."""
        _, r = self.relaxation_gradient(chord, calc_r, omega, v_inf, dt, half_step_ratio, aoa, lift_slope)
        r = np.clip(np.asarray(r, dtype=float) + margin, 0.0, 0.99)
        if per_section:
            value = r.reshape(-1, self.ns).max(axis=0)
        else:
            value = float(np.max(r))
        self.relaxation_estimate = value
        return value
