#!/usr/bin/env python
"""Decay of a mode after the disturbance pulse, in a run below the critical speed.

    .venv/bin/python scripts/pulse_decay.py CASE.toml --mode-frequency 3.1 [--set KEY=VALUE ...]
        [--pattern whirl] [--amplitude 2000] [--start 40] [--window 8] [--margin 5] [--json out.json]

Runs the coupled rotor at the case's wind (held: ``wind.hold_time`` should cover the run), with
the ``[simulation.disturbance]`` pulse at ``--start``; then band-passes the flap tip deflections
(``--band``: 0.75-1.25 x the mode frequency by default), takes the pattern's component (collective: the blade mean;
blade1 / whirl: blade 1 minus the blade mean) and fits ``A exp(sigma t) cos(2 pi f t - phi)``
over ``--window`` seconds from ``--delay`` (0.5) s after the pulse. Prints the frequency, ``sigma`` [1/s], the
damping ratio and the logarithmic decrement, to compare with the stability analysis' damping of
that mode at the same rotor speed (``aeroelastic stability``). With ``--at-rpm R`` the run
starts settled at the stability analysis' operating point of R rpm (the wind of its torque
balance, held), so the rotor speed stays put during the fit instead of still accelerating;
``--at-wind V``: the same at the torque balance of the wind V (the rotor speed found from
``simulation.initial_rpm``, continued up: where a cold start at the speed itself fails).

``--frame ground`` (the whole turbine, ``--set structure.support=turbine``): the fit is of the
cosine multi-blade coordinate ``a_c`` of the tip flap (:func:`structures.multiblade.
coleman_transform` at the blades' azimuths), band-passed around ``--mode-frequency`` taken as
the ground-frame frequency. On the turbine a whirl pair has two blade-frame eigenvalues of
nearly the same blade-frame frequency (BW 2.80 + 0.33 Hz, FW 3.47 - 0.33 Hz at 20 rpm), whose
beat spoils a blade-frame fit; in the ground frame they lie 0.67 Hz apart and the band-pass
keeps one (the stability analysis' ground-frame eigenvalue, ``lambda`` without a frame shift).
"""
import argparse
import json
import math

import numpy as np
from scipy.optimize import curve_fit
from scipy.signal import butter, sosfiltfilt

from aeroelastic.config import load_case
from aeroelastic.coupling import AeroelasticRotor
from aeroelastic.runaway import find_start_point, start_at_operating_point
from structures.multiblade import coleman_transform


