"""Exudyn flexible rotor: blades of 3D geometrically exact beams on a hub (no aero here).

Formulation (chosen by the measurements in ``/work/shared/notes/exudyn-facts.md`` and checked
in ``tests/test_structure_*.py``):

- Each blade: ``ObjectBeamGeometricallyExact`` (2-node, linear shape functions) between
  ``NodeRigidBodyRxyz`` nodes on the *elastic axis*, node frames along the principal axes, so
  the beam's diagonal stiffness ``diag(EA, GA_y, GA_z, GJ, EI_y, EI_z)`` is exact for sections
  whose shear centre is at the elastic centre (true for the NREL 5 MW; otherwise the
  shear-torsion coupling of :meth:`structures.sections.SectionTable.stiffness_6x6` is dropped
  with a warning). The beam carries no mass; each node carries an ``ObjectRigidBody`` with the
  lumped mass, the centre of mass offset from the elastic axis (drives classical flutter) and
  the section inertia about the elastic centre (HAWC2 ri_x, ri_y).
- Structural damping: HAWC2 ``damping_posdef`` stiffness-proportional factors through
  damper-only ``ObjectConnectorRigidBodySpringDamper`` (intrinsic formulation) per element,
  both markers at the element midpoint, so rigid motion (the spin) is not damped; damping per
  element ``beta_j K_j / L`` with ``K = (EA, GA_y, GA_z, GJ, EI_y, EI_z)`` and beta from
  (Kx, Ky, Kz) as ``(Kz, Ky, Kx, Kz, Kx, Ky)``: Kx damps deformation along x_c2 (edgewise
  bending and shear), Ky along y_c2 (flapwise), Kz torsion and extension. With this reading the
  NREL 5 MW blade gets the ~0.48 % damping ratio NREL specifies in both 1st flap and 1st edge
  (the swapped reading would give 0.29 % / 0.75 %). Mass-proportional terms are ignored.
- Hub: a rigid body on a revolute joint about the shaft (5 coordinates constrained, no
  generator torque); with ``drivetrain_flexible`` the generator inertia sits behind the htc
  shaft's torsional stiffness. Blade roots are clamped to the hub by ``ObjectJointGeneric``
  with the pitch angle built into the root frame (pitch fixed).

Frames (what the coupling reads): the *ground frame* has X downwind (horizontal), Z up,
Y = Z x X. Exudyn runs in a frame turned by the shaft tilt about Y so that its X axis is the
shaft axis (pointing downwind); all public outputs are in the ground frame. HAWC2 global
coordinates map to the ground frame by ``X = y_H, Y = x_H, Z = -z_H``. The rotor turns about
+X (clockwise seen from upwind, HAWC2 ``hub_vec`` pointing downwind); rotor speed is positive.
Azimuth 0: blade 1 up; blade k (0-based) is at azimuth ``psi - k 360/nb`` (it lags, as in
the HAWC2 NREL 5 MW htc). Cone tilts the blades upwind; positive pitch turns the leading edge
upwind (towards feather), as HAWC2/NREL.
"""
from __future__ import annotations

import math
from collections import deque
from itertools import repeat

import numpy as np

from structures.blade import BladeStructure
from structures.config import StructureConfig
from structures.errors import StructureInputError
from structures.htc import read_htc, rot_x, rot_y, rot_z
from structures.kinematics import BladeKinematics, LoadFunction, Stations, _cross  # noqa: F401
from structures.kinematics_kernel import ground_kinematics, interpolate_sections, lump_loads
from structures.layout import (HAWC2_TO_GROUND, RotorLayout,  # noqa: F401
                               blade_structure_from_htc, rotor_layout_from_htc)
from structures.prestress import prestress_rotating_frame
from structures.simulation import RotorSimulation  # noqa: F401
from structures.turbine_builder import turbine_layout
from structures.rotations import (interpolate_rotation, matrix_to_rotvec, rotvec_to_matrix,
                                  rxyz_angles, rxyz_angular_velocity, rxyz_matrix)

#: blade main-body axes (x_b, y_b, z_b) at azimuth 0, no cone/pitch, in the Exudyn frame
_INTRINSIC = False  # damper frame of marker 0: same damping, half the Jacobian cost
_BLADE_AXES_UP = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])



