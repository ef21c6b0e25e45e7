"""Physics tests of aeroelastic.aero.far_wake (thesis 2.1, 2.2.2, 3.2; papers II s. 5, III s. 4.1)."""
import dataclasses

import numpy as np
import pytest

from aeroelastic.aero import bem
from aeroelastic.aero.far_wake import FarWake, FarWakeError, FarWakeInputs, FarWakeOptions

R, NB, V, OMEGA = 63.0, 3, 8.0, 1.2
CALC_R = np.linspace(0.1, 0.97, 16) * R
SHAPE = (NB, CALC_R.size)


def _inputs(ct=0.7, phi=0.12, a_nw=0.0, dT=None, cq=None, v=V):
    full = lambda x: np.broadcast_to(np.asarray(x, float), SHAPE).copy()
    return FarWakeInputs(
        ct_local=full(ct),
        inflow_angle=full(phi),
        v_inf=full(v),
        dT=full(1.0 if dT is None else dT),
        w_near_axial=full(a_nw) * v,
        azimuth=np.arange(NB) * 2 * np.pi / NB,
        omega=OMEGA,
        cq_local=None if cq is None else full(cq),
    )


def _run(model, inputs, t_end, dt=0.1, state=None):
    state = model.initial_state() if state is None else state
    history = []
    for _ in range(int(round(t_end / dt))):
        out, state = model.step(state, inputs, dt)
        history.append(out)
    return history, state


def _a_ref(inputs):
    F = bem.prandtl_tip_loss(NB, CALC_R, R, inputs.inflow_angle)
    return bem.axial_induction(np.mean(inputs.ct_local / F, axis=0))


# ---------------------------------------------------------------- bem mode
def test_bem_converges_to_quasi_steady_induction_with_tip_loss():
    model = FarWake(CALC_R, R, NB, FarWakeOptions(mode="bem"))
    inp = _inputs(ct=np.linspace(0.4, 0.9, CALC_R.size))
    hist, _ = _run(model, inp, t_end=12 * np.max(_run(model, inp, 0.1)[0][-1].tau_slow), dt=1.0)
    out = hist[-1]
    assert np.allclose(out.u_axial, _a_ref(inp) * V, rtol=1e-4)
    assert np.all(out.coupling_factor == 1.0) and np.allclose(out.a_fw, out.a_ref)
    assert np.allclose(out.fast_weight, 0.6)


def test_bem_actuator_disc_limit_uniform_thrust_no_tip_loss():
    model = FarWake(CALC_R, R, NB, FarWakeOptions(mode="bem", tip_loss=False))
    inp = _inputs(ct=0.8)
    state = model.initial_state(inp)
    out, _ = model.step(state, inp, 0.1)
    a_disc = bem.axial_induction(0.8)
    assert np.allclose(out.u_axial, a_disc * V)  # uniform induction from the polynomial
    assert out.mean_induction == pytest.approx(a_disc)
    assert model.rotor_mean_qs_induction(inp) == pytest.approx(a_disc * V)


def test_steady_start_gives_quasi_steady_values_at_once():
    for mode in ("bem", "nw"):
        model = FarWake(CALC_R, R, NB, FarWakeOptions(mode=mode))
        inp = _inputs(ct=0.75, a_nw=0.08, cq=0.04)
        out, _ = model.step(model.initial_state(inp), inp, 0.05)
        assert np.allclose(out.u_axial, out.a_fw * V, rtol=1e-6)


