"""Whole-turbine modes in the ground frame (multi-blade coordinates): whirl split f +/- Omega
against the rigid support and against an independent multi-blade transform of the blade
motion rebuilt from the eigenvectors; tower modes of the NREL 5 MW (slow)."""
import math

import numpy as np
import pytest

from structures.config import StructureConfig
from structures.htc import read_htc
from structures.layout import blade_structure_from_htc, rotor_layout_from_htc
from structures.modal import rotor_modes
from structures.multiblade import coleman_transform, whirl_shares
from structures.turbine_builder import turbine_layout
from structures import turbine_modal as tm

from _structure_synthetic import NREL_HTC
from _turbine_synthetic import write_model

RPM = 20.0
OM_HZ = RPM / 60.0


def _setup(path, **kw):
    cfg = StructureConfig(support="turbine", n_blades=3, n_elements=8, damping=False, **kw)
    h = read_htc(path)
    return cfg, turbine_layout(h, cfg), rotor_layout_from_htc(h, cfg), \
        blade_structure_from_htc(h, cfg)


def _first_flap(result, pattern):
    return next(m for m in result.modes if m.family == "flap" and m.pattern == pattern)


@pytest.fixture(scope="module")
def stiff(tmp_path_factory):
    """Synthetic turbine whose tower is the st file's stiff subset (E, G x 1e3)."""
    return _setup(write_model(tmp_path_factory.mktemp("stiff"), tower_st="set 1 2 ;"))


def test_stiff_support_gives_the_rigid_rotor_whirls_at_f_plus_minus_omega(stiff):
    cfg, tl, lay, bl = stiff
    rigid = rotor_modes(bl, StructureConfig(n_blades=3, n_elements=8, damping=False), lay,
                        rpm=RPM, n_modes=8, with_damping=False)
    f_r = next(m.frequency_hz for m in rigid.modes if m.label == "1st flap cyclic")
    res = tm.turbine_modes(bl, cfg, lay, tl, rpm=RPM, n_modes=12, with_damping=False)
    fw, bw = _first_flap(res, "forward whirl"), _first_flap(res, "backward whirl")
    assert fw.frequency_hz == pytest.approx(f_r + OM_HZ, rel=2e-3)
    assert bw.frequency_hz == pytest.approx(f_r - OM_HZ, rel=2e-3)
    assert fw.shares["forward"] > 0.95 and bw.shares["backward"] > 0.95
    assert fw.tower_share < 1e-3


def _blade_signals(model, info, y, freq_hz, t):
    """Blade-local flap coordinate of the blade-1 tip node, all blades, rebuilt in the rotating
    frame from a multi-blade eigenvector: q_k(t) = Re[(a0 + ac cos psi_k + as sin psi_k) e^{iwt}]."""
    ng, nbd = info["n_ground"], info["n_blade_dof"]
    z = y[ng:].reshape(3, nbd)
    _, R, _, _ = model.node_state()
    tip = nbd // 6 - 1
    flap_axis = R[0, tip][:, 1]  # node y axis of blade 1's tip (blade-local = blade 1 frame)
    a = [part.reshape(-1, 6)[tip, :3] @ flap_axis for part in z]
    psi = info["psi0"][:, None] + info["omega"] * t[None, :]
    w = 2 * math.pi * freq_hz
    return psi, np.real((a[0] + a[1] * np.cos(psi) + a[2] * np.sin(psi)) * np.exp(1j * w * t))


