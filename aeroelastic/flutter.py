"""Flutter onset (thesis 6.1) and mode extraction by cosine fits (paper IV 3.2).

Onset: "the flutter speed has been determined at the time where the rotation speed in one time
step is smaller than in the previous time step for the first time in the simulation except the
transients at the start up" (6.1). Noise guard (ours, stated in every summary): a decrease counts
only if it exceeds ``tolerance`` (default 1e-6 rad/s per step, far above the round-off of a
converged implicit step and far below the first flutter-induced dips of 1e-4 rad/s), and only after
``startup`` seconds.

Mode extraction: a cosine ``a cos(2 pi f t - phi)`` is fitted to a moving 0.5 s window of the
blade-1 flap tip deflection; the fit also carries a constant and a linear trend, since the
deflection oscillates about a static value that drifts with the wind ramp. When the amplitude
first reaches ``amplitude_trigger`` (0.1 m), cosines of that frequency are fitted at every radial
station to every quantity; amplitudes are normalised by the flap tip amplitude and phases taken
relative to its phase.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.signal import butter, sosfiltfilt


@dataclass(frozen=True)
class Onset:
    index: int
    time: float
    rotor_speed: float  # rad/s, the critical rotor speed: the speed at onset


def detect_onset(time: np.ndarray, rotor_speed: np.ndarray, startup: float,
                 tolerance: float = 1e-6) -> Onset | None:
    """First step after ``startup`` with omega_i < omega_{i-1} - tolerance (6.1), else None."""
    time = np.asarray(time)
    omega = np.asarray(rotor_speed)
    drop = np.diff(omega) < -tolerance
    valid = time[1:] > startup
    hits = np.flatnonzero(drop & valid)
    if hits.size == 0:
        return None
    i = int(hits[0]) + 1
    return Onset(index=i, time=float(time[i]), rotor_speed=float(omega[i - 1]))


class OnsetDetector:
    """Streaming version of :func:`detect_onset`: feed one sample per step."""

    def __init__(self, startup: float, tolerance: float = 1e-6):
        self.startup = startup
        self.tolerance = tolerance
        self.onset: Onset | None = None
        self._prev: float | None = None
        self._count = 0

    def update(self, t: float, omega: float) -> Onset | None:
        if self.onset is None and self._prev is not None and t > self.startup:
            if omega < self._prev - self.tolerance:
                self.onset = Onset(index=self._count, time=float(t), rotor_speed=float(self._prev))
        self._prev = float(omega)
        self._count += 1
        return self.onset

    def final(self) -> Onset | None:
        """Nothing left to evaluate when the run ends early: every step was tested."""
        return self.onset

    def describe(self) -> str:
        return (f"first step after the start-up window with omega_i < omega_{{i-1}} - "
                f"{self.tolerance:g} rad/s (thesis 6.1)")

    def state(self) -> dict:
        return {"prev": self._prev if self._prev is not None else math.nan, "count": self._count}

    def restore(self, state: dict) -> None:
        prev = float(state["prev"])
        self._prev = None if math.isnan(prev) else prev
        self._count = int(state["count"])


class SustainedDropDetector:
    """Onset for runs with turbulence (ours; ``simulation.onset_rule = "sustained_drop"``).

    In turbulent wind the rotor speed of a runaway falls in every lull, so the seed's rule (the
    first step with a lower rotor speed, :class:`OnsetDetector`) fires at once. Here the rotor
    speed is averaged over consecutive blocks of ``window`` seconds after the start-up; the
    onset is the block of the highest mean so far once a later block mean is ``drop`` (a
    fraction) below it: the time and speed of that peak, i.e. where the rotor stopped speeding
    up because the vibration took its energy (thesis 6.1: "first ... small oscillations of the
    rotor speed and then ... a significant decrease"). Without turbulence the peak is where the
    seed's rule fires on the first small rotor speed oscillation, this rule at the peak of the
    mean speed, later by the time the drain needs to outweigh the ramp (a few seconds, about
    1 % in speed on the synthetic signal of the tests): compare intensities with one rule.
    ``drop`` must exceed the lulls of the turbulent rotor speed (check ``wind/hub_uvw`` and the
    rotor speed of a run below the flutter speed).
    """

    def __init__(self, startup: float, window: float = 2.0, drop: float = 0.01):
        self.startup = startup
        self.window = window
        self.drop = drop
        self.tolerance = drop  # for messages
        self.onset: Onset | None = None
        self._block, self._sum, self._n = -1, 0.0, 0
        self._peak, self._peak_time = -math.inf, math.nan
        self._t_last = math.nan

    def update(self, t: float, omega: float) -> Onset | None:
        if self.onset is not None or t <= self.startup:
            return self.onset
        block = int((t - self.startup) // self.window)
        if block != self._block:
            if self._n:
                mean = self._sum / self._n
                end = self.startup + (self._block + 1) * self.window
                if mean > self._peak:
                    self._peak, self._peak_time = mean, end - 0.5 * self.window
                elif mean < self._peak * (1.0 - self.drop):
                    self.onset = Onset(index=-1, time=float(self._peak_time),
                                       rotor_speed=float(self._peak))
            self._block, self._sum, self._n = block, 0.0, 0
        self._t_last = t
        self._sum += float(omega)
        self._n += 1
        return self.onset

    def final(self) -> Onset | None:
        """The rule applied to the data so far when the run ends early (a blow-up): the open
        block counts if it spans at least half a window."""
        span = self._t_last - (self.startup + self._block * self.window)
        if self.onset is None and self._n and span >= 0.5 * self.window and \
                self._sum / self._n < self._peak * (1.0 - self.drop):
            self.onset = Onset(index=-1, time=float(self._peak_time),
                               rotor_speed=float(self._peak))
        return self.onset

    @property
    def peak(self) -> float:
        """The highest closed block mean so far (the onset's speed once the rule fired)."""
        return self._peak

    def describe(self) -> str:
        return (f"peak of the {self.window:g} s block means of the rotor speed after the start-up "
                f"window, once a block mean is {100 * self.drop:g} % below it (sustained drop)")

    def state(self) -> dict:
        return {"block": self._block, "sum": self._sum, "n": self._n, "peak": self._peak,
                "peak_time": self._peak_time}

    def restore(self, state: dict) -> None:
        self._block, self._n = int(state["block"]), int(state["n"])
        self._sum, self._peak = float(state["sum"]), float(state["peak"])
        self._peak_time = float(state["peak_time"])


@dataclass(frozen=True)
class CosineFit:
    amplitude: float
    frequency_hz: float
    phase: float  # rad, in a cos(2 pi f t - phase)
    offset: float
    trend: float
    rms_residual: float


def _design(t: np.ndarray, f: float) -> np.ndarray:
    w = 2.0 * np.pi * f
    tc = t - t.mean()
    return np.column_stack([np.cos(w * t), np.sin(w * t), np.ones_like(t), tc])


def fit_fixed_frequency(t: np.ndarray, y: np.ndarray, f: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least-squares cosine of frequency f fitted to every column of y[nt, ...].

    Returns (amplitude, phase, rms residual), each of shape y.shape[1:].
    """
    t = np.asarray(t, float)
    y2 = np.asarray(y, float).reshape(t.size, -1)
    a = _design(t, f)
    coef, *_ = np.linalg.lstsq(a, y2, rcond=None)
    c, s = coef[0], coef[1]
    amp = np.hypot(c, s)
    phase = np.arctan2(s, c)  # c cos + s sin = amp cos(w t - phase)
    res = y2 - a @ coef
    rms = np.sqrt(np.mean(res**2, axis=0))
    shape = np.asarray(y).shape[1:]
    return amp.reshape(shape), phase.reshape(shape), rms.reshape(shape)


def fit_cosine(t: np.ndarray, y: np.ndarray, f_min: float = 0.2, f_max: float = 10.0) -> CosineFit:
    """Amplitude, frequency and phase of the dominant cosine in a short window (paper IV 3.2)."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)

    def residual(f: float) -> float:
        return float(fit_fixed_frequency(t, y, f)[2])

    # coarse scan (a 0.5 s window resolves ~2 Hz by FFT only, so scan), then refine
    grid = np.linspace(f_min, f_max, 200)
    res = np.array([residual(f) for f in grid])
    k = int(np.argmin(res))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    f_best = minimize_scalar(residual, bounds=(lo, hi), method="bounded",
                             options={"xatol": 1e-6}).x
    a = _design(t, f_best)
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    amp = float(np.hypot(coef[0], coef[1]))
    return CosineFit(amp, float(f_best), float(np.arctan2(coef[1], coef[0])), float(coef[2]),
                     float(coef[3]), residual(f_best))


def first_window_above(t: np.ndarray, y: np.ndarray, trigger: float, window: float = 0.5,
                       start_time: float | None = None, stride: float = 0.05):
    """Slide a ``window`` over y(t) from ``start_time``; first fit with amplitude >= trigger."""
    t = np.asarray(t)
    t0 = t[0] if start_time is None else start_time
    while t0 + window <= t[-1]:
        sel = (t >= t0) & (t < t0 + window)
        if np.count_nonzero(sel) >= 8:
            fit = fit_cosine(t[sel], np.asarray(y)[sel])
            if fit.amplitude >= trigger:
                return t0, fit
        t0 += stride
    return None, None


def classify_mode(phases: np.ndarray, blade_offsets: np.ndarray, tolerance_deg: float = 40.0) -> str:
    """Symmetric or whirling from the flap phases of the blades (paper IV Fig. 9).

    ``blade_offsets`` are the blades' azimuth offsets in the direction of rotation (0, 120, 240 deg
    as rad). With the fit ``a cos(w t - phi)`` and a blade frequency above the rotor frequency,
    a forward whirl has ``phi_k - phi_0 = +offset_k``, a backward whirl ``-offset_k``, a symmetric
    mode ``0`` (mod 2 pi).
    """
    d = np.angle(np.exp(1j * (np.asarray(phases) - phases[0])))[1:]
    off = np.asarray(blade_offsets)[1:] - blade_offsets[0]
    tol = np.deg2rad(tolerance_deg)

    def near(x, target):
        return bool(np.all(np.abs(np.angle(np.exp(1j * (x - target)))) < tol))

    if near(d, 0.0):
        return "symmetric"
    if near(d, off):
        return "forward whirling"
    if near(d, -off):
        return "backward whirling"
    return "unclassified"


# ----------------------------------------------------------------- linear growth of the runaway
@dataclass(frozen=True)
class GrowthFit:
    """``sigma(Omega) = slope (Omega - zero_damping_speed)`` from the log envelope."""

    zero_damping_speed: float  # rad/s
    slope: float  # d sigma / d Omega [1/rad]
    n_windows: int
    t_range: tuple
    amplitude_range: tuple
    r_squared: float
    band_hz: tuple | None = None  # band-pass applied before the envelope


def envelope(time: np.ndarray, signals: np.ndarray, window: float = 0.5,
             detrend_window: float = 1.0):
    """Oscillation amplitude of ``signals[nt, nb]`` in windows of ``window`` s: the quasi-static
    part (moving average over ``detrend_window``) removed, ``sqrt(2) rms`` over the window
    and the blades. Returns (window centre times, amplitudes)."""
    t = np.asarray(time, float)
    y = np.asarray(signals, float).reshape(t.size, -1)
    dt = float(np.median(np.diff(t)))
    k = max(1, int(round(detrend_window / dt))) | 1  # odd: centred, a linear drift cancels
    kern = np.ones(k) / k
    trend = np.stack([np.convolve(np.pad(c, (k // 2, k - 1 - k // 2), mode="edge"), kern,
                                  mode="valid") for c in y.T], axis=1)
    osc = y - trend
    n = max(2, int(round(window / dt)))
    m = t.size // n
    tc = t[:m * n].reshape(m, n).mean(axis=1)
    amp = np.sqrt(2.0 * np.mean(osc[:m * n].reshape(m, n, -1) ** 2, axis=(1, 2)))
    return tc, amp


def zero_damping_speed(time, rotor_speed, signals, startup: float, lo: float = 1e-11,
                       hi: float = 1e-3, min_windows: int = 6, mode_frequency: float | None = None,
                       band: float = 0.2, floor_factor: float = 300.0,
                       pattern: str | None = None, end_time: float | None = None
                       ) -> GrowthFit | None:
    """Rotor speed of zero damping from the growing vibration of a runaway (issue 10 item 6).

    In its linear range the vibration grows as ``d ln A / dt = sigma(Omega(t))`` with
    ``sigma = k (Omega - Omega_0)`` near the critical speed, so ``ln A = c + k (int Omega dt -
    Omega_0 t)``: linear least squares in ``(c, k, k Omega_0)`` over 0.5 s windows.

    ``mode_frequency`` [Hz, the frame of ``signals``]: the signals are first band-passed to
    ``(1 +- band) mode_frequency`` (4th-order Butterworth, zero phase), so that other modes
    (a start-up transient, the nearly undamped edgewise whirl, tower sway) do not hide the start
    of the growing one. Fit range: the windows leading into the first one at or above ``hi``
    [m], back to where the amplitude falls below ``floor_factor`` times its floor after
    ``startup`` (the minimum of its 5.5 s running median: the noise floor, or the turn from a
    decaying transient to the growth), and never below ``lo``; with ``end_time`` (the onset:
    after it the rotor slows and the motion is not linear) no window from there on. None if that
    range holds fewer than ``min_windows`` windows or less than 3 e-foldings of growth, or if
    ``Omega_0`` lies outside the rotor speeds of the run after ``startup``. The
    windows bias the result by ~0.2 % (an exponential's rms over 0.5 s; measured on a synthetic
    case).

    ``pattern`` (``signals`` one column per blade): ``"symmetric"`` fits the blade mean,
    ``"cyclic"`` the deviation from it (the whirl patterns; for three or more blades the two
    parts are the multi-blade collective and cyclic content exactly), None all blades as given."""
    t = np.asarray(time, float)
    om = np.asarray(rotor_speed, float)
    y = blade_pattern(np.asarray(signals, float).reshape(t.size, -1), pattern)
    band_hz = None
    if mode_frequency is not None and t.size > 100:
        fs = 1.0 / float(np.median(np.diff(t)))
        edges = (1.0 - band) * mode_frequency, min((1.0 + band) * mode_frequency, 0.45 * fs)
        if edges[0] < edges[1]:
            y = sosfiltfilt(butter(4, edges, btype="band", fs=fs, output="sos"), y, axis=0)
            band_hz = (float(edges[0]), float(edges[1]))
    tc, amp = envelope(t, y)
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (om[1:] + om[:-1]) * np.diff(t))])
    ic = np.interp(tc, t, integral)
    after = np.flatnonzero((tc > startup) & (tc < (np.inf if end_time is None else end_time)))
    if after.size < min_windows:
        return None
    above = after[amp[after] >= hi]
    end = int(above[0]) if above.size else int(after[-1]) + 1  # first window at hi (excluded)
    if end <= after[0]:
        return None
    floor = _floor(amp[after[0]:end])
    low = max(lo, floor_factor * floor)
    start = end
    while start - 1 >= after[0] and amp[start - 1] > low:
        start -= 1
    idx = np.arange(start, end)
    if idx.size < min_windows or amp[idx[-1]] < np.e ** 3 * amp[idx].min():
        return None  # no growth of at least 3 e-foldings in the linear range
    y = np.log(amp[idx])
    A = np.column_stack([np.ones(idx.size), ic[idx], tc[idx]])
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    k = float(coef[1])
    if not k > 0:
        return None
    om_c = np.interp(tc[after], t, om)
    if not om_c.min() <= -coef[2] / k <= om_c.max():
        return None  # outside the speeds the run passed through: an extrapolation, not measured
    res = y - A @ coef
    r2 = 1.0 - float(np.sum(res ** 2) / max(np.sum((y - y.mean()) ** 2), 1e-300))
    return GrowthFit(zero_damping_speed=float(-coef[2] / k), slope=k, n_windows=int(idx.size),
                     t_range=(float(tc[idx[0]]), float(tc[idx[-1]])),
                     amplitude_range=(float(amp[idx[0]]), float(amp[idx[-1]])), r_squared=r2,
                     band_hz=band_hz)


#: r^2 of the log-envelope fit above which a pattern's growth counts as a clean exponential
CLEAN_GROWTH_R2 = 0.99


def lowest_clean_fit(fits: dict) -> tuple[str | None, GrowthFit | None]:
    """Of the blade patterns' fits (``{"symmetric": fit, "cyclic": fit}``,
    :func:`zero_damping_speed`), the one with the lowest zero-damping speed among those with a
    clean exponential growth (``r_squared >= CLEAN_GROWTH_R2``): the runaway's analogue of the
    stability analysis' lowest crossing over all modes. Not the extracted mode's pattern: that is
    taken 0.1 m into the nonlinear growth, where another pattern may have overtaken the one that
    went unstable first. ``(None, None)`` if no pattern grew cleanly."""
    clean = [(g.zero_damping_speed, p) for p, g in fits.items()
             if g is not None and g.r_squared >= CLEAN_GROWTH_R2]
    if not clean:
        return None, None
    _, pattern = min(clean)
    return pattern, fits[pattern]


def blade_pattern(y: np.ndarray, pattern: str | None) -> np.ndarray:
    """``y[nt, nb]`` -> its symmetric part (blade mean, every column), its cyclic part (the rest),
    or itself (``pattern`` None)."""
    if pattern is None:
        return y
    mean = np.repeat(y.mean(axis=1, keepdims=True), y.shape[1], axis=1)
    if pattern == "symmetric":
        return mean
    if pattern == "cyclic":
        return y - mean
    raise ValueError(f"pattern must be 'symmetric', 'cyclic' or None, got {pattern!r}")


def _floor(amp: np.ndarray, n: int = 11) -> float:
    """Minimum of the running median of ``amp`` over ``n`` windows (noise dips ignored)."""
    if amp.size < n:
        return float(amp.min())
    return float(np.median(np.lib.stride_tricks.sliding_window_view(amp, n), axis=1).min())


def pattern_label(shares: dict, threshold: float = 0.7) -> str:
    """``symmetric`` / ``forward whirling`` / ``backward whirling`` where that share exceeds
    ``threshold``, else ``mixed``."""
    names = {"symmetric": "symmetric", "forward": "forward whirling",
             "backward": "backward whirling"}
    best = max(names, key=lambda k: shares[k])
    return names[best] if shares[best] > threshold else "mixed"
