"""Onset detection and cosine-fit mode extraction on signals with known answers."""
import numpy as np
import pytest

from aeroelastic.flutter import (
    OnsetDetector, classify_mode, detect_onset, fit_cosine, fit_fixed_frequency,
    first_window_above,
)


def _runaway(dt=0.01):
    t = np.arange(0.0, 100.0, dt)
    omega = 1.0 + 0.01 * t  # ramping rotor speed
    # start-up transient: a dip at t = 2 s, ignored by the start-up window
    omega -= 0.05 * np.exp(-((t - 2.0) / 0.3) ** 2) * (t > 2.0)
    # flutter from t = 70 s: growing oscillation drains the rotation
    grow = (t > 70.0) * 1e-5 * np.exp(0.8 * (t - 70.0))
    omega -= grow * (1.0 + np.sin(2 * np.pi * 3.2 * t))
    return t, omega


def test_onset_is_first_decrease_after_startup():
    t, omega = _runaway()
    onset = detect_onset(t, omega, startup=10.0)
    assert onset is not None and 70.0 < onset.time < 80.0
    i = onset.index
    assert omega[i] < omega[i - 1] and np.all(np.diff(omega[(t > 10.0) & (t < t[i - 1])]) >= -1e-6)
    assert onset.rotor_speed == pytest.approx(omega[i - 1])
    # without a start-up window the transient would be taken for flutter
    assert detect_onset(t, omega, startup=0.0).time < 3.0
    det = OnsetDetector(startup=10.0)
    for ti, wi in zip(t, omega):
        det.update(ti, wi)
    assert det.onset.time == onset.time


def test_monotonic_speed_has_no_onset():
    t = np.linspace(0, 10, 1001)
    assert detect_onset(t, 1 + t**2, startup=0.5) is None


def test_cosine_fit_recovers_amplitude_frequency_phase_on_a_trend():
    t = np.arange(0.0, 0.5, 0.01) + 37.0
    y = 1.7 + 0.02 * (t - 37.0) + 0.13 * np.cos(2 * np.pi * 3.3 * t - 0.7)
    fit = fit_cosine(t, y)
    assert fit.frequency_hz == pytest.approx(3.3, rel=1e-4)
    assert fit.amplitude == pytest.approx(0.13, rel=1e-4)
    assert np.angle(np.exp(1j * (fit.phase - 0.7))) == pytest.approx(0.0, abs=1e-3)


def test_fixed_frequency_fit_of_many_stations_gives_shape_and_phases():
    t = np.arange(0.0, 0.5, 0.005)
    amp = np.array([0.0, 0.2, 0.5, 1.0])
    ph = np.array([0.0, 0.1, -0.4, 2.0])
    y = amp * np.cos(2 * np.pi * 3.0 * t[:, None] - ph) + 4.0
    a, p, rms = fit_fixed_frequency(t, y, 3.0)
    np.testing.assert_allclose(a, amp, atol=1e-10)
    np.testing.assert_allclose(np.angle(np.exp(1j * (p[1:] - ph[1:]))), 0.0, atol=1e-8)


def test_window_trigger_finds_growth():
    t = np.arange(0.0, 20.0, 0.01)
    y = 0.001 * np.exp(0.5 * t) * np.cos(2 * np.pi * 3.0 * t)
    t0, fit = first_window_above(t, y, trigger=0.1)
    # the envelope reaches 0.1 at t = ln(100)/0.5 = 9.21 s
    assert 8.5 < t0 + 0.25 < 9.5 and fit.frequency_hz == pytest.approx(3.0, rel=0.02)


def _blade_flap_of_a_disc_pattern(ground_pattern, rotor_speed, t, n_blades=3):
    """Flap of each blade sampling a ground-frame out-of-plane pattern z(psi, t) of the rotor
    disc, blade k at azimuth psi_k = Omega t + 2 pi k / n (in the direction of rotation)."""
    offsets = 2 * np.pi * np.arange(n_blades) / n_blades
    psi = rotor_speed * t[:, None] + offsets
    return ground_pattern(psi, t[:, None]), offsets


