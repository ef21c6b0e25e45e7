"""The component-mode rotor (``structure.model = "modal"``) against the beam model it is reduced
from: rotating frequencies, damping, loads (virtual work, resultants), kinematics, symmetry,
equilibrium start, exact restart, configuration errors."""
import math

import numpy as np
import pytest

from structures.config import SolverOptions, StructureConfig
from structures.htc import read_htc
from structures.modal import blade_modes, rotor_modes
from structures.modal_rotor import (ModalRotorModel, component_modes, modal_rotor_frequencies,
                                    section_points)
from structures.rotor import (RotorSimulation, blade_structure_from_htc, build_rotor,
                              rotor_layout_from_htc)

import _structure_synthetic as syn

#: modes compared: all blade / rotor modes below this frequency
F_MAX_HZ = 8.0


@pytest.fixture(scope="module")
def nrel():
    htc = read_htc(syn.NREL_HTC)
    cfg = StructureConfig(model="modal")
    layout = rotor_layout_from_htc(htc, cfg)
    blade = blade_structure_from_htc(htc, cfg)
    return cfg, layout, blade, component_modes(blade, cfg, layout)


@pytest.mark.parametrize("rpm", [0.0, 12.1, 20.0])
def test_rotating_frequencies_match_the_beam_model(nrel, rpm):
    """Blade (hub held) and free-rotor frequencies below 8 Hz within 1 % of the beam model's
    rotating-frame modes: the FFRF spin terms plus the Omega^2-scaled geometric stiffness
    reproduce the beam's centrifugal stiffening at, below and above the reference speed."""
    cfg, layout, blade, md = nrel
    model = ModalRotorModel(blade, cfg, layout, hub="free", rotor_speed_rpm=rpm, modes=md)
    beam_blade = np.array([m.frequency_hz for m in blade_modes(
        blade, cfg, layout, rpm=rpm, n_modes=md.n_modes, with_damping=False).modes])
    beam_rotor = np.array([m.frequency_hz for m in rotor_modes(
        blade, cfg, layout, rpm=rpm, n_modes=40, with_damping=False).modes
        if m.frequency_hz > 0.05])
    f_blade = modal_rotor_frequencies(model, "blade")
    f_rotor = modal_rotor_frequencies(model, "rotor")
    nb_ = int(np.sum(beam_blade < F_MAX_HZ))
    nr = int(np.sum(beam_rotor < F_MAX_HZ))
    assert nb_ >= 8 and nr >= 24  # flap 1-3, edge 1-2, torsion ... on three blades
    np.testing.assert_allclose(f_blade[:nb_], beam_blade[:nb_], rtol=0.01)
    np.testing.assert_allclose(f_rotor[:nr], beam_rotor[:nr], rtol=0.01)
    # centrifugal stiffening is there: 1st flap +8 % at 12.1 rpm (structures/NOTES.md)
    if rpm:
        assert f_blade[0] > 1.05 * modal_rotor_frequencies(ModalRotorModel(
            blade, cfg, layout, hub="free", modes=md), "blade")[0]


def test_geometric_stiffness_follows_the_rotor_speed(nrel):
    """``refresh`` sets the Omega^2 geometric stiffness in the running model: at a 12.1 rpm
    spin with the stiffness of 20 rpm the reduced problem is ``K_0 + K_G(20) - S(12.1)``."""
    cfg, layout, blade, md = nrel
    model = ModalRotorModel(blade, cfg, layout, hub="free", rotor_speed_rpm=12.1, modes=md)
    om = 12.1 * math.pi / 30
    model.refresh(rotor_speed=20.0 * math.pi / 30)
    K = md.stiffness(20.0 * math.pi / 30) - om ** 2 * model._spin_softening[0]
    from scipy.linalg import eigh
    f_expected = np.sqrt(eigh(K, model.mbs.ComputeLinearizedSystem()[0][
        model._modal_index[0]:model._modal_index[0] + md.n_modes,
        model._modal_index[0]:model._modal_index[0] + md.n_modes], eigvals_only=True)) / (2 * math.pi)
    np.testing.assert_allclose(modal_rotor_frequencies(model, "blade"), f_expected, rtol=1e-6)
    model.refresh()
    f12 = modal_rotor_frequencies(model, "blade")
    assert f12[0] < f_expected[0] - 0.02


