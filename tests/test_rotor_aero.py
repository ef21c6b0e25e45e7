"""The coupled rotor model on a rigid NREL 5 MW rotor: symmetry, limits, checkpoint, BEM vs NW."""
from dataclasses import replace

import numpy as np
import pytest

from aeroelastic.aero.prescribed import PrescribedRotor, constant
from aeroelastic.aero.rotor import RotorAero, RotorAeroOptions
from aeroelastic.results import load_checkpoint, save_checkpoint
from aeroelastic.validation._rotor_runs import RPM, OperatingPoint, nrel5mw_blade, steady_point


@pytest.fixture(scope="module")
def blade():
    return nrel5mw_blade(n_sections=30)


def _march(blade, model, n, dt=0.02, wind=8.0, rpm=9.2, state=None, t0=0.0):
    rot = PrescribedRotor(blade, 3, omega=constant(rpm * RPM), wind_speed=constant(wind))
    m = RotorAero(blade, 3, RotorAeroOptions(model=model))
    if t0:
        rot.advance(t0)
    st = state or m.initial_state(rot.kinematics(t0))
    loads = None
    for i in range(1, n + 1):
        loads, st = m.step(st, rot.kinematics(t0 + i * dt), dt)
    return loads, st


@pytest.mark.parametrize("model", ["bem", "nw"])
def test_uniform_inflow_loads_are_the_same_on_every_blade(blade, model):
    loads, _ = _march(blade, model, 150)
    for name in ("thrust", "tangential_force", "alpha_qs", "w_near_axial", "u_far_axial"):
        v = getattr(loads, name)
        np.testing.assert_allclose(v, np.broadcast_to(v[0], v.shape), rtol=1e-9, atol=1e-9)


def test_no_wind_no_rotation_gives_no_load(blade):
    loads, _ = _march(blade, "nw", 20, wind=1e-9, rpm=0.0)
    assert np.max(np.abs(loads.force)) < 1e-6


def test_near_wake_induction_grows_towards_the_tip_and_coupling_factor_in_bounds(blade):
    loads, _ = _march(blade, "nw", 500)
    w = loads.w_near_axial[0]
    assert w[-1] > 3.0 * np.median(w)  # tip vortex
    assert 0.5 <= loads.coupling_factor[0] <= 1.0
    assert loads.iterations >= 1


def test_checkpointed_state_continues_identically(blade, tmp_path):
    loads_a, st = _march(blade, "nw", 100)
    save_checkpoint(tmp_path / "aero.h5", {"aero": st})
    back = load_checkpoint(tmp_path / "aero.h5")["aero"]
    la, _ = _march(blade, "nw", 20, state=st, t0=2.0)
    lb, _ = _march(blade, "nw", 20, state=back, t0=2.0)
    np.testing.assert_array_equal(la.force, lb.force)


def test_steady_power_and_thrust_of_nw_match_bem_at_8ms(blade):
    op = OperatingPoint(8.0, 9.2, 0.0)
    bem = steady_point(blade, "bem", op, t_end=80.0)
    nw = steady_point(blade, "nw", op, t_end=80.0)
    assert abs(nw.power_w / bem.power_w - 1.0) < 0.025
    assert abs(nw.thrust_n / bem.thrust_n - 1.0) < 0.025
    # the NREL 5 MW at 8 m/s: about 2 MW aerodynamic power, 0.4 MN thrust
    assert 1.7e6 < bem.power_w < 2.3e6 and 3.4e5 < bem.thrust_n < 4.6e5


def test_compiled_sum_of_the_operating_point_equals_numpys_to_the_bit():
    """The relaxation update compares the operating point with a threshold: its sums must
    round as numpy's (pairwise) summation, for every size a rotor can have."""
    from aeroelastic.aero.rotor import pairwise_sum

    rng = np.random.default_rng(7)
    for n in list(range(1, 400)) * 3 + [1000, 5000, 20011]:
        x = rng.standard_normal(n) * 10.0 ** rng.uniform(-3, 3) + rng.uniform(-1, 1)
        assert pairwise_sum(x, 0, n) == np.sum(x)
        assert pairwise_sum(x, 1, n - 1) == np.sum(x[1:])


def test_fast_record_is_the_frozen_dataclass_of_its_fields():
    import dataclasses

    from aeroelastic.aero.kinematics import SectionLoads
    from aeroelastic.aero.records import record

    values = [np.full((1, 2), float(i)) for i in range(len(dataclasses.fields(SectionLoads)))]
    fast, slow = record(SectionLoads, *values), SectionLoads(*values)
    for f in dataclasses.fields(SectionLoads):
        assert getattr(fast, f.name) is getattr(slow, f.name)
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.lift = None
    assert dataclasses.replace(fast, iterations=3).iterations == 3
    with pytest.raises(ValueError):  # every field, in order
        record(SectionLoads, *values[:-1])