def test_tangential_induction_from_torque_coefficient():
    inp = _inputs(ct=0.7, cq=0.05, a_nw=0.1)
    lam = OMEGA * CALC_R / V
    model = FarWake(CALC_R, R, NB, FarWakeOptions(mode="bem"))
    out, _ = model.step(model.initial_state(inp), inp, 0.1)
    a = out.a_fw[0]
    assert np.allclose(out.u_tangential[0], 0.05 / (4 * (1 - a) * lam) * OMEGA * CALC_R)
    k = 0.7  # nw: reduced torque coefficient, total axial induction a_FW + a_NW
    model = FarWake(CALC_R, R, NB, FarWakeOptions(mode="nw", coupling_factor=k))
    out, _ = model.step(model.initial_state(inp), inp, 0.1)
    a_tot = out.a_fw[0] + 0.1
    assert np.allclose(out.u_tangential[0], k * 0.05 / (4 * (1 - a_tot) * lam) * OMEGA * CALC_R)


# ---------------------------------------------------------------- nw mode: coupling factor
def test_coupling_factor_drives_far_plus_near_wake_to_reference_bem():
    inp = _inputs(ct=np.linspace(0.5, 0.9, CALC_R.size), a_nw=0.06)
    model = FarWake(CALC_R, R, NB, FarWakeOptions(mode="nw"))
    hist, _ = _run(model, inp, t_end=150.0, dt=0.5)
    lo, hi = model.options.coupling_factor_bounds
    for out in hist:
        assert np.all((out.coupling_factor_sectional >= lo) & (out.coupling_factor_sectional <= hi))
    out = hist[-1]
    k = out.coupling_factor_sectional
    free = (k > lo + 1e-9) & (k < hi - 1e-9)
    assert free.sum() > 10
    ct_grid = np.mean(inp.ct_local, axis=0)
    matched = bem.axial_induction(ct_grid, k) + 0.06  # eq. 3.2 with sectional k
    assert np.allclose(matched[free], out.a_ref[free], atol=1e-6)


def test_coupling_factor_stays_clipped_for_extreme_near_wake():
    for a_nw, bound in ((0.0, 1.0), (1.0, 0.5)):  # no near wake / near wake > a_ref
        model = FarWake(CALC_R, R, NB, FarWakeOptions(mode="nw"))
        hist, _ = _run(model, _inputs(ct=0.7, a_nw=a_nw), t_end=60.0, dt=0.5)
        assert np.allclose(hist[-1].coupling_factor_sectional, bound)
        assert np.allclose(hist[-1].coupling_factor, bound)


def test_coupling_factor_time_lag_uses_fast_time_constant():
    inp = _inputs(ct=0.7, a_nw=0.05)
    model = FarWake(CALC_R, R, NB, FarWakeOptions(mode="nw"))
    target = FarWake(CALC_R, R, NB, FarWakeOptions(mode="nw")).initial_state(inp)
    k_star = target.coupling_factor_sectional[0]
    dt = 0.05
    hist, _ = _run(model, inp, t_end=30.0, dt=dt)
    k = np.array([h.coupling_factor_sectional[0] for h in hist])
    j = 8
    assert 0.5 < k_star[j] < 0.99
    remaining = (k[:, j] - k_star[j]) / (1.0 - k_star[j])  # from the start value 1.0
    t63 = (np.argmax(remaining < np.exp(-1.0)) + 1) * dt
    assert t63 == pytest.approx(hist[-1].tau_fast[j], rel=0.1)
    no_lag = FarWake(CALC_R, R, NB, FarWakeOptions(mode="nw", coupling_factor_lag=False))
    out, _ = _run(no_lag, inp, t_end=1.0, dt=dt)
    assert np.allclose(out[-1].coupling_factor_sectional[0], k_star, atol=1e-8)


