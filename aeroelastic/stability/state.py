"""The coupled rotor's state as one vector in blade-local coordinates, and back.

A time step of the runaway maps (structure, last loads, aero state) to the same at the next
step. This module gives that state one real vector, relative to a reference state:

- **structure** (per blade, every node but the clamped root, whose velocities are states too:
  the index-3 integrator does not make them follow the hub exactly): position and rotation
  (rotation vector, spatial) perturbations, velocity and angular velocity perturbations, each in the
  blade's *local frame* ``rot_x(psi_ref + azimuth0_k)`` (x along the shaft = flap, z along the
  undeformed blade = span, y in the rotor plane = edge); collective: rotor speed (a rigid spin
  perturbation of the whole rotor), generator twist against the hub and generator speed. The
  azimuth is not a state: every state is turned back to the reference azimuth (the rotor is
  isotropic about its shaft, so turning it is an exact symmetry of the step);
- **accelerations** and the integrator's **algorithmic accelerations** (generalized-alpha
  carries both from step to step; per blade, every node: translations in the local frame,
  Rxyz angle accelerations as they are; collective: hub and generator);
- **aero**: every float array of :class:`~aeroelastic.aero.rotor.RotorAeroState` (far-wake
  dynamic-inflow filters, coupling factors, indicial circulation and shed-vorticity / dynamic-
  stall states, near-wake trailed-vorticity states, the previous step's induction, thrust and
  torque coefficients, inflow angle); per-blade arrays go with their blade, the far-wake grid
  arrays are collective. The relaxation factor and its reference are parameters, not states.

Vector layout: ``[blade 0 | blade 1 | ... | collective]``; a blade block is
``[structure (n_nodes - 1) x 12, root velocities 6 | accelerations n_nodes x 12 | aero]``, the collective block
``[rotor speed, generator twist, generator speed, hub and generator (acceleration, algorithmic
acceleration) | aero]``.

The node loads of the last load evaluation are carried in :class:`RotorState` too, but only
as the loads of the Newton predictor: they do not change a converged step.

Rxyz angles of blade k equal blade 0's with the first angle shifted by the blade's azimuth
offset (``Rx`` is the outer rotation), so angle rates and accelerations are equivariant over
the blades as they are; translations are turned into the blade frame.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from aeroelastic.stability.chart_kernel import chart_structure, chart_structure_inverse
from structures.htc import rot_x
from structures.rotations import (matrix_to_rotvec, rotvec_to_matrix, rxyz_angles,
                                  rxyz_angular_velocity, rxyz_matrix)

#: far-wake arrays on the induction grid (shared by the blades), not per blade
COLLECTIVE_AERO = ("far_wake.u_fast", "far_wake.u_slow", "far_wake.adapted_weight")
#: parameters of the aero state, not dynamic states
AERO_PARAMETERS = ("relaxation", "relaxation_reference", "started")
#: blade axis of per-blade aero arrays that do not have it first
BLADE_AXIS = {"near_wake.xy": 2}


@dataclass
class RotorState:
    """Everything one coupled step starts from: Exudyn coordinates and velocities, the node
    loads of the last converged load evaluation ``[nb, nn, 3]`` (Exudyn frame), the aero state."""

    q: np.ndarray
    qt: np.ndarray
    force: np.ndarray
    moment: np.ndarray
    aero: object
    qtt: np.ndarray | None = None  # ODE2 accelerations
    aalg: np.ndarray | None = None  # generalized-alpha algorithmic accelerations

    def replace(self, **kw) -> "RotorState":
        return dataclasses.replace(self, **kw)


# ----------------------------------------------------------------------------- aero codec
def _leaves(obj, prefix=""):
    if dataclasses.is_dataclass(obj):
        for f in dataclasses.fields(obj):
            yield from _leaves(getattr(obj, f.name), f"{prefix}{f.name}.")
    elif isinstance(obj, np.ndarray):
        yield prefix[:-1], obj


def _replace_leaves(obj, values: dict, prefix=""):
    if dataclasses.is_dataclass(obj):
        changes = {}
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            path = f"{prefix}{f.name}"
            if dataclasses.is_dataclass(v):
                changes[f.name] = _replace_leaves(v, values, path + ".")
            elif path in values:
                changes[f.name] = values[path]
        return dataclasses.replace(obj, **changes)
    return obj


class AeroCodec:
    """Flattens an aero state into per-blade ``[nb, m]`` and collective ``[n]`` vectors."""

    def __init__(self, template, n_blades: int):
        self.template = template
        self.nb = n_blades
        self.blade_fields, self.collective_fields = [], []
        for path, arr in _leaves(template):
            if path in AERO_PARAMETERS or arr.dtype.kind != "f":
                continue
            if path in COLLECTIVE_AERO:
                self.collective_fields.append((path, arr.shape))
            else:
                ax = BLADE_AXIS.get(path, 0)
                if arr.shape[ax] != n_blades:
                    raise ValueError(f"aero state {path}: blade axis {ax} of shape {arr.shape} "
                                     f"is not the number of blades {n_blades}")
                self.blade_fields.append((path, arr.shape, ax))
        self.blade_sizes = [int(np.prod(s)) // n_blades for _, s, _ in self.blade_fields]
        self.collective_sizes = [int(np.prod(s)) for _, s in self.collective_fields]
        self.n_blade = int(sum(self.blade_sizes))
        self.n_collective = int(sum(self.collective_sizes))

    def blade_slices(self) -> dict:
        """``path -> slice`` of each per-blade field in a blade's aero vector."""
        out, i = {}, 0
        for (path, _, _), n in zip(self.blade_fields, self.blade_sizes):
            out[path] = slice(i, i + n)
            i += n
        return out

    def _get(self, state, path):
        for name in path:
            state = getattr(state, name)
        return state

    def flatten(self, state):
        paths = getattr(self, "_paths", None)
        if paths is None:  # attribute chains of the fields (cheaper than walking the tree)
            paths = self._paths = ([p.split(".") for p, _, _ in self.blade_fields],
                                   [p.split(".") for p, _ in self.collective_fields])
        blade = np.concatenate([(a if ax == 0 else np.moveaxis(a, ax, 0)).reshape(self.nb, -1)
                                for a, ax in ((self._get(state, p), f[2])
                                              for p, f in zip(paths[0], self.blade_fields))],
                               axis=1)
        coll = (np.concatenate([self._get(state, p).ravel() for p in paths[1]])
                if self.collective_fields else np.zeros(0))
        return blade, coll

    def unflatten(self, blade: np.ndarray, coll: np.ndarray, like=None):
        like = self.template if like is None else like
        values, i = {}, 0
        for (p, shape, ax), n in zip(self.blade_fields, self.blade_sizes):
            if ax == 0:
                values[p] = blade[:, i:i + n].reshape(shape).copy()
            else:
                moved = (shape[ax],) + tuple(s for j, s in enumerate(shape) if j != ax)
                values[p] = np.ascontiguousarray(
                    np.moveaxis(blade[:, i:i + n].reshape(moved), 0, ax))
            i += n
        i = 0
        for (p, shape), n in zip(self.collective_fields, self.collective_sizes):
            values[p] = coll[i:i + n].reshape(shape).copy()
            i += n
        return _replace_leaves(like, values)


