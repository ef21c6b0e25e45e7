#!/usr/bin/env python
"""Growth rate of a runaway's vibration along its ramp against the linear damping curve.

    .venv/bin/python scripts/growth_vs_linear.py RUN_DIR STABILITY_DIR [--pattern cyclic]
        [--band 0.2] [--window 10] [--every 5] [--floor 30]

The runaway (``RUN_DIR/run.h5``): tip flap of each blade, its ``--pattern`` part (``cyclic``:
the deviation from the blade mean, the whirls; ``symmetric``: the blade mean), band-passed to
``(1 +- band)`` times the extracted mode's frequency, its 0.5 s envelope
(:func:`aeroelastic.flutter.envelope`), and the local growth rate ``d ln A / dt`` by a linear
fit over ``--window`` seconds, printed every ``--every`` seconds beside the rotor speed. Windows
whose amplitude is below ``--floor`` times the noise floor are marked (there the envelope is the
floor, not the mode).

The linear answer (``STABILITY_DIR/stability.h5``): at each rotor speed, of the modes of that
pattern (``cyclic``: forward or backward share above 0.7; ``symmetric``: symmetric share above
0.7) whose blade-frame frequency lies in the same band, the least damped one's ``sigma =
Re(lambda)``, interpolated linearly in the rotor speed. A whirl pair has one blade-frame
eigenvalue, so either member gives the same ``sigma``.
"""
import argparse
import json
from pathlib import Path

import h5py
import numpy as np
from scipy.signal import butter, sosfiltfilt

from aeroelastic.flutter import blade_pattern, envelope

RPM = 30.0 / np.pi


def linear_sigma(stab: Path, pattern: str, f_lo: float, f_hi: float):
    """(rpm, sigma) of the least damped mode of ``pattern`` in the blade-frame band."""
    rpm, sig = [], []
    with h5py.File(stab / "stability.h5", "r") as f:
        for name in sorted(k for k in f if k.startswith("rpm_")):
            g = f[name]
            fr = g["frequency_rotating_hz"][:]
            share = (g["symmetric_share"][:] if pattern == "symmetric"
                     else np.maximum(g["forward_share"][:], g["backward_share"][:]))
            lam = g["eigenvalue"][:]
            ok = (share > 0.7) & (fr > f_lo) & (fr < f_hi)
            if ok.any():
                rpm.append(float(g.attrs["rpm"]))
                sig.append(float(lam.real[ok].max()))
    return np.array(rpm), np.array(sig)


def local_growth(tc, amp, window):
    """``d ln A / dt`` by least squares over ``window`` seconds centred on each envelope time."""
    la = np.log(np.maximum(amp, 1e-300))
    half = window / 2.0
    out = np.full(tc.size, np.nan)
    for i, t0 in enumerate(tc):
        m = (tc >= t0 - half) & (tc <= t0 + half)
        if m.sum() >= 4:
            out[i] = np.polyfit(tc[m] - t0, la[m], 1)[0]
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("stability", type=Path)
    ap.add_argument("--pattern", default="cyclic", choices=["cyclic", "symmetric"])
    ap.add_argument("--band", type=float, default=0.2)
    ap.add_argument("--window", type=float, default=10.0)
    ap.add_argument("--every", type=float, default=5.0)
    ap.add_argument("--floor", type=float, default=30.0)
    a = ap.parse_args()
    s = json.loads((a.run / "summary.json").read_text())
    with h5py.File(a.run / "run.h5", "r") as f:
        ts = f["timeseries"]
        t, om, flap = ts["time"][:], ts["rotor_speed"][:], ts["tip_flap"][:]
    f0 = s["flutter_frequency_hz"]
    lo, hi = (1 - a.band) * f0, (1 + a.band) * f0
    fs = 1.0 / float(np.median(np.diff(t)))
    y = blade_pattern(flap.reshape(t.size, -1), a.pattern)
    y = sosfiltfilt(butter(4, (lo, hi), btype="band", fs=fs, output="sos"), y, axis=0)
    tc, amp = envelope(t, y)
    keep = (tc > s["startup_window_s"]) & (tc < (s.get("onset_time_s") or np.inf))
    tc, amp = tc[keep], amp[keep]
    floor = float(np.min(amp))
    growth = local_growth(tc, amp, a.window)
    omc = np.interp(tc, t, om)
    r_lin, s_lin = linear_sigma(a.stability, a.pattern, lo, hi)
    print(f"# {a.run}: mode {f0:.3f} Hz (band {lo:.2f}-{hi:.2f}), {a.pattern}, "
          f"onset {s.get('critical_rotor_speed_rpm')} rpm; linear: {a.stability}")
    print("# linear sigma [1/s] at " + ", ".join(f"{r:g}: {v:+.4f}" for r, v in zip(r_lin, s_lin)))
    print("time_s, rpm, amplitude_m, growth_1_s, linear_sigma_1_s, note")
    step = max(1, int(round(a.every / float(np.median(np.diff(tc))))))
    for i in range(0, tc.size, step):
        rpm = omc[i] * RPM
        lin = np.interp(rpm, r_lin, s_lin, left=np.nan, right=np.nan) if r_lin.size else np.nan
        note = "floor" if amp[i] < a.floor * floor else ""
        print(f"{tc[i]:.1f}, {rpm:.3f}, {amp[i]:.3e}, {growth[i]:+.4f}, {lin:+.4f}, {note}")


if __name__ == "__main__":
    main()
