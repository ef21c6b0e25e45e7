"""The Exudyn rotor: geometry against the HAWC2 htc, kinematics and load API, statics against
beam theory, free-spin conservation, the time-stepping driver."""
import math

import numpy as np
import pytest

from structures.config import SolverOptions, StructureConfig
from structures.htc import read_htc
from structures.rotations import matrix_to_rotvec, rxyz_angular_velocity, rxyz_matrix
from structures.rotor import (HAWC2_TO_GROUND, RotorModel, RotorSimulation,
                              blade_structure_from_htc, build_rotor, rotor_layout_from_htc)

import _structure_synthetic as syn


@pytest.fixture(scope="module")
def nrel():
    return read_htc(syn.NREL_HTC)


def test_rotation_helpers_match_exudyn():
    import exudyn as exu
    from exudyn import itemInterface as ei

    ang = np.array([0.4, -0.3, 1.1])
    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    n = mbs.AddNode(ei.NodeRigidBodyRxyz(referenceCoordinates=[0, 0, 0] + list(ang),
                                         initialVelocities=[0, 0, 0, 0.3, -0.2, 0.5]))
    mbs.AddObject(ei.ObjectRigidBody(nodeNumber=n, mass=1, inertia=[1, 1, 1, 0, 0, 0]))
    mbs.Assemble()
    R = mbs.GetNodeOutput(n, exu.OutputVariableType.RotationMatrix).reshape(3, 3)
    w = mbs.GetNodeOutput(n, exu.OutputVariableType.AngularVelocity)
    np.testing.assert_allclose(rxyz_matrix(ang), R, atol=1e-14)
    np.testing.assert_allclose(rxyz_angular_velocity(ang, np.array([0.3, -0.2, 0.5])), w,
                               atol=1e-14)


def test_reference_geometry_matches_the_htc(nrel):
    """With the htc's 5 deg tilt and 2.5 deg cone, section points and frames at the c2_def
    sections equal HAWC2's (orientation chain of the htc, mapped to the ground frame)."""
    cfg = StructureConfig(n_elements=12, tilt_deg=5.0, cone_deg=2.5, damping=False)
    model = build_rotor(syn.NREL_HTC, cfg, hub="free")
    s = model.blade.geometry.section_s
    kin = model.kinematics(model.stations(s))
    frames = nrel.body_frames()
    c2 = nrel.blade_c2_def()
    F_c2 = model.blade.geometry.c2_frame(s)
    for k in range(3):
        fr = frames[f"blade{k + 1}"]
        p = HAWC2_TO_GROUND @ (fr.origin[:, None] + fr.rotation @ (c2.xyz - c2.xyz[0]).T)
        np.testing.assert_allclose(kin.position[k], p.T, atol=1e-9)
        Rb = HAWC2_TO_GROUND @ fr.rotation
        expect = np.einsum("ij,njl->nil", Rb, F_c2) * np.array([-1.0, 1.0, 1.0])
        np.testing.assert_allclose(kin.frame[k], expect, atol=1e-9)
    np.testing.assert_allclose(kin.shaft_axis, [math.cos(math.radians(5)), 0,
                                                -math.sin(math.radians(5))])


def test_section_frame_twist_and_pitch_signs(nrel):
    """Chord (LE->TE) of blade 1 (up) at the root section with 13.3 deg aero twist and +5 deg
    pitch: the leading edge is turned upwind by twist + pitch (towards feather)."""
    for pitch in (0.0, 5.0):
        model = build_rotor(syn.NREL_HTC, StructureConfig(n_elements=10, pitch_deg=pitch,
                                                          damping=False), hub="free")
        kin = model.kinematics(model.stations(np.array([5.0])))
        chord, normal, span = (kin.frame[0, 0, :, j] for j in range(3))
        # motion of blade 1 (up) is -Y; leading edge = -chord; upwind = -X
        le = -chord
        angle = math.degrees(math.atan2(-le[0], -le[1]))  # towards upwind from the motion
        assert angle == pytest.approx(13.308 + pitch, abs=0.05)
        assert normal[0] > 0.9 and span[2] > 0.99  # suction side downwind, span up
        np.testing.assert_allclose(kin.frame[0, 0].T @ kin.frame[0, 0], np.eye(3), atol=1e-12)