def test_section_points_reproduce_each_lumped_section(nrel):
    """The four point masses of every node: non-negative, with the node's mass, first moment
    (cg offset) and inertia tensor about the node."""
    _, _, blade, _ = nrel
    pts, mass = section_points(blade)
    assert np.all(mass >= 0)
    np.testing.assert_allclose(mass.sum(1), blade.mass, rtol=1e-12)
    np.testing.assert_allclose(np.einsum("np,npi->ni", mass, pts), blade.mass[:, None] * blade.cg,
                               atol=1e-9 * blade.mass.max())
    r2 = np.einsum("npi,npi->np", pts, pts)
    J = np.einsum("np,npij->nij", mass, r2[..., None, None] * np.eye(3)
                  - np.einsum("npi,npj->npij", pts, pts))
    np.testing.assert_allclose(J, np.stack([np.diag(j) for j in blade.inertia]),
                               atol=1e-9 * blade.inertia.max())


def test_damping_ratios_match_the_beam_model(nrel):
    """Projected damping matrix: 1st flap and 1st edge damping ratios (0.49 % / 0.45 %) of
    the beam's damper connectors within 2 %."""
    cfg, layout, blade, md = nrel
    beam = blade_modes(blade, cfg, layout, n_modes=4, with_damping=True)
    model = ModalRotorModel(blade, cfg, layout, hub="free", modes=md)
    M, K, D = (np.asarray(a) for a in model.mbs.ComputeLinearizedSystem(
        projectIntoConstraintNullspace=False))
    i0, nm = int(model._modal_index[0]), md.n_modes
    sl = slice(i0, i0 + nm)
    A = np.block([[np.zeros((nm, nm)), np.eye(nm)],
                  [-np.linalg.solve(M[sl, sl], K[sl, sl]), -np.linalg.solve(M[sl, sl], D[sl, sl])]])
    lam = np.linalg.eigvals(A)
    lam = lam[np.imag(lam) > 0]
    for label in ("1st flap", "1st edge"):
        mode = beam.by_label(label)
        k = np.argmin(np.abs(np.abs(lam) - 2 * math.pi * mode.frequency_hz))
        zeta = -np.real(lam[k]) / np.abs(lam[k])
        assert zeta == pytest.approx(mode.damping_ratio, rel=0.02)
    assert 0.0045 < beam.by_label("1st flap").damping_ratio < 0.0052


def _uniform_load_setup(nrel, azimuth_deg=0.0):
    cfg, layout, blade, md = nrel
    model = ModalRotorModel(blade, cfg, layout, hub="free", modes=md, azimuth_deg=azimuth_deg)
    s = np.linspace(0.0, blade.length, 31)
    st = model.stations(s, offset=np.column_stack([np.full(31, -0.6), np.full(31, 0.1)]))
    return cfg, layout, blade, md, model, st


def test_uniform_load_resultants_and_static_deflection_match_the_beam(nrel):
    """A uniform flapwise load with a chordwise offset on all three blades: the hub force and
    moment of the generalized forces equal the resultant of the distributed load about the
    rotor centre (the beam's root reactions summed); the static modal deflection of blade 1
    equals the beam's linear static tip deflection within the truncation (1 %)."""
    cfg, layout, blade, md, model, st = _uniform_load_setup(nrel)
    kin = model.kinematics(st)
    F = np.zeros(kin.position.shape)
    F[..., 0] = 1000.0  # downwind, N/m
    F[..., 1] = 200.0
    M = np.zeros_like(F)
    M[..., 2] = 50.0
    fn, mn = model.nodal_loads(st, F, M, kin)
    Q, F_hub, T_hub = model.generalized_loads(fn, mn)
    Rg, c = model.R_ground, kin.rotor_centre
    point = kin.position + np.einsum("knij,nj->kni", kin.frame[..., :2], st.offset)
    w = st.width[None, :, None]
    np.testing.assert_allclose(Rg @ F_hub, (F * w).sum(axis=(0, 1)), rtol=1e-12)
    np.testing.assert_allclose(Rg @ T_hub, (np.cross(point - c, F * w) + M * w).sum(axis=(0, 1)),
                               rtol=1e-10, atol=1e-6)
    # beam: clamped blade 1, linear static response to the same node loads
    from structures.rotor import RotorModel
    from structures.modal import linearise
    beam = RotorModel(blade, StructureConfig(), layout, hub="fixed", n_blades=1)
    Mb, Kb, _, N = linearise(beam)
    f_full = np.zeros(N.shape[1])
    idx = beam._idx6[0]
    from structures.rotations import rxyz_angular_velocity
    G = np.stack([rxyz_angular_velocity(beam.ref_ang[0], np.broadcast_to(e, (blade.n_nodes, 3)))
                  for e in np.eye(3)], axis=-1)  # node angular velocity per Rxyz rate
    f_full[idx[:, :3]] = fn[0]
    f_full[idx[:, 3:]] = np.einsum("nij,ni->nj", G, mn[0])
    y = np.linalg.solve(Kb, N @ f_full)
    tip_beam = (N.T @ y)[idx[-1, :3]]
    qf = np.linalg.solve(md.stiffness(0.0), Q[0])
    tip_modal = model._U[0, -1] @ qf
    np.testing.assert_allclose(tip_modal, tip_beam, rtol=0.01, atol=0.01 * np.abs(tip_beam).max())
    assert abs(tip_beam[0]) > 0.1  # a real deflection (downwind)


