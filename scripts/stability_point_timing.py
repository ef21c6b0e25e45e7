"""Wall and CPU time of one stability point and its parts, cold and continued.

``PYTHONPATH=TREE python scripts/stability_point_timing.py bem|nw RPM1 RPM2 LABEL``: the
baseline case (``cases/nrel5mw/runaway.toml``) on one BLAS thread; the numba kernels are
compiled (or loaded from the cache) on a small rotor first. Prints one JSON line after the cold
point at RPM1 (what ``aeroelastic bench stability`` times: build, torque balance, blocks,
eigen-solution) and one after the point at RPM2 continued from it (the next point of a
curve), each part as ``[wall, cpu]`` seconds. CPU time is the comparable figure on a loaded
machine: run two trees back to back (``PYTHONPATH`` of each).
"""
import json, sys, time
import numpy as np
from threadpoolctl import threadpool_limits
from aeroelastic.config import load_case
from aeroelastic.turbine import case_data_dir
from aeroelastic.stability.linear import CoupledStep, Linearizer, coupled_blocks
from aeroelastic.stability.modes import eigen_modes
from aeroelastic.stability.operating_point import find_operating_point
model, rpm1, rpm2, label = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
case = load_case(case_data_dir() / "runaway.toml", [f"aero.model={model}"])
clk = lambda: (time.perf_counter(), time.process_time())
out = {"label": label, "model": model}
with threadpool_limits(limits=1):
    # compile (or load) every numba kernel first, on a small rotor of the same model
    small = load_case(case_data_dir() / "runaway.toml", [f"aero.model={model}", "structure.n_elements=4", "aero.n_sections=6"])
    w = CoupledStep(small, rpm1, 6.0)
    s0 = w.initial_state(); ch0 = Linearizer(w).chart(s0); x0 = np.zeros(ch0.size); x0[3] = 1e-6
    ch0.local(w.step(ch0.state(x0))); w.close()
    t0 = clk()
    step = CoupledStep(case, rpm1, 1.0)
    lz = Linearizer(step)
    t1 = clk()
    op, sj = find_operating_point(step, rpm1, linearizer=lz)
    t2 = clk()
    n0 = step.counts["coupled"]
    lin = coupled_blocks(lz, op.state)
    t3 = clk()
    modes, _ = eigen_modes(lin)
    t4 = clk()
    d = lambda a, b: [round(b[0] - a[0], 1), round(b[1] - a[1], 1)]
    out["cold"] = {"operating_point_s[wall,cpu]": d(t1, t4), "build": d(t0, t1), "torque_balance": d(t1, t2),
                   "blocks": d(t2, t3), "eigen": d(t3, t4), "coupled_steps_blocks": step.counts["coupled"] - n0,
                   "coupled_steps_op": op.coupled_steps, "modes": len(modes), "wind": op.wind,
                   "eigen_info": {k: (v["shifts"], v["krylov"]) for k, v in getattr(lin, "eigen_info", {}).items()}}
    print(json.dumps(out), flush=True)
    t5 = clk()
    op2, _ = find_operating_point(step, rpm2, start=op.state, wind0=op.wind, linearizer=lz, lin=sj)
    t6 = clk()
    n0 = step.counts["coupled"]
    lin2 = coupled_blocks(lz, op2.state)
    t7 = clk()
    modes2, _ = eigen_modes(lin2)
    t8 = clk()
    out["continued"] = {"point_s[wall,cpu]": d(t5, t8), "torque_balance": d(t5, t6), "blocks": d(t6, t7),
                        "eigen": d(t7, t8), "coupled_steps_blocks": step.counts["coupled"] - n0,
                        "coupled_steps_op": op2.coupled_steps, "modes": len(modes2), "wind": op2.wind,
                        "eigen_info": {k: (v["shifts"], v["krylov"]) for k, v in getattr(lin2, "eigen_info", {}).items()}}
    step.close()
print(json.dumps(out), flush=True)