def test_rigid_spin_kinematics(nrel):
    cfg = StructureConfig(n_elements=10, damping=False)
    model = build_rotor(syn.NREL_HTC, cfg, hub="free", rotor_speed_rpm=12.1, prestressed=False)
    st = model.stations(np.linspace(0.0, model.blade.length, 17))
    kin = model.kinematics(st)
    om = 12.1 * math.pi / 30
    w = om * kin.shaft_axis
    np.testing.assert_allclose(kin.velocity, np.cross(w, kin.position - kin.rotor_centre),
                               atol=1e-9)
    np.testing.assert_allclose(kin.angular_velocity, np.broadcast_to(w, kin.position.shape),
                               atol=1e-12)
    assert kin.rotor_speed == pytest.approx(om)
    np.testing.assert_allclose(np.degrees(kin.blade_azimuth), [0.0, -120.0, -240.0])
    # tip radius: hub radius + blade (no cone)
    r = np.linalg.norm(kin.position[:, -1] - kin.rotor_centre, axis=-1)
    np.testing.assert_allclose(r, 1.5 + np.hypot(61.5, 0.1201), rtol=2e-4)


def _sections_numpy(model, st):
    """Independent reference for the compiled section kinematics: the same interpolation with
    the vectorised rotation helpers (node rotations along the geodesic between the nodes)."""
    from structures.rotations import interpolate_rotation

    pos, R, v, w = model.node_state()
    e, xi = st.element, st.xi
    N0, N1 = (1.0 - xi)[None, :, None], xi[None, :, None]
    axis = N0 * pos[:, e] + N1 * pos[:, e + 1]
    omega = N0 * w[:, e] + N1 * w[:, e + 1]
    D = R @ np.swapaxes(model.ref_rot, -1, -2)
    Dm = interpolate_rotation(D[:, e], D[:, e + 1], np.broadcast_to(xi, D[:, e].shape[:2]))
    c2 = axis + (Dm @ (st.ref_c2 - st.ref_axis)[..., None])[..., 0]
    vel = N0 * v[:, e] + N1 * v[:, e + 1] + np.cross(omega, c2 - axis)
    return axis, vel, omega, c2, Dm @ st.ref_frame


def test_compiled_section_kinematics_match_numpy_at_a_deformed_moving_state(nrel):
    cfg = StructureConfig(n_elements=10, damping=False)
    model = build_rotor(syn.NREL_HTC, cfg, hub="free", rotor_speed_rpm=12.1, prestressed=False)
    st = model.stations(np.linspace(0.0, model.blade.length, 23))
    sd = model.mbs.systemData
    rng = np.random.default_rng(3)
    q, qt = np.array(sd.GetODE2Coordinates()), np.array(sd.GetODE2Coordinates_t())
    # large deflections and rotations (up to ~0.3 rad relative between nodes) and rates
    q[model._idx6[..., :3]] += rng.normal(0.0, 0.5, model._idx6[..., :3].shape)
    q[model._idx6[..., 3:]] += rng.normal(0.0, 0.3, model._idx6[..., 3:].shape)
    qt[model._idx6] += rng.normal(0.0, 1.0, model._idx6.shape)
    sd.SetODE2Coordinates(q.tolist())
    sd.SetODE2Coordinates_t(qt.tolist())
    got = model._interp(st)
    ref = _sections_numpy(model, st)
    for a, b in zip(got, ref):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(1.0, float(np.abs(b).max())))
    kin = model.kinematics(st)
    Rg = model.R_ground
    np.testing.assert_allclose(kin.frame, Rg @ ref[4], atol=1e-13)
    np.testing.assert_allclose(kin.velocity, ref[1] @ Rg.T, atol=1e-11)
    assert kin.azimuth == q[model._hub_index + 3] and kin.rotor_speed == qt[model._hub_index + 3]