def test_blades_stay_symmetric_and_start_in_equilibrium(nrel):
    """Spinning at 12.1 rpm, same per-blade loads in the blade frames: the three blades' modal
    coordinates stay equal, blade k's sections are blade 1's turned by -k 120 deg about the
    shaft; without loads the equilibrium start holds (tip still to 1e-6 m)."""
    cfg, layout, blade, md = nrel
    model = ModalRotorModel(blade, cfg, layout, hub="free", rotor_speed_rpm=12.1, modes=md)
    st = model.stations(np.linspace(1.0, blade.length, 12))
    q0 = model.modal_coordinates().copy()
    sim = RotorSimulation(model, SolverOptions(dt=0.02))
    sim.run(0.5)
    drift = np.abs(model._U[0] @ (model.modal_coordinates()[0] - q0[0])).max()
    assert drift < 1e-6 and np.abs(q0).max() > 0
    assert sim.newton_iterations <= 30  # one per step

    def loads(t, kin):  # along the chord normal and the chord, blade by blade
        f = 300.0 * kin.frame[..., 1] + 80.0 * kin.frame[..., 0]
        return f * (1.0 + 0.5 * math.sin(4.0 * t)), None
    sim = RotorSimulation(model, SolverOptions(dt=0.02, load_coupling="newton"), st, loads)
    sim.run(sim.time + 1.0)
    qf = model.modal_coordinates()
    assert np.abs(qf[0] - q0[0]).max() > 1e-3
    np.testing.assert_allclose(qf[1:], np.broadcast_to(qf[0], qf[1:].shape), rtol=1e-9,
                               atol=1e-9 * np.abs(qf).max())
    kin = model.kinematics(st)
    rel = (kin.position - kin.rotor_centre) @ model.R_ground
    for k in (1, 2):
        a = -k * 2 * math.pi / 3
        Rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
        np.testing.assert_allclose(rel[k], rel[0] @ Rx.T, atol=1e-9)


def test_undeformed_kinematics_equal_the_beam_model(nrel):
    """At rest, and spinning rigidly, the stations of the modal model are the beam model's."""
    cfg, layout, blade, md = nrel
    beam = build_rotor(syn.NREL_HTC, StructureConfig(tilt_deg=5.0), hub="free")
    model = ModalRotorModel(blade, StructureConfig(model="modal", tilt_deg=5.0), layout,
                            hub="free", modes=md)
    s = np.linspace(0.0, blade.length, 9)
    kb, km = beam.kinematics(beam.stations(s)), model.kinematics(model.stations(s))
    for name in ("position", "frame", "velocity", "angular_velocity", "axis_position"):
        np.testing.assert_allclose(getattr(km, name), getattr(kb, name), atol=1e-12)
    spin = ModalRotorModel(blade, cfg, layout, hub="free", rotor_speed_rpm=10.0, modes=md,
                           prestressed=False)
    k = spin.kinematics(spin.stations(s))
    w = 10.0 * math.pi / 30 * spin.shaft_axis
    np.testing.assert_allclose(k.velocity, np.cross(w, k.position - k.rotor_centre), atol=1e-12)
    np.testing.assert_allclose(k.angular_velocity, np.broadcast_to(w, k.angular_velocity.shape),
                               atol=1e-12)


