"""The stiffness study by stability analysis (issue 10): zero-crossing speeds per blade and mode.

Reads the case folders of a stability sweep (`aeroelastic sweep
cases/nrel5mw/sweep_stiffness_stability.toml --out DIR`) and prints, per blade (I_p, I_x) and
model, the lowest zero-damping crossing of three mode classes:

- ``cyclic``: a whirl family (label BW/FW/mixed at the crossing) above 2 Hz: the seed's whirl
  flutter mode (on the isotropic rigid-support rotor BW and FW are one blade-frame mode and
  cross together; the ground frequencies differ by 2 Omega, the BW one is given);
- ``symmetric``: a symmetric family (label S) above 2 Hz: the seed's symmetric mode;
- ``edgewise``: the 1st edgewise whirls below 2 Hz (nearly undamped over the whole range).

nw above bem per blade and class, and, with ``--runaway SWEEP_CSV`` (a runaway stiffness sweep's
``sweep.csv``, e.g. ``docs/results/stiffness/sweep.csv``), the runaway onsets beside them.

    python scripts/stability_table.py DIR [--runaway docs/results/stiffness/sweep.csv]
        [--csv table.csv] [--plot stability_stiffness.png]
"""
from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

CLASSES = ("cyclic", "symmetric", "edgewise")
EDGEWISE_BELOW_HZ = 2.0


def mode_class(label: str, frequency_hz: float) -> str:
    if frequency_hz < EDGEWISE_BELOW_HZ:
        return "edgewise"
    return "symmetric" if label.startswith("S ") else "cyclic"


def lowest_crossings(summary: dict) -> dict:
    """Per class: (rpm, label, ground frequency Hz) of the lowest zero crossing, or a note."""
    out: dict = {}
    lo, hi = min(summary["rpm"]), max(summary["rpm"])
    for m in summary["modes"]:
        xs = m.get("zero_crossings_rpm") or []
        if m.get("unstable_at_range_start"):
            f = float(m.get("frequency_at_range_start_hz", math.nan))  # older summaries: none
            c = mode_class(m["label"], f) if math.isfinite(f) else "edgewise"
            out.setdefault(f"{c}_below", (lo, m["label"]))
            continue
        if not xs:
            continue
        f = float(m.get("frequency_at_crossing_hz", math.nan))
        label = m.get("label_at_crossing", m["label"])
        c = mode_class(label, f)
        if c not in out or xs[0] < out[c][0]:
            out[c] = (float(xs[0]), label, f)
    out["range"] = (lo, hi)
    return out


def read_cases(sweep_dir: Path) -> list[dict]:
    rows = []
    for d in sorted((sweep_dir / "cases").iterdir()):
        s, c = d / "summary.json", d / "case.json"
        if not s.is_file() or not c.is_file():
            continue
        case = json.loads(c.read_text())
        summary = json.loads(s.read_text())
        rows.append({"torsion": float(case["structure"]["torsion_stiffness_factor"]),
                     "flap": float(case["structure"]["flap_stiffness_factor"]),
                     "model": case["aero"]["model"], "crossings": lowest_crossings(summary),
                     "failed": summary.get("failed_operating_points", []),
                     "wall_time_s": float(sum(summary.get("wall_time_per_rotor_speed_s", []))),
                     "n_speeds": len(summary["rpm"]),
                     "complete": summary.get("complete", True) is not False})
    return rows


def read_runaway(path: Path) -> dict:
    out = {}
    for r in csv.DictReader(open(path)):
        key = (float(r["structure.torsion_stiffness_factor"]),
               float(r["structure.flap_stiffness_factor"]), r["aero.model"])
        out[key] = float(r["critical_rotor_speed_rpm"])
    return out


def _cell(x) -> str:
    if x is None:
        return "-"
    return f"{x[0]:.2f} ({x[1]}, {x[2]:.2f} Hz)"


