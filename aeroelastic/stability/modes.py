"""Eigenvalues of the linearised step, and what each mode is (content, whirl, label, tracking).

Eigenvalues from the blade-pattern blocks of the block-circulant Jacobian (see
:mod:`.linear`): ``n = 0`` symmetric with the collective states, ``n = 1`` cyclic. Ground-frame
frequency and damping from ``lambda_g`` (``lambda`` for symmetric modes, ``lambda + i Omega``
or its conjugate for whirling ones); damping ratio ``-Re / |lambda_g|``, log decrement
``-2 pi Re / Im`` (in percent).

Which eigenvalues are modes: oscillatory roots (0 < f <= f_max) with a damping ratio below
``max_damping_ratio`` (0.95: the nearly real roots of the aero states and of the load states are
left out of the tables; all eigenvalues are in the HDF5 file). Left eigenvectors (participation
factors) would double the cost of the dense eigen-solution, the dominant cost here.

Blade content: modal kinetic-energy shares of the blade-local node motions: flap (along the
shaft, ``m |u_x|^2``), edge (in the rotor plane, ``m |u_y|^2``) and torsion (about the span,
``J_span |theta_z|^2``). Whirl shares: :func:`structures.multiblade.whirl_shares` of the
blades' flap/edge/torsion motions (same weights). Label: ``S`` / ``FW`` / ``BW`` where the
dominant share exceeds 0.7 (else ``mixed``) and the content shares of at least 0.2 in
descending order, e.g. ``BW flap-torsion``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
from scipy.optimize import linear_sum_assignment

from structures.multiblade import coleman_transform, whirl_shares

PATTERN_SHARE = 0.7
#: roots without oscillation in the blade frame (aero states, rigid flap lag) would appear as
#: whirls at exactly 1P in the ground frame: not modes of vibration, left out
MIN_BLADE_FREQUENCY = 0.02
CONTENT_SHARE = 0.2


@dataclass
class Mode:
    frequency_hz: float  # ground frame
    frequency_rotating_hz: float  # blade frame (what a blade's time series shows)
    damping_ratio: float
    log_decrement_pct: float
    eigenvalue: complex  # ground frame, 1/s
    pattern: int  # 0 symmetric, 1 cyclic
    shares: dict  # symmetric/forward/backward/flap/edge/torsion
    participation: float  # structural share of the eigenvector, states in units of their FD steps
    label: str
    vector: np.ndarray  # blade-0 state (complex, the pattern gives the other blades)
    mbc: np.ndarray  # structural motion in multi-blade coordinates [3 (0, FW, BW), n_dof]
    family: int = -1
    content: dict | None = None  # state group -> share of the eigenvector (state_content)


def _blocks(lin):
    if getattr(lin, "blocks", None) is not None:
        return lin.blocks
    ch = lin.chart
    J = lin.jacobian
    nb = ch.nb
    C = [J[ch.blade_block(j), ch.blade_block(0)] for j in range(nb)]
    c = ch.collective_block
    sym = np.vstack([np.hstack([sum(C), J[ch.blade_block(0), c]]),
                     np.hstack([nb * J[c, ch.blade_block(0)], J[c, c]])])
    w = np.exp(2j * np.pi / nb)
    cyc = sum(Cj * w ** (-j) for j, Cj in enumerate(C))
    return sym, cyc


def _eig_reduced(A):
    """Eigen of A without the states that influence nothing (zero columns: exact)."""
    live = np.flatnonzero(np.any(A != 0.0, axis=0))
    Ar = A[np.ix_(live, live)]
    mu, vr = sla.eig(Ar, left=False, right=True, overwrite_a=True, check_finite=False)
    return mu, vr, live


#: blocks larger than this (or with near-wake states: :class:`.linear.NearWakeBlock`) are solved
#: by shift-invert (:mod:`.shift_invert`): the dense eigen-solution of an ``nw`` block of ~8000
#: states would take of the order of an hour on one core
MAX_DENSE_EIGEN = 3000


def eigen_modes(lin, f_max: float = 8.0, max_damping_ratio: float = 0.95,
                zeta_cover: float | None = None):
    """All modes of a :class:`~aeroelastic.stability.linear.Linearisation` up to ``f_max``
    (ground frame); returns ``(modes, all_eigenvalues)`` (the latter ground frame, 1/s).
    Blocks with near-wake states or above :data:`MAX_DENSE_EIGEN` states: every mode from
    :data:`.shift_invert.F_MIN` to ``f_max`` with damping ratio between
    ``-ZETA_UNSTABLE`` and ``zeta_cover`` (default :data:`.shift_invert.ZETA_COVER`) at least,
    by shift-invert (:func:`.shift_invert.shift_invert_eigen`); ``lin.eigen_info`` says what
    it did."""
    from aeroelastic.stability import shift_invert as si

    blocks = _blocks(lin)
    modes, eig_all = [], []
    lin.eigen_info = {}
    for pattern, A in zip((0, 1), blocks):
        structured = not isinstance(A, np.ndarray)
        if structured or A.shape[0] > MAX_DENSE_EIGEN:
            blk = A if structured else si.DenseBlock(A)
            mu, v, info = si.shift_invert_eigen(
                blk, lin.dt, f_max, frame_omega=lin.rotor_speed if pattern else None,
                zeta_cover=si.ZETA_COVER if zeta_cover is None else zeta_cover)
            lin.eigen_info[f"n{pattern}"] = info
        else:
            mu, vr, live = _eig_reduced(A)
            v = np.zeros((A.shape[0], mu.size), complex)
            v[live] = vr
        md, lg = modes_from_eigenpairs(lin.chart, lin.dt, lin.rotor_speed, pattern, mu, v,
                                       f_max, max_damping_ratio)
        modes += md
        eig_all += lg
    modes.sort(key=lambda md: md.frequency_hz)
    return modes, np.array(eig_all)


def modes_from_eigenpairs(ch, dt: float, omega: float, pattern: int, mu: np.ndarray,
                          vectors: np.ndarray, f_max: float = 8.0,
                          max_damping_ratio: float = 0.95):
    """Modes of the blade-pattern block ``pattern`` (0 symmetric with the collective states,
    1 cyclic) from its step eigenvalues ``mu`` and eigenvectors ``vectors[:, i]`` (chart
    coordinates of blade 0, then the collective states for ``pattern = 0``). Returns
    ``(modes, ground-frame eigenvalues)``; the dense and the matrix-free solution share it."""
    nb, m = ch.nb, ch.n_blade
    seg = ch.segments()
    blade = ch.model.blade
    mass = blade.mass[1:]
    j_span = blade.inertia[1:, 0]
    weights = np.r_[mass, mass, j_span]  # flap, edge, torsion per node
    psi_k = ch.psi + ch.model.blade_azimuth0
    hf = ch.step_sizes()
    h = np.r_[hf[ch.blade_block(0)], hf[ch.collective_block]]
    modes, eig_all = [], []
    with np.errstate(divide="ignore", invalid="ignore"):
        lam_rot = np.log(np.asarray(mu).astype(complex)) / dt
    lam = lam_rot + 1j * omega if pattern == 1 else lam_rot
    for i in range(lam.size):
        lg = lam[i]
        v = np.asarray(vectors[:, i], complex)
        sign = 1
        if pattern == 0 and lg.imag < 0:
            continue  # the conjugate is kept
        if pattern == 1 and lg.imag < 0:
            lg, v, sign = np.conj(lg), np.conj(v), -1
        eig_all.append(lg)
        f = lg.imag / (2 * math.pi)
        if not (1e-3 < f <= f_max) or abs(lam_rot[i].imag) / (2 * math.pi) < MIN_BLADE_FREQUENCY:
            continue
        if not np.isfinite(lg) or -lg.real / abs(lg) >= max_damping_ratio:
            continue
        part = float(np.sum(np.abs(v[:m][seg["struct"]] / h[seg["struct"]]) ** 2)
                     / np.sum(np.abs(v / h[:v.size]) ** 2))
        # blade motions: flap, edge, torsion per node (blade-local), blade k = v w^(sign k)
        st = v[seg["struct"]][:-6].reshape(-1, 12)  # nodes 1.., not the root velocities
        dof = np.r_[st[:, 0], st[:, 1], st[:, 5]]
        if pattern == 0:
            bl = np.tile(dof, (nb, 1))
        else:
            bl = np.stack([dof * np.exp(2j * np.pi * sign * k / nb) for k in range(nb)])
        a0, ac, as_ = coleman_transform(bl, psi_k)
        sh = whirl_shares(a0, ac, as_, weights)
        fw = 0.5 * (ac + 1j * as_)
        bw = 0.5 * (ac - 1j * as_)
        nn1 = st.shape[0]
        e = weights * np.abs(dof) ** 2
        content = np.array([e[:nn1].sum(), e[nn1:2 * nn1].sum(), e[2 * nn1:].sum()])
        content = content / content.sum() if content.sum() > 0 else content
        shares = {"symmetric": sh["symmetric"], "forward": sh["forward"],
                  "backward": sh["backward"], "flap": float(content[0]),
                  "edge": float(content[1]), "torsion": float(content[2])}
        sig = lg.real
        modes.append(Mode(
            frequency_hz=f,
            frequency_rotating_hz=abs(lam_rot[i].imag) / (2 * math.pi),
            damping_ratio=float(-sig / abs(lg)),
            log_decrement_pct=float(-2 * math.pi * sig / lg.imag * 100.0),
            eigenvalue=complex(lg), pattern=pattern, shares=shares, participation=part,
            label=label(shares), vector=v,
            mbc=np.stack([a0, fw, bw]) * np.sqrt(np.r_[weights])[None],
            content=state_content(ch, v, h)))
    return modes, eig_all


def state_content(ch, v: np.ndarray, h: np.ndarray) -> dict:
    """Where an eigenvector lives: the share of ``sum |v / h|^2`` (every state in units of its
    finite-difference step, :meth:`StateChart.step_sizes`) per state group of blade 0's block
    (``structure``, ``accelerations``, each aero field by its path) and, when ``v`` carries the
    collective block, per collective group (``rotor`` = hub and generator, each collective aero
    field). A relative measure: it tells a blade mode from a root of the aero states or of the
    free rotor speed, not an energy."""
    w = np.abs(v / h[:v.size]) ** 2
    total = float(w.sum()) or 1.0
    seg, m = ch.segments(), ch.n_blade
    out = {"structure": w[seg["struct"]].sum(), "accelerations": w[seg["accel"]].sum()}
    a0 = seg["aero"].start
    for path, sl in ch.codec.blade_slices().items():
        out[path] = w[a0 + sl.start:a0 + sl.stop].sum()
    if v.size > m:
        c = w[m:]
        out["rotor"] = c[seg["struct_c"]].sum()
        i = ch.n_struct_collective
        for (path, _), n in zip(ch.codec.collective_fields, ch.codec.collective_sizes):
            out[path] = c[i:i + n].sum()
            i += n
    return {k: float(x) / total for k, x in out.items()}


def label(shares: dict) -> str:
    pat = max(("symmetric", "forward", "backward"), key=lambda k: shares[k])
    pre = {"symmetric": "S", "forward": "FW", "backward": "BW"}[pat] \
        if shares[pat] > PATTERN_SHARE else "mixed"
    fam = sorted(("flap", "edge", "torsion"), key=lambda k: -shares[k])
    content = [k for k in fam if shares[k] >= CONTENT_SHARE] or fam[:1]
    return f"{pre} {'-'.join(content)}"


def mac(a: np.ndarray, b: np.ndarray) -> float:
    a, b = a.ravel(), b.ravel()
    den = np.vdot(a, a).real * np.vdot(b, b).real
    return float(abs(np.vdot(a, b)) ** 2 / den) if den > 0 else 0.0


def track(previous: list[Mode], current: list[Mode], next_family: int, min_mac: float = 0.5):
    """Give ``current`` the families of ``previous`` by the best one-to-one MAC of their
    multi-blade structural motions; unmatched modes start new families. Returns the next free
    family number."""
    if previous:
        M = np.array([[mac(p.mbc, c.mbc) for c in current] for p in previous])
        ri, ci = linear_sum_assignment(-M)
        for r, c in zip(ri, ci):
            if M[r, c] >= min_mac:
                current[c].family = previous[r].family
    for md in current:
        if md.family < 0:
            md.family = next_family
            next_family += 1
    return next_family
