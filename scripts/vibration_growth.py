#!/usr/bin/env python
"""How the vibration of a runaway run builds up before its onset (the rotor speed drop).

    .venv/bin/python scripts/vibration_growth.py RUN_DIR [RUN_DIR ...]

Fits ``a cos(2 pi f t - phi)`` (f: the run's flutter frequency) plus a quadratic trend in 1 s
windows of the blade-1 flap tip deflection from 70 s on, takes the growth rate
``sigma = d ln a / dt`` over 10 s, and prints the rotor speed where sigma last crosses zero
(a rough zero-damping speed: the windows lag a fast ramp), the amplitude there (the numerical
noise the vibration grows from) and sigma at the onset. The onset needs ``ln(0.1 m / a)``
e-foldings after the zero-damping speed; the faster the ramp, the more the rotor speeds up
meanwhile.
"""
import json
import sys

import h5py
import numpy as np

from aeroelastic.flutter import fit_fixed_frequency

for d in sys.argv[1:]:
    s = json.load(open(f"{d}/summary.json"))
    f0 = s["flutter_frequency_hz"] or 3.1
    with h5py.File(f"{d}/run.h5", "r") as f:
        g = f["timeseries"]; t = g["time"][:]; w = g["rotor_speed"][:]; y = g["tip_flap"][:, 0]
    to = s["onset_time_s"]
    ts, amps, ws = [], [], []
    for a in np.arange(70.0, to - 1.0, 1.0):
        sel = (t >= a) & (t < a + 1.0)
        tt, yy = t[sel], y[sel]
        p = np.polyfit(tt - tt.mean(), yy, 2)
        r = yy - np.polyval(p, tt - tt.mean())
        amp, _, _ = fit_fixed_frequency(tt, r[:, None], f0)
        ts.append(a + 0.5); amps.append(float(amp[0])); ws.append(float(np.mean(w[sel])))
    ts, la, ws = np.array(ts), np.log(np.array(amps)), np.array(ws)
    # growth rate over 10 s windows
    sig = np.array([np.polyfit(ts[i:i+10], la[i:i+10], 1)[0] for i in range(len(ts) - 10)])
    wm = np.array([ws[i:i+10].mean() for i in range(len(ts) - 10)])
    # zero crossing of sigma (last negative -> positive)
    k = np.flatnonzero((sig[:-1] <= 0) & (sig[1:] > 0))
    w0 = float(np.interp(0.0, sig[k[-1]:k[-1]+2], wm[k[-1]:k[-1]+2])) if k.size else float("nan")
    print(f"{d.split('/')[-1]:40s} onset omega {s['critical_rotor_speed_rad_s']:.4f}  zero-damping omega {w0:.4f}  "
          f"amp at zero-damping {np.exp(np.interp(w0, ws, la)):.1e} m, sigma at onset {sig[-1]:.3f} 1/s")
