"""``aeroelastic bench coupled``: wall time per simulated second of the coupled runaway case.

The baseline case (``cases/nrel5mw/runaway.toml``) is run for a warm-up (start-up transient,
many Newton iterations) and then timed over ``--seconds`` simulated seconds, once with ``bem``
and once with ``nw``. The time is split into aero (the aerodynamic model's step), coupling
(aero points, section kinematics from the beam nodes, load lumping: the Python side) and
structure (the rest: Exudyn's solver).
"""
from __future__ import annotations

import time

from aeroelastic.registry import benchmarks


def measure(model: str, seconds: float = 10.0, warmup: float = 5.0, overrides=()) -> dict:
    from aeroelastic.config import load_case
    from aeroelastic.coupling import AeroelasticRotor
    from aeroelastic.turbine import case_data_dir

    case = load_case(case_data_dir() / "runaway.toml", [f"aero.model={model}", *overrides])
    rotor = AeroelasticRotor(case)
    n_warm = int(round(warmup / case.simulation.dt))
    n = int(round(seconds / case.simulation.dt))
    for _ in range(n_warm):
        rotor.step()
    rotor.timing = {"aero": 0.0, "coupling": 0.0}
    rotor.sim.timing = {"kinematics": 0.0, "loads": 0.0}
    calls0 = rotor.aero_calls
    newton0 = rotor.sim.newton_iterations
    t0 = time.perf_counter()
    for _ in range(n):
        rotor.step()
    wall = time.perf_counter() - t0
    aero = rotor.timing["aero"]
    # coupling: aero points from the sections, section kinematics from the beam nodes, loads
    # lumped to the nodes and set in Exudyn; structure: the rest (Exudyn's solver)
    coupling = rotor.timing["coupling"] + rotor.sim.timing["kinematics"] + rotor.sim.timing["loads"]
    newton = (rotor.sim.newton_iterations - newton0) / n
    rotor.close()
    return {
        "wall_per_simulated_s": wall / seconds,
        "realtime_factor": seconds / wall,
        "share_aero": aero / wall,
        "share_coupling": coupling / wall,
        "share_structure": 1.0 - (aero + coupling) / wall,
        "aero_calls_per_step": (rotor.aero_calls - calls0) / n,
        "newton_iterations_per_step": newton,
        "aero_us_per_call": 1e6 * aero / max(rotor.aero_calls - calls0, 1),
        "dt_s": case.simulation.dt,
        "coupling_scheme": case.simulation.coupling,
    }


@benchmarks.register("coupled")
def run(args) -> dict:
    seconds = float(getattr(args, "seconds", None) or 10.0)
    overrides = list(getattr(args, "set", None) or [])
    bem = measure("bem", seconds, overrides=overrides)
    nw = measure("nw", seconds, overrides=overrides)
    return {
        "realtime_factor_bem": bem["realtime_factor"],
        "realtime_factor_nw": nw["realtime_factor"],
        "nw_extra_wall_time_pct": 100.0 * (nw["wall_per_simulated_s"] / bem["wall_per_simulated_s"] - 1.0),
        "bem": bem,
        "nw": nw,
        "simulated_seconds_timed": seconds,
        "overrides": overrides,
    }
