"""The whole turbine from the htc: bodies, orientation and constraints -> a support layout.

HAWC2 builds a turbine from main bodies joined by the ``constraint`` block. This module reads
that block and the ``orientation`` block (no Exudyn here) and sorts the bodies the way
HAWCStab2's substructures do:

- **support** (ground side of the shaft bearing): the body clamped by ``fix0`` and every body
  reached from it by ``fix1`` (tower, tower top);
- **rotor hub** (between the shaft bearing ``bearing1`` and the blade bearings): the shaft and
  the hubs, reached from the bearing's ``body2`` by ``fix1``;
- **blades**: ``body2`` of the ``bearing2`` pitch bearings (held at the case's pitch) or of a
  ``fix1`` from a hub.

``bearing3`` (HAWC2: a bearing driven at constant speed) is read as the shaft bearing but
modelled free (the runaway needs the free rotor), with a warning. Any other constraint type
(``fix2``, ``fix3``, ``fix4``, ``bearing4``, ...) is an error naming the htc file, its line and
the body.

Rigid or flexible: an htc body whose cantilever tip compliance (bending, from its st set:
``L^3 / (3 E I_min) + L / (k G A)``, uniform at the body's mean section) is below
``rigid_compliance_ratio`` (default 1e-3) times the tip compliance of the chain it hangs on
(zero for the ground: the body clamped to the ground is always flexible) is a rigid body
merged into the node it is fixed to. For the NREL 5 MW htc this makes the tower flexible
(tip compliance 7.7e-7 m/N), the tower top (3e-5 of it), the shaft (2.6e-4) and the hubs
(2e-6) rigid; the shaft's torsion stays flexible through the drivetrain spring
(:class:`structures.layout.RotorLayout`). The rotor-hub bodies must be rigid in this model
(a flexible one is warned about and made rigid); they are compared with the more flexible of
the support chain and the blades.

Concentrated masses (``concentrated_mass node x y z m Ixx Iyy Izz``: offset and inertia in
the body's axes) become rigid bodies with that inertia on the body's node (or the node the
rigid body is merged into).

Geometry: HAWC2 global -> ground frame by :data:`structures.layout.HAWC2_TO_GROUND`; the
shaft frame is turned about the lateral axis from the htc's tilt to the case's
``structure.tilt_deg`` (the seed's simplification "tilt 0" is thus set through the orientation
angle, the tower stays where the htc puts it); the cone is the case's ``cone_deg`` as in the
rigid-support model. The model frame (what :class:`structures.rotor.RotorModel` integrates in)
has its origin at the rotor centre and its X axis along the shaft, downwind.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from structures.blade import BladeGeometry, BladeStructure, discretise_blade
from structures.config import StructureConfig
from structures.errors import HtcFormatError
from structures.htc import C2Def, HtcBlock, HtcFile, HtcLine, rot_y
from structures.layout import HAWC2_TO_GROUND
from structures.sections import SectionTable
from structures.st_file import read_st

SUPPORTED = ("fix0", "fix1", "bearing1", "bearing2", "bearing3")
#: body -> node 1 flip for bodies whose c2_def runs towards -z (a tower hanging from z = 0 to
#: z = -H in HAWC2 coordinates): a proper rotation of the body axes (x, -y, -z)
_FLIP = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class Constraint:
    """One block of ``begin constraint``; nodes are 1-based or ``"last"``."""

    kind: str
    name: str
    body1: str | None
    node1: str | None
    body2: str
    node2: str
    bearing_vector: tuple[int, np.ndarray] | None
    line: int
    path: Path

    def error(self, msg: str, key: str = "body") -> HtcFormatError:
        return HtcFormatError(f"constraint {self.kind} ({self.body2}): {msg}", self.path,
                              self.line, key)


def _body_line(blk: HtcBlock, *keys: str) -> HtcLine | None:
    for k in keys:
        if blk.has(k):
            return blk.line_of(k)
    return None


def read_constraints(htc: HtcFile) -> list[Constraint]:
    """The constraint block; unknown bodies and unsupported types are errors (file, line,
    body)."""
    blk = htc.structure.block("constraint", required=False)
    if blk is None:
        raise htc.structure.error("no 'begin constraint' block: the turbine support needs the "
                                  "htc's constraints", "constraint")
    names = set(htc.main_body_names())
    out = []
    for c in blk.children:
        if not isinstance(c, HtcBlock):
            continue
        b2 = _body_line(c, "body2", "mbdy2", "body", "mbdy")
        body = b2.word(0) if b2 is not None else "?"
        if c.name not in SUPPORTED:
            raise HtcFormatError(f"constraint type '{c.name}' (body {body}) is not supported; "
                                 f"supported: {', '.join(SUPPORTED)}", c.path, c.line, c.name)
        if b2 is None:
            raise c.error(f"constraint {c.name}: no body given", "body")
        b1 = _body_line(c, "body1", "mbdy1") if c.name != "fix0" else None
        if c.name != "fix0" and b1 is None:
            raise HtcFormatError(f"constraint {c.name} ({body}): 'body1' missing", c.path,
                                 c.line, "body1")
        for ln in (b1, b2):
            if ln is not None and ln.word(0) not in names:
                raise HtcFormatError(f"constraint {c.name} names main_body '{ln.word(0)}', "
                                     f"which does not exist; bodies: {', '.join(sorted(names))}",
                                     ln.path, ln.line, ln.key)
        bv = c.line_of("bearing_vector", required=False)
        vec = None
        if bv is not None:
            v = bv.floats(4)
            vec = (int(v[0]), v[1:4] / max(np.linalg.norm(v[1:4]), 1e-300))
        nm = c.line_of("name", required=False)
        out.append(Constraint(
            c.name, nm.word(0) if nm is not None else "", b1.word(0) if b1 else None,
            (b1.word(1) if len(b1.values) > 1 else "last") if b1 else None, body,
            b2.word(1) if len(b2.values) > 1 else "1", vec, c.line, c.path))
    return out


# -------------------------------------------------------------------------- layout
@dataclass(frozen=True)
class PointMass:
    """A rigid lump in the model frame: ``mass``, centre ``position[3]`` and inertia about its
    centre ``inertia[3,3]`` (model axes)."""

    mass: float
    position: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class SupportBody:
    """A flexible support body: beam nodes in the model frame and the discretised structure.

    ``node_pos[n,3]``, ``node_frame[n,3,3]`` (columns: span, y_e, -x_e of the body's beam, in
    the model frame), ``structure`` (masses/stiffness per node/element as for a blade, in the
    body's own coordinates), ``parent`` = (index into the layout's flexible bodies, node index)
    it is clamped to, or None for the ground; ``masses[node]`` = rigid lumps on that node
    (concentrated masses and merged rigid bodies)."""

    name: str
    node_pos: np.ndarray
    node_frame: np.ndarray
    structure: BladeStructure
    parent: tuple[int, int] | None
    masses: dict = field(default_factory=dict)
    compliance: float = 0.0
    c2_nodes: np.ndarray = field(default_factory=lambda: np.zeros(0, int))  # c2 sec -> node


@dataclass(frozen=True)
class TurbineLayout:
    """What the turbine support adds to the rotor model (model frame: origin at the rotor
    centre, X along the shaft downwind; ``R_ground`` its axes in the ground frame).

    ``bodies``: flexible support bodies (parents first); ``bearing`` = (body index, node index,
    bearing point [3]); ``rotor_masses``: rigid lumps of the shaft/hub bodies (moving with the
    hub); ``rigid`` / ``flexible``: names and the compliance ratio that decided."""

    bodies: tuple[SupportBody, ...]
    bearing: tuple[int, int, np.ndarray]
    rotor_centre: np.ndarray  # ground frame
    R_ground: np.ndarray
    rotor_masses: tuple[PointMass, ...]
    shaft_body: str
    hub_bodies: tuple[str, ...]
    blade_bodies: tuple[str, ...]
    decisions: dict
    bearing_kind: str


def _st_section(htc: HtcFile, name: str):
    body = htc.main_body(name)
    st_file = read_st(body.st_filename, fpm=body.fpm)
    try:
        sub = st_file.subset(*body.st_set)
    except HtcFormatError:
        raise
    except Exception as e:  # StFormatError: name the body and its htc line too
        raise HtcFormatError(f"main_body '{name}': st set {body.st_set[0]} "
                             f"{body.st_set[1]}: {e}", body.path, body.line, "set") from None
    return body, sub


def _oriented_c2(c2: C2Def):
    """(c2 for BladeGeometry with z increasing, flip rotation applied to the body axes)."""
    if np.all(np.diff(c2.z) > 0):
        return c2, np.eye(3)
    if np.all(np.diff(c2.z) < 0):
        if np.any(c2.twist_deg != 0):
            raise HtcFormatError("a body running towards -z with a c2_def twist is not "
                                 "supported", c2.path, c2.lines[0], "sec")
        return C2Def(c2.x.copy(), -c2.y, -c2.z, c2.twist_deg.copy(), c2.path, c2.lines), _FLIP
    raise HtcFormatError("c2_def z must be monotonic along the body", c2.path, c2.lines[0],
                         "sec")


def _discretise(htc: HtcFile, name: str, n_elements: int, config: StructureConfig):
    body, sub = _st_section(htc, name)
    c2, flip = _oriented_c2(body.c2_def)
    col = {k: i for i, k in enumerate(("r", "m", "x_cg", "y_cg", "ri_x", "ri_y", "x_sh",
                                       "y_sh", "E", "G", "I_x", "I_y", "I_p", "k_x", "k_y",
                                       "A", "pitch", "x_e", "y_e"))}
    if flip is _FLIP:
        d = sub.data
        if np.any(d[:, [col["y_cg"], col["y_sh"], col["y_e"], col["pitch"]]] != 0):
            raise HtcFormatError(f"main_body '{name}' runs towards -z and its st set has y "
                                 "offsets or a structural pitch (not supported)", body.path,
                                 body.line, "set")
    geo = BladeGeometry(c2)
    sec = SectionTable.from_st(sub, body_length=geo.length)
    node_s = geo.section_s if n_elements == 0 else np.unique(np.concatenate(
        [np.linspace(0.0, geo.length, n_elements + 1), geo.section_s]))
    bs = discretise_blade(geo, sec, len(node_s) - 1, body.damping_posdef, cg_offset=True,
                          elastic_axis_offset=True, node_s=node_s)
    return body, bs, flip, geo


def _compliance(bs: BladeStructure) -> float:
    """Cantilever tip compliance [m/N] (bending about the weaker axis + shear), uniform beam at
    the mean element stiffness."""
    L = bs.length
    k = bs.stiffness.mean(axis=0)  # (EA, GAy, GAz, GJ, EIy, EIz)
    return L ** 3 / (3.0 * min(k[4], k[5])) + L / min(k[1], k[2])


def _lumps_of(bs: BladeStructure, pos: np.ndarray, frames: np.ndarray) -> list[PointMass]:
    """The lumped node masses of a discretised body as rigid lumps (model frame)."""
    out = []
    for i in range(bs.n_nodes):
        R = frames[i]
        c = pos[i] + R @ bs.cg[i]
        J_node = np.diag(bs.inertia[i])  # about the node, node axes
        m = float(bs.mass[i])
        r = bs.cg[i]
        J_cg = J_node - m * (r @ r * np.eye(3) - np.outer(r, r))
        out.append(PointMass(m, c, R @ J_cg @ R.T))
    return out


def _concentrated(body, c2_pos: np.ndarray, R_body: np.ndarray) -> dict[int, list[PointMass]]:
    out: dict[int, list[PointMass]] = {}
    n = len(c2_pos)
    for cm in body.concentrated_masses:
        if not 1 <= cm.node <= n:
            raise HtcFormatError(f"main_body '{body.name}': concentrated_mass on node {cm.node}, "
                                 f"the body has {n} nodes", body.path, cm.line,
                                 "concentrated_mass")
        p = c2_pos[cm.node - 1] + R_body @ cm.offset
        out.setdefault(cm.node - 1, []).append(
            PointMass(cm.mass, p, R_body @ np.diag(cm.inertia) @ R_body.T))
    return out


def turbine_layout(htc: HtcFile, config: StructureConfig, blade_bodies=None) -> TurbineLayout:
    """Sort and place the htc's bodies (see the module docstring)."""
    cons = read_constraints(htc)
    frames = htc.body_frames()
    oris = {o.body: o for o in htc.orientations()}
    for c in cons:
        for b in (c.body1, c.body2):
            if b is not None and b not in frames:
                raise c.error(f"main_body '{b}' is not placed by the orientation block "
                              "(no base/relative orientation reaches it)")
    fix0 = [c for c in cons if c.kind == "fix0"]
    if len(fix0) != 1:
        raise htc.structure.error(f"the turbine support needs exactly one fix0 constraint "
                                  f"(the tower base), found {len(fix0)}", "fix0")
    bearings = [c for c in cons if c.kind in ("bearing1", "bearing3")]
    if len(bearings) != 1:
        raise htc.structure.error(f"the turbine support needs exactly one shaft bearing "
                                  f"(bearing1/bearing3), found {len(bearings)}", "bearing1")
    shaft_bearing = bearings[0]
    if shaft_bearing.kind == "bearing3":
        warnings.warn(f"{shaft_bearing.path}:{shaft_bearing.line}: bearing3 (constant speed) "
                      "is modelled as a free shaft bearing", stacklevel=2)
    children: dict[str, list[Constraint]] = {}
    for c in cons:
        if c.body1 is not None:
            children.setdefault(c.body1, []).append(c)
    # support chain: fix1 from the fix0 body, not through the bearing
    support = [(fix0[0].body2, None)]
    k = 0
    while k < len(support):
        for c in children.get(support[k][0], []):
            if c.kind == "fix1":
                support.append((c.body2, c))
        k += 1
    support_names = [s[0] for s in support]
    if shaft_bearing.body1 not in support_names:
        raise shaft_bearing.error(f"body1 '{shaft_bearing.body1}' is not on the support (the "
                                  f"fix0/fix1 chain from '{fix0[0].body2}')", "body1")
    rotor = [shaft_bearing.body2]
    k = 0
    blades = []
    while k < len(rotor):
        for c in children.get(rotor[k], []):
            if c.kind == "fix1" and (blade_bodies is None or c.body2 not in blade_bodies):
                rotor.append(c.body2)
            elif c.kind in ("bearing2", "fix1"):
                blades.append(c.body2)
            else:
                raise c.error(f"{c.kind} inside the rotor is not supported")
        k += 1
    if not blades:
        raise shaft_bearing.error("no blade bearing (bearing2) on the rotor side of the shaft "
                                  "bearing")

    # ---- model frame: rotor centre and shaft axis with the case's tilt
    H = HAWC2_TO_GROUND
    shaft = htc.main_body(shaft_bearing.body2)
    Rs = H @ frames[shaft.name].rotation
    axis_dw = -Rs[:, 2]
    htc_tilt = math.asin(float(np.clip(-axis_dw[2], -1.0, 1.0)))
    tilt = math.radians(config.tilt_deg)
    fixR = rot_y(tilt - htc_tilt)
    bearing_pt = _node_position(htc, frames, shaft_bearing.body1, shaft_bearing.node1)
    c2 = shaft.c2_def.xyz
    centre = H @ frames[shaft.name].origin + fixR @ Rs @ (c2[-1] - c2[0])
    if shaft_bearing.bearing_vector is not None:
        coo, v = shaft_bearing.bearing_vector
        R_coo = {0: np.eye(3), 1: frames[shaft_bearing.body1].rotation,
                 2: frames[shaft.name].rotation}.get(coo)
        if R_coo is None:
            raise shaft_bearing.error(f"bearing_vector coordinate system {coo} (0, 1 or 2)",
                                      "bearing_vector")
        a = fixR @ H @ R_coo @ v if coo == 2 else H @ R_coo @ v
        if abs(abs(float(a @ (fixR @ axis_dw))) - 1.0) > 1e-6:
            raise shaft_bearing.error("bearing_vector is not along the shaft (the rotor turns "
                                      "about the shaft axis in this model)", "bearing_vector")
    Rg = rot_y(tilt)

    def to_model(p_ground):
        return Rg.T @ (np.asarray(p_ground) - centre)

    # ---- support bodies
    decisions = {}
    bodies: list[SupportBody] = []
    index: dict[str, tuple[int, int] | None] = {}  # rigid body -> (flex body, node) it is on
    lumps: dict[tuple[int, int], list[PointMass]] = {}
    comp_of: dict[str, float] = {}
    for name, con in support:
        body, bs, flip, geo = _discretise(htc, name, config.support_elements, config)
        if config.support_stiffness_factor != 1.0:
            bs = replace(bs, stiffness=bs.stiffness * config.support_stiffness_factor)
        R_body = Rg.T @ H @ frames[name].rotation  # body axes, model frame
        origin = to_model(H @ frames[name].origin)
        c2_pos = origin + (R_body @ (body.c2_def.xyz - body.c2_def.xyz[0]).T).T
        Rf = R_body @ flip  # axes of the flipped (z increasing) body
        pos = origin + (Rf @ (bs.node_pos - bs.geometry.position(np.zeros(1))[0]).T).T
        frm = np.einsum("ij,njk->nik", Rf, bs.node_frame)
        comp = _compliance(bs)
        parent_comp = 0.0 if con is None else comp_of[con.body1]
        rigid = con is not None and comp < config.rigid_compliance_ratio * parent_comp
        decisions[name] = {"rigid": bool(rigid), "compliance_m_per_N": comp,
                           "ratio": comp / parent_comp if parent_comp > 0 else math.inf}
        comp_of[name] = parent_comp + (0.0 if rigid else comp)
        cms = _concentrated(body, c2_pos, R_body)
        if con is not None:
            p_idx, p_node = _attach(htc, con, index, bodies)
        if rigid:
            index[name] = (p_idx, p_node)
            lst = lumps.setdefault((p_idx, p_node), [])
            lst += _lumps_of(bs, pos, frm)
            for v in cms.values():
                lst += v
            continue
        if con is not None:
            _check_coincident(con, pos[0], bodies[p_idx].node_pos[p_node])
        node_of_c2 = np.searchsorted(bs.node_s, geo.section_s - 1e-9)
        masses = {}
        for n, v in cms.items():
            masses.setdefault(int(node_of_c2[n]), []).extend(v)
        bodies.append(SupportBody(name, pos, frm, bs, None if con is None else (p_idx, p_node),
                                  masses, comp, node_of_c2))
        index[name] = None
    for (bi, ni), lst in lumps.items():
        bodies[bi].masses.setdefault(ni, []).extend(lst)
    bearing_idx, bearing_node = _attach(htc, shaft_bearing, index, bodies)
    # ---- rotor-hub bodies: rigid lumps in the model frame (about the rotor centre)
    rotor_masses: list[PointMass] = []
    blade_comp = _compliance(_discretise(htc, blades[0], 0, config)[1])
    for name in rotor:
        body, bs, flip, geo = _discretise(htc, name, 0, config)
        R_body = fixR_frame(Rg, H, frames, name, fixR, shaft.name, rotor)
        origin = _rotor_origin(H, frames, name, shaft.name, fixR, centre, Rg)
        c2_pos = origin + (R_body @ (body.c2_def.xyz - body.c2_def.xyz[0]).T).T
        Rf = R_body @ flip
        pos = origin + (Rf @ (bs.node_pos - bs.geometry.position(np.zeros(1))[0]).T).T
        frm = np.einsum("ij,njk->nik", Rf, bs.node_frame)
        comp = _compliance(bs)
        # against the more flexible of its neighbours: the support chain and the blades
        ratio = comp / max(comp_of[shaft_bearing.body1], blade_comp)
        decisions[name] = {"rigid": True, "compliance_m_per_N": comp, "ratio": ratio}
        if ratio >= config.rigid_compliance_ratio:
            warnings.warn(f"main_body '{name}' (rotor hub side) has compliance ratio "
                          f"{ratio:.2e} >= {config.rigid_compliance_ratio:g} but is modelled "
                          "rigid (flexible shaft/hub bodies are not implemented)", stacklevel=2)
        rotor_masses += _lumps_of(bs, pos, frm)
        last = len(body.c2_def.z) - 1
        for n, v in _concentrated(body, c2_pos, R_body).items():
            if name == shaft.name and n != last:
                continue  # the generator: the drivetrain's (RotorLayout.generator_inertia)
            rotor_masses += v
    return TurbineLayout(tuple(bodies), (bearing_idx, bearing_node, to_model(bearing_pt)),
                         centre, Rg, tuple(rotor_masses), shaft.name,
                         tuple(rotor[1:]), tuple(blades), decisions, shaft_bearing.kind)