def test_load_lumping_conserves_force_and_moment(nrel):
    cfg = StructureConfig(n_elements=9, damping=False, tilt_deg=5.0, cone_deg=2.5)
    model = build_rotor(syn.NREL_HTC, cfg, hub="free")
    rng = np.random.default_rng(1)
    s = np.sort(rng.uniform(0, model.blade.length, 23))
    off = np.column_stack([rng.uniform(-1, 1, 23), rng.uniform(-0.2, 0.2, 23)])
    st = model.stations(s, offset=off)
    kin = model.kinematics(st)
    F, M = rng.normal(size=(3, 23, 3)), rng.normal(size=(3, 23, 3))
    fn, mn = model.nodal_loads(st, F, M)
    Rg, c = model.R_ground, kin.rotor_centre
    point = kin.position + np.einsum("knij,nj->kni", kin.frame[..., :2], off)
    w = st.width[None, :, None]
    np.testing.assert_allclose((fn @ Rg.T).sum(axis=(0, 1)), (F * w).sum(axis=(0, 1)))
    x_nodes = model.node_state()[0] @ Rg.T + c
    m_nodes = (np.cross(x_nodes - c, fn @ Rg.T) + mn @ Rg.T).sum(axis=(0, 1))
    m_exp = (np.cross(point - c, F * w) + M * w).sum(axis=(0, 1))
    np.testing.assert_allclose(m_nodes, m_exp, rtol=1e-10)
    assert st.width.sum() == pytest.approx(model.blade.length)


def _static(model):
    from structures.modal import _static_settings

    ss = _static_settings(model.exu)
    model.mbs.SolveStatic(ss)


def test_static_tip_loads_match_timoshenko_beam():
    """Tip force (flap, edge), tip torque and an offset force on a uniform cantilever."""
    P = dict(length=30.0, m=100.0, E=1e10, G=1e9, I_x=0.02, I_y=0.1, I_p=0.01, A=0.05, k=0.5)
    L, EIx, EIy, GJ, kGA = 30.0, 1e10 * 0.02, 1e10 * 0.1, 1e9 * 0.01, 0.5 * 1e9 * 0.05
    blade = syn.uniform_blade(30, **P)
    cases = [  # (force ground, moment ground, offset (chord, normal))
        (np.array([2e3, 0, 0]), np.zeros(3), (0.0, 0.0)),
        (np.array([0, 3e3, 0]), np.zeros(3), (0.0, 0.0)),
        (np.zeros(3), np.array([0, 0, 1e3]), (0.0, 0.0)),
        (np.array([2e3, 0, 0]), np.zeros(3), (0.4, 0.0)),
    ]
    for F, M, off in cases:
        model = RotorModel(blade, syn.config(), syn.layout(), hub="fixed", n_blades=1)
        st = model.stations(np.array([L]), offset=np.array([off]), width=np.array([1.0]))
        model.apply_loads(st, F[None, None], M[None, None])
        _static(model)
        kin = model.kinematics(st)
        d = kin.position[0, 0] - np.array([0, 0, L])
        tol = 1e-3 * np.max(np.abs(d)) + 1e-12  # geometric nonlinearity (9 cm of 30 m)
        rv = matrix_to_rotvec(kin.frame[0, 0] @ st.ref_frame[0, 0].T)
        lever = np.array([0, off[0], 0])  # chord of blade 1 points to +Y (trailing edge)
        Mt = M + np.cross(lever, F)
        assert d[0] == pytest.approx(F[0] * (L ** 3 / (3 * EIx) + L / kGA), rel=2e-3,
                                     abs=tol)
        assert d[1] == pytest.approx(F[1] * (L ** 3 / (3 * EIy) + L / kGA), rel=2e-3, abs=tol)
        assert rv[2] == pytest.approx(Mt[2] * L / GJ, rel=2e-3, abs=1e-12)