def damped_fit(t, y, f0):
    def model(t, a, sigma, f, phi):
        return a * np.exp(sigma * (t - t[0])) * np.cos(2 * np.pi * f * (t - t[0]) - phi)

    a0 = np.max(np.abs(y[: max(4, len(y) // 10)]))
    p, _ = curve_fit(model, t, y, p0=[a0, -0.5, f0, 0.0], maxfev=20000)
    resid = y - model(t, *p)
    return {"amplitude_m": abs(p[0]), "sigma_1_s": p[1], "frequency_hz": p[2],
            "fit_rms_over_rms": float(np.std(resid) / np.std(y))}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("case")
    ap.add_argument("--mode-frequency", type=float, required=True)
    ap.add_argument("--pattern", default="whirl", choices=["collective", "blade1", "whirl"])
    ap.add_argument("--amplitude", type=float, default=2000.0, help="N/m at the tip")
    ap.add_argument("--duration", type=float, default=0.1)
    ap.add_argument("--start", type=float, default=40.0)
    ap.add_argument("--window", type=float, default=8.0)
    ap.add_argument("--delay", type=float, default=0.5,
                    help="s after the pulse before the fit (let the faster modes die out)")
    ap.add_argument("--margin", type=float, default=5.0,
                    help="s simulated after the fit window (keeps the filter's end transient out)")
    ap.add_argument("--band", type=float, default=0.25,
                    help="half width of the band-pass, fraction of the mode frequency")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--at-rpm", type=float, help="start settled at the stability analysis' "
                    "operating point of this rotor speed (its wind held)")
    ap.add_argument("--at-wind", type=float, help="start settled at the torque balance of this "
                    "wind (held; simulation.initial_rpm: the first guess of its rotor speed, "
                    "the cold start): where the cold start at --at-rpm fails (turbine, 20 rpm)")
    ap.add_argument("--frame", default="blade", choices=["blade", "ground"],
                    help="blade: the --pattern signal of the blade tips; ground: the cosine "
                    "multi-blade coordinate, --mode-frequency in the ground frame")
    ap.add_argument("--json")
    ap.add_argument("--npz", help="also save t, the band-passed pattern signal and the rotor speed")
    a = ap.parse_args()
    # the run goes on for --margin s after the fit window: the zero-phase band-pass has an end
    # transient (at 19.2 rpm it pulled a 15 s fit ending 0.5 s before the record's end from
    # sigma 0.059 to 0.022 1/s)
    end = a.start + a.duration + a.delay + a.window + a.margin
    case_keys = a.set + [
        f"simulation.disturbance.amplitude={a.amplitude}", f"simulation.disturbance.pattern={a.pattern}",
        f"simulation.disturbance.start_time={a.start}", f"simulation.disturbance.duration={a.duration}",
        f"wind.hold_time={end + 1.0}", f"wind.end_time={end}"]
    case = load_case(a.case, case_keys)
    op = None
    if a.at_rpm:  # the stability analysis' operating point of initial_rpm, its wind held
        point = find_start_point(load_case(a.case, a.set + [f"simulation.initial_rpm={a.at_rpm}"]),
                                 hold="rpm")
        case = load_case(a.case, case_keys + [f"wind.start_speed={point.wind}"])
    elif a.at_wind:  # the balance of that wind: the runaway's start (simulation.start)
        point = find_start_point(load_case(a.case, a.set + [f"wind.start_speed={a.at_wind}"]))
        case = load_case(a.case, case_keys + [f"wind.start_speed={point.wind}"])
    rotor = AeroelasticRotor(case)
    if a.at_rpm or a.at_wind:
        op = start_at_operating_point(rotor, case, point)
    t, tips, omega, cosine = [], [], [], []
    try:
        while rotor.time < end - 0.5 * rotor.dt:
            kin = rotor.step()
            if rotor.time >= a.start - 2.0:
                t.append(rotor.time)
                tips.append(rotor.deflections(kin).flap[:, -1])
                omega.append(kin.rotor_speed)
                cosine.append(coleman_transform(tips[-1], np.asarray(kin.blade_azimuth))[1])
    finally:
        rotor.close()
    t, tips = np.array(t), np.array(tips)
    fs = 1.0 / rotor.dt
    sos = butter(4, [(1 - a.band) * a.mode_frequency, (1 + a.band) * a.mode_frequency], btype="band", fs=fs, output="sos")
    if a.frame == "ground":
        y = sosfiltfilt(sos, np.array(cosine))
    else:
        band = sosfiltfilt(sos, tips, axis=0)
        mean = band.mean(axis=1)
        y = mean if a.pattern == "collective" else band[:, 0] - mean
    t0 = a.start + a.duration + a.delay
    sel = (t >= t0) & (t <= t0 + a.window)
    fit = damped_fit(t[sel], y[sel], a.mode_frequency)
    if a.npz:
        np.savez(a.npz, t=t, y=y, tips=tips, omega=np.array(omega), fit_start=t0)
    w = 2 * np.pi * fit["frequency_hz"]
    fit["damping_ratio"] = -fit["sigma_1_s"] / math.hypot(fit["sigma_1_s"], w)
    fit["log_decrement"] = -2 * np.pi * fit["sigma_1_s"] / w
    fit["rotor_speed_rpm"] = float(np.mean(omega) * 30 / np.pi)
    fit["wind_speed_m_s"] = float(case.wind.speed(t0))
    fit["start_operating_point"] = op
    fit["rotor_speed_range_rpm"] = [float(np.min(omega) * 30 / np.pi),
                                    float(np.max(omega) * 30 / np.pi)]
    fit.update(pattern=a.pattern, frame=a.frame, support=case.structure.support,
               aero_model=case.aero.model, window_s=[t0, t0 + a.window])
    print(json.dumps(fit, indent=1))
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(fit, fh, indent=1)


if __name__ == "__main__":
    main()
