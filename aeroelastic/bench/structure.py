"""``aeroelastic bench structure``: wall time per step of the Exudyn rotor.

NREL 5 MW, three blades of 20 elements, free hub spinning at 12.1 rpm (started in its
centrifugal equilibrium), structural damping on, dt = 0.02 s, and a Python load update every
step (section kinematics at 40 stations, a load callback returning per-length forces and
moments, consistent lumping to the nodes, Exudyn load parameters set). Reported:
``structure_step_ms`` (median over ``--repeat`` runs, one ``RotorSimulation.run``), the same
driven one step per call (``structure_step_ms_per_call``), loads every Newton iteration
(``structure_step_ms_newton``), without structural damping (``structure_step_ms_undamped``,
the damper connectors cost ~0.5 ms), the Python share (kinematics + loads) per update, Newton
iterations and Jacobian updates per step, and the solver settings. ``--set structure.KEY=VALUE``
changes the model (e.g. ``structure.model=modal``).
"""
from __future__ import annotations

import time

import numpy as np

from aeroelastic.registry import benchmarks

N_STEPS = 250
N_STATIONS = 40


def structure_overrides(overrides) -> dict:
    """``--set structure.KEY=VALUE`` items -> the ``[structure]`` table (other keys: error)."""
    from aeroelastic.configio import ConfigError, apply_overrides

    table = apply_overrides({}, list(overrides or []))
    other = sorted(set(table) - {"structure"})
    if other:
        raise ConfigError(f"bench structure: only structure.* keys can be set, got {other}")
    return table.get("structure", {})


def _setup(coupling: str, n_elements: int = 20, dt: float = 0.02, damping: bool = True,
           structure: dict | None = None):
    from structures.config import SolverOptions, StructureConfig
    from structures.rotor import RotorSimulation, build_rotor
    from aeroelastic.turbine import default_htc

    cfg = StructureConfig.from_dict({"n_elements": n_elements, **(structure or {}),
                                     "damping": damping})
    model = build_rotor(default_htc(), cfg, hub="free", rotor_speed_rpm=12.1)
    s = np.linspace(0.5, model.blade.length - 0.2, N_STATIONS)
    st = model.stations(s, offset=np.column_stack([-0.5 * np.ones(N_STATIONS),
                                                   np.zeros(N_STATIONS)]))
    nb = model.n_blades

    def loads(t, kin):
        # a state-dependent load (damping-like, small) so every update does real work
        f = -10.0 * (kin.velocity - kin.velocity.mean(axis=1, keepdims=True))
        return f, np.zeros((nb, N_STATIONS, 3))

    opts = SolverOptions(dt=dt, load_coupling=coupling)
    sim = RotorSimulation(model, opts, st, load_fn=loads)
    return model, st, sim, opts


def _time_run(coupling: str, per_call: bool = False, damping: bool = True,
              structure: dict | None = None) -> tuple[float, float, float]:
    model, st, sim, opts = _setup(coupling, damping=damping, structure=structure)
    sim.run(5 * opts.dt)  # warm-up
    n0, j0, t0s = sim.newton_iterations, sim.jacobian_updates, sim.steps
    tic = time.perf_counter()
    if per_call:
        for _ in range(N_STEPS):
            sim.step()
    else:
        sim.run(sim.time + N_STEPS * opts.dt)
    el = time.perf_counter() - tic
    steps = sim.steps - t0s
    return (1e3 * el / steps, (sim.newton_iterations - n0) / steps,
            (sim.jacobian_updates - j0) / steps)


@benchmarks.register("structure")
def run(args) -> dict:
    repeat = max(1, int(getattr(args, "repeat", 3)))
    table = structure_overrides(getattr(args, "set", None))
    res = [_time_run("step", structure=table) for _ in range(repeat)]
    ms = [r[0] for r in res]
    half = max(1, repeat // 2)
    per_call = [_time_run("step", per_call=True, structure=table)[0] for _ in range(half)]
    newton = [_time_run("newton", structure=table)[0] for _ in range(half)]
    undamped = [_time_run("step", damping=False, structure=table)[0] for _ in range(half)]
    model, st, sim, opts = _setup("step", structure=table)
    f = np.zeros((model.n_blades, N_STATIONS, 3))
    n = 200
    tic = time.perf_counter()
    for _ in range(n):
        kin = model.kinematics(st)
        model.apply_loads(st, f, f, kin)
    py_ms = 1e3 * (time.perf_counter() - tic) / n
    return {
        "structure_step_ms": float(np.median(ms)),
        "structure_step_ms_samples": ms,
        "structure_step_ms_per_call": float(np.median(per_call)),
        "structure_step_ms_newton": float(np.median(newton)),
        "structure_step_ms_undamped": float(np.median(undamped)),
        "python_load_update_ms": py_ms,
        "newton_iterations_per_step": float(np.median([r[1] for r in res])),
        "jacobian_updates_per_step": float(np.median([r[2] for r in res])),
        "dt": opts.dt,
        "n_elements_per_blade": model.blade.n_nodes - 1,
        "structure_model": model.config.model,
        "overrides": list(getattr(args, "set", None) or []),
        "n_stations": N_STATIONS,
        "solver": (f"Exudyn generalized-alpha, spectral radius {opts.spectral_radius}, "
                   f"modified Newton, Jacobian update per step, rel. tol "
                   f"{opts.newton_relative_tolerance:g}, EigenSparse, 1 thread"),
    }