def test_prestressed_start_is_in_equilibrium(nrel):
    cfg = StructureConfig(n_elements=12, damping=False)
    out = {}
    for pre in (False, True):
        model = build_rotor(syn.NREL_HTC, cfg, hub="free", rotor_speed_rpm=12.1,
                            prestressed=pre)
        st = model.stations(np.array([model.blade.length]))
        sim = RotorSimulation(model, SolverOptions(dt=0.02))
        r0 = _tip_in_rotor(model, st)
        amp = 0.0
        for t in np.arange(0.1, 2.01, 0.1):
            sim.run(t)
            amp = max(amp, np.max(np.abs(_tip_in_rotor(model, st) - r0)))
        out[pre] = amp
    # 48 mm of start-up vibration without, 0.35 mm with the equilibrium start
    assert out[True] < 1e-3 and out[False] > 30 * out[True]


def _tip_in_rotor(model, st):
    """Tip position in the rotating hub frame (removes the rigid spin)."""
    kin = model.kinematics(st)
    psi = kin.azimuth
    c, s = math.cos(psi), math.sin(psi)
    Rx = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    return (kin.position[:, 0] - kin.rotor_centre) @ model.R_ground @ Rx


def test_constant_torque_accelerates_the_rotor_inertia(nrel):
    cfg = StructureConfig(n_elements=10, damping=False, drivetrain_flexible=False)
    # rotor inertia from the angular momentum of a rigid spin
    spin = build_rotor(syn.NREL_HTC, cfg, hub="free", rotor_speed_rpm=1.0, prestressed=False)
    J = spin.angular_momentum() / (math.pi / 30)
    lay = rotor_layout_from_htc(nrel, cfg)
    assert J > lay.hub_inertia + lay.generator_inertia + 3 * 1.0e7
    model = build_rotor(syn.NREL_HTC, cfg, hub="free")
    s = np.linspace(2.0, 60.0, 30)
    st = model.stations(s)
    kin = model.kinematics(st)
    tang = np.cross(kin.shaft_axis, kin.position - kin.rotor_centre)
    tang /= np.linalg.norm(tang, axis=-1, keepdims=True)
    f = 200.0 * tang  # N/m in the direction of rotation
    torque = np.sum(np.cross(kin.position - kin.rotor_centre, f * st.width[None, :, None])
                    @ kin.shaft_axis)
    sim = RotorSimulation(model, SolverOptions(dt=0.02), st,
                          load_fn=lambda t, k: (200.0 * _tangent(k), None))
    sim.run(1.0)
    assert model.rotor_speed / 1.0 == pytest.approx(torque / J, rel=0.02)


def _tangent(kin):
    t = np.cross(kin.shaft_axis, kin.position - kin.rotor_centre)
    return t / np.linalg.norm(t, axis=-1, keepdims=True)


def test_newton_and_step_coupling_agree_and_callbacks(nrel):
    cfg = StructureConfig(n_elements=8)
    res = {}
    for coupling in ("step", "newton"):
        model = build_rotor(syn.NREL_HTC, cfg, hub="free", rotor_speed_rpm=10.0)
        st = model.stations(np.linspace(1, 61, 12))
        calls, commits = [], []

        def loads(t, kin):
            calls.append(t)
            f = np.zeros(kin.position.shape)
            f[..., 0] = 300.0 - 5.0 * kin.velocity[..., 0]  # thrust with aerodynamic damping
            return f, None

        def on_step(t, kin):
            commits.append(t)
            return t < 0.59

        sim = RotorSimulation(model, SolverOptions(dt=0.02, load_coupling=coupling), st,
                              load_fn=loads, on_step=on_step)
        t_end = sim.run(1.0)
        assert t_end == pytest.approx(0.6) and commits[-1] == pytest.approx(0.6)
        assert len(commits) == 30
        n_calls = len(calls)
        assert (n_calls == 30) if coupling == "step" else (n_calls > 45)
        res[coupling] = model.kinematics(st).position[:, -1, 0] - model.rotor_centre[0]
    # the lag of the explicit coupling is small at this dt
    np.testing.assert_allclose(res["step"], res["newton"], atol=2e-3)
    assert np.all(res["newton"] > 0.05)  # the blades bend downwind