def test_whirl_direction_and_split_from_the_rebuilt_blade_motion(tmp_path):
    """Flexible synthetic tower: the pair splits (not degenerate in the rotating frame), and the
    labels agree with a Coleman transform of the blade motion rebuilt in time: a forward whirl
    is seen on the blades at f - Omega, a backward one at f + Omega."""
    cfg, tl, lay, bl = _setup(write_model(tmp_path))
    model = tm.build_modal_turbine(bl, cfg, lay, tl, RPM)
    MN, DN, KN, info = tm.mbc_matrices(model, RPM)
    lam, Y = tm.ground_frame_modes(MN, DN, KN, with_damping=False)
    res = tm.turbine_modes(bl, cfg, lay, tl, rpm=RPM, n_modes=12, with_damping=False)
    fw, bw = _first_flap(res, "forward whirl"), _first_flap(res, "backward whirl")
    assert abs(fw.rotating_frame_hz - bw.rotating_frame_hz) > 1e-3 * fw.rotating_frame_hz
    t = np.linspace(0.0, 60.0, 6000, endpoint=False)
    f_axis = np.fft.rfftfreq(len(t), t[1] - t[0])
    for mode, sense in ((fw, "forward"), (bw, "backward")):
        j = int(np.argmin(np.abs(np.abs(lam) / (2 * math.pi) - mode.frequency_hz)))
        psi, q = _blade_signals(model, info, Y[:, j], mode.frequency_hz, t)
        # rotating frame: blade 1 oscillates at f -/+ Omega
        peak = f_axis[np.argmax(np.abs(np.fft.rfft(q[0])))]
        expected = mode.frequency_hz + (-OM_HZ if sense == "forward" else OM_HZ)
        assert peak == pytest.approx(expected, abs=2.0 / t[-1])
        # ground frame: Coleman transform of the three blades at each instant
        cyc = np.array([coleman_transform(q[:, i], psi[:, i]) for i in range(len(t))])
        w = 2 * math.pi * mode.frequency_hz
        basis = np.exp(1j * w * t)
        amp = [2 * np.mean(cyc[:, c] * np.conj(basis)) for c in range(3)]
        s = whirl_shares(amp[0], amp[1], amp[2])
        assert s[sense] > 0.9, (sense, s)


@pytest.mark.slow
def test_nrel_tower_modes_at_standstill():
    """NREL/TP-500-38060 Table 9-1: 1st tower fore-aft 0.324 Hz, side-side 0.312 Hz."""
    cfg = StructureConfig(support="turbine", damping=False)
    h = read_htc(NREL_HTC)
    tl, lay, bl = turbine_layout(h, cfg), rotor_layout_from_htc(h, cfg), \
        blade_structure_from_htc(h, cfg)
    res = tm.turbine_modes(bl, cfg, lay, tl, rpm=0.0, n_modes=24, with_damping=False)
    assert res.frequency("1st tower fore-aft") == pytest.approx(0.324, rel=0.05)
    assert res.frequency("1st tower side-side") == pytest.approx(0.312, rel=0.05)
    rigid = rotor_modes(bl, StructureConfig(damping=False), lay, rpm=0.0, n_modes=16,
                        with_damping=False)
    # modes the support does not take part in: collective edge, drivetrain, 1st edge cyclic
    for label_t, label_r in (("1st edge symmetric", "1st edge symmetric"),
                             ("1st drivetrain", "1st drivetrain"),
                             ("1st edge cyclic", "1st edge cyclic")):
        assert res.frequency(label_t) == pytest.approx(rigid.frequency(label_r), rel=0.01)


def test_nrel_blade_mode_shifts_are_support_coupling():
    """The turbine's 1st flap pair and collective flap move by 1-5 % from the rigid-support
    rotor at standstill (coupling with the tower top's tilt, yaw and fore-aft motion). With the
    support bodies 1000x stiffer every blade mode below 4 Hz returns to the rigid support's
    frequency within 0.2 % (1st and 2nd flap and edge: 0.05 %): the builder leaves the blades alone, the shifts are the support's."""
    h = read_htc(NREL_HTC)
    cfg_r = StructureConfig(damping=False)
    lay, bl = rotor_layout_from_htc(h, cfg_r), blade_structure_from_htc(h, cfg_r)
    rigid = rotor_modes(bl, cfg_r, lay, rpm=0.0, n_modes=16, with_damping=False)

    def blade_modes(result):
        out = {}
        for m in result.modes:
            if m.family in ("flap", "edge") and m.frequency_hz < 4.0:
                key = (m.label.split()[0], m.family, m.pattern == "symmetric")
                out.setdefault(key, []).append(m.frequency_hz)
        return {k: sorted(v) for k, v in out.items()}

    reference = blade_modes(rigid)
    assert ("1st", "flap", True) in reference and ("2nd", "edge", False) in reference
    for factor, tol in ((1000.0, 2e-3), (1.0, None)):
        cfg = StructureConfig(support="turbine", damping=False, support_stiffness_factor=factor)
        got = blade_modes(tm.turbine_modes(bl, cfg, lay, turbine_layout(h, cfg), rpm=0.0,
                                           n_modes=24, with_damping=False))
        for key, freqs in reference.items():
            if tol is not None:
                assert got[key] == pytest.approx(freqs, rel=tol), key
        if tol is None:  # the flexible support: the flap pair splits, collective flap rises
            pair = got[("1st", "flap", False)]
            assert pair[1] - pair[0] > 0.02 * reference[("1st", "flap", False)][0]
            assert got[("1st", "flap", True)][0] > 1.02 * reference[("1st", "flap", True)][0]
