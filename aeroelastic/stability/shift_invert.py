"""Eigenvalues of a large blade-pattern block near the unit circle: shift-invert at a few shifts.

Why: an ``nw`` block has ~8000 states (base NREL 5 MW, 40 sections: 6560 of them near-wake);
its dense QR eigen-solution takes of the order of an hour on one core, and ARPACK for the
eigenvalues of largest modulus did not finish in 20 min: the step's spectrum is crowded near
``|mu| = 1`` by real roots (near-wake decays up to 0.985 per step, the far-wake dynamic-inflow
filters above 0.999), which are not the modes one looks for.

What: the modes one looks for lie in a thin region of the ``mu`` plane: ``mu = exp(lambda dt)``
with ground-frame frequency ``f_min <= f <= f_max`` and damping ratio between
``-zeta_unstable`` and ``zeta_cover``. Shift-invert maps the eigenvalues nearest a shift
``mu0`` to the largest ones of ``(A - mu0 I)^-1``, which ARPACK finds in a few dozen products.
For each shift ``mu0 = exp((sigma0 + i omega0) dt)`` the ``k`` eigenvalues returned are *all*
the eigenvalues inside the disc ``|mu - mu0| < r`` (``r`` the distance to the farthest one
returned); shifts are added along the frequency axis, from the lowest frequency up, until
sample points covering the whole region (a fine grid in frequency and damping) lie in the
union of the discs. Eigenvalues found twice are merged; every eigenpair's residual
``|A v - mu v| / |v|`` is checked with the block itself.

The solve with ``A - mu0 I``: :meth:`.linear.NearWakeBlock.shifted_solver` (the near-wake
states eliminated exactly, one LU of ~1500 states per shift) or one dense LU of the block
(:class:`DenseBlock`).

Rotating frame: the cyclic block's eigenvalues are rotating-frame ones; its ground frequency
is ``|Im(lambda) + Omega|`` (:mod:`.modes`), so its region is the one of the ground frame
shifted by ``-Omega``, on both sides of the real axis, without the rotating-frame
frequencies below ``f_min`` (the real roots' crowd).
"""
from __future__ import annotations

import math
import time

import numpy as np
import scipy.linalg as sla

#: the region covered by default: every mode between these damping ratios ...
ZETA_COVER = 0.2
ZETA_UNSTABLE = 0.2
#: ... and above this ground-frame (and rotating-frame) frequency [Hz], up to f_max
F_MIN = 0.1
#: Arnoldi vectors per shift. Base rotor, nw, 18 rpm: 50, 70 and 120 need the same shifts (6
#: symmetric, 8 cyclic) and find the same modes of the region (within 4e-10), 50 at 43 % of the
#: cost of 120 (the solves dominate); bem blocks: 6 symmetric shifts at 70 against 9 at 120
KRYLOV = 50


class DenseBlock:
    """An explicit block with the interface of :class:`.linear.NearWakeBlock`."""

    def __init__(self, A: np.ndarray):
        self.A = A

    @property
    def shape(self):
        return self.A.shape

    def dense(self) -> np.ndarray:
        return self.A

    def matvec(self, x):
        return self.A @ x

    def shifted_solver(self, mu0: complex):
        K = self.A.astype(complex)
        K[np.diag_indices_from(K)] -= mu0
        lu = sla.lu_factor(K, overwrite_a=True, check_finite=False)
        return lambda b: sla.lu_solve(lu, np.asarray(b, complex), check_finite=False)


def _region(dt, f_max, f_min, zeta_cover, zeta_unstable, frame_omega, n_freq=600, n_damp=7):
    """Sample points ``mu`` of the region (module docstring) and their ground frequencies."""
    wg = 2 * math.pi * np.geomspace(f_min, f_max, n_freq)
    lo = -zeta_cover / math.sqrt(1 - zeta_cover ** 2)
    hi = zeta_unstable / math.sqrt(1 - zeta_unstable ** 2)
    frac = np.linspace(lo, hi, n_damp)
    pts, freq = [], []
    signs = (1.0,) if frame_omega is None else (1.0, -1.0)
    for sgn in signs:
        # block frame: omega = sgn wg - Omega (the cyclic block), or wg (symmetric)
        w = sgn * wg - (frame_omega or 0.0)
        if frame_omega is not None:
            keep = np.abs(w) >= 2 * math.pi * f_min
            w, wgk = w[keep], wg[keep]
        else:
            wgk = wg
        lam = frac[None, :] * wgk[:, None] + 1j * w[:, None]
        pts.append(np.exp(lam * dt).ravel())
        freq.append(np.repeat(wgk, n_damp))
    return np.concatenate(pts), np.concatenate(freq)


def arnoldi(solve, v0: np.ndarray, size: int):
    """Arnoldi with full re-orthogonalisation: ``S Q[:, :m] = Q[:, :m+1] H`` for the operator
    ``solve``; returns ``(Q, H)`` (shorter if an invariant subspace was found)."""
    n = v0.size
    V = np.zeros((size + 1, n), complex)  # basis vectors as rows (contiguous)
    H = np.zeros((size + 1, size), complex)
    V[0] = v0 / np.linalg.norm(v0)
    for j in range(size):
        w = solve(V[j])
        for _ in range(2):  # classical Gram-Schmidt, twice
            c = (V[:j + 1] @ w.conj()).conj()  # conj(V) w without a conjugated copy of V
            w = w - c @ V[:j + 1]
            H[:j + 1, j] += c
        H[j + 1, j] = np.linalg.norm(w)
        if H[j + 1, j] <= 1e-14 * np.abs(H[:j + 2, j]).max():
            return V[:j + 1].T, H[:j + 1, :j + 1]
        V[j + 1] = w / H[j + 1, j]
    return V.T, H