def _blade_coupling_factor(kind, n, weights):
    """Blade coupling factor (eq. 3.5) of a rotor whose near wake takes a smooth share of the
    induction, a_NW(r) = 0.1 (r/R)^2, under thrust per metre dT(r) ~ (r/R)^2 (1 - r/R)^0.3,
    on ``n`` sections of the distribution ``kind`` (no lag: the sectional factors are those of
    3.3 at once); weights as the rotor passes them (force: per metre x section width)."""
    from aeroelastic.aero.radial import radial_points

    calc_r, trail_r = radial_points(kind, n, 0.03 * R, R)
    x = calc_r / R
    per_metre = np.broadcast_to(x**2 * (1.0 - x) ** 0.3, (NB, n))
    width = np.diff(trail_r)
    dT = per_metre * width if weights == "section_force" else per_metre
    opts = FarWakeOptions(mode="nw", coupling_factor_lag=False, coupling_factor_weights=weights)
    model = FarWake(calc_r, R, NB, opts, trail_r=trail_r)
    full = lambda a: np.broadcast_to(np.asarray(a, float), (NB, n)).copy()
    inp = FarWakeInputs(ct_local=full(0.75), inflow_angle=full(0.12), v_inf=full(V), dT=full(dT),
                        w_near_axial=full(0.1 * x**2 * V), azimuth=np.arange(NB) * 2 * np.pi / NB,
                        omega=OMEGA)
    out, _ = model.step(model.initial_state(), inp, 0.1)
    k = out.coupling_factor_sectional[0]
    # the thrust-weighted mean int k dT dr / int dT dr of the same k(r), by a fine quadrature
    fine = np.linspace(0.03 * R, R, 20001)
    k_fine = np.interp(fine, calc_r, k)
    w_fine = (fine / R) ** 2 * (1.0 - fine / R) ** 0.3
    return float(out.coupling_factor[0]), float(np.trapezoid(k_fine * w_fine, fine) / np.trapezoid(w_fine, fine))


def test_blade_coupling_factor_weighted_by_section_forces_is_the_thrust_weighted_mean():
    """Eq. 3.5 weighted by the sectional thrust forces (dT dr, default) is the thrust-weighted
    mean of k over the blade, whatever the point distribution; weighted by the thrust per
    metre (the literal eq. 3.5 with dT of eq. 2.6) it depends on the distribution: the closely
    spaced root and tip sections of a full cosine distribution get too much weight."""
    got = {}
    for kind in ("equidistant", "full_cosine"):
        for weights in ("section_force", "thrust_per_metre"):
            got[kind, weights] = _blade_coupling_factor(kind, 40, weights)
    for kind in ("equidistant", "full_cosine"):
        k, mean = got[kind, "section_force"]
        assert 0.55 < k < 0.95 and k == pytest.approx(mean, abs=2e-3)
    per_metre = [got[kind, "thrust_per_metre"][0] for kind in ("equidistant", "full_cosine")]
    forces = [got[kind, "section_force"][0] for kind in ("equidistant", "full_cosine")]
    assert abs(forces[0] - forces[1]) < 2e-3 < abs(per_metre[0] - per_metre[1])
    with pytest.raises(FarWakeError, match="coupling_factor_weights"):
        FarWakeOptions(coupling_factor_weights="per_length")


def test_fixed_coupling_factor_has_no_tip_loss_and_scales_thrust():
    k = 0.75
    model = FarWake(CALC_R, R, NB, FarWakeOptions(mode="nw", coupling_factor=k))
    outs = []
    for phi in (0.05, 0.4):
        out, _ = model.step(model.initial_state(), _inputs(ct=0.8, phi=phi), 0.1)
        outs.append(out)
        assert np.allclose(out.a_fw, bem.axial_induction(0.8, k))  # eq. 2.32
        assert np.allclose(out.coupling_factor, k)
    assert not np.allclose(outs[0].a_ref, outs[1].a_ref)  # reference has tip loss