def table(rows: list[dict], runaway: dict | None) -> tuple[str, list[dict]]:
    by = {(r["torsion"], r["flap"], r["model"]): r for r in rows}
    blades = sorted({(r["torsion"], r["flap"]) for r in rows})
    head = ["I_p", "I_x"]
    for cls in ("cyclic", "symmetric"):
        head += [f"bem {cls}", f"nw {cls}", f"nw above bem, {cls}"]
    if runaway:
        head += ["runaway onset bem / nw"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    flat = []
    for tp, fx in blades:
        cells = [f"{tp:.0%}", f"{fx:.0%}"]
        rec = {"torsion_stiffness_factor": tp, "flap_stiffness_factor": fx}
        for cls in ("cyclic", "symmetric"):
            vals = {}
            for model in ("bem", "nw"):
                r = by.get((tp, fx, model))
                x = None if r is None else r["crossings"].get(cls)
                below = None if r is None else r["crossings"].get(f"{cls}_below")
                vals[model] = x
                if x is None and below is not None:
                    cells.append(f"below {below[0]:.0f} rpm")
                elif x is None and r is not None:
                    cells.append(f"none in {r['crossings']['range'][0]:.0f}-"
                                 f"{r['crossings']['range'][1]:.0f} rpm")
                else:
                    cells.append(_cell(x))
                rec[f"{model}_{cls}_rpm"] = x[0] if x else ""
                rec[f"{model}_{cls}_label"] = x[1] if x else ""
                rec[f"{model}_{cls}_frequency_hz"] = x[2] if x else ""
            if vals["bem"] and vals["nw"]:
                pct = 100.0 * (vals["nw"][0] / vals["bem"][0] - 1.0)
                cells.append(f"{pct:+.1f} %")
                rec[f"nw_above_bem_{cls}_percent"] = pct
            else:
                cells.append("-")
                rec[f"nw_above_bem_{cls}_percent"] = ""
        if runaway:
            b, n = runaway.get((tp, fx, "bem")), runaway.get((tp, fx, "nw"))
            cells.append(f"{b:.2f} / {n:.2f}" if b and n else "-")
        lines.append("| " + " | ".join(cells) + " |")
        flat.append(rec)
    return "\n".join(lines), flat


def plot(flat: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, cls in zip(axes, ("cyclic", "symmetric")):
        for model, mk in (("bem", "o"), ("nw", "s")):
            for tp, ls in ((0.7, ":"), (1.0, "-"), (1.3, "--")):
                pts = [(r["flap_stiffness_factor"], r[f"{model}_{cls}_rpm"]) for r in flat
                       if r["torsion_stiffness_factor"] == tp and r[f"{model}_{cls}_rpm"] != ""]
                if pts:
                    x, y = zip(*sorted(pts))
                    ax.plot([100 * v for v in x], y, ls, marker=mk,
                            label=f"{model}, I_p {tp:.0%}")
        ax.set_title(f"{cls} mode: zero damping")
        ax.set_xlabel("flapwise stiffness I_x [%]")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("rotor speed [rpm]")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep_dir", type=Path)
    ap.add_argument("--runaway", type=Path, help="a runaway stiffness sweep's sweep.csv")
    ap.add_argument("--csv", type=Path)
    ap.add_argument("--plot", type=Path)
    a = ap.parse_args(argv)
    rows = read_cases(a.sweep_dir)
    if not rows:
        raise SystemExit(f"{a.sweep_dir}: no finished stability cases (cases/*/summary.json)")
    md, flat = table(rows, read_runaway(a.runaway) if a.runaway else None)
    print(md)
    print()
    for r in rows:
        edge = r["crossings"].get("edgewise") or r["crossings"].get("edgewise_below")
        print(f"I_p {r['torsion']:.0%} I_x {r['flap']:.0%} {r['model']}: edgewise {edge}, "
              f"{r['n_speeds']} speeds in {r['wall_time_s']:.0f} s"
              + (f", failed operating points {r['failed']}" if r["failed"] else "")
              + ("" if r["complete"] else " (still running: partial)"))
    total = sum(r["wall_time_s"] for r in rows)
    print(f"sum of case wall times: {total / 60:.1f} min over {len(rows)} cases")
    if a.csv:
        with open(a.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(flat[0]))
            w.writeheader()
            w.writerows(flat)
    if a.plot:
        plot(flat, a.plot)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