def _damped_thrust_run(predictor, tol, n_steps=40):
    """Rotor with a velocity-dependent thrust (aerodynamic damping), Newton load coupling."""
    model = build_rotor(syn.NREL_HTC, StructureConfig(n_elements=8), hub="free",
                        rotor_speed_rpm=10.0)
    st = model.stations(np.linspace(1, 61, 12))
    calls = []

    def loads(t, kin):
        calls.append(t)
        f = np.zeros(kin.position.shape)
        f[..., 0] = 300.0 - 5.0 * kin.velocity[..., 0]
        f[..., 1] = 20.0 * np.sin(8.0 * t)  # unsteady in-plane load
        return f, None

    opts = SolverOptions(dt=0.02, load_coupling="newton", predictor_loads=predictor,
                         newton_relative_tolerance=tol)
    sim = RotorSimulation(model, opts, st, load_fn=loads, on_step=lambda t, k: None)
    sim.run(n_steps * 0.02)
    kin = model.kinematics(st)
    return kin.position[:, -1] - model.rotor_centre, len(calls) / n_steps, sim.stale_load_steps


def test_predictor_loads_do_not_change_the_converged_step(nrel):
    """Keeping the last step's loads at the Newton predictor changes the path, not the answer:
    with a tight tolerance both choices give the same state; at the default tolerance both
    are within the Newton tolerance of it (tip 60 m from the centre: 1e-6 relative is 6e-5 m),
    the predictor-kept loads with fewer load evaluations per step (measured on the NREL 5 MW
    runaway: 2 instead of 4, and closer to the tight solution, 3.9e-6 instead of 3.0e-5 rad/s)."""
    ref, _, _ = _damped_thrust_run("evaluate", 1e-11)
    tight, _, _ = _damped_thrust_run("previous", 1e-11)
    np.testing.assert_allclose(tight, ref, atol=1e-8)
    prev, calls_prev, stale = _damped_thrust_run("previous", 1e-6)
    ev, calls_ev, _ = _damped_thrust_run("evaluate", 1e-6)
    assert stale == 0  # every step evaluated the loads at its converged state
    assert np.abs(prev - ref).max() < 6e-5 and np.abs(ev - ref).max() < 6e-5
    assert calls_prev < calls_ev


def test_free_spin_conserves_energy_and_momentum_short(nrel):
    # measured: 9e-6 (energy), 4.5e-6 (angular momentum) after 10 s at dt = 0.02
    _conservation(t_end=10.0, tol=2e-5, dt=0.02)


@pytest.mark.slow
def test_free_spin_conserves_energy_and_momentum_100s(nrel):
    """100 s undamped free spin at 12.1 rpm. The drift grows linearly in time and with dt^2:
    dt = 0.01: 3e-5 / 1.6e-5 (energy / angular momentum); dt = 0.02: 1.2e-4 / 6e-5."""
    _conservation(t_end=100.0, tol=1e-4, dt=0.01)


def _conservation(t_end, tol, dt):
    cfg = StructureConfig(n_elements=20, damping=False)
    model = build_rotor(syn.NREL_HTC, cfg, hub="free", rotor_speed_rpm=12.1)
    e0, l0 = model.energy()["total"], model.angular_momentum()
    sim = RotorSimulation(model, SolverOptions(dt=dt))
    sim.run(t_end)
    e1, l1 = model.energy()["total"], model.angular_momentum()
    assert abs(e1 / e0 - 1) < tol and abs(l1 / l0 - 1) < tol
    assert model.rotor_speed == pytest.approx(12.1 * math.pi / 30, rel=1e-3)