@pytest.mark.parametrize(
    "ground, expected",
    [("tilt_with_rotation", "forward whirling"), ("tilt_against_rotation", "backward whirling"),
     ("axial", "symmetric"), ("mixed", "unclassified"), ("mostly_axial", "symmetric")],
)
def test_mode_type_of_a_whirl_synthesised_in_the_ground_frame(ground, expected):
    """Independent of the phase convention: a rigid tilt of the disc rotating at w_g in the
    ground frame, sampled by three blades rotating at Omega, fitted per blade with the fit of
    the runaway analysis. A tilt rotating with the rotor faster than it is a forward whirl
    (blade frequency w_g - Omega), against it a backward whirl (w_g + Omega); an axial
    (umbrella) motion is symmetric; equal parts of tilt and axial motion are mixed."""
    rotor = 2 * np.pi * 0.2  # 12 rpm
    blade_hz = 3.1
    t = np.arange(0.0, 2.0, 0.002)
    wb = 2 * np.pi * blade_hz
    patterns = {
        "tilt_with_rotation": lambda psi, tt: 0.3 * np.cos(psi - (wb + rotor) * tt),
        "tilt_against_rotation": lambda psi, tt: 0.3 * np.cos(psi + (wb - rotor) * tt),
        "axial": lambda psi, tt: 0.3 * np.cos(wb * tt + 0 * psi),
        "mixed": lambda psi, tt: 0.3 * np.cos(wb * tt + 0 * psi) + 0.3 * np.cos(psi - (wb + rotor) * tt),
        "mostly_axial": lambda psi, tt: 0.3 * np.cos(wb * tt + 0 * psi) + 0.03 * np.cos(psi + (wb - rotor) * tt),
    }
    flap, offsets = _blade_flap_of_a_disc_pattern(patterns[ground], rotor, t)
    amplitude, phases, _ = fit_fixed_frequency(t, flap, blade_hz)
    assert np.all(amplitude > 0.02)
    assert classify_mode(phases, offsets) == expected


def _run_detector(det, t, omega):
    for ti, wi in zip(t, omega):
        det.update(ti, wi)
    return det.onset


def test_sustained_drop_ignores_turbulent_lulls_and_finds_the_flutter_peak():
    """Rotor speed with random slow lulls (as in turbulent wind) and the flutter drain from 70 s:
    the seed's first-drop rule fires in the first lull; the sustained-drop rule at the peak of
    the mean rotor speed before the drain. That is later than the seed's rule on the clean
    signal (which fires on the first small rotor speed oscillation): by the time the drain
    needs to outweigh the ramp, here 4 s and +1.3 % in speed."""
    from aeroelastic.flutter import SustainedDropDetector

    t, omega_clean = _runaway()
    rng = np.random.default_rng(1)
    slow = np.convolve(rng.normal(size=t.size), np.ones(500) / 500, mode="same")  # 5 s smoothing
    omega = omega_clean + 0.004 * slow / slow.std()  # lulls ~0.4 % of the rotor speed
    assert detect_onset(t, omega, startup=10.0).time < 20.0  # false onset in a lull
    det = SustainedDropDetector(startup=10.0, window=2.0, drop=0.01)
    onset = _run_detector(det, t, omega)
    clean = detect_onset(t, omega_clean, startup=10.0)
    mean_clean = np.convolve(omega_clean, np.ones(200) / 200, mode="valid")  # 2 s means
    peak = int(np.argmax(mean_clean))
    assert onset is not None and abs(onset.time - t[peak + 100]) < 2.0
    assert onset.rotor_speed == pytest.approx(mean_clean[peak], rel=0.005)
    assert clean.time < onset.time < clean.time + 5.0
    assert onset.rotor_speed == pytest.approx(clean.rotor_speed, rel=0.02)
    # resumed from its state mid-run: the same onset
    first = SustainedDropDetector(10.0, 2.0, 0.01)
    half = t.size // 2
    _run_detector(first, t[:half], omega[:half])
    second = SustainedDropDetector(10.0, 2.0, 0.01)
    second.restore(first.state())
    assert _run_detector(second, t[half:], omega[half:]) == onset


def test_sustained_drop_at_a_blow_up_uses_the_open_block():
    """A run that blows up inside the block that would show the drop: ``final`` applies the
    rule to the open block (at least half a window) and finds the same peak; cut before the
    drain began it finds nothing."""
    from aeroelastic.flutter import SustainedDropDetector

    t, omega = _runaway()
    det = SustainedDropDetector(10.0, 2.0, 0.01)
    fired = next(i for i, (ti, wi) in enumerate(zip(t, omega)) if det.update(ti, wi))
    full = det.onset
    cut = SustainedDropDetector(10.0, 2.0, 0.01)
    n = fired - int(0.3 / (t[1] - t[0]))  # blown up 0.3 s before that block closed
    assert _run_detector(cut, t[:n], omega[:n]) is None
    assert cut.final() == full
    early = SustainedDropDetector(10.0, 2.0, 0.01)
    m = int(np.searchsorted(t, full.time - 10.0))
    _run_detector(early, t[:m], omega[:m])
    assert early.final() is None