def shift_invert_eigen(block, dt: float, f_max: float, *, frame_omega: float | None = None,
                       zeta_cover: float = ZETA_COVER, zeta_unstable: float = ZETA_UNSTABLE,
                       f_min: float = F_MIN, krylov: int = KRYLOV, residual_tol: float = 1e-9,
                       max_shifts: int = 60, seed: int = 0):
    """Eigenpairs ``(mu, vectors, info)`` of ``block`` covering the region of the module
    docstring; ``frame_omega``: the rotor speed for the cyclic block (rotating frame), None for
    the symmetric one (real block: the upper half plane).

    Per shift ``mu0``: a Krylov space of ``krylov`` vectors of ``(A - mu0 I)^-1`` (Arnoldi),
    its Ritz pairs, each checked by its residual ``|A x - mu x| / |x| < residual_tol`` with the
    block itself. The disc the shift covers reaches to the nearest Ritz value that has not
    converged: the eigenvalues nearest the shift are the best separated ones of the inverted
    operator and converge first; where the crowd of real roots begins, Ritz values stop
    converging."""
    tic = time.perf_counter()
    n = block.shape[0]
    m = int(min(krylov, n - 1))
    pts, _ = _region(dt, f_max, f_min, zeta_cover, zeta_unstable, frame_omega)
    covered = np.zeros(pts.size, bool)
    lam_pts = np.log(pts) / dt
    off = frame_omega or 0.0
    rng = np.random.default_rng(seed)
    mus, vecs, resid, shifts = [], [], [], []
    reach, target_missed = None, False
    while not covered.all() and len(shifts) < max_shifts:
        free = np.flatnonzero(~covered)
        i0 = free[np.argmin(np.abs(lam_pts[free].imag + off))]  # lowest ground frequency
        lam_t = lam_pts[i0]
        same = free[np.abs(lam_pts[free].imag - lam_t.imag) < 1e-9]
        sig0 = float(np.mean(lam_pts[same].real))
        w0 = lam_t.imag
        if reach is not None and not target_missed:
            w0 = w0 + np.sign(w0 + off) * 0.7 * reach  # the disc reaches back to the target
        mu0 = complex(np.exp((sig0 + 1j * w0) * dt))
        solve = block.shifted_solver(mu0)
        v0 = rng.standard_normal(n) + 1j * rng.standard_normal(n)
        Q, H = arnoldi(solve, v0, m)
        k = H.shape[1]
        theta, Y = np.linalg.eig(H[:k, :k])
        ok = np.abs(theta) > 0
        theta, Y = theta[ok], Y[:, ok]
        X = Q[:, :k] @ Y
        X /= np.linalg.norm(X, axis=0)
        mu = mu0 + 1.0 / theta
        res = np.linalg.norm(block.matvec(X) - X * mu[None, :], axis=0)
        conv = res < residual_tol * np.maximum(np.abs(mu), 1.0)
        dist = np.abs(mu - mu0)
        if conv.all():
            r = float(dist.max())
        else:
            r = float(dist[~conv].min())
        r *= 1 - 1e-9
        inside = np.abs(pts - mu0) < r
        target_missed = not inside[i0]
        shifts.append({"mu0": mu0, "frequency_hz": float(w0 / (2 * math.pi)), "radius": r,
                       "converged": int(conv.sum()), "ritz": int(theta.size)})
        if target_missed and np.abs(pts[i0] - mu0) < 1e-12 + r:
            pass
        if target_missed and shifts[-1]["frequency_hz"] == (shifts[-2]["frequency_hz"]
                                                            if len(shifts) > 1 else None):
            covered[i0] = True  # no progress at this point: give up on it (reported)
            shifts[-1]["gave_up"] = True
        covered |= inside
        reach = r / (abs(mu0) * dt) if r > 0 else None
        mus.append(mu[conv])
        vecs.append(X[:, conv])
        resid.append(res[conv] / np.maximum(np.abs(mu[conv]), 1.0))
    mu = np.concatenate(mus) if mus else np.zeros(0, complex)
    v = np.hstack(vecs) if vecs else np.zeros((n, 0), complex)
    mu, v = _merge(mu, v, np.concatenate(resid) if resid else np.zeros(0))
    uncovered = int(np.sum(~covered)) + sum(1 for s in shifts if s.get("gave_up"))
    info = {"method": "shift-invert", "shifts": len(shifts), "products": len(shifts) * m,
            "krylov": m, "eigenvalues": int(mu.size), "uncovered_points": uncovered,
            "covered": uncovered == 0,
            "region": {"f_min_hz": f_min, "f_max_hz": f_max, "zeta_cover": zeta_cover,
                       "zeta_unstable": zeta_unstable},
            "shift_frequencies_hz": [s["frequency_hz"] for s in shifts],
            "shift_radii": [s["radius"] for s in shifts],
            "wall_time_s": time.perf_counter() - tic}
    return mu, v, info


def _merge(mu, v, residual, rel=1e-8):
    """Eigenvalues found from two shifts once: the one with the smaller residual kept (the
    shift nearer to it, whose Ritz pair converged further)."""
    keep = []
    for i in np.argsort(residual, kind="stable"):
        if not any(abs(mu[i] - mu[j]) <= rel * abs(mu[i]) for j in keep):
            keep.append(i)
    keep.sort()
    return mu[keep], v[:, keep]
