"""The shipped runaway case file and the rejection of bad overrides, naming the key."""
from pathlib import Path

import pytest

from aeroelastic.config import ConfigError, load_case

CASE = Path(__file__).resolve().parent.parent / "cases" / "nrel5mw" / "runaway.toml"


def test_runaway_case_loads_with_the_seed_settings():
    case = load_case(CASE)
    assert case.turbine.htc.is_file()
    assert case.wind.ramp_slope == 0.005  # seed 6.2.1
    s = case.structure
    assert (s.gravity, s.tilt_deg, s.cone_deg, s.pitch_deg) == (False, 0.0, 0.0, 0.0)
    assert case.aero.model in ("bem", "nw")
    assert case.wind.duration() > case.wind.hold_time


def test_fixed_override_names_are_accepted():
    case = load_case(CASE, ["aero.model=bem", "wind.ramp_slope=0.02",
                            "structure.flap_stiffness_factor=0.7",
                            "structure.torsion_stiffness_factor=1.3", "simulation.dt=0.005"])
    assert case.aero.model == "bem" and case.wind.ramp_slope == 0.02
    assert case.structure.flap_stiffness_factor == 0.7
    assert case.structure.torsion_stiffness_factor == 1.3 and case.simulation.dt == 0.005


@pytest.mark.parametrize("override, key", [
    ("simulation.dt=-0.01", "simulation.dt"),
    ("structure.flap_stiffness_factor=0", "structure.flap_stiffness_factor"),
    ("structure.torsion_stiffness_factor=-1", "structure.torsion_stiffness_factor"),
    ("wind.ramp_slope=0", "wind.ramp_slope"),
    ("wind.ramp_slop=0.01", "wind.ramp_slop"),
    ("aero.model=vortex", "aero.model"),
    ("simulation.dt=fast", "simulation.dt"),
    ("turbine.htc=missing.htc", "turbine.htc"),
    ("simulation.newton_relative_tolerance=1.5", "simulation.newton_relative_tolerance"),
    ("simulation.newton_relative_tolerance=0", "simulation.newton_relative_tolerance"),
    ("simulation.predictor_loads=extrapolate", "simulation.predictor_loads"),
])
def test_bad_values_are_rejected_before_anything_runs(override, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_case(CASE, [override])