# ---------------------------------------------------------------- adapted weights (3.6-3.7)
def test_adapted_weight_follows_with_the_slow_time_constant_of_hawc2():
    """3.7: the adapted weight approaches its value of 3.6 with the slow dynamic-inflow time
    constant, here computed by hand from the published HAWC2 form (Madsen et al. 2020:
    tau_2 = tau_2*(r/R) R / (v max(1 - 1.9266 a, 0.2)), a the rotor-mean far-wake induction):
    63.2 % of the way after tau_2, 86.5 % after 2 tau_2."""
    k, dt = 0.7, 0.05
    inp = _inputs(ct=0.8)
    model = FarWake(CALC_R, R, NB, FarWakeOptions(mode="nw", coupling_factor=k))
    hist, _ = _run(model, inp, t_end=70.0, dt=dt)
    a = bem.axial_induction(0.8, k)
    x = CALC_R / R
    tau2 = (-0.1667 * x**2 + 0.0881 * x + 2.0214) * R / (V * max(1 - 1.9266 * a, 0.2))
    slow = np.array([1 - h.fast_weight[0] for h in hist])  # [n, ns]
    target = np.clip(0.4 * _a_ref(inp) / a, 0, 1)  # 3.6 (slow filter, module docstring)
    progress = (slow - 0.4) / (target - 0.4)
    t = np.arange(1, len(hist) + 1) * dt
    for j in (0, 8, 15):
        assert abs(target[j] - 0.4) > 0.02
        assert np.interp(tau2[j], t, progress[:, j]) == pytest.approx(1 - np.exp(-1), abs=0.01)
        assert np.interp(2 * tau2[j], t, progress[:, j]) == pytest.approx(1 - np.exp(-2), abs=0.01)


# ---------------------------------------------------------------- symmetry, purity, errors
def test_symmetric_blades_identical_and_permutation_equivariant():
    model = FarWake(CALC_R, R, NB, FarWakeOptions(mode="nw"))
    out, _ = _run(model, _inputs(ct=0.7, a_nw=0.05, cq=0.03), t_end=2.0)
    for field in ("u_axial", "u_tangential", "coupling_factor_sectional", "a_ref", "a_fw"):
        arr = getattr(out[-1], field)
        assert np.allclose(arr, arr[:1]), field
    rng = np.random.default_rng(3)
    inp = _inputs(ct=0.7, a_nw=rng.uniform(0, 0.1, SHAPE), dT=rng.uniform(1, 2, SHAPE))
    perm = np.array([2, 0, 1])
    inp_p = dataclasses.replace(
        inp, w_near_axial=inp.w_near_axial[perm], dT=inp.dT[perm], azimuth=inp.azimuth[perm]
    )
    o, _ = _run(model, inp, t_end=2.0)
    op, _ = _run(model, inp_p, t_end=2.0)
    assert np.allclose(op[-1].coupling_factor, o[-1].coupling_factor[perm])
    assert np.allclose(op[-1].u_axial, o[-1].u_axial[perm])


def test_step_does_not_modify_state():
    model = FarWake(CALC_R, R, NB, FarWakeOptions(mode="nw"))
    inp = _inputs(ct=0.7, a_nw=0.05)
    state = model.initial_state(inp)
    copies = {k: v.copy() for k, v in dataclasses.asdict(state).items()}
    out1, _ = model.step(state, _inputs(ct=0.9, a_nw=0.02), 0.1)
    out2, _ = model.step(state, _inputs(ct=0.9, a_nw=0.02), 0.1)
    for k, v in dataclasses.asdict(state).items():
        assert np.array_equal(v, copies[k]), k
    assert np.array_equal(out1.u_axial, out2.u_axial)