def test_restart_continues_the_run(nrel):
    """The integrator state (with the modal coordinates and the node loads) restarts a run to
    round-off."""
    cfg, layout, blade, md = nrel
    runs = []
    for restart in (False, True):
        model = ModalRotorModel(blade, cfg, layout, hub="free", rotor_speed_rpm=12.1, modes=md)
        st = model.stations(np.linspace(1.0, blade.length, 10))

        def loads(t, kin):
            return 400.0 * (1.0 + 0.3 * math.sin(5.0 * t)) * kin.frame[..., 1], None
        opts = SolverOptions(dt=0.02, load_coupling="newton")
        sim = RotorSimulation(model, opts, st, loads)
        sim.run(0.4)
        if restart:
            state = sim.integrator_state()
            sim = RotorSimulation(model, opts, st, loads)
            sim.restart(state)
        sim.run(0.8)
        runs.append(np.asarray(model.mbs.systemData.GetODE2Coordinates()))
    np.testing.assert_allclose(runs[1], runs[0], rtol=0, atol=1e-10 * np.abs(runs[0]).max())


def test_bad_model_names_and_unsupported_setups_are_config_errors():
    with pytest.raises(ValueError, match="structure.model must be 'beam' or 'modal'"):
        StructureConfig(model="foo")
    with pytest.raises(ValueError, match="structure.n_modes"):
        StructureConfig(model="modal", n_modes=0)
    with pytest.raises(ValueError, match="structure.modal_reference"):
        StructureConfig(model="modal", modal_reference="deflected")
    with pytest.raises(ValueError, match="support = 'rigid'"):
        StructureConfig(model="modal", support="turbine")
    from aeroelastic.config import load_case
    from aeroelastic.stability.linear import check_isotropic
    quick = syn.NREL_HTC.parent / "runaway_quick.toml"
    with pytest.raises(ValueError, match="structure.model"):
        load_case(quick, ["structure.model=foo"])
    with pytest.raises(ValueError, match="stability: structure.model = 'modal' is not supported"):
        check_isotropic(load_case(quick, ["structure.model=modal"]))


def test_spinning_rotor_flap_frequency_in_the_time_domain(nrel):
    """The modal rotor spinning at 12.1 rpm (time integration: the FFRF's Coriolis and spin
    terms, the geometric stiffness set from the hub speed): its symmetric flap vibration has the
    beam's rotating-frame 1st flap symmetric frequency within 0.5 %, 6 % above standstill."""
    cfg, layout, blade, md = nrel
    beam = rotor_modes(blade, StructureConfig(), layout, rpm=12.1, n_modes=6)
    f_beam = beam.by_label("1st flap symmetric").frequency_hz
    model = ModalRotorModel(blade, cfg, layout, hub="free", rotor_speed_rpm=12.1, modes=md)
    st = model.stations(np.linspace(1.0, blade.length, 21))
    shape = (st.s / blade.length) ** 2
    tip = []

    def loads(t, kin):
        f = np.zeros(kin.position.shape)
        if t < 0.6:
            f[..., 0] = 400.0 * shape[None, :]
        return f, None

    def on_step(t, kin):
        if t > 5.0:
            d = kin.position[:, -1] - kin.rotor_centre
            tip.append((t, float(np.mean(d @ kin.shaft_axis))))

    sim = RotorSimulation(model, SolverOptions(dt=0.02), st, load_fn=loads, on_step=on_step)
    sim.run(35.0)
    t, x = np.array(tip).T
    x = x - x.mean()
    up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    tz = t[up] - x[up] * (t[up + 1] - t[up]) / (x[up + 1] - x[up])
    f_sim = (len(tz) - 1) / (tz[-1] - tz[0])
    assert f_sim == pytest.approx(f_beam, rel=5e-3)
    f0 = rotor_modes(blade, StructureConfig(), layout, rpm=0.0, n_modes=6).by_label(
        "1st flap symmetric").frequency_hz
    assert f_sim / f0 - 1 > 0.06
