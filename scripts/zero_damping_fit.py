#!/usr/bin/env python
"""Refit a finished runaway's zero-damping rotor speed from its run folder (issue 10 item 6).

    .venv/bin/python scripts/zero_damping_fit.py RUN_DIR [RUN_DIR ...] [--band 0.2] [--floor 300]

Reads ``run.h5`` (time, rotor speed, tip flap) and ``summary.json`` (start-up window, the
extracted mode's frequency) and prints the fit of :func:`aeroelastic.flutter.zero_damping_speed`
with and without the band-pass around the mode, beside the run's onset, then the band-passed fit
of the symmetric (blade-mean) and the cyclic part of the tip flap, each up to the onset.
"""
import argparse
import json
import math
from pathlib import Path

import h5py

from aeroelastic.flutter import zero_damping_speed


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--band", type=float, default=0.2)
    ap.add_argument("--floor", type=float, default=300.0)
    a = ap.parse_args()
    print("run, onset_rpm, mode_hz, zero_damping_rpm (band-passed), r2, amplitude range, "
          "zero_damping_rpm (unfiltered), r2")
    for run in a.runs:
        s = json.loads((run / "summary.json").read_text())
        with h5py.File(run / "run.h5", "r") as f:
            ts = f["timeseries"]
            t, om, flap = ts["time"][:], ts["rotor_speed"][:], ts["tip_flap"][:]
        freq = s.get("flutter_frequency_hz")
        fits = [zero_damping_speed(t, om, flap, s["startup_window_s"], mode_frequency=mf,
                                   band=a.band, floor_factor=a.floor) for mf in (freq, None)]
        cols = [str(run), f"{s.get('critical_rotor_speed_rpm') or math.nan:.3f}", f"{freq or math.nan:.3f}"]
        for i, g in enumerate(fits):
            if g is None:
                cols += ["none", ""] + ([""] if i == 0 else [])
                continue
            cols += [f"{g.zero_damping_speed * 30 / math.pi:.3f}", f"{g.r_squared:.3f}"]
            if i == 0:
                cols.append(f"{g.amplitude_range[0]:.1e}-{g.amplitude_range[1]:.1e} m")
        print(", ".join(cols))
        for pattern in ("symmetric", "cyclic"):
            g = zero_damping_speed(t, om, flap, s["startup_window_s"], mode_frequency=freq,
                                   band=a.band, floor_factor=a.floor, pattern=pattern,
                                   end_time=s.get("onset_time_s"))
            print(f"    {pattern}: " + ("none" if g is None else
                  f"{g.zero_damping_speed * 30 / math.pi:.3f} rpm, r2 {g.r_squared:.3f}, "
                  f"{g.amplitude_range[0]:.1e}-{g.amplitude_range[1]:.1e} m, "
                  f"t {g.t_range[0]:.0f}-{g.t_range[1]:.0f} s"))


if __name__ == "__main__":
    main()