def test_bad_input_and_options_raise_clear_errors():
    model = FarWake(CALC_R, R, NB)
    bad = dataclasses.replace(_inputs(), ct_local=np.ones((NB, 3)))
    with pytest.raises(FarWakeError, match="ct_local"):
        model.step(model.initial_state(), bad, 0.1)
    with pytest.raises(FarWakeError, match="v_inf"):
        model.step(model.initial_state(), _inputs(v=-1.0), 0.1)
    nan_dT = dataclasses.replace(_inputs(), dT=np.full(SHAPE, np.nan))
    with pytest.raises(FarWakeError, match="dT"):  # every field is checked at a steady start
        model.initial_state(nan_dT)
    checked = FarWake(CALC_R, R, NB, FarWakeOptions(check_inputs=True))
    with pytest.raises(FarWakeError, match="dT"):  # ... and in each step on request
        checked.step(checked.initial_state(), nan_dT, 0.1)
    nw = FarWake(CALC_R, R, NB, FarWakeOptions(mode="nw"))  # unchecked: a field that feeds
    nan_w = dataclasses.replace(_inputs(), w_near_axial=np.full(SHAPE, np.nan))
    with pytest.raises(FarWakeError, match="w_near_axial"):  # the induction is named once
        nw.step(nw.initial_state(), nan_w, 0.1)  # the induction is not finite
    with pytest.raises(FarWakeError, match="inflow_angle"):
        model.step(model.initial_state(),
                   dataclasses.replace(_inputs(), inflow_angle=np.full(SHAPE, np.nan)), 0.1)
    with pytest.raises(FarWakeError, match="mode"):
        FarWakeOptions(mode="vortex")
    with pytest.raises(FarWakeError, match="coupling_factor"):
        FarWakeOptions(mode="nw", coupling_factor=-0.2)
    with pytest.raises(FarWakeError, match="calc_r"):
        FarWake(np.array([10.0, 70.0]), R, NB)


# ---------------------------------------------------------------- independent BEM check
def test_unsteady_bem_with_velocity_triangle_converges_to_textbook_bem():
    """Time-marched unsteady BEM (linear polar) -> steady classical BEM within polynomial accuracy."""
    Rr, B, tsr, v = 40.0, 3, 7.0, 8.0
    omega = tsr * v / Rr
    r = np.linspace(0.25, 0.95, 20) * Rr
    cla, cd0, alpha_d = 2 * np.pi, 0.01, np.deg2rad(6.0)
    phi_opt = 2 / 3 * np.arctan(v / (omega * r))
    chord = 8 * np.pi * r / (B * cla * alpha_d) * (1 - np.cos(phi_opt))
    theta = phi_opt - alpha_d
    sigma = B * chord / (2 * np.pi * r)
    shape = (B, r.size)

    model = FarWake(r, Rr, B, FarWakeOptions(mode="bem"))
    state = model.initial_state()
    u_ax = u_t = np.zeros(shape)
    for _ in range(1000):
        v_oop, v_ip = v - u_ax, omega * r + u_t
        phi, v_rel = np.arctan2(v_oop, v_ip), np.hypot(v_oop, v_ip)
        cl = cla * (phi - theta)
        ct = bem.local_thrust_coefficient(v_rel, chord, B, cl, cd0, phi, r, v)
        cq = bem.local_torque_coefficient(v_rel, chord, B, cl, cd0, phi, r, v)
        inp = FarWakeInputs(ct, phi, np.full(shape, v), 0.5 * 1.225 * chord * v_rel**2 * cl,
                            azimuth=np.arange(B) * 2 * np.pi / B, omega=omega, cq_local=cq)
        out, state = model.step(state, inp, 0.2)
        u_ax, u_t = out.u_axial, out.u_tangential

    a_tb, ap_tb = np.zeros_like(r), np.zeros_like(r)  # classical BEM (Hansen, ch. 6)
    for _ in range(400):
        phi = np.arctan((1 - a_tb) * v / ((1 + ap_tb) * omega * r))
        cl = cla * (phi - theta)
        cn, ctn = cl * np.cos(phi) + cd0 * np.sin(phi), cl * np.sin(phi) - cd0 * np.cos(phi)
        F = 2 / np.pi * np.arccos(np.exp(-B / 2 * (Rr - r) / (r * np.sin(phi))))
        a_tb = 0.7 * a_tb + 0.3 / (4 * F * np.sin(phi) ** 2 / (sigma * cn) + 1)
        ap_tb = 0.7 * ap_tb + 0.3 / (4 * np.sin(phi) * np.cos(phi) / (sigma * ctn) - 1)
    inboard = r / Rr < 0.9
    assert np.max(np.abs(u_ax[0, inboard] / v - a_tb[inboard])) < 0.01
    assert np.allclose(u_t[0, inboard] / (omega * r[inboard]), ap_tb[inboard], rtol=0.05)


