#!/usr/bin/env python
"""Fig. 6.4 table from a turbulence sweep folder: two flutter speeds per case.

    .venv/bin/python scripts/turbulence_table.py SWEEP_DIR [--csv out.csv] [--plot out.png]
        [--reference MODEL=RPM ...]

Per finished case (``cases/*/summary.json``):
- ``critical``: the sweep's critical speed (the case's onset rule, ``sustained_drop`` in
  ``sweep_turbulence.toml``: the peak 2 s block mean of the rotor speed once a block is 1 %
  below it); none when the solution blew up before the rotor slowed by 1 %;
- ``peak``: the highest 2 s block mean of the rotor speed after the start-up window over the
  whole run: the same number where the onset rule fired (the run stops 5 s later), and the
  speed the flutter vibration had reached when a run blew up (a flutter run: the blade-1 flap
  tip amplitude past 0.1 m, the mode fitted). The Fig. 6.4 measure, defined for every run;
- ``at 0.1 m``: the rotor speed when the flap tip amplitude first reached 0.1 m (the mode-fit
  time, paper IV 3.2): meaningless at high intensities, where the turbulent flap response
  itself passes 0.1 m (its mode frequency then is the rotor's, ~0.2 Hz).
Then per model and intensity the mean, min and max of ``peak`` over the seeds. Markdown on stdout.
"""
import argparse
import csv
import json
import math
from collections import defaultdict
from pathlib import Path

import h5py
import numpy as np

from aeroelastic.flutter import SustainedDropDetector


def case_rows(sweep_dir: Path) -> list[dict]:
    rows = []
    for d in sorted((sweep_dir / "cases").iterdir()):
        if not (d / "summary.json").is_file():
            continue
        s = json.loads((d / "summary.json").read_text())
        turb = s["case"]["wind"].get("turbulence", {})
        with h5py.File(d / "run.h5", "r") as f:
            t, om = f["timeseries/time"][:], f["timeseries/rotor_speed"][:] * 30.0 / math.pi
        at_mode = math.nan
        if s.get("mode_time_s") is not None:
            at_mode = float(np.interp(s["mode_time_s"], t, om))
        peak = peak_block_mean(t, om, s["startup_window_s"], s["case"]["simulation"].get(
            "onset_window", 2.0))
        crit = s.get("critical_rotor_speed_rpm")
        rows.append({"model": s["aero_model"], "intensity_pct": 100.0 * turb.get("intensity", 0.0),
                     "seed": turb.get("seed"), "status": s["status"],
                     "critical_rpm": math.nan if crit is None else crit, "peak_rpm": peak,
                     "rpm_at_0.1m": at_mode, "mode": s.get("mode_type") or "-",
                     "frequency_hz": s.get("flutter_frequency_hz") or math.nan})
    return rows


def peak_block_mean(t, om, startup: float, window: float) -> float:
    """Highest mean of the rotor speed over the ``window`` s blocks after ``startup``: the
    blocks of the onset rule itself (:class:`aeroelastic.flutter.SustainedDropDetector`, its
    drop threshold never reached)."""
    det = SustainedDropDetector(startup, window, drop=1.0)
    for ti, wi in zip(t, om):
        det.update(float(ti), float(wi))
    return det.peak


def _stats(vals):
    v = [x for x in vals if not math.isnan(x)]
    return (np.mean(v), min(v), max(v), len(v)) if v else (math.nan, math.nan, math.nan, 0)


def plot(groups, references, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    colors = {"bem": "C0", "nw": "C1"}
    for model in sorted({m for m, _ in groups}):
        tis = sorted(ti for m, ti in groups if m == model)
        for ti in tis:
            vals = [r["peak_rpm"] for r in groups[(model, ti)]]
            ax.plot([ti] * len(vals), vals, "o", color=colors.get(model), alpha=0.5, ms=4)
        means = [_stats([r["peak_rpm"] for r in groups[(model, ti)]])[0] for ti in tis]
        ax.plot(tis, means, "-", color=colors.get(model), label=f"{model}: mean over seeds")
    for ref in references:
        model, rpm = ref.split("=")
        ax.axhline(float(rpm), ls="--", color=colors.get(model, "k"), lw=1,
                   label=f"{model}: stability zero damping {float(rpm):.2f} rpm")
    ax.set(xlabel="turbulence intensity [%]", ylabel="flutter rotor speed [rpm]",
           title="Flutter speed vs turbulence (cf. thesis Fig. 6.4)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("sweep_dir", type=Path)
    ap.add_argument("--csv", type=Path)
    ap.add_argument("--plot", type=Path)
    ap.add_argument("--reference", action="append", default=[],
                    help="MODEL=RPM: a zero-damping speed of the stability analysis, drawn dashed")
    a = ap.parse_args()
    rows = case_rows(a.sweep_dir)
    print("| model | TI [%] | seed | status | critical [rpm] | peak [rpm] | at 0.1 m [rpm] | mode, Hz |")
    print("|---|---|---|---|---|---|---|---|")
    for r in sorted(rows, key=lambda r: (r["model"], r["intensity_pct"], r["seed"])):
        print(f"| {r['model']} | {r['intensity_pct']:g} | {r['seed']} | {r['status']} | "
              f"{r['critical_rpm']:.2f} | {r['peak_rpm']:.2f} | {r['rpm_at_0.1m']:.2f} | {r['mode']}, "
              f"{r['frequency_hz']:.2f} |")
    groups = defaultdict(list)
    for r in rows:
        groups[(r["model"], r["intensity_pct"])].append(r)
    print("\n| model | TI [%] | seeds | peak: mean (min-max) [rpm] | vs 0 % |")
    print("|---|---|---|---|---|")
    base = {m: _stats([r["peak_rpm"] for r in sub])[0] for (m, ti), sub in groups.items() if ti == 0}
    for (model, ti), sub in sorted(groups.items()):
        p = _stats([r["peak_rpm"] for r in sub])
        rel = 100.0 * (p[0] / base[model] - 1.0) if model in base else math.nan
        print(f"| {model} | {ti:g} | {p[3]} | {p[0]:.2f} ({p[1]:.2f}-{p[2]:.2f}) | {rel:+.1f} % |")
    if a.plot:
        plot(groups, a.reference, a.plot)
    if a.csv:
        with open(a.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)


if __name__ == "__main__":
    main()
