"""Matrix-free eigen-solution of the linearised coupled step, one blade-pattern harmonic at a time.

The step Jacobian of the isotropic rotor is block-circulant over the blades (:mod:`.linear`):
blade patterns ``x_k = v exp(2 pi i n k / nb)`` decouple into harmonic blocks ``A_n`` (``n = 0``
with the collective states). Instead of assembling ``A_n`` column by column (one coupled step
per state of a blade: :func:`.linear.coupled_jacobian`), ARPACK (implicitly restarted Arnoldi,
``scipy.sparse.linalg.eigs``, ``which = "LM"``) finds the eigenvalues of largest modulus
``|mu|`` -- the least damped ones -- from products ``A_n v`` alone. One product is a
directional finite difference of one whole coupled step:

- ``n = 0``: every blade perturbed by ``v`` (collective states by their part of ``v``); the
  response is the blade mean (blade 0's response, with the round-off of the blades averaged)
  and the collective states;
- ``n != 0``: every blade perturbed by the *real* pattern ``Re(v w^(n k))``, ``w = exp(2 pi i /
  nb)``. Blade b responds with ``Re(u w^(n b))``, ``u = A_n v``, so the harmonic projection
  ``(2 / nb) sum_b w^(-n b) y_b`` gives the complex ``u`` from this one real step whenever ``2n``
  is not a multiple of ``nb`` (the three-bladed rotor); otherwise a second step with ``Im`` is
  taken. The collective states do not respond to ``n != 0`` (linear order).

Scaling: the unknowns are in units of the dense path's finite-difference steps
(:meth:`StateChart.step_sizes`), and each product perturbs the state by ``v / max|v|`` of them,
so the perturbation is as large as one column of the dense Jacobian's (one-sided, like it).

Which eigenvalues. ``|mu| = exp(sigma dt)``: for ``k`` eigenvalues of largest modulus returned,
every eigenvalue with ``|mu| > mu_k`` (the smallest of them) is among them, i.e. every mode of
ground frequency f with damping ratio below ``zeta_c(f)``, ``sigma_c = ln(mu_k) / dt``
(:func:`complete_below`). ``k`` grows until ``mu_k`` is below ``exp(-zeta_cover 2 pi f_max dt /
sqrt(1 - zeta_cover^2))``.

Measured: it agrees with the dense Jacobian (small test rotor, bem: every mode with damping
ratio < 0.2 in the covered range within 1e-4 of its eigenvalue; ``test_stability.py``), but it
is not cheaper here. The spectrum of the step is crowded near the unit circle: base NREL 5 MW
blade, bem, 18 rpm (1425 / 1218 states in the symmetric / cyclic block): 121 / 2 eigenvalues
with ``|mu| > 0.999`` (the far-wake dynamic-inflow filters, collective, hence symmetric),
248 / 51 above 0.99, 407 / 206 above 0.95; near-wake states decay by ``exp(-dbeta / Phi)`` per
step, up to 0.985 (3300 of the 6560 near-wake states of a blade above 0.95), i.e. they are slow
too. ARPACK then needs more products than the block has columns: small rotor bem 436 + 253
products (k = 130 / 100) against 399 columns; small rotor nw 4002 + 3267 (k = 250) against 839
columns (204 s against 16 s); base bem symmetric block alone 8001 products (k = 300, tol 1e-8:
the finite-difference noise of the products slows the restarts) against 1426 columns. The
``dense`` method (:func:`.linear.coupled_blocks`; for blocks too large for LAPACK,
shift-invert at a few shifts near the unit circle: :mod:`.shift_invert`) is therefore the
default. (ARPACK for the largest ``|mu|`` on the *explicit* ``nw`` block, which the dense
method used before, did not finish in 20 min on the base rotor: the crowd again.)
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse.linalg as spla

from aeroelastic.stability.modes import modes_from_eigenpairs


class HarmonicResponse:
    """Products ``A_n v`` of the harmonic blocks by directional finite differences of whole
    coupled steps about ``chart.ref`` (module docstring); ``v`` in units of the FD steps."""

    def __init__(self, step, chart, base: np.ndarray | None = None):
        self.step, self.ch = step, chart
        h = chart.step_sizes()
        self.hb = h[chart.blade_block(0)]
        self.hc = h[chart.collective_block]
        self.base = chart.local(step.step(chart.ref)) if base is None else base
        self.products = {}
        self.steps = 1 if base is None else 0

    def dim(self, n: int) -> int:
        return self.ch.n_blade + (self.ch.n_collective if n == 0 else 0)

    def _response(self, x: np.ndarray) -> np.ndarray:
        self.steps += 1
        return self.ch.local(self.step.step(self.ch.state(x))) - self.base

    def apply(self, n: int, z: np.ndarray) -> np.ndarray:
        ch = self.ch
        nb, m = ch.nb, ch.n_blade
        z = np.asarray(z).ravel()
        self.products[n] = self.products.get(n, 0) + 1
        scale = float(np.max(np.abs(z)))
        if scale == 0.0:
            return np.zeros_like(z)
        zz = z / scale
        x = np.zeros(ch.size)
        if n == 0:
            x[:nb * m] = np.tile(self.hb * zz[:m].real, nb)
            x[ch.collective_block] = self.hc * zz[m:].real
            y = self._response(x)
            out = np.r_[y[:nb * m].reshape(nb, m).mean(axis=0) / self.hb,
                        y[ch.collective_block] / self.hc]
            return out * scale
        ph = np.exp(2j * np.pi * n * np.arange(nb) / nb)
        pattern = self.hb[None, :] * zz[None, :] * ph[:, None]  # [nb, m] complex

        def projected(xb):
            x[:nb * m] = xb.ravel()
            y = self._response(x)[:nb * m].reshape(nb, m)
            return (np.conj(ph)[:, None] * y).sum(axis=0) / nb

        if (2 * n) % nb:
            u = 2.0 * projected(pattern.real)
        else:
            u = projected(pattern.real) + 1j * projected(pattern.imag)
        return u / self.hb * scale

    def operator(self, n: int) -> spla.LinearOperator:
        d = self.dim(n)
        return spla.LinearOperator((d, d), matvec=lambda z: self.apply(n, z),
                                   dtype=float if n == 0 else complex)


def cover_modulus(dt: float, f_max: float, zeta_cover: float) -> float:
    """``|mu|`` of a mode at ``f_max`` (ground frame) with damping ratio ``zeta_cover``."""
    return math.exp(-zeta_cover * 2 * math.pi * f_max * dt / math.sqrt(1.0 - zeta_cover ** 2))


def complete_below(mu_smallest: float, dt: float, f_hz: float) -> float:
    """Damping ratio below which every mode at ground frequency ``f_hz`` is among the
    eigenvalues found, given the smallest ``|mu|`` returned (module docstring)."""
    sigma = -math.log(mu_smallest) / dt
    w = 2 * math.pi * f_hz
    return sigma / math.hypot(sigma, w)


@dataclass
class HarmonicBlock:
    pattern: int
    eigenvalues: np.ndarray  # step eigenvalues mu
    vectors: np.ndarray  # chart units [dim, k]
    k: int
    ncv: int
    products: int
    mu_smallest: float
    converged: bool
    wall_time: float


@dataclass
class MatrixFreeLinearisation:
    """What :func:`matrix_free_modes` found about ``reference`` (the counterpart of
    :class:`.linear.Linearisation` without the matrix)."""

    chart: object
    reference: object
    dt: float
    rotor_speed: float
    wind: float
    wall_time: float
    blocks: dict = field(default_factory=dict)
    jacobian: None = None

    @property
    def products(self) -> int:
        return sum(b.products for b in self.blocks.values())

    def info(self, f_max: float) -> dict:
        out = {}
        for n, b in self.blocks.items():
            out[f"n{n}"] = {"k": b.k, "ncv": b.ncv, "products": b.products,
                            "smallest_modulus": b.mu_smallest, "converged": b.converged,
                            "complete_below_damping_ratio_at_f_max":
                                complete_below(b.mu_smallest, self.dt, f_max),
                            "wall_time_s": b.wall_time}
        return out


def harmonic_block(resp: HarmonicResponse, n: int, k: int, *, ncv: int | None = None,
                   tol: float = 1e-6, maxiter: int | None = None, seed: int = 0) -> HarmonicBlock:
    """The ``k`` eigenvalues of largest modulus of ``A_n`` (ARPACK)."""
    tic = time.perf_counter()
    d = resp.dim(n)
    k = int(min(k, d - 2))
    ncv = int(min(d, ncv or max(2 * k + 1, k + 40)))
    p0 = resp.products.get(n, 0)
    rng = np.random.default_rng(seed)
    v0 = rng.standard_normal(d) + (1j * rng.standard_normal(d) if n else 0.0)
    op = resp.operator(n)
    converged = True
    for attempt in range(3):
        try:
            mu, z = spla.eigs(op, k=k, ncv=ncv, which="LM", tol=tol, v0=v0,
                              maxiter=maxiter or 50 * d)
            break
        except spla.ArpackNoConvergence as exc:
            mu, z, converged = exc.eigenvalues, exc.eigenvectors, False
            break
        except spla.ArpackError:
            if attempt == 2 or ncv >= d:
                raise
            ncv = int(min(d, ncv + max(k // 2, 20)))  # "no shifts could be applied"
    h = np.r_[resp.hb, resp.hc] if n == 0 else resp.hb
    vec = z * h[:, None]
    return HarmonicBlock(n, mu, vec, k, ncv, resp.products.get(n, 0) - p0,
                         float(np.min(np.abs(mu))) if mu.size else 1.0, converged,
                         time.perf_counter() - tic)


#: default numbers of eigenvalues (n = 0, n = 1) for a first rotor speed
DEFAULT_K = {0: 120, 1: 80}


def matrix_free_modes(step, linearizer, reference, f_max: float = 8.0, *, k=None,
                      zeta_cover: float = 0.02, max_k: int = 800, tol: float = 1e-6,
                      max_damping_ratio: float = 0.95, quiet: bool = True):
    """Modes of the linearised step about ``reference`` from ARPACK on each harmonic block.

    ``k``: ``{n: k_n}`` to start with (the previous rotor speed's; :data:`DEFAULT_K`); it grows
    by 1.6x until the smallest modulus found is below :func:`cover_modulus` ``(dt, f_max,
    zeta_cover)`` or ``max_k``. Returns ``(modes, eigenvalues (ground frame), MatrixFreeLinearisation)``."""
    tic = time.perf_counter()
    ch = linearizer.chart(reference)
    resp = HarmonicResponse(step, ch)
    target = cover_modulus(step.dt, f_max, zeta_cover)
    k = dict(DEFAULT_K if k is None else k)
    lin = MatrixFreeLinearisation(ch, reference, step.dt, ch.omega, step.wind, 0.0)
    modes, eig_all = [], []
    for n in range(0, ch.nb // 2 + 1):
        kn = k.get(n, DEFAULT_K.get(1))
        total = 0
        while True:
            blk = harmonic_block(resp, n, kn, tol=tol)
            total += blk.products
            if not quiet:
                print(f"    n = {n}: k {blk.k}, ncv {blk.ncv}, {blk.products} products, "
                      f"smallest |mu| {blk.mu_smallest:.5f} (target {target:.5f})", flush=True)
            if blk.mu_smallest <= target or blk.k >= min(max_k, resp.dim(n) - 2):
                break
            kn = int(min(max_k, 1.6 * blk.k))
        blk.products = total
        lin.blocks[n] = blk
        md, lg = modes_from_eigenpairs(ch, step.dt, ch.omega, 1 if n else 0, blk.eigenvalues,
                                       blk.vectors, f_max, max_damping_ratio)
        modes += md
        eig_all += lg
    modes.sort(key=lambda md: md.frequency_hz)
    lin.wall_time = time.perf_counter() - tic
    return modes, np.array(eig_all), lin
