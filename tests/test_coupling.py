"""The coupled Exudyn rotor + aero model: directions of the physics, symmetry, load transfer."""
import numpy as np
import pytest

from aeroelastic.config import load_case
from aeroelastic.coupling import AeroelasticRotor
from aeroelastic.turbine import case_data_dir

SMALL = ["aero.n_sections=12", "structure.n_elements=8", "simulation.dt=0.02",
         "simulation.coupling=prestep", "wind.hold_time=1.0", "wind.end_time=5.0"]


def _rotor(*extra):
    return AeroelasticRotor(load_case(case_data_dir() / "runaway.toml", SMALL + list(extra)))


@pytest.fixture(scope="module")
def spun():
    """A slow rotor in a strong wind: 1 s of coupled simulation."""
    rotor = _rotor("simulation.initial_rpm=6.0", "wind.start_speed=10.0")
    omega0 = rotor.model.rotor_speed
    kin = None
    for _ in range(50):
        kin = rotor.step()
    yield rotor, kin, omega0
    rotor.close()


def test_wind_accelerates_a_slow_rotor_and_bends_the_blades_downwind(spun):
    rotor, kin, omega0 = spun
    assert kin.rotor_speed > omega0 * 1.001  # positive aerodynamic torque at low tip speed ratio
    d = rotor.deflections(kin)
    assert np.all(d.flap[:, -1] > 0.3)  # thrust pushes the tips downwind (ground +X)
    assert np.all(np.abs(d.flap[:, 0]) < 0.05 * np.abs(d.flap[:, -1]))  # clamped root


def test_uniform_wind_gives_the_same_response_on_every_blade(spun):
    rotor, kin, _ = spun
    d = rotor.deflections(kin)
    for a in (d.flap, d.edge, d.torsion, rotor.last_loads.thrust):
        np.testing.assert_allclose(a, np.broadcast_to(a[0], a.shape), rtol=1e-6, atol=1e-6)


def test_aero_points_are_at_three_quarter_chord_and_move_with_the_rotor(spun):
    rotor, kin, _ = spun
    skin = rotor.section_kinematics(rotor.time, kin)
    arm = skin.position - kin.position
    np.testing.assert_allclose(np.linalg.norm(arm, axis=-1),
                               np.broadcast_to(0.25 * rotor.blade.chord, arm.shape[:2]), rtol=1e-9)
    # velocity of a rigidly rotating point: omega x r (deformation rates are small here)
    rel = skin.position - kin.rotor_centre
    v_rigid = kin.rotor_speed * np.cross(kin.shaft_axis, rel)
    err = np.linalg.norm(skin.velocity - v_rigid, axis=-1) / np.linalg.norm(v_rigid, axis=-1)
    assert np.median(err) < 0.1


def test_lumped_loads_keep_total_force_and_moment(spun):
    rotor, kin, _ = spun
    loads = rotor.last_loads
    fn, mn = rotor.model.nodal_loads(rotor.stations, loads.force, loads.moment)
    rg = rotor.model.R_ground
    total = np.sum(loads.force * rotor.stations.width[None, :, None], axis=(0, 1))
    np.testing.assert_allclose(np.sum(fn, axis=(0, 1)) @ rg.T, total, rtol=1e-9, atol=1e-6)


def test_looser_newton_tolerance_takes_fewer_iterations_for_nearly_the_same_state():
    """simulation.newton_relative_tolerance reaches Exudyn: fewer Newton iterations per step,
    a state within a small fraction of the tight solution's change."""
    runs = {}
    for tol in (1e-6, 1e-3):
        rotor = _rotor("simulation.coupling=newton", f"simulation.newton_relative_tolerance={tol}",
                       "simulation.initial_rpm=6.0", "wind.start_speed=10.0")
        omega0 = rotor.model.rotor_speed
        for _ in range(25):
            kin = rotor.step()
        runs[tol] = (rotor.sim.newton_iterations, kin.rotor_speed - omega0,
                     rotor.deflections(kin).flap[:, -1])
        rotor.close()
    (n_tight, dw_tight, flap_tight), (n_loose, dw_loose, flap_loose) = runs[1e-6], runs[1e-3]
    assert n_loose < n_tight
    assert dw_loose == pytest.approx(dw_tight, rel=0.02)
    np.testing.assert_allclose(flap_loose, flap_tight, rtol=0.02)
