#!/usr/bin/env python
"""Fig. 6.4 table from a turbulence sweep folder: two flutter speeds per case.

    .venv/bin/python scripts/turbulence_table.py SWEEP_DIR [--csv out.csv]

Per finished case (``cases/*/summary.json``): the sweep's critical speed (the onset rule of the
case, ``sustained_drop`` in ``sweep_turbulence.toml``), and the rotor speed when the blade-1 flap
tip amplitude first reached 0.1 m (the mode-fit time of paper IV 3.2, ``mode_time_s``): a
second measure that needs no rotor speed drop, so it also exists for runs that blew up while the
rotor was still speeding up. Then per model and intensity the mean, min and max over the seeds.
Markdown on stdout.
"""
import argparse
import csv
import json
import math
from collections import defaultdict
from pathlib import Path

import h5py
import numpy as np


def case_rows(sweep_dir: Path) -> list[dict]:
    rows = []
    for d in sorted((sweep_dir / "cases").iterdir()):
        if not (d / "summary.json").is_file():
            continue
        s = json.loads((d / "summary.json").read_text())
        turb = s["case"]["wind"].get("turbulence", {})
        at_mode = math.nan
        if s.get("mode_time_s") is not None:
            with h5py.File(d / "run.h5", "r") as f:
                t, om = f["timeseries/time"][:], f["timeseries/rotor_speed"][:]
            at_mode = float(np.interp(s["mode_time_s"], t, om)) * 30.0 / math.pi
        crit = s.get("critical_rotor_speed_rpm")
        rows.append({"model": s["aero_model"], "intensity_pct": 100.0 * turb.get("intensity", 0.0),
                     "seed": turb.get("seed"), "status": s["status"],
                     "critical_rpm": math.nan if crit is None else crit,
                     "rpm_at_0.1m": at_mode, "mode": s.get("mode_type") or "-",
                     "frequency_hz": s.get("flutter_frequency_hz") or math.nan})
    return rows


def _stats(vals):
    v = [x for x in vals if not math.isnan(x)]
    return (np.mean(v), min(v), max(v), len(v)) if v else (math.nan, math.nan, math.nan, 0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("sweep_dir", type=Path)
    ap.add_argument("--csv", type=Path)
    a = ap.parse_args()
    rows = case_rows(a.sweep_dir)
    print("| model | TI [%] | seed | status | critical [rpm] | at 0.1 m [rpm] | mode, Hz |")
    print("|---|---|---|---|---|---|---|")
    for r in sorted(rows, key=lambda r: (r["model"], r["intensity_pct"], r["seed"])):
        print(f"| {r['model']} | {r['intensity_pct']:g} | {r['seed']} | {r['status']} | "
              f"{r['critical_rpm']:.2f} | {r['rpm_at_0.1m']:.2f} | {r['mode']}, "
              f"{r['frequency_hz']:.2f} |")
    groups = defaultdict(list)
    for r in rows:
        groups[(r["model"], r["intensity_pct"])].append(r)
    print("\n| model | TI [%] | seeds | critical mean (min-max) [rpm] | at 0.1 m mean (min-max) [rpm] |")
    print("|---|---|---|---|---|")
    for (model, ti), sub in sorted(groups.items()):
        c, a01 = _stats([r["critical_rpm"] for r in sub]), _stats([r["rpm_at_0.1m"] for r in sub])
        print(f"| {model} | {ti:g} | {len(sub)} | {c[0]:.2f} ({c[1]:.2f}-{c[2]:.2f}), n={c[3]} | "
              f"{a01[0]:.2f} ({a01[1]:.2f}-{a01[2]:.2f}), n={a01[3]} |")
    if a.csv:
        with open(a.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)


if __name__ == "__main__":
    main()