def test_annular_grid_averages_and_maps_back():
    from aeroelastic.aero.far_wake import AnnularGrid
    rng = np.random.default_rng(7)
    weights = rng.uniform(0.1, 1.0, CALC_R.size)
    grid = AnnularGrid(NB, weights / weights.sum())
    x, k = rng.standard_normal(SHAPE), rng.uniform(0.5, 1.0, NB)
    np.testing.assert_allclose(grid.to_grid(x), x.mean(axis=0, keepdims=True), atol=1e-15)
    np.testing.assert_allclose(grid.weighted_to_grid(k, x), (k[:, None] * x).mean(0, keepdims=True),
                               atol=1e-15)
    back = grid.to_blades(grid.to_grid(x))
    assert back.shape == SHAPE and np.all(back == back[:1])
    assert grid.rotor_mean(np.full((1, CALC_R.size), 2.5)) == pytest.approx(2.5)


def test_input_checks_do_not_change_results():
    inp = _inputs(ct=np.linspace(0.5, 0.9, CALC_R.size), a_nw=0.05, cq=0.03)
    plain = FarWake(CALC_R, R, NB, FarWakeOptions(mode="nw"))
    checked = FarWake(CALC_R, R, NB, FarWakeOptions(mode="nw", check_inputs=True))
    o1, s1 = plain.step(plain.initial_state(inp), inp, 0.1)
    o2, s2 = checked.step(checked.initial_state(inp), inp, 0.1)
    for f in dataclasses.fields(o1):
        np.testing.assert_array_equal(getattr(o1, f.name), getattr(o2, f.name))
    # scalar / per-blade rotor speed give the same as the full [nb, ns] array
    for omega in (np.full(NB, OMEGA), np.full(SHAPE, OMEGA)):
        o3, _ = plain.step(plain.initial_state(inp), dataclasses.replace(inp, omega=omega), 0.1)
        np.testing.assert_allclose(o3.u_tangential, o1.u_tangential, rtol=1e-14)


def test_polynomial_argument_limit_keeps_a_high_tip_speed_ratio_start_finite():
    """An NREL 5 MW runaway operating point (6 m/s, 16 rpm) started from zero induction:
    without the limit the tip induction explodes (C_T/F >> 2 where F -> 0); with it the run is
    finite and normal operation (C_T/F < 1.6) is unchanged."""
    import numpy as np
    from aeroelastic.aero.far_wake import FarWakeOptions
    from aeroelastic.aero.rotor import RotorAeroOptions
    from aeroelastic.validation._rotor_runs import OperatingPoint, nrel5mw_blade, steady_point

    blade = nrel5mw_blade(n_sections=40)
    op = OperatingPoint(6.0, 16.0, 0.0)
    unlimited = RotorAeroOptions(far_wake=FarWakeOptions(polynomial_argument_limit=None))
    with pytest.raises(FarWakeError):
        steady_point(blade, "bem", op, t_end=2.0, options=unlimited)
    res = steady_point(blade, "bem", op, t_end=2.0)
    assert np.all(np.isfinite(res.loads.force))
    normal = OperatingPoint(8.0, 9.2, 0.0)
    a = steady_point(blade, "bem", normal, t_end=60.0)
    b = steady_point(blade, "bem", normal, t_end=60.0, options=unlimited)
    assert a.thrust_n == pytest.approx(b.thrust_n, rel=1e-4)  # only the start-up differs (decaying)


