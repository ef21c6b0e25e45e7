"""``aeroelastic bench stability``: one stability operating point, timed.

The baseline case (``cases/nrel5mw/runaway.toml``, ``--set`` applies) at 18 rpm with ``bem``:
``operating_point_s`` is the whole point (torque balance, Jacobian, eigen-analysis) from a
cold start; its parts are reported beside it, with the counts of structure-only steps, aero
evaluations and coupled steps. One BLAS thread. ``method``: the analysis' (``dense``: the
blade-pattern blocks column by column; ``matrix-free``: ARPACK on coupled-step products).
"""
from __future__ import annotations

import time

from aeroelastic.registry import benchmarks


def measure(model: str = "bem", rpm: float = 18.0, overrides=(), method: str = "dense") -> dict:
    from threadpoolctl import threadpool_limits

    from aeroelastic.config import load_case
    from aeroelastic.stability.harmonic import matrix_free_modes
    from aeroelastic.stability.linear import CoupledStep, Linearizer, coupled_blocks
    from aeroelastic.stability.modes import eigen_modes
    from aeroelastic.stability.operating_point import find_operating_point
    from aeroelastic.turbine import case_data_dir

    case = load_case(case_data_dir() / "runaway.toml", [f"aero.model={model}", *overrides])
    with threadpool_limits(limits=1):
        t0 = time.perf_counter()
        step = CoupledStep(case, rpm, 1.0)
        lz = Linearizer(step)
        t1 = time.perf_counter()
        op, _ = find_operating_point(step, rpm, linearizer=lz)
        t2 = time.perf_counter()
        n0 = step.counts["coupled"]
        if method == "dense":
            lin = coupled_blocks(lz, op.state)
            t3 = time.perf_counter()
            modes, _ = eigen_modes(lin)
        else:
            modes, _, lin = matrix_free_modes(step, lz, op.state)
            t3 = time.perf_counter()
        t4 = time.perf_counter()
        n_lin = step.counts["coupled"] - n0
        step.close()
    return {"operating_point_s": t4 - t0, "build_s": t1 - t0, "torque_balance_s": t2 - t1,
            "jacobian_s": t3 - t2, "eigen_s": t4 - t3, "n_states": int(lin.chart.size),
            "newton_iterations": op.iterations, "jacobians_in_torque_balance": op.jacobians,
            "coupled_steps_in_torque_balance": op.coupled_steps,
            "coupled_steps_in_linearisation": n_lin, "method": method,
            "modes": len(modes), "wind_speed_m_s": op.wind, "aero_model": case.aero.model,
            "rpm": rpm}


@benchmarks.register("stability")
def run(args) -> dict:
    overrides = list(getattr(args, "set", None) or [])
    return measure(getattr(args, "aero", None) or "bem", overrides=overrides,
                   method=getattr(args, "method", None) or "dense")