# ----------------------------------------------------------------------------- structure
def rotate_state(model, s: RotorState, angle: float) -> RotorState:
    """The whole rotor turned by ``angle`` about the shaft (Exudyn X): node positions,
    velocities and loads rotated, the first Rxyz angle of every node (and the hub and generator
    angles) increased by ``angle`` (``Rx(d) Rx(a) Ry(b) Rz(c) = Rx(a + d) Ry(b) Rz(c)``, so the
    Rxyz rates and accelerations stay)."""
    R = rot_x(angle)
    q, qt = s.q.copy(), s.qt.copy()
    idx = model._idx6
    pos = model.ref_pos + q[idx[..., :3]]
    q[idx[..., :3]] = pos @ R.T - model.ref_pos
    q[idx[..., 3]] += angle
    qt[idx[..., :3]] = qt[idx[..., :3]] @ R.T
    q[model._hub_index + 3] += angle
    if model.generator_node is not None:
        q[model.mbs.GetNodeODE2Index(model.generator_node)] += angle
    acc = []
    for a in (s.qtt, s.aalg):
        if a is not None:
            a = a.copy()
            a[idx[..., :3]] = a[idx[..., :3]] @ R.T
        acc.append(a)
    return RotorState(q, qt, s.force @ R.T, s.moment @ R.T, s.aero, acc[0], acc[1])


def _rates_matrix(ang: np.ndarray) -> np.ndarray:
    """``G[..., 3, 3]`` with ``omega = G @ rates`` for Rxyz angles."""
    return np.stack([rxyz_angular_velocity(ang, np.broadcast_to(e, ang.shape)) for e in np.eye(3)],
                    axis=-1)


class BladeBlocks:
    """Index blocks of a chart vector ``[blade 0 | ... | blade nb-1 | collective]`` (``nb``,
    ``n_blade``, ``size`` set by the chart)."""

    def blade_block(self, k: int) -> slice:
        return slice(k * self.n_blade, (k + 1) * self.n_blade)

    @property
    def collective_block(self) -> slice:
        return slice(self.nb * self.n_blade, self.size)