@pytest.mark.parametrize("options", [
    FarWakeOptions(mode="nw"), FarWakeOptions(mode="bem"),
    FarWakeOptions(mode="nw", coupling_factor=0.8, adapted_weight_filter="fast"),
    FarWakeOptions(mode="nw", coupling_factor_lag=False, filter_tangential=False, polynomial_argument_limit=None),
    FarWakeOptions(mode="bem", tip_loss=False, adapt_weights=False),
])
def test_compiled_annular_step_equals_the_general_grid_code(options):
    """The annular grid's numba kernel and the grid-generic code of FarWake.step (used by the
    polar grid) give the same induction, coupling factors and states."""
    rng = np.random.default_rng(3)
    fast, general = FarWake(CALC_R, R, NB, options), FarWake(CALC_R, R, NB, options)
    general._compiled_step = False
    s_fast = s_gen = fast.initial_state()
    for i in range(30):
        inputs = _inputs(ct=rng.uniform(0.3, 1.4, SHAPE), phi=rng.uniform(0.05, 0.5, SHAPE),
                         a_nw=rng.uniform(0.0, 0.1, SHAPE), dT=rng.uniform(0.5, 2.0, SHAPE),
                         cq=rng.uniform(0.0, 0.2, SHAPE), v=V + rng.uniform(-1, 1, SHAPE))
        out_f, s_fast = fast.step(s_fast, inputs, 0.05)
        out_g, s_gen = general.step(s_gen, inputs, 0.05)
    for f in dataclasses.fields(out_f):
        np.testing.assert_allclose(getattr(out_f, f.name), getattr(out_g, f.name), rtol=1e-12,
                                   atol=1e-14, err_msg=f.name)
    for f in dataclasses.fields(s_fast):
        np.testing.assert_allclose(getattr(s_fast, f.name), getattr(s_gen, f.name), rtol=1e-12,
                                   atol=1e-14, err_msg=f.name)


@pytest.mark.parametrize("options", [FarWakeOptions(mode="nw"), FarWakeOptions(mode="bem")])
def test_advance_of_the_rotor_model_is_the_step_without_its_record(options):
    """``FarWake.advance`` (the rotor model's path: arrays, no input record) gives the same
    induction, coupling factors and states as ``step``, to the bit, and the same v_inf error."""
    rng = np.random.default_rng(5)
    a, b = FarWake(CALC_R, R, NB, options), FarWake(CALC_R, R, NB, options)
    assert a.compiled
    s_a = s_b = a.initial_state()
    for i in range(20):
        inputs = _inputs(ct=rng.uniform(0.3, 1.4, SHAPE), phi=rng.uniform(0.05, 0.5, SHAPE),
                         a_nw=rng.uniform(0.0, 0.1, SHAPE), dT=rng.uniform(0.5, 2.0, SHAPE),
                         cq=rng.uniform(0.0, 0.2, SHAPE), v=V + rng.uniform(-1, 1, SHAPE))
        out, s_a = a.step(s_a, inputs, 0.05)
        u, k, s_b = b.advance(s_b, inputs.ct_local, inputs.cq_local, inputs.inflow_angle,
                              inputs.v_inf, inputs.dT, inputs.w_near_axial, OMEGA, 0.05)
        assert np.array_equal(u[0], out.u_axial) and np.array_equal(u[1], out.u_tangential)
        assert np.array_equal(k, out.coupling_factor)
    for f in dataclasses.fields(s_a):
        assert np.array_equal(getattr(s_a, f.name), getattr(s_b, f.name)), f.name
    v = inputs.v_inf.copy()
    v[1, 2] = np.nan
    with pytest.raises(FarWakeError, match="v_inf"):
        b.advance(s_b, inputs.ct_local, None, inputs.inflow_angle, v, inputs.dT, None, OMEGA, 0.05)
    assert not FarWake(CALC_R, R, NB, FarWakeOptions(check_inputs=True)).compiled