def fixR_frame(Rg, H, frames, name, fixR, shaft_name, rotor):
    """Axes of a rotor-side body in the model frame with the case's tilt."""
    return Rg.T @ fixR @ H @ frames[name].rotation


def _rotor_origin(H, frames, name, shaft_name, fixR, centre, Rg):
    o_shaft = H @ frames[shaft_name].origin
    o = H @ frames[name].origin
    return Rg.T @ (o_shaft + fixR @ (o - o_shaft) - centre)


def _node_position(htc: HtcFile, frames, body: str, node: str) -> np.ndarray:
    """Ground-frame position of a body's node (HAWC2 node = c2_def section)."""
    c2 = htc.main_body(body).c2_def.xyz
    n = len(c2) if node == "last" else int(float(node))
    fr = frames[body]
    return HAWC2_TO_GROUND @ (fr.origin + fr.rotation @ (c2[n - 1] - c2[0]))


def _attach(htc, con: Constraint, index, bodies) -> tuple[int, int]:
    """(flexible body index, beam node index) where ``con.body1``'s node is."""
    parent = con.body1
    if parent not in index:
        raise con.error(f"body1 '{parent}' is not built before '{con.body2}'", "body1")
    if index[parent] is not None:  # rigid, merged into a flexible node
        return index[parent]
    bi = next(i for i, b in enumerate(bodies) if b.name == parent)
    nmap = bodies[bi].c2_nodes
    n = len(nmap) if con.node1 == "last" else int(float(con.node1))
    if not 1 <= n <= len(nmap):
        raise con.error(f"node {con.node1} of '{parent}' out of range 1..{len(nmap)}", "body1")
    return bi, int(nmap[n - 1])


def _check_coincident(con: Constraint, p_child: np.ndarray, p_parent: np.ndarray) -> None:
    if np.linalg.norm(p_child - p_parent) > 1e-3:
        raise con.error(f"fix1 joins points {np.linalg.norm(p_child - p_parent):.4f} m apart "
                        "(node 1 of the body must sit on the parent's node)")


def composite(lumps, about: np.ndarray, axes: np.ndarray):
    """(mass, centre of mass, inertia about ``about``) of rigid lumps, in ``axes`` (columns:
    a node's axes in the model frame) relative to ``about``; inertia as a 3x3."""
    m = sum(p.mass for p in lumps)
    if m <= 0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    c = sum(p.mass * p.position for p in lumps) / m
    J = np.zeros((3, 3))
    for p in lumps:
        r = p.position - about
        J += p.inertia + p.mass * (r @ r * np.eye(3) - np.outer(r, r))
    return float(m), axes.T @ (c - about), axes.T @ J @ axes