class StateChart(BladeBlocks):
    """Blade-local coordinates of rotor states relative to a reference state (module doc)."""

    def __init__(self, model, reference: RotorState, codec: AeroCodec):
        self.model, self.ref, self.codec = model, reference, codec
        nb, nn = model._idx6.shape[:2]
        self.nb, self.nn = nb, nn
        self.n_struct = (nn - 1) * 12 + 6
        self.n_loads = nn * 12  # accelerations and algorithmic accelerations
        self.n_blade = self.n_struct + self.n_loads + codec.n_blade
        self.gen_index = (None if model.generator_node is None
                          else model.mbs.GetNodeODE2Index(model.generator_node))
        self.n_struct_collective = 3 if self.gen_index is None else 7
        self.n_collective = self.n_struct_collective + codec.n_collective
        self.size = nb * self.n_blade + self.n_collective
        hub = model._hub_index + 3
        self.psi = float(reference.q[hub])
        self.omega = float(reference.qt[hub])
        self.frames = np.stack([rot_x(self.psi + a) for a in model.blade_azimuth0])  # [nb,3,3]
        self.p, self.R, self.v, self.w, self.ang = (
            np.ascontiguousarray(a) for a in self._nodes(reference.q, reference.qt))
        self._ref_pos = np.ascontiguousarray(model.ref_pos, dtype=float)
        self._ref_ang = np.ascontiguousarray(model.ref_ang, dtype=float)
        self._kernel_args = (model._idx6, self._ref_pos, self._ref_ang, self.p, self.R, self.v,
                             self.w, self.frames)
        self.aero_blade, self.aero_coll = codec.flatten(reference.aero)

    def _nodes(self, q, qt):
        m = self.model
        idx = m._idx6
        ang = m.ref_ang + q[idx[..., 3:]]
        pos = m.ref_pos + q[idx[..., :3]]
        return pos, rxyz_matrix(ang), qt[idx[..., :3]], rxyz_angular_velocity(ang, qt[idx[..., 3:]]), ang

    # ------------------------------------------------------------------ state -> vector
    def local(self, s: RotorState, structure: bool = True) -> np.ndarray:
        """Chart coordinates of ``s``; ``structure=False`` leaves the structural coordinates
        zero (cheaper, for aero-only evaluations)."""
        m, nb = self.model, self.nb
        hub = m._hub_index + 3
        d_omega = float(s.qt[hub]) - self.omega
        ex = np.array([1.0, 0.0, 0.0])
        FT = np.swapaxes(self.frames, -1, -2)  # global -> local, per blade

        def loc(x):  # [nb, n, 3] global -> local
            return np.einsum("kij,knj->kni", FT, x)

        if structure:
            nodes = np.empty((nb, self.nn, 12))
            chart_structure(np.asarray(s.q, float), np.asarray(s.qt, float), *self._kernel_args,
                            d_omega, nodes)
            struct = np.concatenate([nodes[:, 1:].reshape(nb, -1), nodes[:, 0, 6:12]], axis=1)
        else:
            struct = np.zeros((nb, self.n_struct))
        idx = m._idx6
        parts = []
        for a, a0 in ((s.qtt, self.ref.qtt), (s.aalg, self.ref.aalg)):
            d = a - a0
            parts += [loc(d[idx[..., :3]]), d[idx[..., 3:]]]
        acc = np.concatenate([parts[0], parts[1], parts[2], parts[3]], axis=-1).reshape(nb, -1)
        ab, ac = self.codec.flatten(s.aero)
        coll = [d_omega]
        if self.gen_index is not None:
            g = self.gen_index
            coll += [(s.q[g] - s.q[hub]) - (self.ref.q[g] - self.ref.q[hub]),
                     s.qt[g] - self.ref.qt[g] - d_omega]
        for a, a0 in ((s.qtt, self.ref.qtt), (s.aalg, self.ref.aalg)):
            coll.append(a[hub] - a0[hub])
            if self.gen_index is not None:
                coll.append(a[self.gen_index] - a0[self.gen_index])
        blades = np.concatenate([struct, acc, ab - self.aero_blade], axis=1)
        return np.concatenate([blades.ravel(), coll, ac - self.aero_coll])

    # ------------------------------------------------------------------ vector -> state
    def state(self, x: np.ndarray) -> RotorState:
        m, nb, nn = self.model, self.nb, self.nn
        x = np.asarray(x, float)
        blades = x[:nb * self.n_blade].reshape(nb, self.n_blade)
        coll = x[nb * self.n_blade:]
        hub = m._hub_index + 3
        d_omega = float(coll[0])
        ex = np.array([1.0, 0.0, 0.0])
        F = self.frames
        st = np.zeros((nb, nn, 12))
        st[:, 1:] = blades[:, :self.n_struct - 6].reshape(nb, nn - 1, 12)
        st[:, 0, 6:12] = blades[:, self.n_struct - 6:self.n_struct]

        def glob(xl):
            return np.einsum("kij,knj->kni", F, xl)

        q, qt = self.ref.q.copy(), self.ref.qt.copy()
        if d_omega != 0.0 or np.any(st != 0.0):
            # positions, rotations (Rxyz on the reference's branch), velocities, rates
            chart_structure_inverse(st, m._idx6, self._ref_pos, self._ref_ang, self.p, self.R,
                                    self.v, self.w, self.ang, self.frames, d_omega, q, qt)
        qt[hub] = self.omega + d_omega
        ic = 1
        if self.gen_index is not None:
            g = self.gen_index
            q[g] = self.ref.q[g] + coll[1]
            qt[g] = self.ref.qt[g] + d_omega + coll[2]
            ic = 3
        acc = blades[:, self.n_struct:self.n_struct + self.n_loads].reshape(nb, nn, 12)
        idx = m._idx6
        out = []
        for j, a0 in enumerate((self.ref.qtt, self.ref.aalg)):
            a = a0.copy()
            if np.any(acc[..., 6 * j:6 * j + 6] != 0.0):
                a[idx[..., :3]] += glob(acc[..., 6 * j:6 * j + 3])
                a[idx[..., 3:]] += acc[..., 6 * j + 3:6 * j + 6]
            a[hub] += coll[ic]
            ic += 1
            if self.gen_index is not None:
                a[self.gen_index] += coll[ic]
                ic += 1
            out.append(a)
        force, moment = self.ref.force, self.ref.moment
        dab = blades[:, self.n_struct + self.n_loads:]
        dac = coll[self.n_struct_collective:]
        if np.any(dab != 0.0) or np.any(dac != 0.0):
            aero = self.codec.unflatten(self.aero_blade + dab, self.aero_coll + dac,
                                        like=self.ref.aero)
        else:
            aero = self.ref.aero
        return RotorState(q, qt, force, moment, aero, out[0], out[1])

    # ------------------------------------------------------------------ index helpers
    def segments(self) -> dict:
        """Index ranges inside a blade block (``struct``, ``accel`` (accelerations and
        algorithmic accelerations), ``aero``) and inside the collective block (``struct_c``,
        ``aero_c``)."""
        a, b = self.n_struct, self.n_struct + self.n_loads
        c = self.n_struct_collective
        return {"struct": slice(0, a), "accel": slice(a, b), "aero": slice(b, self.n_blade),
                "struct_c": slice(0, c), "aero_c": slice(c, self.n_collective)}

    def step_sizes(self) -> np.ndarray:
        """Finite-difference step of every coordinate (scaled by what it describes)."""
        nb, nn = self.nb, self.nn
        seg = self.segments()
        blade = np.empty(self.n_blade)
        unit = np.r_[np.tile(np.r_[np.full(3, 1e-5), np.full(3, 1e-6), np.full(3, 1e-5),
                                   np.full(3, 1e-6)], nn - 1), np.full(3, 1e-5), np.full(3, 1e-6)]
        blade[seg["struct"]] = unit
        blade[seg["accel"]] = np.tile(np.r_[np.full(3, 1e-4), np.full(3, 1e-5)], 2 * nn)
        blade[seg["aero"]] = _field_scales(self.codec.blade_fields, self.codec.blade_sizes,
                                           self.aero_blade)
        coll = np.empty(self.n_collective)
        coll[0] = 1e-6
        c = self.n_struct_collective
        coll[1:c] = 1e-5  # accelerations (rad/s^2)
        if self.gen_index is not None:
            coll[1:3] = 1e-7, 1e-6
        coll[seg["aero_c"]] = _field_scales(self.codec.collective_fields,
                                            self.codec.collective_sizes, self.aero_coll[None])
        return np.concatenate([np.tile(blade, nb), coll])


def _field_scales(fields, sizes, values: np.ndarray) -> np.ndarray:
    out, i = [], 0
    for _, n in zip(fields, sizes):
        v = values[..., i:i + n]
        scale = float(np.max(np.abs(v))) if v.size else 0.0
        out.append(np.full(n, 1e-6 * max(scale, 1e-2)))
        i += n
    return np.concatenate(out) if out else np.zeros(0)
