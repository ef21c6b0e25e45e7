"""The coupled step of this tree against an older commit, in one process (loaded-machine safe).

``python scripts/bench_coupled_ab.py REV [--batches 16] [--steps 25] [--model nw]``: exports
``aeroelastic/``, ``structures/`` and ``cases/`` of git revision ``REV`` (as packages
``aeroelastic_before``, ``structures_before``; :func:`bench_aero_ab.export`), builds the
runaway case (``cases/nrel5mw/runaway.toml``, as ``aeroelastic bench coupled``) with both
trees, warms both up for 300 steps and times batches of ``--steps`` coupled steps
alternately (the order swapped every batch), so that both see the same machine load; the
same for the driver's per-step records when ``--records`` is given (``RunawayRun._record``
into a ``run.h5`` in a temporary folder). Prints the median and best CPU time per step of each
and the ratio this tree / ``REV``, and the largest relative difference of the tip flap
deflections and the node loads after the run (0 when the change keeps the results to the
bit; round-off otherwise).
"""
from __future__ import annotations

import argparse
import importlib
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_aero_ab import ROOT, export  # noqa: E402

PACKAGES = ("aeroelastic", "structures")


def build(package: str, model: str, records: bool):
    config = importlib.import_module(f"{package}.config")
    turbine = importlib.import_module(f"{package}.turbine")
    case = config.load_case(turbine.case_data_dir() / "runaway.toml", [f"aero.model={model}"])
    if records:
        runaway = importlib.import_module(f"{package}.runaway")
        results = importlib.import_module(f"{package}.results")
        out = Path(tempfile.mkdtemp(prefix=f"ab_{package}_"))
        run = runaway.RunawayRun(case, out, quiet=True)
        writer = results.StreamWriter(out / "run.h5", {}, mode="w")
        return run.rotor, (run, writer)
    coupling = importlib.import_module(f"{package}.coupling")
    return coupling.AeroelasticRotor(case), None


def compare(model: str, batches: int, steps: int, records: bool) -> None:
    runs = {"before": build("aeroelastic_before", model, records),
            "after": build("aeroelastic", model, records)}
    counters = {k: 0 for k in runs}
    for key, (rotor, driver) in runs.items():
        for _ in range(300):
            kin = rotor.step()
            counters[key] += 1
            if driver:
                driver[0]._record(driver[1], counters[key], kin)
    cpu = {k: [] for k in runs}
    for b in range(batches):
        for key in (("before", "after") if b % 2 == 0 else ("after", "before")):
            rotor, driver = runs[key]
            c = time.process_time()
            for _ in range(steps):
                kin = rotor.step()
                counters[key] += 1
                if driver:
                    driver[0]._record(driver[1], counters[key], kin)
            cpu[key].append((time.process_time() - c) / steps * 1e3)
    kin = {k: r.sim.last_kinematics for k, (r, _) in runs.items()}
    flap = {k: r.deflections(kin[k]).flap[:, -1] for k, (r, _) in runs.items()}
    loads = {k: r.model.node_loads[0] for k, (r, _) in runs.items()}
    d_flap = np.max(np.abs(flap["after"] - flap["before"])) / np.max(np.abs(flap["before"]))
    d_load = np.max(np.abs(loads["after"] - loads["before"])) / np.max(np.abs(loads["before"]))
    n = counters["after"]
    print(f"{model}{' + records' if records else ''}: after {n} steps, largest relative "
          f"difference: tip flap {d_flap:.2g}, node forces {d_load:.2g}")
    for key in runs:
        print(f"{model} {key}: CPU median {np.median(cpu[key]):.3f} best {min(cpu[key]):.3f} "
              "ms/step")
    print(f"{model} after / before: CPU {np.median(cpu['after']) / np.median(cpu['before']):.3f} "
          "(medians)", flush=True)
    for rotor, driver in runs.values():
        if driver:
            driver[1].close()
        rotor.close()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("rev", help="git revision to compare with")
    p.add_argument("--batches", type=int, default=16)
    p.add_argument("--steps", type=int, default=25, help="coupled steps per batch")
    p.add_argument("--model", choices=("bem", "nw", "both"), default="both")
    p.add_argument("--records", action="store_true",
                   help="also the runaway driver's records (deflections, HDF5 appends)")
    args = p.parse_args()
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", args.rev], check=True,
                            capture_output=True, text=True).stdout.strip()
    dest = Path(tempfile.gettempdir()) / f"bench_coupled_ab_{commit[:12]}"  # kept: numba's cache
    if not (dest / "structures_before").is_dir():
        dest.mkdir(exist_ok=True)
        export(commit, dest, PACKAGES)
    sys.path.insert(0, str(dest))
    for model in (("bem", "nw") if args.model == "both" else (args.model,)):
        compare(model, args.batches, args.steps, args.records)


if __name__ == "__main__":
    main()