def test_model_rejects_bad_setups(nrel):
    cfg = StructureConfig(n_elements=4)
    blade = blade_structure_from_htc(nrel, cfg)
    lay = rotor_layout_from_htc(nrel, cfg)
    with pytest.raises(ValueError, match="hub"):
        RotorModel(blade, cfg, lay, hub="loose")
    with pytest.raises(ValueError, match="fixed hub"):
        RotorModel(blade, cfg, lay, hub="fixed", rotor_speed_rpm=5.0)
    model = RotorModel(blade, cfg, lay)
    with pytest.raises(ValueError, match="span positions"):
        model.stations(np.array([-1.0, 10.0]))
    with pytest.raises(ValueError, match="stations"):
        RotorSimulation(model, load_fn=lambda t, k: None)


@pytest.mark.slow
def test_spinning_rotor_flap_frequency_matches_rotating_frame_modes(nrel):
    """Independent check of the centrifugal stiffening: the symmetric flap vibration of the
    spinning rotor (inertial-frame time integration, Coriolis included) has the frequency of
    the rotating-frame modal analysis."""
    from structures.modal import rotor_modes

    rpm = 12.1
    cfg = StructureConfig(n_elements=20)
    lay = rotor_layout_from_htc(nrel, cfg)
    blade = blade_structure_from_htc(nrel, cfg)
    f_modal = rotor_modes(blade, cfg, lay, rpm=rpm, n_modes=6).by_label(
        "1st flap symmetric").frequency_hz
    model = RotorModel(blade, cfg, lay, hub="free", rotor_speed_rpm=rpm)
    s = np.linspace(1.0, blade.length, 20)
    st = model.stations(np.concatenate([s, [blade.length]]))
    shape = (st.s / blade.length) ** 2
    tip = []

    def loads(t, kin):
        f = np.zeros(kin.position.shape)
        if t < 0.6:
            f[..., 0] = 400.0 * shape[None, :]
        return f, None

    def on_step(t, kin):
        if t > 5.0:
            tip.append((t, _tip_in_rotor(model, st)[:, 0].mean()))

    sim = RotorSimulation(model, SolverOptions(dt=0.02), st, load_fn=loads, on_step=on_step)
    sim.run(35.0)
    t, x = np.array(tip).T
    x = x - x.mean()
    up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    tz = t[up] - x[up] * (t[up + 1] - t[up]) / (x[up + 1] - x[up])
    f_sim = (len(tz) - 1) / (tz[-1] - tz[0])
    assert f_sim == pytest.approx(f_modal, rel=5e-3)
    f0 = rotor_modes(blade, cfg, lay, rpm=0.0, n_modes=6).by_label(
        "1st flap symmetric").frequency_hz
    assert f_sim / f0 - 1 > 0.06  # the stiffening is really there in the time domain


def test_gravity_sag_of_a_horizontal_blade():
    """Blade 1 at azimuth 90 deg (horizontal), gravity on: edgewise sag q L^4 / (8 EI), no
    flapwise deflection."""
    P = dict(length=30.0, m=100.0, E=1e10, G=1e9, I_x=0.02, I_y=0.1, I_p=0.01, A=0.05, k=0.5)
    blade = syn.uniform_blade(30, shear=1e3, **P)
    model = RotorModel(blade, syn.config(gravity=True), syn.layout(), hub="fixed", n_blades=1,
                       azimuth_deg=90.0)
    st = model.stations(np.array([30.0]))
    ref = model.kinematics(st).position[0, 0].copy()
    _static(model)
    d = model.kinematics(st).position[0, 0] - ref
    assert d[2] == pytest.approx(-100.0 * 9.81 * 30.0 ** 4 / (8 * 1e10 * 0.1), rel=3e-3)
    assert abs(d[0]) < 1e-6