class RotorModel:
    """The Exudyn model of the rotor; see the module docstring for the formulation.

    Parameters: ``blade`` (discretised), ``config``, ``layout`` (from the htc),
    ``hub = "free"`` (revolute, runaway) or ``"fixed"`` (hub held; clamped blades),
    ``rotor_speed_rpm`` initial speed (rigid-body consistent velocities of every node),
    ``n_blades`` (default ``layout.n_blades``), ``azimuth_deg`` initial azimuth of blade 1,
    ``rotating_frame_rpm``: if given, the model is built in a frame rotating at that speed
    (hub fixed, centrifugal forces m Omega^2 r_perp on every lumped mass at its centre of
    mass as negative Cartesian springs to the shaft axis; Coriolis and the centrifugal
    moment of the section inertia are not included) - used for modal analysis.
    """

    def __init__(self, blade: BladeStructure, config: StructureConfig, layout: RotorLayout,
                 *, hub: str = "free", rotor_speed_rpm: float = 0.0, n_blades: int | None = None,
                 azimuth_deg: float = 0.0, rotating_frame_rpm: float | None = None,
                 prestressed: bool = True, root_penalty: float | None = None,
                 turbine=None, support_penalty: float | None = None):
        import exudyn as exu
        from exudyn import itemInterface as ei
        from exudyn.rigidBodyUtilities import HomogeneousTransformation as HT

        if hub not in ("free", "fixed"):
            raise ValueError(f"hub must be 'free' or 'fixed', got {hub!r}")
        if hub == "fixed" and rotor_speed_rpm != 0.0:
            raise ValueError("a fixed hub cannot start spinning: use hub='free' or "
                             "rotating_frame_rpm")
        if rotating_frame_rpm is not None and rotor_speed_rpm != 0.0:
            raise ValueError("rotating_frame_rpm needs rotor_speed_rpm = 0 (the frame "
                             "rotates, the rotor does not)")
        self.exu = exu
        self.blade = blade
        self.config = config
        self.layout = layout
        self.n_blades = int(n_blades or layout.n_blades)
        self.hub_mode = hub
        self.rotating_frame_rpm = rotating_frame_rpm
        omega0 = rotor_speed_rpm * math.pi / 30.0
        self.initial_rotor_speed = omega0
        tilt = math.radians(config.tilt_deg)
        cone = math.radians(config.cone_deg)
        pitch = math.radians(config.pitch_deg)
        # Exudyn frame axes in the ground frame: shaft axis downwind, upwind end up for tilt>0
        self.R_ground = rot_y(tilt)
        self.rotor_centre = np.asarray(layout.rotor_centre, float)
        self.turbine = turbine if hub == "free" else None
        if self.turbine is not None:
            self.R_ground = turbine.R_ground
            self.rotor_centre = np.asarray(turbine.rotor_centre, float)
        self.shaft_axis = self.R_ground[:, 0].copy()

        SC = exu.SystemContainer()
        mbs = SC.AddSystem()
        self.SC, self.mbs = SC, mbs
        ground = mbs.AddObject(ei.ObjectGround())
        gnode = mbs.AddNode(ei.NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))
        m_ground_origin = mbs.AddMarker(ei.MarkerBodyPosition(bodyNumber=ground,
                                                              localPosition=[0.0, 0.0, 0.0]))
        self._ground = ground

        # ---- hub
        ex = np.array([1.0, 0.0, 0.0])
        j_hub = layout.hub_inertia + (0.0 if config.drivetrain_flexible
                                      else layout.generator_inertia)
        j_hub = max(j_hub, 1.0)
        hub_node = mbs.AddNode(ei.NodeRigidBodyRxyz(
            referenceCoordinates=[0.0] * 6,
            initialVelocities=[0.0, 0.0, 0.0, omega0, 0.0, 0.0]))
        if self.turbine is None:
            hub_body = mbs.AddObject(ei.ObjectRigidBody(
                nodeNumber=hub_node, mass=max(layout.hub_mass, 1.0),
                inertia=[j_hub, 0.5 * j_hub, 0.5 * j_hub, 0.0, 0.0, 0.0]))
        else:
            hub_body = self._add_hub_body(ei, hub_node, j_hub - layout.hub_inertia)
        self.hub_node, self.hub_body = hub_node, hub_body
        locked = [0, 1, 2, 4, 5] + ([3] if hub == "fixed" else [])
        self._hub_constraints = {}
        self.support_nodes: list = []
        if self.turbine is not None:
            locked = []
            self._build_support(exu, ei, HT, ground, hub_body, support_penalty)
        for k in locked:
            m0 = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=gnode, coordinate=0))
            m1 = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=hub_node, coordinate=k))
            self._hub_constraints[k] = mbs.AddObject(ei.ObjectConnectorCoordinate(
                markerNumbers=[m0, m1], offset=0.0))
        self.generator_node = None
        self._m_hub_angle = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=hub_node,
                                                                  coordinate=3))
        if hub == "free" and config.drivetrain_flexible and layout.generator_inertia > 0 \
                and math.isfinite(layout.shaft_stiffness):
            gen = mbs.AddNode(ei.Node1D(referenceCoordinates=[0.0], initialCoordinates=[0.0],
                                        initialVelocities=[omega0]))
            mbs.AddObject(ei.ObjectRotationalMass1D(nodeNumber=gen,
                                                    inertia=layout.generator_inertia))
            mg = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=gen, coordinate=0))
            mbs.AddObject(ei.ObjectConnectorCoordinateSpringDamper(
                markerNumbers=[self._m_hub_angle, mg], stiffness=layout.shaft_stiffness,
                damping=layout.shaft_damping if config.damping else 0.0))
            self.generator_node = gen

        # ---- blades
        b = blade
        nn = b.n_nodes
        nb = self.n_blades
        self.blade_azimuth0 = np.array([math.radians(azimuth_deg) - k * 2 * math.pi / nb
                                        for k in range(nb)])
        R_root = np.empty((nb, 3, 3))
        p_root = np.empty((nb, 3))
        for k in range(nb):
            Rk = rot_x(self.blade_azimuth0[k]) @ rot_y(-cone)
            R_root[k] = Rk @ _BLADE_AXES_UP @ rot_z(-pitch)
            p_root[k] = Rk @ np.array([0.0, 0.0, layout.hub_radius])
        self.R_root, self.p_root = R_root, p_root
        ref_pos = p_root[:, None, :] + np.einsum("kij,nj->kni", R_root, b.node_pos)
        ref_rot = np.einsum("kij,njl->knil", R_root, b.node_frame)
        ref_ang = rxyz_angles(ref_rot)
        if np.max(np.abs(ref_ang[..., 1])) > math.radians(70.0):
            raise StructureInputError(
                "a beam node frame is within 20 deg of the Rxyz singularity (blade pitched/ "
                f"twisted towards 90 deg: pitch {config.pitch_deg} deg); not supported",
                field="structure.pitch_deg")
        self.ref_pos, self.ref_rot, self.ref_ang = ref_pos, ref_rot, ref_ang
        self._add_blades(exu, ei, HT, hub_body, m_ground_origin, omega0, root_penalty)
        mbs.Assemble()
        self._index_blades()
        self._hub_index = mbs.GetNodeODE2Index(hub_node)
        self._support_index = [np.array([mbs.GetNodeODE2Index(n) for n in nodes], dtype=int)
                               for nodes in self.support_nodes]
        self._ref_rot_T = np.swapaxes(ref_rot, -1, -2).copy()
        self.time = 0.0
        self._kinematics_cache = None
        self._station_arrays = {}  # id(stations) -> contiguous arrays for the kinematics kernel
        self._last_loads = (np.zeros((nb, nn, 3)), np.zeros((nb, nn, 3)))
        if omega0 != 0.0 and prestressed:
            self._start_in_equilibrium(omega0)

    # ---------------------------------------------------------------- blades
    def _add_blades(self, exu, ei, HT, hub_body, m_ground_origin, omega0: float,
                    root_penalty: float | None) -> None:
        """The blades of the beam model: ``NodeRigidBodyRxyz`` nodes with their lumped bodies
        and node loads, ``ObjectBeamGeometricallyExact`` elements, the damper connectors, the
        root clamps (see the module docstring)."""
        mbs, b, config = self.mbs, self.blade, self.config
        nb, nn = self.n_blades, b.n_nodes
        R_root, p_root = self.R_root, self.p_root
        ref_pos, ref_rot, ref_ang = self.ref_pos, self.ref_rot, self.ref_ang
        rotating_frame_rpm = self.rotating_frame_rpm
        ex = np.array([1.0, 0.0, 0.0])
        w0 = omega0 * ex
        node_ids = np.empty((nb, nn), dtype=object)
        body_ids = np.empty((nb, nn), dtype=object)
        self._force_loads = np.empty((nb, nn), dtype=object)
        self._torque_loads = np.empty((nb, nn), dtype=object)
        gravity = self.R_ground.T @ np.array([0.0, 0.0, -9.81])
        omega_f = None if rotating_frame_rpm is None else rotating_frame_rpm * math.pi / 30.0
        self._centrifugal = []
        for k in range(nb):
            for i in range(nn):
                v0 = np.cross(w0, ref_pos[k, i])
                nd = mbs.AddNode(ei.NodeRigidBodyRxyz(
                    referenceCoordinates=list(ref_pos[k, i]) + list(ref_ang[k, i]),
                    initialVelocities=list(v0) + [omega0, 0.0, 0.0]))
                node_ids[k, i] = nd
                bd = mbs.AddObject(ei.ObjectRigidBody(
                    nodeNumber=nd, mass=float(b.mass[i]),
                    inertia=[float(b.inertia[i, 0]), float(b.inertia[i, 1]),
                             float(b.inertia[i, 2]), 0.0, 0.0, 0.0],
                    centerOfMass=[float(c) for c in b.cg[i]]))
                body_ids[k, i] = bd
                mpos = mbs.AddMarker(ei.MarkerNodePosition(nodeNumber=nd))
                mrig = mbs.AddMarker(ei.MarkerNodeRigid(nodeNumber=nd))
                self._force_loads[k, i] = mbs.AddLoad(ei.LoadForceVector(
                    markerNumber=mpos, loadVector=[0.0, 0.0, 0.0]))
                self._torque_loads[k, i] = mbs.AddLoad(ei.LoadTorqueVector(
                    markerNumber=mrig, loadVector=[0.0, 0.0, 0.0]))
                if config.gravity:
                    mm = mbs.AddMarker(ei.MarkerBodyMass(bodyNumber=bd))
                    mbs.AddLoad(ei.LoadMassProportional(markerNumber=mm,
                                                        loadVector=list(gravity)))
                if omega_f:
                    mc = mbs.AddMarker(ei.MarkerBodyPosition(
                        bodyNumber=bd, localPosition=[float(c) for c in b.cg[i]]))
                    kc = -float(b.mass[i]) * omega_f ** 2
                    self._centrifugal.append(mbs.AddObject(ei.ObjectConnectorCartesianSpringDamper(
                        markerNumbers=[m_ground_origin, mc], stiffness=[0.0, kc, kc],
                        damping=[0.0, 0.0, 0.0], offset=[0.0, 0.0, 0.0])))
            # elements
            for i in range(nn - 1):
                L = float(np.linalg.norm(ref_pos[k, i + 1] - ref_pos[k, i]))
                sec = exu.BeamSection()
                sec.stiffnessMatrix = np.diag(b.stiffness[i])
                sec.massPerLength = 0.0
                sec.inertia = np.zeros((3, 3))
                mbs.AddObject(ei.ObjectBeamGeometricallyExact(
                    nodeNumbers=[node_ids[k, i], node_ids[k, i + 1]], length=L,
                    sectionData=sec))
                if config.damping and np.any(b.damping_k > 0):
                    kx, ky, kz = b.damping_k
                    beta = np.array([kz, ky, kx, kz, kx, ky])
                    c = beta * b.stiffness[i] / L
                    pm = 0.5 * (ref_pos[k, i] + ref_pos[k, i + 1])
                    Rm = interpolate_rotation(ref_rot[k, i], ref_rot[k, i + 1], np.array(0.5))
                    mk = []
                    for j in (i, i + 1):
                        Rj, pj = ref_rot[k, j], ref_pos[k, j]
                        mk.append(mbs.AddMarker(ei.MarkerBodyRigid(
                            bodyNumber=body_ids[k, j],
                            localHT=HT(Rj.T @ Rm, Rj.T @ (pm - pj)))))
                    mbs.AddObject(ei.ObjectConnectorRigidBodySpringDamper(
                        markerNumbers=mk, stiffness=np.zeros((6, 6)), damping=np.diag(c),
                        useIntrinsicFormulation=_INTRINSIC))
            # root clamp (pitch fixed)
            m_h = mbs.AddMarker(ei.MarkerBodyRigid(bodyNumber=hub_body,
                                                   localHT=HT(R_root[k], p_root[k])))
            R0 = ref_rot[k, 0]
            m_r = mbs.AddMarker(ei.MarkerBodyRigid(bodyNumber=body_ids[k, 0],
                                                   localHT=HT(R0.T @ R_root[k],
                                                              R0.T @ (p_root[k] - ref_pos[k, 0]))))
            if root_penalty is None:
                mbs.AddObject(ei.ObjectJointGeneric(markerNumbers=[m_h, m_r],
                                                    constrainedAxes=[1, 1, 1, 1, 1, 1]))
            else:
                # stiff spring instead of the joint: its linearisation contains the geometric
                # terms of the root reactions, which ComputeLinearizedSystem leaves out for
                # Lagrange-multiplier constraints (prestressed rotating rotor)
                kt = root_penalty * float(np.max(b.stiffness[0, :3])) / float(b.node_s[1])
                kr = root_penalty * float(np.max(b.stiffness[0, 3:])) / float(b.node_s[1])
                mbs.AddObject(ei.ObjectConnectorRigidBodySpringDamper(
                    markerNumbers=[m_h, m_r], stiffness=np.diag([kt] * 3 + [kr] * 3),
                    damping=np.zeros((6, 6)), useIntrinsicFormulation=True))
        self.node_ids, self.body_ids = node_ids, body_ids

    def _index_blades(self) -> None:
        """Coordinate indices of the blade nodes and the node-load list (after ``Assemble``)."""
        mbs, node_ids = self.mbs, self.node_ids
        nb, nn = node_ids.shape
        self._index = np.array([[mbs.GetNodeODE2Index(node_ids[k, i]) for i in range(nn)]
                                for k in range(nb)], dtype=int)
        self._idx6 = self._index[..., None] + np.arange(6)
        self._force_list = list(self._force_loads.ravel())
        self._torque_list = list(self._torque_loads.ravel())
        self._load_list = self._force_list + self._torque_list  # order of set_node_loads

    # ------------------------------------------------------------- turbine support
    def _add_hub_body(self, ei, hub_node, extra_polar: float):
        """Shaft + hub bodies of the htc as one rigid body on the hub node (rotor centre):
        their st masses and concentrated masses (the generator is the drivetrain's); HAWC2's
        hub mass has no transverse inertia, given half its polar one (thin disc) here."""
        from structures.turbine_builder import composite

        m, c, J = composite(self.turbine.rotor_masses, np.zeros(3), np.eye(3))
        J = J.copy()
        J[0, 0] += extra_polar
        J[0, 0] = max(J[0, 0], 1.0)
        for k in (1, 2):
            J[k, k] = max(J[k, k], 0.5 * J[0, 0])
        return self.mbs.AddObject(ei.ObjectRigidBody(
            nodeNumber=hub_node, mass=max(m, 1.0), centerOfMass=[float(x) for x in c],
            inertia=[J[0, 0], J[1, 1], J[2, 2], J[1, 2], J[0, 2], J[0, 1]]))

    def _clamp(self, ei, HT, body0, R0, p0, body1, R1, p1, axes, stiffness):
        """Joint between two bodies at a point (frames given in the model frame): Lagrange
        (``ObjectJointGeneric`` with ``axes`` constrained) or, with ``stiffness`` = (k_t, k_r),
        a stiff spring (the modal model: its linearisation keeps the geometric terms)."""
        mbs = self.mbs
        Rj = np.eye(3)
        m0 = mbs.AddMarker(ei.MarkerBodyRigid(bodyNumber=body0, localHT=HT(R0.T @ Rj,
                                                                            R0.T @ (p1 - p0))))
        m1 = mbs.AddMarker(ei.MarkerBodyRigid(bodyNumber=body1, localHT=HT(R1.T @ Rj,
                                                                            R1.T @ (p1 - p1))))
        if stiffness is None:
            return mbs.AddObject(ei.ObjectJointGeneric(markerNumbers=[m0, m1],
                                                       constrainedAxes=list(axes)))
        kt, kr = stiffness
        k = np.array([kt, kt, kt, kr, kr, kr]) * np.asarray(axes, float)
        return mbs.AddObject(ei.ObjectConnectorRigidBodySpringDamper(
            markerNumbers=[m0, m1], stiffness=np.diag(k), damping=np.zeros((6, 6)),
            useIntrinsicFormulation=True))

    def _penalty(self, penalty, stiffness, length):
        """(k_t, k_r) of a stiff joint spring: ``penalty`` times the adjacent element's
        stiffness, at most ``penalty`` times the blade root element's (a very stiff support
        body would otherwise ruin the conditioning)."""
        b = self.blade
        lb = float(b.node_s[1])
        kt = min(float(np.max(stiffness[:3])) / length, float(np.max(b.stiffness[0, :3])) / lb)
        kr = min(float(np.max(stiffness[3:])) / length, float(np.max(b.stiffness[0, 3:])) / lb)
        return penalty * kt, penalty * kr

    def _build_support(self, exu, ei, HT, ground, hub_body, penalty):
        """Support bodies of :class:`structures.turbine_builder.TurbineLayout` (beam chains
        with lumped masses, rigid lumps, clamps) and the shaft bearing to the hub body."""
        from structures.turbine_builder import composite

        mbs, tl, cfg = self.mbs, self.turbine, self.config
        gravity = self.R_ground.T @ np.array([0.0, 0.0, -9.81])
        self.support_bodies = []
        for bi, sb in enumerate(tl.bodies):
            bs = sb.structure
            ang = rxyz_angles(sb.node_frame)
            nodes, bodies = [], []
            for i in range(bs.n_nodes):
                nd = mbs.AddNode(ei.NodeRigidBodyRxyz(
                    referenceCoordinates=list(sb.node_pos[i]) + list(ang[i])))
                bd = mbs.AddObject(ei.ObjectRigidBody(
                    nodeNumber=nd, mass=max(float(bs.mass[i]), 1e-6),
                    inertia=[max(float(x), 1e-6) for x in bs.inertia[i]] + [0.0] * 3,
                    centerOfMass=[float(c) for c in bs.cg[i]]))
                nodes.append(nd)
                bodies.append(bd)
                lumps = sb.masses.get(i, [])
                if lumps:
                    R = sb.node_frame[i]
                    m, c, J = composite(lumps, sb.node_pos[i], R)
                    if m > 0:
                        bl = mbs.AddObject(ei.ObjectRigidBody(
                            nodeNumber=nd, mass=m, centerOfMass=[float(x) for x in c],
                            inertia=[J[0, 0], J[1, 1], J[2, 2], J[1, 2], J[0, 2], J[0, 1]]))
                        if cfg.gravity:
                            mm = mbs.AddMarker(ei.MarkerBodyMass(bodyNumber=bl))
                            mbs.AddLoad(ei.LoadMassProportional(markerNumber=mm,
                                                                loadVector=list(gravity)))
                if cfg.gravity:
                    mm = mbs.AddMarker(ei.MarkerBodyMass(bodyNumber=bd))
                    mbs.AddLoad(ei.LoadMassProportional(markerNumber=mm,
                                                        loadVector=list(gravity)))
            for i in range(bs.n_nodes - 1):
                L = float(np.linalg.norm(sb.node_pos[i + 1] - sb.node_pos[i]))
                sec = exu.BeamSection()
                sec.stiffnessMatrix = np.diag(bs.stiffness[i])
                sec.massPerLength = 0.0
                sec.inertia = np.zeros((3, 3))
                mbs.AddObject(ei.ObjectBeamGeometricallyExact(
                    nodeNumbers=[nodes[i], nodes[i + 1]], length=L, sectionData=sec))
                if cfg.damping and np.any(bs.damping_k > 0):
                    kx, ky, kz = bs.damping_k
                    c = np.array([kz, ky, kx, kz, kx, ky]) * bs.stiffness[i] / L
                    pm = 0.5 * (sb.node_pos[i] + sb.node_pos[i + 1])
                    Rm = interpolate_rotation(sb.node_frame[i], sb.node_frame[i + 1],
                                              np.array(0.5))
                    mk = [mbs.AddMarker(ei.MarkerBodyRigid(
                        bodyNumber=bodies[j], localHT=HT(sb.node_frame[j].T @ Rm,
                                                         sb.node_frame[j].T @ (pm - sb.node_pos[j]))))
                        for j in (i, i + 1)]
                    mbs.AddObject(ei.ObjectConnectorRigidBodySpringDamper(
                        markerNumbers=mk, stiffness=np.zeros((6, 6)), damping=np.diag(c),
                        useIntrinsicFormulation=_INTRINSIC))
            L0 = float(np.linalg.norm(sb.node_pos[1] - sb.node_pos[0]))
            k_pen = None if penalty is None else self._penalty(penalty, bs.stiffness[0], L0)
            if sb.parent is None:
                self._clamp(ei, HT, ground, np.eye(3), np.zeros(3), bodies[0], sb.node_frame[0],
                            sb.node_pos[0], [1] * 6, k_pen)
            else:
                pb, pn = sb.parent
                P = self.support_bodies[pb]
                self._clamp(ei, HT, P[1][pn], tl.bodies[pb].node_frame[pn],
                            tl.bodies[pb].node_pos[pn], bodies[0], sb.node_frame[0],
                            sb.node_pos[0], [1] * 6, k_pen)
            self.support_nodes.append(nodes)
            self.support_bodies.append((nodes, bodies))
        bi, ni, pt = tl.bearing
        sb = tl.bodies[bi]
        body_p = self.support_bodies[bi][1][ni]
        Rp, pp = sb.node_frame[ni], sb.node_pos[ni]
        k_pen = None
        if penalty is not None:
            L0 = float(np.linalg.norm(sb.node_pos[ni] - sb.node_pos[ni - 1]))
            k_pen = self._penalty(penalty, sb.structure.stiffness[ni - 1], L0)
        m0 = self.mbs.AddMarker(ei.MarkerBodyRigid(bodyNumber=body_p, localHT=HT(
            Rp.T, Rp.T @ (pt - pp))))
        m1 = self.mbs.AddMarker(ei.MarkerBodyRigid(bodyNumber=hub_body, localHT=HT(
            np.eye(3), pt)))
        if k_pen is None:
            self._bearing = mbs.AddObject(ei.ObjectJointGeneric(
                markerNumbers=[m0, m1], constrainedAxes=[1, 1, 1, 0, 1, 1]))
        else:
            kt, kr = k_pen
            self._bearing = mbs.AddObject(ei.ObjectConnectorRigidBodySpringDamper(
                markerNumbers=[m0, m1], stiffness=np.diag([kt, kt, kt, 0.0, kr, kr]),
                damping=np.zeros((6, 6)), useIntrinsicFormulation=True))

    def _start_in_equilibrium(self, omega: float) -> None:
        """Initial blade deflection = static equilibrium under the centrifugal forces of the
        spin (solved in the rotating frame), velocities of the rigid spin of that shape."""
        rot = RotorModel(self.blade, self.config, self.layout, hub="fixed",
                         n_blades=self.n_blades, azimuth_deg=math.degrees(self.blade_azimuth0[0]),
                         rotating_frame_rpm=omega * 30.0 / math.pi, prestressed=False)
        prestress_rotating_frame(rot, unlock_azimuth=False)
        exu = self.exu
        sd_r, sd = rot.mbs.systemData, self.mbs.systemData
        q_r = np.asarray(sd_r.GetODE2Coordinates())[rot._idx6]  # [nb,nn,6]
        q = np.asarray(sd.GetODE2Coordinates(configuration=exu.ConfigurationType.Initial))
        qt = np.asarray(sd.GetODE2Coordinates_t(configuration=exu.ConfigurationType.Initial))
        q[self._idx6] = q_r
        pos = self.ref_pos + q_r[..., :3]
        ang = self.ref_ang + q_r[..., 3:]
        ex = np.array([1.0, 0.0, 0.0])
        v = _cross(np.broadcast_to(omega * ex, pos.shape), pos)
        # Rxyz rates giving the angular velocity omega e_x: G(ang) rates = omega e_x
        G = np.stack([rxyz_angular_velocity(ang, np.broadcast_to(e, ang.shape))
                      for e in np.eye(3)], axis=-1)
        rates = np.linalg.solve(G, np.broadcast_to(omega * ex, pos.shape)[..., None])[..., 0]
        qt[self._idx6] = np.concatenate([v, rates], axis=-1)
        sd.SetODE2Coordinates(q, configuration=exu.ConfigurationType.Initial)
        sd.SetODE2Coordinates_t(qt, configuration=exu.ConfigurationType.Initial)
        sd.SetODE2Coordinates(q, configuration=exu.ConfigurationType.Current)
        sd.SetODE2Coordinates_t(qt, configuration=exu.ConfigurationType.Current)

    # ------------------------------------------------------------------ state access
    def _blade_coordinates(self, q, qt):
        """Coordinates and velocities in the layout the node index ``_idx6`` reads (Rxyz beam
        nodes): the model's own for the beam model."""
        return q, qt

    def refresh(self, rotor_speed: float | None = None) -> None:
        """Update the parameters that follow the state (called after every completed step and
        at a restart); the beam model has none."""

    def node_state(self, configuration=None):
        """Node positions ``[nb,nn,3]``, rotations ``[nb,nn,3,3]``, velocities, angular
        velocities (Exudyn frame) from the current coordinates."""
        sd = self.mbs.systemData
        q, qt = self._blade_coordinates(np.asarray(sd.GetODE2Coordinates()),
                                        np.asarray(sd.GetODE2Coordinates_t()))
        dq, dqt = q[self._idx6], qt[self._idx6]
        pos = self.ref_pos + dq[..., :3]
        ang = self.ref_ang + dq[..., 3:]
        R = rxyz_matrix(ang)
        w = rxyz_angular_velocity(ang, dqt[..., 3:])
        return pos, R, dqt[..., :3], w

    @property
    def azimuth(self) -> float:
        q = self.mbs.systemData.GetODE2Coordinates()
        return float(q[self._hub_index + 3])

    @property
    def rotor_speed(self) -> float:
        return float(self.mbs.systemData.GetODE2Coordinates_t()[self._hub_index + 3])

    @property
    def rotor_acceleration(self) -> float:
        return float(self.mbs.systemData.GetODE2Coordinates_tt()[self._hub_index + 3])

    # ------------------------------------------------------------ stations / kinematics
    def stations(self, s: np.ndarray, offset: np.ndarray | None = None,
                 width: np.ndarray | None = None) -> Stations:
        """Precompute interpolation for span positions ``s[ns]`` [m along c2_def from the root].

        Interpolation between the two nodes of the element holding ``s``: node positions and
        velocities linearly (the element's own shape functions), node rotations by the
        geodesic between them; the deformation rotation ``R(s) R_ref(s)^T`` is applied to the
        exact reference c2 point and section frame, so the undeformed blade is reproduced
        exactly at any ``s``.
        """
        b = self.blade
        s = np.asarray(s, float)
        if s.ndim != 1 or s.size == 0:
            raise ValueError("span positions must be a non-empty 1-D array")
        if np.any(s < -1e-9) or np.any(s > b.length + 1e-9):
            raise ValueError(f"span positions must lie in [0, {b.length:.4f}] m")
        ns = s.size
        off = np.zeros((ns, 2)) if offset is None else np.broadcast_to(
            np.asarray(offset, float), (ns, 2)).copy()
        if width is None:
            edges = np.concatenate([[0.0], 0.5 * (s[1:] + s[:-1]), [b.length]])
            width = np.diff(edges)
        width = np.asarray(width, float)
        e, xi = b.reference_node_interpolation(s)
        c2, aero = b.reference_section(s)
        ref_c2 = self.p_root[:, None, :] + np.einsum("kij,nj->kni", self.R_root, c2)
        ref_frame = np.einsum("kij,njl->knil", self.R_root, aero)
        N0, N1 = (1.0 - xi)[None, :, None], xi[None, :, None]
        ref_axis = N0 * self.ref_pos[:, e] + N1 * self.ref_pos[:, e + 1]
        W = np.zeros((b.n_nodes, ns))
        W[e, np.arange(ns)] += 1.0 - xi
        W[e + 1, np.arange(ns)] += xi
        return Stations(s, e, xi, width, off, ref_c2, ref_axis, ref_frame, W)

    def _interp(self, st: Stations, q=None, qt=None):
        """Beam-axis point, velocity of the c2 point, angular velocity, c2 point and section
        frame at the stations (Exudyn frame), from the coordinates ``q`` and velocities ``qt``
        (default: the current ones): :func:`structures.kinematics_kernel.interpolate_sections`
        (node positions and velocities linear over the element, node rotations along the
        geodesic, the deformation rotation applied to the reference c2 point and frame)."""
        if q is None:
            sd = self.mbs.systemData
            q, qt = np.asarray(sd.GetODE2Coordinates()), np.asarray(sd.GetODE2Coordinates_t())
        q, qt = self._blade_coordinates(q, qt)
        nb, ns = self._idx6.shape[0], st.s.size
        axis, vel, omega, c2 = (np.empty((nb, ns, 3)) for _ in range(4))
        frame = np.empty((nb, ns, 3, 3))
        element, xi, arm, ref_frame = self._kernel_stations(st)[1:5]
        interpolate_sections(np.ascontiguousarray(q, dtype=float),
                             np.ascontiguousarray(qt, dtype=float), self._idx6, self.ref_pos,
                             self.ref_ang, self._ref_rot_T, element, xi, arm, ref_frame,
                             axis, vel, omega, c2, frame)
        return axis, vel, omega, c2, frame

    def _kernel_stations(self, st: Stations) -> tuple:
        """``(st, element, xi, c2 arm, ref_frame, width, offset)`` of the stations as the
        kernels take them (contiguous; made once per stations object)."""
        cached = self._station_arrays.get(id(st))
        if cached is None or cached[0] is not st:
            cached = self._station_arrays[id(st)] = (
                st, np.ascontiguousarray(st.element, dtype=np.int64),
                np.ascontiguousarray(st.xi, dtype=float),
                np.ascontiguousarray(st.ref_c2 - st.ref_axis), np.ascontiguousarray(st.ref_frame),
                np.ascontiguousarray(st.width, dtype=float),
                np.ascontiguousarray(st.offset, dtype=float))
        return cached

    def kinematics(self, st: Stations) -> BladeKinematics:
        """Section kinematics at the stations, ground frame (see :class:`BladeKinematics`).

        The last result is reused while the coordinates, velocities, rotor acceleration and
        time are bit-identical (the coupling asks again for the converged state after the last
        Newton residual, and for the start-of-step state after the previous step's end); its
        arrays are read-only."""
        sd = self.mbs.systemData
        q = sd.GetODE2Coordinates()  # copies: the key must not follow the solver
        qt = sd.GetODE2Coordinates_t()
        rotor_acceleration = float(sd.GetODE2Coordinates_tt(copy=False)[self._hub_index + 3])
        key = (id(st), self.time, rotor_acceleration)
        cache = self._kinematics_cache
        if cache is not None and cache[0] == key and np.array_equal(cache[1], q) \
                and np.array_equal(cache[2], qt):
            return cache[3]
        kin = self._kinematics(st, q, qt, rotor_acceleration)
        for a in (kin.position, kin.frame, kin.velocity, kin.angular_velocity, kin.axis_position):
            a.flags.writeable = False
        self._kinematics_cache = (key, q, qt, kin)
        return kin

    def _kinematics(self, st: Stations, q=None, qt=None, rotor_acceleration=None) -> BladeKinematics:
        """:meth:`kinematics` without the cache: :func:`structures.kinematics_kernel.ground_kinematics`
        from the coordinates ``q``, velocities ``qt`` (default: the current ones)."""
        if q is None:
            sd = self.mbs.systemData
            q, qt = sd.GetODE2Coordinates(), sd.GetODE2Coordinates_t()
        if rotor_acceleration is None:
            rotor_acceleration = self.rotor_acceleration
        q, qt = self._blade_coordinates(q, qt)
        nb, ns = self._idx6.shape[0], st.s.size
        vectors = np.empty((4, nb, ns, 3))  # position, velocity, angular velocity, axis point
        frame = np.empty((nb, ns, 3, 3))
        hub_rotation = np.empty((3, 3))
        element, xi, arm, ref_frame = self._kernel_stations(st)[1:5]
        h = self._hub_index
        ground_kinematics(np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(qt, dtype=float),
                          self._idx6, self.ref_pos, self.ref_ang, self._ref_rot_T, element, xi,
                          arm, ref_frame, self.R_ground, self.rotor_centre, h, vectors[0], frame,
                          vectors[1], vectors[2], vectors[3], hub_rotation)
        psi = float(q[h + 3])
        centre, shaft = self.hub_position_and_axis(q)
        return BladeKinematics(
            time=self.time, position=vectors[0], frame=frame, velocity=vectors[1],
            angular_velocity=vectors[2], azimuth=psi, rotor_speed=float(qt[h + 3]),
            rotor_acceleration=rotor_acceleration,
            shaft_axis=shaft, rotor_centre=centre,
            blade_azimuth=psi + self.blade_azimuth0,
            axis_position=vectors[3],
            hub_rotation=hub_rotation)

    def hub_rotation(self) -> np.ndarray:
        """Rotation of the hub node from its reference orientation (model frame, [3,3])."""
        q = self.mbs.systemData.GetODE2Coordinates()
        h = self._hub_index
        return rxyz_matrix(np.array([q[h + 3], q[h + 4], q[h + 5]], float))

    def hub_position_and_axis(self, q=None):
        """Rotor centre [3] and downwind shaft axis [3] (ground frame) at the coordinates ``q``
        (default: the current ones): the hub node's (moving with the tower top on the turbine
        support)."""
        if self.turbine is None:
            return self.rotor_centre.copy(), self.shaft_axis.copy()
        if q is None:
            q = np.asarray(self.mbs.systemData.GetODE2Coordinates())
        h = self._hub_index
        R = rxyz_matrix(q[h + 3:h + 6])
        return self.rotor_centre + self.R_ground @ q[h:h + 3], self.R_ground @ R[:, 0]

    def nodal_loads(self, st: Stations, force: np.ndarray, moment: np.ndarray | None = None,
                    kin: BladeKinematics | None = None):
        """Per-length loads ``[nb,ns,3]`` (ground frame) at the stations' load points ->
        consistent node forces and moments ``[nb,nn,3]`` (Exudyn frame).

        Each station's strip ``width * load`` acts at ``c2 point + frame @ (offset_c,
        offset_n, 0)``; with the element's linear shape functions N_i the virtual work gives
        node force ``N_i F`` and node moment ``N_i (M + (p - x(s)) x F)``, x(s) being the
        interpolated beam axis. Total force and moment about any point are conserved.
        Pass ``kin`` (from :meth:`kinematics` at the current state) to skip recomputing it.
        """
        if kin is None:
            kin = self.kinematics(st)
        nb, nn = self._idx6.shape[:2]
        fn, mn = np.empty((nb, nn, 3)), np.empty((nb, nn, 3))
        element, xi, width, offset = (self._kernel_stations(st)[i] for i in (1, 2, 5, 6))
        force = np.ascontiguousarray(force, dtype=float)
        moment_given = moment is not None
        moment = np.ascontiguousarray(moment, dtype=float) if moment_given else force
        lump_loads(force, moment, moment_given, width, offset, kin.position, kin.frame,
                   kin.axis_position, element, xi, self.R_ground, fn, mn)
        return fn, mn

    def set_node_loads(self, fn: np.ndarray, mn: np.ndarray) -> None:
        """Set node forces/moments ``[nb,nn,3]`` (Exudyn frame) on the model's loads (one
        ``SetLoadParameter`` per load: Exudyn 1.13.6 has no call that sets several)."""
        values = np.concatenate((np.reshape(fn, (-1, 3)), np.reshape(mn, (-1, 3)))).tolist()
        deque(map(self.mbs.SetLoadParameter, self._load_list, repeat("loadVector"), values),
              maxlen=0)
        self._last_loads = (fn, mn)

    @property
    def node_loads(self) -> tuple[np.ndarray, np.ndarray]:
        """The node forces and moments ``[nb,nn,3]`` (Exudyn frame) last set."""
        return self._last_loads

    def apply_loads(self, st: Stations, force: np.ndarray, moment: np.ndarray | None = None,
                    kin: BladeKinematics | None = None):
        """Apply per-length forces/moments ``[nb,ns,3]`` (ground frame) at the stations."""
        fn, mn = self.nodal_loads(st, force, moment, kin)
        self.set_node_loads(fn, mn)

    # -------------------------------------------------------------------- diagnostics
    def energy(self) -> dict:
        """Mechanical energy [J]: ``kinetic`` (lumped bodies, hub, generator), ``strain``
        (beams, :meth:`strain_energy`), ``drivetrain`` (shaft spring) and their ``total``."""
        ke, _ = self._kinetic_and_momentum()
        u = self.strain_energy()
        ud = 0.0
        if self.generator_node is not None:
            q = self.mbs.systemData.GetODE2Coordinates()
            gi = self.mbs.GetNodeODE2Index(self.generator_node)
            ud = 0.5 * self.layout.shaft_stiffness * (q[self._hub_index + 3] - q[gi]) ** 2
        return {"kinetic": ke, "strain": u, "drivetrain": float(ud), "total": ke + u + ud}

    def angular_momentum(self) -> float:
        """Angular momentum about the shaft axis [kg m^2/s] (blades, hub, generator)."""
        return self._kinetic_and_momentum()[1]

    def _kinetic_and_momentum(self):
        pos, R, v, w = self.node_state()
        b = self.blade
        c = np.einsum("knij,nj->kni", R, b.cg)
        vc = v + _cross(w, c)
        J = np.einsum("knij,nj,knlj->knil", R, b.inertia, R)  # about the node
        m = b.mass[None, :, None]
        # T = 1/2 m v^2 + m v.(w x c) + 1/2 w.J_node w
        ke = 0.5 * np.sum(m[..., 0] * np.sum(v * v, -1)) + np.sum(
            m[..., 0] * np.sum(v * _cross(w, c), -1)) + 0.5 * np.sum(
            np.einsum("kni,knij,knj->kn", w, J, w))
        Jc = J - m[..., None] * (np.einsum("kni,kni->kn", c, c)[..., None, None] * np.eye(3)
                                 - np.einsum("kni,knj->knij", c, c))
        L = np.sum(m * _cross(pos + c, vc), axis=(0, 1)) + np.sum(
            np.einsum("knij,knj->kni", Jc, w), axis=(0, 1))
        wh = self.rotor_speed
        jh = self.mbs.GetObjectParameter(self.hub_body, "inertia")[0]
        ke += 0.5 * jh * wh ** 2
        Lx = L[0] + jh * wh
        if self.generator_node is not None:
            gi = self.mbs.GetNodeODE2Index(self.generator_node)
            wg = float(self.mbs.systemData.GetODE2Coordinates_t()[gi])
            jg = self.layout.generator_inertia
            ke += 0.5 * jg * wg ** 2
            Lx += jg * wg
        return float(ke), float(Lx)

    def strain_energy(self) -> float:
        """Beam strain energy [J] evaluated like a reduced-integration (midpoint) geometrically
        exact element: ``Gamma = R_m^T dx/L - Gamma_0``, ``K = log(R_i^T R_j)/L - K_0`` in the
        midpoint frame, ``U = 1/2 L (Gamma^T C_t Gamma + K^T C_r K)`` with the diagonal
        stiffness. (Exudyn 1.13.6 reports no potential energy for this element.)"""
        pos, R, _, _ = self.node_state()

        def strains(p, Rn):
            Ri, Rj = Rn[:, :-1], Rn[:, 1:]
            rel = matrix_to_rotvec(np.swapaxes(Ri, -1, -2) @ Rj)
            Rm = Ri @ rotvec_to_matrix(0.5 * rel)
            dx = p[:, 1:] - p[:, :-1]
            L = np.linalg.norm(self.ref_pos[:, 1:] - self.ref_pos[:, :-1], axis=-1)
            gam = (np.swapaxes(Rm, -1, -2) @ dx[..., None])[..., 0] / L[..., None]
            return gam, rel / L[..., None], L

        g0, k0, L = strains(self.ref_pos, self.ref_rot)
        g, k, _ = strains(pos, R)
        C = self.blade.stiffness[None]
        dg, dk = g - g0, k - k0
        u = 0.5 * L * (np.sum(C[..., :3] * dg ** 2, -1) + np.sum(C[..., 3:] * dk ** 2, -1))
        return float(np.sum(u))



def build_rotor(htc_path, config: StructureConfig | None = None, **kwargs) -> RotorModel:
    """Convenience: read the htc, discretise the blade, build the rotor model (``config.model``:
    the beam model or :class:`structures.modal_rotor.ModalRotorModel`)."""
    config = config or StructureConfig()
    htc = read_htc(htc_path)
    layout = rotor_layout_from_htc(htc, config)
    blade = blade_structure_from_htc(htc, config)
    if config.model == "modal":
        from structures.modal_rotor import ModalRotorModel
        return ModalRotorModel(blade, config, layout, **kwargs)
    if config.support == "turbine" and "turbine" not in kwargs:
        kwargs["turbine"] = turbine_layout(htc, config)
    return RotorModel(blade, config, layout, **kwargs)
