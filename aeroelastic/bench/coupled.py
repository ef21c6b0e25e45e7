"""``aeroelastic bench coupled``: wall time per simulated second of the coupled runaway case.

The baseline case (``cases/nrel5mw/runaway.toml``) is run for a warm-up (start-up transient,
many Newton iterations) and then timed over ``--seconds`` simulated seconds, once with ``bem``
and once with ``nw``, with the runaway driver's per-step records (``RunawayRun._record``:
deflections, the time series, distributions and wind streamed to a ``run.h5`` in a temporary
folder) timed apart: ``realtime_factor`` counts the coupled steps only,
``realtime_factor_with_records`` both. ``per_step_us`` says where a step's wall time goes:

- ``structure``: Exudyn's solver (the step minus the Python callbacks it calls);
- ``section_kinematics``: the stations' kinematics from the beam nodes (ground frame);
- ``aero_points``: the 3/4-chord points, their velocity, pitch rate and wind;
- ``aero``: the aerodynamic model's step;
- ``load_lumping``: the station loads to consistent node loads;
- ``set_loads``: the node loads set in Exudyn (one ``SetLoadParameter`` per load);
- ``newton_python``: the rest of the callbacks (Newton residual and end-of-step callbacks,
  the load function's own Python, the aero state commit);
- ``driver_python``: ``AeroelasticRotor.step`` outside Exudyn's ``SolveSteps``;
- ``records``: the driver's records (deflections, buffered time series), including the HDF5
  writes that fall in the timed window (every 10 s of wall time).
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

from aeroelastic.registry import benchmarks

PARTS = ("structure", "section_kinematics", "aero_points", "aero", "load_lumping", "set_loads",
         "newton_python", "driver_python", "records")


def measure(model: str, seconds: float = 10.0, warmup: float = 5.0, overrides=()) -> dict:
    from aeroelastic.config import load_case
    from aeroelastic.results import StreamWriter
    from aeroelastic.runaway import RunawayRun
    from aeroelastic.turbine import case_data_dir
    from structures.simulation import empty_timing

    case = load_case(case_data_dir() / "runaway.toml", [f"aero.model={model}", *overrides])
    with tempfile.TemporaryDirectory() as tmp:
        driver = RunawayRun(case, Path(tmp), quiet=True)
        rotor = driver.rotor
        writer = StreamWriter(Path(tmp) / "run.h5", driver._metadata())
        dt = case.simulation.dt
        n_warm = int(round(warmup / dt))
        n = int(round(seconds / dt))
        for step in range(1, n_warm + 1):
            driver._record(writer, step, rotor.step())
        writer.flush()
        rotor.timing = {"aero": 0.0, "aero_points": 0.0}
        rotor.sim.timing = empty_timing()
        calls0 = rotor.aero_calls
        newton0 = rotor.sim.newton_iterations
        solver0 = rotor.sim.wall_time
        stepping = records = 0.0
        cpu0 = time.process_time()
        for step in range(n_warm + 1, n_warm + n + 1):
            t0 = time.perf_counter()
            kin = rotor.step()
            t1 = time.perf_counter()
            driver._record(writer, step, kin)
            t2 = time.perf_counter()
            stepping += t1 - t0
            records += t2 - t1
        cpu = time.process_time() - cpu0
        writer.close()
        rotor.close()
    sim, own = rotor.sim.timing, rotor.timing
    solver = rotor.sim.wall_time - solver0
    parts = {
        "structure": solver - sim["callbacks"],
        "section_kinematics": sim["kinematics"],
        "aero_points": own["aero_points"],
        "aero": own["aero"],
        "load_lumping": sim["lumping"],
        "set_loads": sim["set_loads"],
        "newton_python": sim["callbacks"] - sim["kinematics"] - own["aero_points"] - own["aero"]
        - sim["lumping"] - sim["set_loads"],
        "driver_python": stepping - solver,
        "records": records,
    }
    coupling = sum(parts[k] for k in PARTS[1:] if k not in ("aero", "records"))
    newton = (rotor.sim.newton_iterations - newton0) / n
    aero_calls = rotor.aero_calls - calls0
    return {
        "wall_per_simulated_s": stepping / seconds,
        "realtime_factor": seconds / stepping,
        "realtime_factor_with_records": seconds / (stepping + records),
        "cpu_over_wall": cpu / (stepping + records),
        "share_aero": parts["aero"] / stepping,
        "share_coupling": coupling / stepping,
        "share_structure": parts["structure"] / stepping,
        "per_step_us": {k: 1e6 * v / n for k, v in parts.items()},
        "aero_calls_per_step": aero_calls / n,
        "newton_iterations_per_step": newton,
        "aero_us_per_call": 1e6 * parts["aero"] / max(aero_calls, 1),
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
