"""Component-mode blades on the hub (``structure.model = "modal"``): a reduced-order rotor.

Each blade is an Exudyn ``ObjectFFRFreducedOrder`` (floating frame of reference with modal
reduction; Zwoelfer and Gerstmayr 2020, the formulation of Exudyn's ``FEMinterface``) whose
floating frame is the hub node itself: the blade is clamped to the hub, and the FFRF inertia
terms carry the rigid rotation with the hub, the Coriolis and Euler forces, the centrifugal
load and the spin softening. What the beam model gives it:

- Mode basis: the ``n_modes`` lowest modes of the beam blade (:class:`structures.rotor.RotorModel`,
  hub held, clamped root) linearised about its centrifugal equilibrium at
  ``modal_reference_rpm`` (:mod:`structures.modal`), each beam node's translation ``u`` and
  rotation vector ``theta`` per unit modal coordinate.
- Mesh: the FFRF takes modes on translational points. Each beam node becomes four points at
  ``+-a_y e_y`` and ``+-a_z e_z`` in the node's section axes, displaced by ``u + theta x r``,
  with point masses that reproduce the node's lumped mass, its centre of mass (the cg offset)
  and its section inertia exactly (:func:`section_points`); Exudyn's
  ``ObjectFFRFreducedOrderInterface`` computes the FFRF inertia invariants from them.
- Stiffness: ``K(Omega) = K_0 + (Omega / Omega_ref)^2 (K_ref - K_0)``, ``K_0`` the beam's
  stiffness unloaded and ``K_ref`` its structural stiffness at the centrifugal equilibrium of
  ``Omega_ref`` (the centrifugal negative springs of the rotating-frame model switched off:
  elastic plus geometric stiffness only, the spin softening is the FFRF's own), projected on
  the modes. The geometric stiffness is proportional to the centrifugal axial force, hence to
  ``Omega^2``; it is set from the hub speed after every completed step (:meth:`refresh`): the
  rotor speed changes by ~1e-4 of itself per step in a runaway, so the one-step lag is
  ~1e-4 of the geometric stiffness.
- Damping: the beam's damping matrix (the ``damping_posdef`` connectors) projected on the
  modes, so the modes keep the beam model's damping ratios.

Loads: the coupling's node forces and moments (:meth:`RotorModel.nodal_loads`) go to the
modal coordinates as ``Q = sum_i u_i^T A^T f_i + theta_i^T A^T m_i`` (``A`` the hub rotation)
and to the hub node as their resultant force and moment about the hub (virtual work of the
same node loads as the beam model's). Kinematics: the equivalent beam-node state (positions,
Rxyz angles and rates of every node) is rebuilt from the hub state and the modal coordinates
(:func:`node_coordinates_kernel`), so stations, section kinematics, load lumping and the
deflections are the beam model's code.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from itertools import repeat

import numpy as np
from numba import njit
from scipy.linalg import eigh

from structures.config import StructureConfig
from structures.kinematics_kernel import rotvec_matrix_into, rxyz_matrix_into
from structures.layout import RotorLayout
from structures.modal import linearise
from structures.prestress import _prestress
from structures.rotations import rxyz_angular_velocity
from structures.rotor import RotorModel


@dataclass(frozen=True)
class ComponentModes:
    """Modes of the clamped beam blade, prestressed at ``rpm_ref``, in the blade-root frame.

    ``displacement`` / ``rotation`` ``[nn, 3, nm]``: node translation and rotation vector per
    unit modal coordinate (mass-normalised); ``mass``, ``stiffness_0`` (unloaded),
    ``stiffness_ref`` (elastic + geometric at ``rpm_ref``), ``damping`` ``[nm, nm]``;
    ``frequency_hz`` the beam's rotating-blade frequencies at ``rpm_ref`` (Ritz frequencies of
    the basis: the modes', then the static shapes' stiff pseudo-modes); ``n_static`` static
    shapes among the ``n_modes`` coordinates."""

    rpm_ref: float
    displacement: np.ndarray
    rotation: np.ndarray
    mass: np.ndarray
    stiffness_0: np.ndarray
    stiffness_ref: np.ndarray
    damping: np.ndarray
    frequency_hz: np.ndarray
    n_static: int = 0
    #: loaded reference (``component_modes(node_loads=...)``, diagnostic; None: the undeformed
    #: blade): node displacement ``[nn, 3]`` and node frames ``[nn, 3, 3]`` of the deflected
    #: blade, the reference node forces / moments ``[2, nn, 3]`` (blade-root frame) and the
    #: centrifugal part of the geometric stiffness (the only part scaled with ``Omega^2``)
    base_displacement: np.ndarray | None = None
    base_frame: np.ndarray | None = None
    reference_loads: np.ndarray | None = None
    centrifugal_stiffness: np.ndarray | None = None

    @property
    def n_modes(self) -> int:
        """Coordinates per blade: the modes and the static shapes."""
        return self.mass.shape[0]

    def geometric_stiffness(self, omega: float) -> np.ndarray:
        """Reduced geometric stiffness at the rotor speed ``omega`` [rad/s]."""
        om_ref = self.rpm_ref * math.pi / 30.0
        if self.centrifugal_stiffness is None:
            return (omega / om_ref) ** 2 * (self.stiffness_ref - self.stiffness_0)
        return (self.stiffness_ref - self.stiffness_0
                + ((omega / om_ref) ** 2 - 1.0) * self.centrifugal_stiffness)

    def stiffness(self, omega: float) -> np.ndarray:
        """Reduced elastic + geometric stiffness at the rotor speed ``omega`` [rad/s]."""
        if self.centrifugal_stiffness is not None:
            return self.stiffness_0 + self.geometric_stiffness(omega)
        om_ref = self.rpm_ref * math.pi / 30.0
        return self.stiffness_0 + (omega / om_ref) ** 2 * (self.stiffness_ref - self.stiffness_0)


def component_modes(blade, config: StructureConfig, layout: RotorLayout,
                    n_modes: int | None = None, rpm_ref: float | None = None,
                    node_loads: tuple[np.ndarray, np.ndarray] | None = None) -> ComponentModes:
    """:class:`ComponentModes` from the beam model (one blade, hub held, cone and pitch of
    ``config``): modes of the blade at its centrifugal equilibrium of ``rpm_ref`` (default
    ``config.modal_reference_rpm``), the ``n_modes`` (default ``config.n_modes``) lowest, and
    with ``config.modal_static_shapes`` the static responses to the distributed loads of
    :data:`STATIC_LOADS` (so that the quasi-static response to such loads, e.g. the elastic twist
    under the aerodynamic moments that the torsion modes above 10 Hz carry, is exact).

    ``node_loads`` (diagnostic): node forces and moments ``[nn, 3]`` on the blade at azimuth 0
    (Exudyn frame) added to the prestress, i.e. modes and stiffness about the beam's loaded,
    deflected equilibrium (its geometric stiffness then also scales with ``Omega^2``)."""
    nm = int(n_modes or config.n_modes)
    rpm_ref = float(rpm_ref or config.modal_reference_rpm)
    beam = RotorModel(blade, config, layout, hub="fixed", n_blades=1, rotating_frame_rpm=rpm_ref)
    _prestress(beam, unlock_azimuth=False)
    mbs = beam.mbs
    if node_loads is not None:
        from structures.prestress import _inertia_moments, _static_settings
        from exudyn import ConfigurationType as CT
        om = rpm_ref * math.pi / 30.0
        ss = _static_settings(beam.exu)
        ss.staticSolver.numberOfLoadSteps = 4
        for _ in range(3):  # the inertia moments follow the deflected sections
            beam.set_node_loads(np.asarray(node_loads[0], float)[None],
                                np.asarray(node_loads[1], float)[None] + _inertia_moments(beam, om))
            if not mbs.SolveStatic(ss):
                raise RuntimeError("static solution of the loaded rotating blade did not converge")
        mbs.systemData.SetODE2Coordinates(mbs.systemData.GetODE2Coordinates(),
                                          configuration=CT.Initial)
    M, K, _D, N = linearise(beam)
    Ks = 0.5 * (K + K.T)
    w2, Y = eigh(Ks, M)
    if nm > Y.shape[1]:
        raise ValueError(f"structure.n_modes = {nm} exceeds the beam blade's {Y.shape[1]} "
                         "degrees of freedom")
    Y = Y[:, :nm]
    if config.modal_static_shapes:
        # static responses to the distributed loads of STATIC_LOADS, then Ritz vectors of the
        # modes and them together (the lowest stay the modes, the rest are stiff pseudo-modes)
        S = np.linalg.solve(Ks, N @ static_loads(beam).T)
        B = np.column_stack([Y, S])
        w2, Z = eigh(B.T @ Ks @ B, B.T @ M @ B)
        Y = B @ Z
    V = N.T @ Y  # full coordinates of the basis
    for c in beam._centrifugal:  # structural stiffness only: the FFRF has its own spin softening
        mbs.SetObjectParameter(c, "activeConnector", False)
    M_f, K_f, D_f = (np.asarray(a) for a in mbs.ComputeLinearizedSystem(
        projectIntoConstraintNullspace=False))
    unloaded = RotorModel(blade, config, layout, hub="fixed", n_blades=1)
    K_0 = np.asarray(unloaded.mbs.ComputeLinearizedSystem(projectIntoConstraintNullspace=False)[1])
    from exudyn import ConfigurationType
    q0 = np.asarray(mbs.systemData.GetODE2Coordinates(configuration=ConfigurationType.Initial))
    idx = beam._idx6[0]
    ang = beam.ref_ang[0] + q0[idx[:, 3:]]
    u = V[idx[:, :3], :]
    th = np.stack([rxyz_angular_velocity(ang, V[idx[:, 3:], j]) for j in range(V.shape[1])],
                  axis=-1)
    Rt = beam.R_root[0].T  # Exudyn frame of that model -> blade-root frame
    sym = lambda A: V.T @ (0.5 * (A + A.T)) @ V  # noqa: E731
    base = {}
    if node_loads is not None:
        pos, R, _, _ = beam.node_state()
        centrifugal = RotorModel(blade, config, layout, hub="fixed", n_blades=1,
                                 rotating_frame_rpm=rpm_ref)
        _prestress(centrifugal, unlock_azimuth=False)
        for c in centrifugal._centrifugal:
            centrifugal.mbs.SetObjectParameter(c, "activeConnector", False)
        K_c = np.asarray(centrifugal.mbs.ComputeLinearizedSystem(
            projectIntoConstraintNullspace=False)[1])
        base = dict(base_displacement=(pos[0] - beam.ref_pos[0]) @ Rt.T,
                    base_frame=np.einsum("ij,njk->nik", Rt, R[0]),
                    reference_loads=np.stack([np.asarray(node_loads[0], float) @ Rt.T,
                                              np.asarray(node_loads[1], float) @ Rt.T]),
                    centrifugal_stiffness=sym(K_c) - sym(K_0))
    return ComponentModes(
        rpm_ref=rpm_ref, displacement=np.einsum("ij,njm->nim", Rt, u),
        rotation=np.einsum("ij,njm->nim", Rt, th), mass=sym(M_f), stiffness_0=sym(K_0),
        stiffness_ref=sym(K_f), damping=V.T @ D_f @ V,
        frequency_hz=np.sqrt(np.abs(w2[:V.shape[1]])) / (2 * math.pi),
        n_static=V.shape[1] - nm, **base)


#: distributed loads whose static response :func:`component_modes` adds to the modes: (kind,
#: power of s / L) with kind a force along the node's flapwise (y_e) or edgewise (-x_e)
#: principal axis or a moment about the span axis (torsion)
STATIC_LOADS = (("flap", 0), ("flap", 1), ("edge", 0), ("edge", 1),
                ("torsion", 0), ("torsion", 1), ("torsion", 2))


def static_loads(beam: RotorModel) -> np.ndarray:
    """``[len(STATIC_LOADS), n_coordinates]`` generalized forces of the distributed loads of
    :data:`STATIC_LOADS` (per unit length, lumped over each node's half elements) on blade 1 of
    ``beam`` at its current state (Rxyz rotation coordinates: ``Q = G^T m``)."""
    from exudyn import ConfigurationType

    b = beam.blade
    q = np.asarray(beam.mbs.systemData.GetODE2Coordinates(configuration=ConfigurationType.Initial))
    idx = beam._idx6[0]
    ang = beam.ref_ang[0] + q[idx[:, 3:]]
    G = np.stack([rxyz_angular_velocity(ang, np.broadcast_to(e, ang.shape)) for e in np.eye(3)],
                 axis=-1)  # angular velocity per unit Rxyz rate
    R = beam.ref_rot[0]
    width = np.diff(np.concatenate([[0.0], 0.5 * (b.node_s[1:] + b.node_s[:-1]), [b.length]]))
    s = b.node_s / b.length
    out = np.zeros((len(STATIC_LOADS), q.size))
    for j, (kind, power) in enumerate(STATIC_LOADS):
        w = width * s ** power
        if kind == "torsion":
            out[j, idx[:, 3:]] = np.einsum("nij,ni->nj", G, R[:, :, 0] * w[:, None])
        else:
            out[j, idx[:, :3]] = R[:, :, 1 if kind == "flap" else 2] * w[:, None]
    return out


def section_points(blade) -> tuple[np.ndarray, np.ndarray]:
    """Four points per beam node, ``(+a_y e_y, -a_y e_y, +a_z e_z, -a_z e_z)`` in node axes
    ``[nn, 4, 3]``, and their masses ``[nn, 4]``, with the node's mass ``m``, first moment
    ``m c`` (cg offset) and second moments ``S = tr(J)/2 - J`` (``J`` the section inertia about
    the node, principal: ``J_span = J_y + J_z``, so ``S_span = 0``) exactly.

    Per axis j the pair carries ``w_j m`` with ``a_j^2 = S_jj / (w_j m)``, the masses
    ``w_j m / 2 +- m c_j / (2 a_j)``; ``w_j = m c_j^2 / S_jj + (1 - sum_k m c_k^2 / S_kk) / 2``
    keeps both >= 0 (possible when ``sum m c^2 / S <= 1``, 0.12 at most on the NREL 5 MW)."""
    m = np.asarray(blade.mass, float)
    S = np.stack([blade.inertia[:, 2], blade.inertia[:, 1]], axis=-1)  # along node y, node z
    c = np.asarray(blade.cg, float)[:, 1:3]
    safe = np.where(S > 0, S, 1.0)
    rel = np.where(S > 0, m[:, None] * c ** 2 / safe, 0.0)
    if np.any(rel.sum(-1) > 1.0) or np.any((S <= 0) & (np.abs(c) > 0)):
        raise ValueError("section_points: a cg offset larger than the section's radius of "
                         "gyration cannot be represented by non-negative point masses")
    w = rel + 0.5 * (1.0 - rel.sum(-1, keepdims=True))
    a = np.sqrt(np.where(S > 0, safe / np.maximum(w * m[:, None], 1e-300), 1.0))
    points = np.zeros((blade.n_nodes, 4, 3))
    mass = np.zeros((blade.n_nodes, 4))
    for j, axis in enumerate((1, 2)):
        for s, sign in enumerate((1.0, -1.0)):
            points[:, 2 * j + s, axis] = sign * a[:, j]
            mass[:, 2 * j + s] = np.where(S[:, j] > 0, 0.5 * S[:, j] / a[:, j] ** 2
                                          + sign * 0.5 * m * c[:, j] / a[:, j], 0.0)
    return points, mass


class ModalRotorModel(RotorModel):
    """The rotor with component-mode blades (see the module docstring); same interface as
    :class:`RotorModel` (stations, kinematics, loads, state, rotor speed, azimuth).

    Not available: ``rotating_frame_rpm`` (modes of this model come from the linearisation at
    the spinning state, :func:`modal_rotor_frequencies`), the turbine support, the energy
    diagnostics of the beam."""

    def __init__(self, blade, config: StructureConfig, layout: RotorLayout, *, hub: str = "free",
                 rotor_speed_rpm: float = 0.0, n_blades: int | None = None,
                 azimuth_deg: float = 0.0, rotating_frame_rpm: float | None = None,
                 prestressed: bool = True, root_penalty: float | None = None, turbine=None,
                 support_penalty: float | None = None, modes: ComponentModes | None = None):
        if rotating_frame_rpm is not None:
            raise ValueError("the modal rotor has no rotating-frame variant: its FFRF inertia "
                             "gives the spin terms at the spinning state")
        if turbine is not None:
            raise ValueError("structure.model = 'modal' is built on the rigid support only")
        self.modes = modes or component_modes(blade, config, layout)
        self._stiffness_omega = None
        super().__init__(blade, config, layout, hub=hub, rotor_speed_rpm=rotor_speed_rpm,
                         n_blades=n_blades, azimuth_deg=azimuth_deg, prestressed=prestressed)
        self.refresh()

    # ---------------------------------------------------------------- blades
    def _add_blades(self, exu, ei, HT, hub_body, m_ground_origin, omega0: float,
                    root_penalty) -> None:
        import scipy.sparse as sparse
        from exudyn.FEM import FEMinterface, ObjectFFRFreducedOrderInterface

        mbs, b, md = self.mbs, self.blade, self.modes
        nb, nn, nm = self.n_blades, b.n_nodes, md.n_modes
        points, point_mass = section_points(b)
        mass_diag = sparse.csr_matrix(sparse.diags(np.repeat(point_mass.reshape(-1), 3)))
        gravity = self.R_ground.T @ np.array([0.0, 0.0, -9.81])
        self.node_ids = self.body_ids = None
        self._ffrf, self._modal_nodes, self._geometric = [], [], []
        U = np.einsum("kij,njm->knim", self.R_root, md.displacement)  # hub (= Exudyn) frame
        TH = np.einsum("kij,njm->knim", self.R_root, md.rotation)
        self._centrifugal_force = np.empty((nb, nm))
        self._spin_softening = np.empty((nb, nm, nm))
        if md.base_displacement is None:  # the undeformed blade
            self._base_pos, self._base_rot = self.ref_pos, self.ref_rot
        else:  # the loaded reference (diagnostic)
            self._base_pos = np.ascontiguousarray(
                self.ref_pos + np.einsum("kij,nj->kni", self.R_root, md.base_displacement))
            self._base_rot = np.ascontiguousarray(
                np.einsum("kij,njl->knil", self.R_root, md.base_frame))
        for k in range(nb):
            X = self._base_pos[k][:, None, :] + np.einsum("nij,npj->npi", self._base_rot[k],
                                                          points)
            r = X - self._base_pos[k][:, None, :]
            psi = U[k][:, None] + np.cross(TH[k][:, None], r[..., None], axisa=2, axisb=2,
                                           axisc=2)
            psi = psi.reshape(-1, nm)  # [nn * 4 * 3, nm]
            fem = FEMinterface()
            fem.nodes = {"Position": X.reshape(-1, 3)}
            fem.massMatrix = mass_diag
            fem.stiffnessMatrix = sparse.csr_matrix(mass_diag.shape)
            fem.modeBasis = {"matrix": psi, "type": "NormalModes"}
            inv = ObjectFFRFreducedOrderInterface(fem, rigidBodyNodeType="NodeType.RotationRxyz")
            m_dof = np.repeat(point_mass.reshape(-1), 3)
            in_plane = np.tile([0.0, 1.0, 1.0], nn * 4)  # P per point coordinate
            self._centrifugal_force[k] = psi.T @ (m_dof * in_plane * X.reshape(-1))
            self._spin_softening[k] = psi.T @ ((m_dof * in_plane)[:, None] * psi)
            gn = mbs.AddNode(ei.NodeGenericODE2(numberOfODE2Coordinates=nm,
                                                referenceCoordinates=[0.0] * nm,
                                                initialCoordinates=[0.0] * nm,
                                                initialCoordinates_t=[0.0] * nm))
            obj = mbs.AddObject(ei.ObjectFFRFreducedOrder(
                nodeNumbers=[self.hub_node, gn],
                massMatrixReduced=_matrix(exu, inv.massMatrixReduced),
                stiffnessMatrixReduced=_matrix(exu, md.stiffness_0),
                dampingMatrixReduced=_matrix(exu, md.damping if self.config.damping
                                             else np.zeros((nm, nm))),
                modeBasis=psi, referencePositions=inv.xRef, mass=inv.totalMass,
                inertia=inv.inertiaLocal, centerOfMass=inv.chiU,
                mPsiTildePsi=inv.mPsiTildePsi, mPsiTildePsiTilde=inv.mPsiTildePsiTilde,
                mPhitTPsi=inv.mPhitTPsi, mPhitTPsiTilde=inv.mPhitTPsiTilde,
                mXRefTildePsi=inv.mXRefTildePsi, mXRefTildePsiTilde=inv.mXRefTildePsiTilde,
                computeFFRFterms=True))
            # the geometric stiffness (set every step: a parameter set on the FFRF object would
            # need a new Assemble()) and the modal forces of the loads, on one generic object
            self._geometric.append(mbs.AddObject(ei.ObjectGenericODE2(
                nodeNumbers=[gn], stiffnessMatrix=_matrix(exu, md.geometric_stiffness(omega0)),
                forceVector=[0.0] * nm)))
            if self.config.gravity:
                mm = mbs.AddMarker(ei.MarkerBodyMass(bodyNumber=obj))
                mbs.AddLoad(ei.LoadMassProportional(markerNumber=mm, loadVector=list(gravity)))
            self._ffrf.append(obj)
            self._modal_nodes.append(gn)
        self._U = np.ascontiguousarray(U)
        self._TH = np.ascontiguousarray(TH)
        # modal force that holds the loaded reference in equilibrium at the reference speed:
        # -(its loads' generalized force + the centrifugal one); zero for the undeformed blade
        self._reference_force = np.zeros((nb, nm))
        if md.reference_loads is not None:
            om = md.rpm_ref * math.pi / 30.0
            f_ref = np.einsum("kij,nj->kni", self.R_root, md.reference_loads[0])
            m_ref = np.einsum("kij,nj->kni", self.R_root, md.reference_loads[1])
            self._reference_force = -(np.einsum("knim,kni->km", U, f_ref)
                                      + np.einsum("knim,kni->km", TH, m_ref)
                                      + om ** 2 * self._centrifugal_force)
        mp = mbs.AddMarker(ei.MarkerNodePosition(nodeNumber=self.hub_node))
        mr = mbs.AddMarker(ei.MarkerNodeRigid(nodeNumber=self.hub_node))
        self._hub_force = mbs.AddLoad(ei.LoadForceVector(markerNumber=mp, loadVector=[0.0] * 3))
        self._hub_torque = mbs.AddLoad(ei.LoadTorqueVector(markerNumber=mr, loadVector=[0.0] * 3))

    def _index_blades(self) -> None:
        mbs, nb, nn = self.mbs, self.n_blades, self.blade.n_nodes
        self._modal_index = np.array([mbs.GetNodeODE2Index(n) for n in self._modal_nodes],
                                     dtype=np.int64)
        self._n_coordinates = len(mbs.systemData.GetODE2Coordinates())
        self._idx6 = self._n_coordinates + np.arange(nb * nn * 6).reshape(nb, nn, 6)

    def _start_in_equilibrium(self, omega: float) -> None:
        """Modal coordinates at the FFRF's own centrifugal equilibrium at ``omega``:
        ``(K(Omega) - Omega^2 Psi^T M P Psi) q = Omega^2 Psi^T M P x_ref`` (``P`` projects on the
        rotor plane); velocities of the rigid spin (the hub's; modal rates zero)."""
        exu = self.exu
        sd = self.mbs.systemData
        K = self.modes.stiffness(omega)
        q = np.asarray(sd.GetODE2Coordinates(configuration=exu.ConfigurationType.Initial))
        for k in range(self.n_blades):
            qf = np.linalg.solve(K - omega ** 2 * self._spin_softening[k],
                                 omega ** 2 * self._centrifugal_force[k]
                                 + self._reference_force[k])
            i0 = self._modal_index[k]
            q[i0:i0 + qf.size] = qf
        for conf in (exu.ConfigurationType.Initial, exu.ConfigurationType.Current):
            sd.SetODE2Coordinates(q, configuration=conf)

    # ---------------------------------------------------------------- state
    def _blade_coordinates(self, q, qt):
        """The model's coordinates followed by the equivalent Rxyz beam-node coordinates
        (:func:`node_coordinates_kernel`), the layout ``_idx6`` indexes."""
        n = self._n_coordinates
        nb, nn = self.n_blades, self.blade.n_nodes
        qx = np.empty(n + nb * nn * 6)
        qtx = np.empty(n + nb * nn * 6)
        qx[:n] = q
        qtx[:n] = qt
        node_coordinates_kernel(qx, qtx, n, self._hub_index, self._modal_index, self._U,
                                self._TH, self._base_pos, self._base_rot, self.ref_pos,
                                self.ref_ang)
        return qx, qtx

    def refresh(self, rotor_speed: float | None = None) -> None:
        """Geometric stiffness of the rotor speed (default: the hub's current speed)."""
        omega = self.rotor_speed if rotor_speed is None else float(rotor_speed)
        if omega == self._stiffness_omega:
            return
        K = _matrix(self.exu, self.modes.geometric_stiffness(omega))
        for obj in self._geometric:
            self.mbs.SetObjectParameter(obj, "stiffnessMatrix", K)
        self._stiffness_omega = omega

    def generalized_loads(self, fn: np.ndarray, mn: np.ndarray):
        """Node forces/moments ``[nb, nn, 3]`` (Exudyn frame) -> modal forces ``[nb, nm]``,
        resultant force and moment about the hub node ``[3]`` at the current state."""
        q = np.asarray(self.mbs.systemData.GetODE2Coordinates())
        nb, nm = self.n_blades, self.modes.n_modes
        Q = np.empty((nb, nm))
        F, T = np.empty(3), np.empty(3)
        generalized_loads_kernel(q, self._hub_index, self._modal_index, self._U, self._TH,
                                 self._base_pos, np.ascontiguousarray(fn, dtype=float),
                                 np.ascontiguousarray(mn, dtype=float), Q, F, T)
        return Q, F, T

    def set_node_loads(self, fn: np.ndarray, mn: np.ndarray) -> None:
        """The node loads as generalized forces (:meth:`generalized_loads`) on the modal
        coordinates (the ``forceVector`` of each blade's ``ObjectGenericODE2``) and the hub
        node."""
        Q, F, T = self.generalized_loads(fn, mn)
        Q += self._reference_force
        mbs = self.mbs
        deque(map(mbs.SetObjectParameter, self._geometric, repeat("forceVector"), Q.tolist()),
              maxlen=0)
        mbs.SetLoadParameter(self._hub_force, "loadVector", F.tolist())
        mbs.SetLoadParameter(self._hub_torque, "loadVector", T.tolist())
        self._last_loads = (fn, mn)

    def modal_coordinates(self) -> np.ndarray:
        """``[nb, nm]`` modal coordinates of the blades."""
        q = np.asarray(self.mbs.systemData.GetODE2Coordinates())
        return np.stack([q[i:i + self.modes.n_modes] for i in self._modal_index])

    def energy(self) -> dict:
        raise NotImplementedError("energy diagnostics are the beam model's (structure.model = "
                                  "'beam')")

    def angular_momentum(self) -> float:
        raise NotImplementedError("angular momentum diagnostics are the beam model's")

    def strain_energy(self) -> float:
        raise NotImplementedError("strain energy diagnostics are the beam model's")


def _matrix(exu, A: np.ndarray):
    mc = exu.MatrixContainer()
    mc.SetWithDenseMatrix(np.ascontiguousarray(A, dtype=float), useDenseMatrix=True)
    return mc


@njit(cache=True, nogil=True)
def node_coordinates_kernel(qx, qtx, offset, hub, modal_index, U, TH, base_pos, base_rot, ref_pos,
                            ref_ang):
    """Equivalent beam-node coordinates written into ``qx[offset:]``, ``qtx[offset:]`` (blade,
    node, 6: position minus reference, Rxyz angles minus reference; their rates) from the hub
    node (Rxyz, reference at the origin, unrotated) and the modal coordinates in ``qx``,
    ``qtx``: ``x = p_H + A (X + U q)``, ``R = A exp(TH q) R_base``, ``v = v_H + w_H x A (X + U q)
    + A U q'``, ``w = w_H + A TH q'`` (first order in the deformation rotation); ``X``,
    ``R_base`` the base state (``base_pos``, ``base_rot``: the undeformed ``ref_pos``,
    ``ref_rot`` unless a loaded reference is used), the output relative to ``ref_pos``,
    ``ref_ang``."""
    nb, nn, _, nm = U.shape
    A = np.empty((3, 3))
    E = np.empty((3, 3))
    R0 = np.empty((3, 3))
    R = np.empty((3, 3))
    a, b, c = qx[hub + 3], qx[hub + 4], qx[hub + 5]
    rxyz_matrix_into(a, b, c, A)
    da, db, dc = qtx[hub + 3], qtx[hub + 4], qtx[hub + 5]
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
    wh0 = da + sb * dc
    wh1 = ca * db - sa * cb * dc
    wh2 = sa * db + ca * cb * dc
    out = offset
    u = np.empty(3)
    ud = np.empty(3)
    th = np.empty(3)
    thd = np.empty(3)
    loc = np.empty(3)
    for k in range(nb):
        i0 = modal_index[k]
        for n in range(nn):
            for i in range(3):
                u[i] = ud[i] = th[i] = thd[i] = 0.0
                for j in range(nm):
                    u[i] += U[k, n, i, j] * qx[i0 + j]
                    ud[i] += U[k, n, i, j] * qtx[i0 + j]
                    th[i] += TH[k, n, i, j] * qx[i0 + j]
                    thd[i] += TH[k, n, i, j] * qtx[i0 + j]
            for i in range(3):
                loc[i] = base_pos[k, n, i] + u[i]
            for i in range(3):
                x = qx[hub + i] + A[i, 0] * loc[0] + A[i, 1] * loc[1] + A[i, 2] * loc[2]
                qx[out + i] = x - ref_pos[k, n, i]
            r0 = A[0, 0] * loc[0] + A[0, 1] * loc[1] + A[0, 2] * loc[2]
            r1 = A[1, 0] * loc[0] + A[1, 1] * loc[1] + A[1, 2] * loc[2]
            r2 = A[2, 0] * loc[0] + A[2, 1] * loc[1] + A[2, 2] * loc[2]
            v0 = qtx[hub] + wh1 * r2 - wh2 * r1
            v1 = qtx[hub + 1] + wh2 * r0 - wh0 * r2
            v2 = qtx[hub + 2] + wh0 * r1 - wh1 * r0
            qtx[out] = v0 + A[0, 0] * ud[0] + A[0, 1] * ud[1] + A[0, 2] * ud[2]
            qtx[out + 1] = v1 + A[1, 0] * ud[0] + A[1, 1] * ud[1] + A[1, 2] * ud[2]
            qtx[out + 2] = v2 + A[2, 0] * ud[0] + A[2, 1] * ud[1] + A[2, 2] * ud[2]
            rotvec_matrix_into(th[0], th[1], th[2], E)
            for i in range(3):  # R0 = E R_ref, R = A R0
                for j in range(3):
                    R0[i, j] = E[i, 0] * base_rot[k, n, 0, j] + E[i, 1] * base_rot[k, n, 1, j] \
                        + E[i, 2] * base_rot[k, n, 2, j]
            for i in range(3):
                for j in range(3):
                    R[i, j] = A[i, 0] * R0[0, j] + A[i, 1] * R0[1, j] + A[i, 2] * R0[2, j]
            # Rxyz angles of R = Rx(a) Ry(b) Rz(c)
            na = math.atan2(-R[1, 2], R[2, 2])
            nb_ = math.asin(min(max(R[0, 2], -1.0), 1.0))
            nc = math.atan2(-R[0, 1], R[0, 0])
            qx[out + 3] = na - ref_ang[k, n, 0]
            qx[out + 4] = nb_ - ref_ang[k, n, 1]
            qx[out + 5] = nc - ref_ang[k, n, 2]
            w0 = wh0 + A[0, 0] * thd[0] + A[0, 1] * thd[1] + A[0, 2] * thd[2]
            w1 = wh1 + A[1, 0] * thd[0] + A[1, 1] * thd[1] + A[1, 2] * thd[2]
            w2 = wh2 + A[2, 0] * thd[0] + A[2, 1] * thd[1] + A[2, 2] * thd[2]
            # Rxyz rates from w = e_x a' + Rx(a) e_y b' + Rx(a) Ry(b) e_z c'
            c_a, s_a = math.cos(na), math.sin(na)
            c_b, s_b = math.cos(nb_), math.sin(nb_)
            rc = (-s_a * w1 + c_a * w2) / c_b
            qtx[out + 4] = c_a * w1 + s_a * w2
            qtx[out + 5] = rc
            qtx[out + 3] = w0 - s_b * rc
            out += 6


@njit(cache=True, nogil=True)
def generalized_loads_kernel(q, hub, modal_index, U, TH, base_pos, fn, mn, Q, F, T):
    """Virtual work of node forces ``fn`` and moments ``mn`` ``[nb, nn, 3]`` (Exudyn frame) on
    the modal coordinates, ``Q[k] = sum_n U^T A^T f + TH^T A^T m``, and on the hub node: ``F =
    sum f``, ``T = sum (x - p_H) x f + m`` with the deformed node positions ``x``; filled."""
    nb, nn, _, nm = U.shape
    A = np.empty((3, 3))
    rxyz_matrix_into(q[hub + 3], q[hub + 4], q[hub + 5], A)
    for i in range(3):
        F[i] = 0.0
        T[i] = 0.0
    loc = np.empty(3)
    r = np.empty(3)
    fl = np.empty(3)
    ml = np.empty(3)
    for k in range(nb):
        i0 = modal_index[k]
        for j in range(nm):
            Q[k, j] = 0.0
        for n in range(nn):
            for i in range(3):
                s = 0.0
                for j in range(nm):
                    s += U[k, n, i, j] * q[i0 + j]
                loc[i] = base_pos[k, n, i] + s
            for i in range(3):
                r[i] = A[i, 0] * loc[0] + A[i, 1] * loc[1] + A[i, 2] * loc[2]
                fl[i] = A[0, i] * fn[k, n, 0] + A[1, i] * fn[k, n, 1] + A[2, i] * fn[k, n, 2]
                ml[i] = A[0, i] * mn[k, n, 0] + A[1, i] * mn[k, n, 1] + A[2, i] * mn[k, n, 2]
            f0, f1, f2 = fn[k, n, 0], fn[k, n, 1], fn[k, n, 2]
            F[0] += f0
            F[1] += f1
            F[2] += f2
            T[0] += r[1] * f2 - r[2] * f1 + mn[k, n, 0]
            T[1] += r[2] * f0 - r[0] * f2 + mn[k, n, 1]
            T[2] += r[0] * f1 - r[1] * f0 + mn[k, n, 2]
            for j in range(nm):
                s = 0.0
                for i in range(3):
                    s += U[k, n, i, j] * fl[i] + TH[k, n, i, j] * ml[i]
                Q[k, j] += s


def modal_rotor_frequencies(model: ModalRotorModel, kind: str = "rotor") -> np.ndarray:
    """Undamped frequencies [Hz] of the modal rotor at its current (spinning) state, without
    Coriolis (like :mod:`structures.modal`): Exudyn's linearisation of the FFRF model (its
    inertia terms give the spin softening) at the rotor's speed, ``K phi = w^2 M phi``;
    ``kind = "blade"``: blade 1's modal coordinates with the hub held, ``"rotor"``: the free
    rotor (its rigid rotation dropped)."""
    mbs = model.mbs
    if kind == "blade":
        M, K, _ = (np.asarray(a) for a in mbs.ComputeLinearizedSystem(
            projectIntoConstraintNullspace=False))
        i0, nm = int(model._modal_index[0]), model.modes.n_modes
        sl = slice(i0, i0 + nm)
        M, K = M[sl, sl], K[sl, sl]
    elif kind == "rotor":
        M, K = (np.asarray(a) for a in mbs.ComputeLinearizedSystem(
            projectIntoConstraintNullspace=True)[:2])
    else:
        raise ValueError(f"kind must be 'blade' or 'rotor', got {kind!r}")
    w2 = eigh(0.5 * (K + K.T), M, eigvals_only=True)
    f = np.sqrt(np.abs(w2)) / (2 * math.pi)
    return np.sort(f[f > 0.05]) if kind == "rotor" else np.sort(f)
