"""Far-wake induction: unsteady BEM (HAWC2 baseline) or the far wake of the coupled model.

Modes (``FarWakeOptions.mode``)
-------------------------------
``"bem"``: unsteady BEM with tip loss, the HAWC2 baseline: ``a = a(C_T / F)`` (eq. 2.11) on the
induction grid, filtered by the dynamic inflow model (2.12-2.17) with ``A_1, A_2 = 0.6, 0.4``.

``"nw"``: far wake of the coupled near/far wake model (thesis 2.2.2, 3.2; papers II section 5,
III section 4.1). Per step:

1. reference BEM induction with tip loss ``a_ref,QS = a(C_T / F)`` (eq. 2.11, 3.2);
2. coupling factor per blade and section, Newton update of eqs 3.3-3.4 towards
   ``a_ref,QS = a_FW,QS + a_NW`` with ``a_NW = w_near_axial / v_inf`` (the dynamic near-wake
   induction), time-lagged with the fast dynamic-inflow time constant ``tau_1`` (``k <- k +
   (1 - exp(-dt/tau_1)) dk``), clipped to ``[0.5, 1]`` and averaged per blade weighted by the
   sectional thrust ``dT`` (eq. 3.5). ``coupling_factor = <float>`` fixes ``k_FW`` instead
   (the original model, 2.32). Deviation from the seed (``coupling_factor_weights``): eq. 3.5
   weights with ``dT_j``, which eq. 2.6 defines as thrust per metre; by default we weight
   with the thrust *force* of the section, ``dT_j dr_j`` ("weighted by the sectional thrust
   forces", 3.4.1, whose stated purpose is to match the complete thrust of BEM): the
   discrete form of the thrust-weighted mean ``int k dT dr / int dT dr``, independent of the
   radial point distribution. Per metre (``"thrust_per_metre"``, the literal 3.5) over-weights
   the closely spaced tip and root sections of a cosine distribution: NREL 5 MW, 4 m/s, full
   cosine, 40 sections, +6.7 % power against BEM (per section force: 1.33 %, the seed's
   agreement of 4.3.2);
3. far-wake induction ``a_FW,QS = a(k_FW C_T)`` without tip loss (eq. 2.32);
4. adapted dynamic-inflow weights (3.6-3.7) low-pass filtered with ``tau_2``, see below.

Which filter gets the weight of eq. 3.6
---------------------------------------
The thesis writes ``A_1,FW = 0.4 a_ref / a_FW`` and states the purpose: "roughly 40 % of the
total induction are considered to be reacting slowly, as in the original dynamic inflow model
(2.12)". In 2.12 the weight 0.4 belongs to the *slow* filter (``tau_2 > tau_1``). The total
quasi-steady induction of the coupled model is ``a_FW + a_NW ~ a_ref``; the slowly reacting
part is ``A_slow a_FW``, so ``A_slow a_FW = 0.4 a_ref`` gives exactly 40 % of the total only if
the weight goes to the slow filter. Putting it on the fast filter instead would leave
``a_FW - 0.4 a_ref`` (less than 40 %) slow and contradict the stated intent. So by default
(``adapted_weight_filter="slow"``) ``A_2,FW = 0.4 a_ref / a_FW`` (the 0.4 is ``1 - A_1`` of
2.12) and ``A_1,FW = 1 - A_2,FW``; ``"fast"`` gives the literal reading. The quasi-steady value
is clipped to ``[0, 1]`` (not in the thesis: near the tip ``a_ref / a_FW`` can exceed 2.5) and
falls back to the 2.12 weight where ``a_FW ~ 0``.

Tangential induction
--------------------
Quasi-steady ``a' = C_Q / (4 (1 - a) lambda_r)`` (``bem.tangential_induction``, HAWC2). In ``nw``
mode the far wake uses the same reduced-load logic as the axial far wake: torque coefficient
``k_FW C_Q`` and no tip loss; ``1 - a`` uses the total axial induction of the annulus, ``a_FW,QS +
a_NW``. (The seed gives no formula; paper II section 6.1.3 only shows that the far-wake part of
the coupled model carries the tangential induction of the far wake and of the other blades.)
Both components go through the same dynamic inflow filters (``filter_tangential``). Without
``cq_local`` in the inputs the tangential induction is zero.

Induction grid
--------------
Annular elements (thesis 2.1.2 simplified as in paper III section 2.2): ``AnnularGrid`` maps
blade values ``[nb, ns]`` to grid values ``[n_az=1, ns]`` (blade average of ``C_T``) and grid
induction back to each blade. The blade azimuth is carried so a polar grid (2.1.2, 3.5) can
replace ``AnnularGrid`` behind the same ``step``.

Sign convention: ``u_axial > 0`` reduces the axial flow (``v_oop = v_inf - u_axial``, eq. 2.1,
``u_tot = u_FW + W`` eq. 2.31); ``u_tangential > 0`` increases the in-plane speed (eq. 2.2).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from aeroelastic.aero.bem import (
    MIN_AXIAL_FLOW_FRACTION,
    PrandtlTipLoss,
    induction_polynomial,
    induction_polynomial_slope,
    tip_loss_kernel,
)
from aeroelastic.aero.dynamic_inflow import (
    DynamicInflow,
    DynamicInflowOptions,
    annulus_area_weights,
    filter_with_decay,
    loading_scales,
)
from aeroelastic.aero.records import record

_MODES = ("bem", "nw")
COUPLING_FACTOR_WEIGHTS = ("section_force", "thrust_per_metre")
_EPS_A = 1e-8  # induction below which the adapted weight falls back to 2.12
_V_MIN = 1e-6


class FarWakeError(ValueError):
    """Bad far-wake option or input; the message names the field."""


@dataclass(frozen=True)
class FarWakeOptions:
    """Switches of the far-wake model (each Pirrung modification can be turned off)."""

    mode: str = "bem"
    coupling_factor: float | None = None  # None: computed (3.3-3.5); a number: fixed (2.32)
    adapt_weights: bool = True  # 3.6-3.7 (nw mode)
    tip_loss: bool = True  # bem mode (a_ref always has tip loss)
    adapted_weight_filter: str = "slow"  # filter that gets the weight of 3.6 (see module doc)
    coupling_factor_bounds: tuple[float, float] = (0.5, 1.0)  # clip before averaging (3.5)
    # weights of the blade average 3.5: "section_force" dT_j dr_j [N] (ours, a deviation, see
    # the module docstring) or "thrust_per_metre" dT_j [N/m] (eq. 3.5 with dT of eq. 2.6)
    coupling_factor_weights: str = "section_force"
    coupling_factor_lag: bool = True  # time lag tau_1 on the sectional coupling factors
    initial_coupling_factor: float = 1.0  # start value without inputs (thesis gives none)
    filter_tangential: bool = True  # dynamic inflow on the tangential induction too
    # validate every input field (finite, shape) in each step as initial_state(inputs) does;
    # without it a step checks shapes, v_inf > 0 and that the induction came out finite
    check_inputs: bool = False
    # |k C_T / F| at most this in the polynomial of 2.11 / 2.32 (ours, not in the seed: the
    # polynomial fits Glauert's correction only up to C_T ~ 1.5-2; beyond it, e.g. at the tip
    # (F -> 0) of a rotor starting at a high tip speed ratio, it explodes; AeroDyn limits C_T
    # to +-2 likewise). Normal operation stays below 1.6 (NREL 5 MW, 4-25 m/s). None: no limit.
    polynomial_argument_limit: float | None = 2.0
    dynamic_inflow: DynamicInflowOptions = field(default_factory=DynamicInflowOptions)
    # induction grid: annular elements (paper III 2.2) or HAWC2's polar grid (thesis 2.1.2,
    # aeroelastic.aero.polar_grid) with this many azimuthal grid points
    induction: str = "annulus"
    polar_grid_azimuths: int = 16

    def __post_init__(self):
        if self.induction not in ("annulus", "polar_grid"):
            raise FarWakeError("aero.far_wake.induction must be 'annulus' or 'polar_grid', "
                               f"got {self.induction!r}")
        if self.polar_grid_azimuths < 2:
            raise FarWakeError(f"aero.far_wake.polar_grid_azimuths must be >= 2, got {self.polar_grid_azimuths}")
        lim = self.polynomial_argument_limit
        if lim is not None and not (np.isfinite(lim) and lim > 0):
            raise FarWakeError(f"aero.far_wake.polynomial_argument_limit must be > 0 or None, got {lim!r}")
        if self.mode not in _MODES:
            raise FarWakeError(f"FarWakeOptions.mode must be one of {_MODES}, got {self.mode!r}")
        if self.coupling_factor is not None and not (
            np.isfinite(self.coupling_factor) and self.coupling_factor > 0
        ):
            raise FarWakeError(
                f"FarWakeOptions.coupling_factor must be > 0 or None, got {self.coupling_factor}"
            )
        lo, hi = self.coupling_factor_bounds
        if not (0 < lo <= hi):
            raise FarWakeError(
                f"FarWakeOptions.coupling_factor_bounds must satisfy 0 < lo <= hi, got {(lo, hi)}"
            )
        if self.coupling_factor_weights not in COUPLING_FACTOR_WEIGHTS:
            raise FarWakeError(
                f"aero.far_wake.coupling_factor_weights must be one of {COUPLING_FACTOR_WEIGHTS}, "
                f"got {self.coupling_factor_weights!r}"
            )
        if self.adapted_weight_filter not in ("slow", "fast"):
            raise FarWakeError(
                "FarWakeOptions.adapted_weight_filter must be 'slow' or 'fast', "
                f"got {self.adapted_weight_filter!r}"
            )
        if not (np.isfinite(self.initial_coupling_factor) and self.initial_coupling_factor > 0):
            raise FarWakeError(
                "FarWakeOptions.initial_coupling_factor must be > 0, "
                f"got {self.initial_coupling_factor}"
            )


@dataclass(frozen=True)
class FarWakeInputs:
    """Per blade and section ``[nb, ns]`` unless noted.

    ``ct_local``: local thrust coefficient of eq. 2.8 (quasi-steady polar); ``inflow_angle``:
    phi of eq. 2.3 [rad]; ``v_inf``: free wind normal to the rotor [m/s]; ``dT``: the weights
    of eq. 3.5, per ``FarWakeOptions.coupling_factor_weights`` the thrust force of the section
    [N] (thrust per unit length times the section width, default) or the thrust per unit
    length [N/m]; ``w_near_axial``: near-wake axial
    induced velocity [m/s] (``a_NW`` of 3.2), None = 0; ``azimuth``: blade azimuth ``[nb]``
    [rad]; ``omega``: rotor speed [rad/s] (scalar or ``[nb]``); ``cq_local``: local torque
    coefficient (``bem.local_torque_coefficient``), None = no tangential induction;
    ``v_inf_grid``: free wind normal to the rotor at the grid points ``[n_az, ns]`` (polar
    grid), None = interpolated from the blades' ``v_inf``.
    """

    ct_local: np.ndarray
    inflow_angle: np.ndarray
    v_inf: np.ndarray
    dT: np.ndarray
    w_near_axial: np.ndarray | None = None
    azimuth: np.ndarray | None = None
    omega: float | np.ndarray = 0.0
    cq_local: np.ndarray | None = None
    v_inf_grid: np.ndarray | None = None


@dataclass(frozen=True)
class FarWakeOutputs:
    """Induced velocities at the blades and the model's internals (``[nb, ns]`` unless noted)."""

    u_axial: np.ndarray  # m/s, eq. 2.31's u_FW (dynamic)
    u_tangential: np.ndarray  # m/s
    coupling_factor: np.ndarray  # [nb], eq. 3.5 (1 in bem mode)
    coupling_factor_sectional: np.ndarray  # [nb, ns], eqs 3.3-3.4 after lag and clipping
    a_ref: np.ndarray  # reference BEM induction with tip loss, QS (2.11)
    a_fw: np.ndarray  # far-wake induction actually used, QS (2.32; = a_ref in bem mode)
    tip_loss: np.ndarray  # Prandtl F per blade and section
    fast_weight: np.ndarray  # A_1 used by the dynamic inflow filters
    tau_fast: np.ndarray  # [ns] tau_1, s
    tau_slow: np.ndarray  # [ns] tau_2, s
    mean_induction: float  # u_FW,QS / v_inf, rotor mean (2.15-2.16)


@dataclass(frozen=True)
class FarWakeState:
    """Filter states on the grid ``[2 (axial, tangential), n_az, ns]`` [m/s], coupling factors
    ``[nb, ns]`` and the low-pass filtered adapted weight of eq. 3.6 ``[n_az, ns]``."""

    u_fast: np.ndarray
    u_slow: np.ndarray
    coupling_factor_sectional: np.ndarray
    adapted_weight: np.ndarray


class AnnularGrid:
    """Induction grid of annular elements (one grid point per radius, ``n_az = 1``).

    The only place where blade quantities meet the grid: a polar grid (thesis 2.1.2) would
    interpolate in azimuth here, with the same shapes on the blade side.
    """

    n_azimuth = 1

    def __init__(self, n_blades: int, area_weights: np.ndarray):
        self.n_blades = int(n_blades)
        self.area_weights = np.asarray(area_weights, dtype=float)
        self._blade_rows = np.zeros(self.n_blades, dtype=np.intp)  # grid row seen by each blade
        self._mean_row = np.full((1, self.n_blades), 1.0 / self.n_blades)  # blade average
        self._mean_weights = np.tile(self.area_weights, self.n_azimuth) / self.n_azimuth

    def to_grid(self, blade_values: np.ndarray, azimuth=None) -> np.ndarray:
        """``[nb, ns]`` -> ``[n_az, ns]``: the blade average (azimuthal average of the annulus)."""
        return np.dot(self._mean_row, blade_values)

    def weighted_to_grid(self, blade_weights: np.ndarray, blade_values: np.ndarray) -> np.ndarray:
        """``to_grid(blade_weights[:, None] * blade_values)`` (e.g. ``k_FW C_T``) in one product."""
        return np.dot((blade_weights * (1.0 / self.n_blades))[None], blade_values)

    def to_blades(self, grid_values: np.ndarray, azimuth=None) -> np.ndarray:
        """``[..., n_az, ns]`` -> ``[..., nb, ns]``: grid value at each blade's position."""
        return grid_values.take(self._blade_rows, axis=-2)

    def rotor_mean(self, grid_values: np.ndarray) -> float:
        """Rotor-mean (area weighted) of a grid field ``[n_az, ns]``."""
        return float(np.dot(grid_values.reshape(-1), self._mean_weights))


class FarWake:
    """Far wake / unsteady BEM induction of one rotor (see module docstring).

    Everything that depends on geometry or options only is precomputed here; ``step`` checks
    shapes and ``v_inf > 0`` and that the result is finite (naming the bad input field if it is
    not); ``FarWakeOptions.check_inputs`` or ``initial_state(inputs)`` check every field.
    """

    def __init__(self, calc_r, rotor_radius: float, n_blades: int,
                 options: FarWakeOptions | None = None, trail_r=None):
        self.calc_r = np.asarray(calc_r, dtype=float)
        self.rotor_radius = float(rotor_radius)
        self.n_blades = int(n_blades)
        self.options = options or FarWakeOptions()
        if self.calc_r.ndim != 1 or self.calc_r.size < 1:
            raise FarWakeError("FarWake: calc_r must be a 1-D array of section radii")
        if not self.rotor_radius > 0 or np.any(self.calc_r <= 0) or np.any(
            self.calc_r > self.rotor_radius
        ):
            raise FarWakeError(
                "FarWake: need 0 < calc_r <= rotor_radius, got calc_r in "
                f"[{self.calc_r.min()}, {self.calc_r.max()}], R = {self.rotor_radius}"
            )
        if self.n_blades < 1:
            raise FarWakeError(f"FarWake: n_blades must be >= 1, got {n_blades}")
        opts = self.options
        nb, ns = self.shape = (self.n_blades, self.calc_r.size)
        self.radius_ratio = self.calc_r / self.rotor_radius
        weights = annulus_area_weights(self.calc_r, self.rotor_radius, trail_r)
        self._polar = opts.induction == "polar_grid"
        if self._polar:
            from aeroelastic.aero.polar_grid import PolarGrid

            self.grid = PolarGrid(self.n_blades, weights, opts.polar_grid_azimuths)
        else:
            self.grid = AnnularGrid(self.n_blades, weights)
        self.inflow = DynamicInflow(self.radius_ratio, self.rotor_radius, opts.dynamic_inflow)
        self._default_fast = float(opts.dynamic_inflow.fast_weight)
        # radii broadcast to [nb, ns]: same-shape arithmetic in each step
        self._tip_loss_fn = PrandtlTipLoss(
            self.n_blades, np.broadcast_to(self.calc_r, self.shape), self.rotor_radius
        )
        self._nw = opts.mode == "nw"
        self._adapt = self._nw and opts.adapt_weights
        self._computed_k = self._nw and opts.coupling_factor is None
        # constant outputs (read-only, shared by all steps)
        k_fixed = 1.0 if not self._nw else float(opts.coupling_factor or 1.0)
        self._r_min = float(self.calc_r.min())
        self._k_fixed_sectional = _read_only(np.full(self.shape, k_fixed))
        self._k_fixed_blade = _read_only(np.full(nb, k_fixed))
        self._default_fast_blades = _read_only(np.full(self.shape, self._default_fast))
        self._k_fixed = k_fixed
        self._zeros = _read_only(np.zeros(self.shape))
        self._hawc2_inflow = opts.dynamic_inflow.time_constants == "hawc2_2020"
        # the annular grid steps in one compiled kernel; the polar grid by the general code
        self._compiled_step = not self._polar
        lo, hi = opts.coupling_factor_bounds
        tip = self._tip_loss_fn
        self._annular_constants = (
            tip.exponent, tip._min_sin, tip.floor, self.calc_r, self.grid.area_weights,
            self.inflow._tau_shape, self.rotor_radius, self._hawc2_inflow, self._nw,
            self._computed_k, opts.coupling_factor_lag, self._adapt,
            opts.adapted_weight_filter == "slow", opts.filter_tangential, opts.tip_loss,
            self._k_fixed, float(lo), float(hi), self._limit(), self._default_fast)
        self._omega_grid = np.empty(ns)  # rotor speed at the grid radii (scratch)

    # ------------------------------------------------------------------ inputs
    def _blade_array(self, name, value):
        arr = np.asarray(value, dtype=float)
        try:
            arr = np.broadcast_to(arr, self.shape)
        except ValueError:
            raise FarWakeError(
                f"FarWakeInputs.{name}: shape {np.shape(value)} does not fit [nb, ns] = {self.shape}"
            ) from None
        if not np.all(np.isfinite(arr)):
            raise FarWakeError(f"FarWakeInputs.{name}: contains NaN or inf")
        return arr

    def _inputs(self, inputs: FarWakeInputs):
        """All input fields as ``[nb, ns]`` arrays, each checked (shape, finite, v_inf > 0)."""
        ct = self._blade_array("ct_local", inputs.ct_local)
        phi = self._blade_array("inflow_angle", inputs.inflow_angle)
        v = self._blade_array("v_inf", inputs.v_inf)
        dT = self._blade_array("dT", inputs.dT)
        w = 0.0 if inputs.w_near_axial is None else inputs.w_near_axial
        w = self._blade_array("w_near_axial", w)
        cq = None if inputs.cq_local is None else self._blade_array("cq_local", inputs.cq_local)
        omega = np.asarray(inputs.omega, dtype=float)
        if omega.ndim == 1:
            omega = omega[:, None]
        omega = self._blade_array("omega", omega)
        if np.any(v <= 0):
            raise FarWakeError("FarWakeInputs.v_inf: must be > 0 (wind normal to the rotor)")
        return ct, phi, v, dT, w, cq, omega

    def _fit(self, name, value):
        """``value`` as a float ``[nb, ns]`` array; the cheap path for arrays already so."""
        if type(value) is np.ndarray and value.shape == self.shape and value.dtype == np.float64:
            return value
        return self._blade_array(name, value)

    def _step_inputs(self, inputs: FarWakeInputs):
        """Inputs of a step with shape checks only (``v_inf > 0`` is checked in ``step``)."""
        fit = self._fit
        ct, phi, v, dT = (fit("ct_local", inputs.ct_local), fit("inflow_angle", inputs.inflow_angle),
                          fit("v_inf", inputs.v_inf), fit("dT", inputs.dT))
        w = None if inputs.w_near_axial is None else fit("w_near_axial", inputs.w_near_axial)
        cq = None if inputs.cq_local is None else fit("cq_local", inputs.cq_local)
        omega = inputs.omega
        if isinstance(omega, (int, float, np.floating)):
            omega = float(omega)
        else:
            omega = np.asarray(omega, dtype=float)
            if omega.shape == (self.n_blades,):
                omega = float(np.add.reduce(omega)) / self.n_blades  # blade average, as to_grid
            else:
                omega = self.grid.to_grid(fit("omega", omega))
        return ct, phi, v, dT, w, cq, omega

    def _set_azimuth(self, inputs: FarWakeInputs) -> None:
        """Polar grid: this step's blade azimuths (the annular grid does not need them)."""
        if self._polar:
            if inputs.azimuth is None:
                raise FarWakeError("FarWakeInputs.azimuth: the polar grid needs the blade azimuths")
            self.grid.set_azimuth(inputs.azimuth)

    def _grid_wind(self, inputs: FarWakeInputs, v: np.ndarray) -> np.ndarray:
        """Free wind on the grid: given at the grid points, else from the blades."""
        if inputs.v_inf_grid is None:
            return self.grid.to_grid(v)
        vg = np.asarray(inputs.v_inf_grid, dtype=float)
        if vg.shape != (self.grid.n_azimuth, self.calc_r.size) or not np.all(vg > 0.0):
            raise FarWakeError(f"FarWakeInputs.v_inf_grid: shape {vg.shape} (expected "
                               f"{(self.grid.n_azimuth, self.calc_r.size)}) or not > 0")
        return vg

    def _at_blades(self, grid_values):
        """Grid values where eqs 3.3-3.4 need them per blade: broadcast (annulus) or
        interpolated at the blades (polar grid)."""
        return self.grid.to_blades(grid_values) if self._polar else grid_values

    # ------------------------------------------------------------------ quasi-steady parts
    def _poly(self, x: np.ndarray) -> np.ndarray:
        """Eqs 2.11 / 2.32 at ``x = k C_T / F``, with the argument limit of the options."""
        lim = self.options.polynomial_argument_limit
        if lim is not None:
            x = np.clip(x, -lim, lim)
        return induction_polynomial(x)

    def _limit(self) -> float:
        lim = self.options.polynomial_argument_limit
        return math.inf if lim is None else float(lim)

    def _tip_loss(self, phi):
        return self._tip_loss_fn(phi)

    def _coupling_update(self, k, ct_grid, a_ref_grid, a_nw, lag):
        """Newton step of eqs 3.3-3.4 per blade and section, lagged, clipped.

        ``k``, ``a_nw``: ``[nb, ns]``; ``ct_grid``, ``a_ref_grid``: grid values ``[n_az, ns]`` at
        the blades (broadcast); ``lag``: ``[ns]`` or a number.
        """
        lo, hi = self.options.coupling_factor_bounds
        x = k * ct_grid
        lim = self.options.polynomial_argument_limit
        if lim is not None:
            x = np.clip(x, -lim, lim)
        residual = induction_polynomial(x)
        residual += a_nw
        np.subtract(a_ref_grid, residual, out=residual)  # a_ref - (a_FW(k) + a_NW)
        slope = induction_polynomial_slope(x)
        slope *= ct_grid  # da_FW / dk, eq. 3.4
        ok = np.abs(slope) > 1e-12
        residual /= np.where(ok, slope, np.inf)  # dk (0 where the slope vanishes)
        residual *= lag
        residual += k
        np.maximum(residual, lo, out=residual)
        np.minimum(residual, hi, out=residual)
        return residual

    def _blade_average(self, k_sectional, dT, dT_total=None):
        """Thrust-weighted blade average of the sectional coupling factors, eq. 3.5
        (``dT_total``: ``dT`` summed over the sections, if already at hand)."""
        total = np.add.reduce(dT, axis=1) if dT_total is None else dT_total
        weighted = np.add.reduce(k_sectional * dT, axis=1)
        ok = np.abs(total) > 1e-12
        if ok.all():
            weighted /= total
            return weighted
        plain = np.add.reduce(k_sectional, axis=1) / k_sectional.shape[1]
        return np.where(ok, weighted / np.where(ok, total, 1.0), plain)

    def _far_wake_induction(self, k_blade, ct):
        """``a_FW,QS = a(k_FW C_T)`` on the grid, eq. 2.32 (no tip loss)."""
        return self._poly(self.grid.weighted_to_grid(k_blade, ct))

    def _quasi_steady(self, k_blade, ct, F, v_grid, a_nw, cq, omega, a_ref=None):
        """QS grid fields: ``a_ref, a_fw, u_qs[2 (axial, tangential), n_az, ns]``.

        ``k_blade[nb]`` blade coupling factors (nw mode; ignored in bem mode), ``F`` tip loss,
        ``v_grid`` free wind on the grid, ``a_nw`` near-wake induction factor ``[nb, ns]`` or
        None, ``omega`` a float or grid values, ``a_ref`` the reference induction if at hand.
        """
        g = self.grid
        if a_ref is None:
            a_ref = self._poly(g.to_grid(ct / F))  # 2.11, with tip loss
        if not self._nw:
            a_fw = a_ref if self.options.tip_loss else self._poly(g.to_grid(ct))
            a_total = a_fw
            cq_fw = None if cq is None else g.to_grid(cq)
        else:
            a_fw = self._far_wake_induction(k_blade, ct)  # 2.32, no tip loss
            a_total = a_fw if a_nw is None else a_fw + g.to_grid(a_nw)
            cq_fw = None if cq is None else g.weighted_to_grid(k_blade, cq)
        u_qs = np.empty((2,) + a_fw.shape)
        np.multiply(a_fw, v_grid, out=u_qs[0])
        if cq_fw is None:
            u_qs[1] = 0.0
        else:
            # a' Omega r = C_Q / (4 (1 - a) lambda_r) Omega r = C_Q v / (4 (1 - a)) where the
            # rotor turns (|lambda_r| > 1e-5), bem.tangential_induction
            flow = 1.0 - a_total
            np.maximum(flow, MIN_AXIAL_FLOW_FRACTION, out=flow)
            u_t = np.multiply(cq_fw, v_grid, out=u_qs[1])
            u_t /= flow
            u_t *= 0.25
            if type(omega) is not float or (
                abs(omega) * self._r_min <= 1e-5 * np.maximum.reduce(v_grid, axis=None)
            ):  # some section does not turn
                u_t *= np.abs(omega * self.calc_r) > 1e-5 * v_grid
        return a_ref, a_fw, u_qs

    def _adapted_weight_qs(self, a_ref, a_fw):
        """Quasi-steady weight of eq. 3.6 on the filter chosen by ``adapted_weight_filter``."""
        base = 1.0 - self._default_fast  # the 0.4 of eq. 3.6 (slow weight of 2.12)
        ok = np.abs(a_fw) > _EPS_A
        ratio = a_ref / np.where(ok, a_fw, 1.0)
        ratio *= base
        ratio = np.where(ok, ratio, base)
        np.maximum(ratio, 0.0, out=ratio)
        np.minimum(ratio, 1.0, out=ratio)
        return ratio

    def _fast_weight(self, adapted):
        if not self._adapt:
            return self._default_fast
        return 1.0 - adapted if self.options.adapted_weight_filter == "slow" else adapted

    def _rotor_mean_wind(self, v_grid) -> float:
        """Rotor-mean free wind (2.15-2.16), held >= 1e-6 m/s."""
        return max(self.grid.rotor_mean(v_grid), _V_MIN)

    # ------------------------------------------------------------------ state
    def initial_state(self, inputs: FarWakeInputs | None = None, iterations: int = 50) -> FarWakeState:
        """Without inputs: no induction, ``k = initial_coupling_factor`` (or the fixed value).

        With inputs (every field checked): steady start, filters at the quasi-steady values
        and (nw mode, computed coupling factor) the sectional coupling factors iterated to
        ``a_ref = a_FW + a_NW`` without lag (``iterations`` Newton steps, clipped).
        """
        opts = self.options
        nb, ns = self.shape
        n_az = self.grid.n_azimuth
        k0 = opts.coupling_factor if opts.coupling_factor is not None else opts.initial_coupling_factor
        if opts.mode == "bem":
            k0 = 1.0
        k = np.full(self.shape, float(k0))
        if inputs is None:
            # 3.6 with a_ref = a_FW: the 2.12 slow weight
            zeros = np.zeros((2, n_az, ns))
            adapted = np.full((n_az, ns), 1.0 - self._default_fast)
            return FarWakeState(zeros, zeros.copy(), k, adapted)
        self._set_azimuth(inputs)
        ct, phi, v, dT, w, cq, omega = self._inputs(inputs)
        F = self._tip_loss(phi)
        a_nw = w / v
        if self._computed_k:
            g = self.grid
            a_ref = self._poly(g.to_grid(ct / F))
            ct_grid = g.to_grid(ct)
            ct_b, a_ref_b = self._at_blades(ct_grid), self._at_blades(a_ref)
            for _ in range(iterations):  # fixed-point on the whole [nb, ns] array at once
                k = self._coupling_update(k, ct_b, a_ref_b, a_nw, 1.0)
        k_blade = self._blade_average(k, dT)
        v_grid = self._grid_wind(inputs, v)
        a_ref, a_fw, u = self._quasi_steady(k_blade, ct, F, v_grid, a_nw, cq, self.grid.to_grid(omega))
        adapted = self._adapted_weight_qs(a_ref, a_fw)
        return FarWakeState(u, u.copy(), k, adapted)

    # ------------------------------------------------------------------ step
    def step(self, state: FarWakeState, inputs: FarWakeInputs, dt: float):
        """Advance one time step: ``(FarWakeOutputs, new_state)``; ``state`` is not modified."""
        if not 0.0 < dt < math.inf:
            raise FarWakeError(f"FarWake.step: dt must be > 0, got {dt}")
        opts = self.options
        g = self.grid
        if opts.check_inputs:
            self._inputs(inputs)
        self._set_azimuth(inputs)
        ct, phi, v, dT, w, cq, omega = self._step_inputs(inputs)
        if self._compiled_step and inputs.v_inf_grid is None:  # (else the general code)
            return self._annular_step(state, inputs, dt, ct, phi, v, dT, w, cq, omega)
        if not np.minimum.reduce(v, axis=None) > 0.0:
            raise FarWakeError("FarWakeInputs.v_inf: must be > 0 (wind normal to the rotor)")
        F = self._tip_loss(phi)
        a_nw = None if (w is None or not self._nw) else w / v
        v_grid = self._grid_wind(inputs, v)
        v_mean = self._rotor_mean_wind(v_grid)

        # coupling factors (3.3-3.5)
        a_ref = None
        if not self._computed_k:
            k_sec, k_blade = self._k_fixed_sectional, self._k_fixed_blade
        else:
            k_prev = state.coupling_factor_sectional
            ct_grid = g.to_grid(ct)
            a_ref = self._poly(g.to_grid(ct / F))
            dT_total = np.add.reduce(dT, axis=1)
            lag = 1.0
            if opts.coupling_factor_lag:
                # tau_1 from the far-wake loading with the previous coupling factors
                a_prev = self._far_wake_induction(self._blade_average(k_prev, dT, dT_total), ct)
                a_prev *= v_grid
                a_mean_prev = g.rotor_mean(a_prev) / v_mean
                lag = np.exp(-dt / self.inflow.fast_time_constant(v_mean, a_mean_prev))
                np.subtract(1.0, lag, out=lag)
            k_sec = self._coupling_update(k_prev, self._at_blades(ct_grid), self._at_blades(a_ref),
                                          0.0 if a_nw is None else a_nw, lag)
            k_blade = self._blade_average(k_sec, dT, dT_total)

        # quasi-steady far wake on the grid and the dynamic inflow filters
        a_ref, a_fw, u_qs = self._quasi_steady(k_blade, ct, F, v_grid, a_nw, cq, omega, a_ref)
        a_mean = g.rotor_mean(u_qs[0]) / v_mean  # u_FW,QS / v_inf (2.15-2.16)
        taus = self.inflow.time_constant_array(v_mean, a_mean)  # [2 (tau_1, tau_2), ns]
        decay = np.divide(-dt, taus)
        np.exp(decay, out=decay)
        if self._adapt:
            adapted = filter_with_decay(
                state.adapted_weight, self._adapted_weight_qs(a_ref, a_fw), decay[1]
            )
        else:
            adapted = state.adapted_weight
        fast = self._fast_weight(adapted)
        u_dyn, u_fast, u_slow = self.inflow.filter(
            state.u_fast, state.u_slow, u_qs, decay[0], decay[1], fast
        )
        if not opts.filter_tangential:
            u_dyn[1] = u_qs[1]
        if not math.isfinite(np.dot(u_dyn.reshape(-1), u_dyn.reshape(-1))):
            self._inputs(inputs)  # names the bad field, if it is an input
            raise FarWakeError("FarWake.step: the induction is not finite")

        u_blades = g.to_blades(u_dyn)
        a_ref_blades = g.to_blades(a_ref)
        outputs = FarWakeOutputs(
            u_axial=u_blades[0],
            u_tangential=u_blades[1],
            coupling_factor=k_blade,
            coupling_factor_sectional=k_sec,
            a_ref=a_ref_blades,
            a_fw=a_ref_blades if a_fw is a_ref else g.to_blades(a_fw),
            tip_loss=F,
            fast_weight=self._default_fast_blades if not self._adapt else g.to_blades(fast),
            tau_fast=taus[0],
            tau_slow=taus[1],
            mean_induction=a_mean,
        )
        return outputs, FarWakeState(u_fast, u_slow, k_sec, adapted)

    @property
    def compiled(self) -> bool:
        """True where :meth:`advance` applies (the annular grid: one compiled kernel)."""
        return self._compiled_step and not self.options.check_inputs

    def advance(self, state: FarWakeState, ct, cq, phi, v, dT, w, omega: float, dt: float):
        """:meth:`step` on the annular grid for a caller whose inputs are the model's float
        ``[nb, ns]`` arrays by construction (the rotor model): no input record, no shape
        checks; ``cq``, ``w``: ``None`` as in :class:`FarWakeInputs`; ``omega`` a number.
        Returns ``(u[2 (axial, tangential), nb, ns], coupling_factor[nb], new_state)``."""
        blade_out, _, k_blade, _, new = self._annular_kernel_step(state, dt, ct, phi, v, dT, w,
                                                                   cq, float(omega), None)
        return blade_out[:2], k_blade if self._computed_k else self._k_fixed_blade, new

    def _annular_kernel_step(self, state, dt, ct, phi, v, dT, w, cq, omega, inputs):
        """``_annular_step_kernel`` and the new state: ``(blade_out, grid_out, k_blade, a_mean,
        new_state)``; ``v_inf > 0`` and a finite result checked (``inputs``, if given, to name
        a bad field)."""
        ns = self.shape[1]
        if type(omega) is float:
            omega_grid = self._omega_grid
            omega_grid.fill(omega)
        else:
            omega_grid = np.ascontiguousarray(np.asarray(omega, dtype=float).reshape(ns))
        nb = self.n_blades
        blade_out = np.empty((7, nb, ns))  # u_axial, u_tangential, k_sec, a_ref, a_fw, F, fast
        grid_out = np.empty((7, ns))  # u_fast[2], u_slow[2], tau_1, tau_2, adapted weight
        k_blade = np.empty(nb)
        a_mean, power, v_min = _annular_step_kernel(
            ct, phi, v, dT, self._zeros if w is None else w, self._zeros if cq is None else cq,
            omega_grid, state.coupling_factor_sectional, state.u_fast.reshape(2, ns),
            state.u_slow.reshape(2, ns), state.adapted_weight.reshape(ns), float(dt),
            w is not None, cq is not None, self._annular_constants, blade_out, grid_out, k_blade)
        if not v_min > 0.0:
            raise FarWakeError("FarWakeInputs.v_inf: must be > 0 (wind normal to the rotor)")
        if not math.isfinite(power):
            if inputs is not None:
                self._inputs(inputs)  # names the bad field, if it is an input
            raise FarWakeError("FarWake.step: the induction is not finite")
        k_sec = blade_out[2] if self._computed_k else self._k_fixed_sectional
        new_state = record(FarWakeState, grid_out[0:2].reshape(2, 1, ns),
                            grid_out[2:4].reshape(2, 1, ns), k_sec,
                            grid_out[6].reshape(1, ns) if self._adapt else state.adapted_weight)
        return blade_out, grid_out, k_blade, a_mean, new_state

    def _annular_step(self, state, inputs, dt, ct, phi, v, dT, w, cq, omega):
        """:meth:`step` on the annular grid: one numba kernel (``_annular_step_kernel``, the
        same steps as the general-grid code of :meth:`step`; ``tests/test_far_wake.py`` checks
        that the two agree)."""
        blade_out, grid_out, k_blade, a_mean, new_state = self._annular_kernel_step(
            state, dt, ct, phi, v, dT, w, cq, omega, inputs)
        taus = grid_out[4:6]
        outputs = FarWakeOutputs(
            u_axial=blade_out[0],
            u_tangential=blade_out[1],
            coupling_factor=k_blade if self._computed_k else self._k_fixed_blade,
            coupling_factor_sectional=new_state.coupling_factor_sectional,
            a_ref=blade_out[3],
            a_fw=blade_out[4],
            tip_loss=blade_out[5],
            fast_weight=self._default_fast_blades if not self._adapt else blade_out[6],
            tau_fast=taus[0],
            tau_slow=taus[1],
            mean_induction=a_mean,
        )
        return outputs, new_state

    def rotor_mean_qs_induction(self, inputs: FarWakeInputs, state: FarWakeState | None = None) -> float:
        """Rotor-mean quasi-steady far-wake induction ``u_FW,QS`` [m/s] of eqs 2.15-2.16."""
        self._set_azimuth(inputs)
        ct, phi, v, dT, w, cq, omega = self._inputs(inputs)
        if not self._computed_k:
            k = self._k_fixed_blade
        else:
            k_sec = (state.coupling_factor_sectional if state is not None
                     else np.full(self.shape, self.options.initial_coupling_factor))
            k = self._blade_average(k_sec, dT)
        _, _, u = self._quasi_steady(k, ct, self._tip_loss(phi), self.grid.to_grid(v), w / v, None, 0.0)
        return self.grid.rotor_mean(u[0])


def _read_only(arr: np.ndarray) -> np.ndarray:
    arr.flags.writeable = False
    return arr


# -- compiled kernels (numba), annular grid: grid values are [ns] (n_az = 1), the blade average
@njit(cache=True, nogil=True, error_model="numpy")
def _clip(x, lo, hi):
    """``min(max(x, lo), hi)``; NaN stays NaN (as ``np.clip``)."""
    return lo if x < lo else (hi if x > hi else x)


@njit(cache=True, nogil=True, error_model="numpy")
def _grid_mean(weights, values, s):
    """``AnnularGrid.weighted_to_grid`` at section ``s``: ``sum_b weights[b] / nb values[b, s]``."""
    nb = values.shape[0]
    acc = 0.0
    for b in range(nb):
        acc += (weights[b] * (1.0 / nb)) * values[b, s]
    return acc


@njit(cache=True, nogil=True, error_model="numpy")
def _coupling_update_kernel(k, ct_grid, a_ref_grid, a_nw, lag, lo, hi, lim):
    """Newton step of eqs 3.3-3.4 per blade and section, lagged, clipped to ``[lo, hi]``:
    ``k + lag (a_ref - a_FW(k) - a_NW) / (da_FW / dk)`` (no step where the slope vanishes)."""
    nb, ns = k.shape
    out = np.empty((nb, ns))
    for b in range(nb):
        for s in range(ns):
            x = _clip(k[b, s] * ct_grid[s], -lim, lim)
            residual = a_ref_grid[s] - (induction_polynomial(x) + a_nw[b, s])
            slope = induction_polynomial_slope(x) * ct_grid[s]  # da_FW / dk, eq. 3.4
            dk = residual / slope if abs(slope) > 1e-12 else residual / np.inf
            out[b, s] = _clip(dk * lag[s] + k[b, s], lo, hi)
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def _blade_average_kernel(k_sectional, dT):
    """Eq. 3.5: ``sum_s k dT / sum_s dT`` per blade (the plain mean where ``|sum dT| <= 1e-12``)."""
    nb, ns = k_sectional.shape
    out = np.empty(nb)
    for b in range(nb):
        total = 0.0
        weighted = 0.0
        plain = 0.0
        for s in range(ns):
            total += dT[b, s]
            weighted += k_sectional[b, s] * dT[b, s]
            plain += k_sectional[b, s]
        out[b] = weighted / total if abs(total) > 1e-12 else plain / ns
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def _quasi_steady_kernel(k_blade, ct, F, v_grid, a_nw, has_a_nw, cq, has_cq, omega_grid, calc_r,
                         nw, tip_loss_on, lim):
    """Quasi-steady grid fields ``(a_ref[ns], a_fw[ns], u_qs[2, ns])``: reference BEM induction
    with tip loss (2.11), far-wake induction (2.32 with ``k_FW C_T``, no tip loss, in nw mode;
    BEM: ``a_ref``, or without tip loss if ``tip_loss_on`` is False) and the axial and
    tangential velocities; ``a' Omega r = C_Q v / (4 (1 - a))`` where the section turns
    (``|Omega r| > 1e-5 v``, ``bem.tangential_induction``)."""
    nb, ns = ct.shape
    ones = np.ones(nb)
    a_ref = np.empty(ns)
    a_fw = np.empty(ns)
    u_qs = np.empty((2, ns))
    for s in range(ns):
        ct_f = 0.0
        for b in range(nb):
            ct_f += (1.0 / nb) * (ct[b, s] / F[b, s])
        a_ref[s] = induction_polynomial(_clip(ct_f, -lim, lim))
        if not nw:
            a_fw[s] = a_ref[s] if tip_loss_on else induction_polynomial(_clip(_grid_mean(ones, ct, s), -lim, lim))
            a_total = a_fw[s]
            cq_fw = _grid_mean(ones, cq, s)
        else:
            a_fw[s] = induction_polynomial(_clip(_grid_mean(k_blade, ct, s), -lim, lim))
            a_total = a_fw[s] + _grid_mean(ones, a_nw, s) if has_a_nw else a_fw[s]
            cq_fw = _grid_mean(k_blade, cq, s)
        u_qs[0, s] = a_fw[s] * v_grid[s]
        if has_cq:
            flow = 1.0 - a_total
            flow = MIN_AXIAL_FLOW_FRACTION if flow < MIN_AXIAL_FLOW_FRACTION else flow
            u_t = cq_fw * v_grid[s] / flow * 0.25
            turning = abs(omega_grid[s] * calc_r[s]) > 1e-5 * v_grid[s]
            u_qs[1, s] = u_t if turning else u_t * 0.0
        else:
            u_qs[1, s] = 0.0
    return a_ref, a_fw, u_qs


@njit(cache=True, nogil=True, error_model="numpy")
def _adapted_weight_kernel(a_ref, a_fw, default_fast):
    """Quasi-steady weight of eq. 3.6, ``(1 - A_1) a_ref / a_FW`` in [0, 1] (the 2.12 weight
    where ``|a_FW| <= 1e-8``)."""
    base = 1.0 - default_fast  # the 0.4 of eq. 3.6 (slow weight of 2.12)
    out = np.empty(a_ref.size)
    for s in range(a_ref.size):
        ratio = a_ref[s] / a_fw[s] * base if abs(a_fw[s]) > _EPS_A else base
        out[s] = _clip(ratio, 0.0, 1.0)
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def _annular_step_kernel(ct, phi, v, dT, w, cq, omega_grid, k_prev, u_fast, u_slow, adapted_prev,
                         dt, has_w, has_cq, constants, blade_out, grid_out, k_blade_out):
    """One :meth:`FarWake.step` on the annular grid (module docstring, steps 1-4). Fills
    ``blade_out[7, nb, ns]`` (u_axial, u_tangential, k_sec, a_ref, a_fw, F, fast weight: grid
    values at the blades), ``grid_out[7, ns]`` (u_fast[2], u_slow[2], tau_1, tau_2, adapted
    weight) and ``k_blade_out[nb]``; returns ``(a_mean, sum of u_dyn^2, min v)``. ``constants``: the
    model's geometry and switches (``FarWake._annular_constants``)."""
    (tip_exponent, tip_min_sin, tip_floor, calc_r, area_weights, tau_shape, rotor_radius,
     hawc2_inflow, nw, computed_k, lag_on, adapt, weight_on_slow, filter_tangential, tip_loss_on,
     k_fixed, lo, hi, lim, default_fast) = constants
    nb, ns = ct.shape
    F = blade_out[5]
    tip_loss_kernel(phi.reshape(nb * ns), tip_exponent.reshape(nb * ns), tip_min_sin, tip_floor,
                    F.reshape(nb * ns))
    ones = np.ones(nb)
    has_a_nw = nw and has_w
    a_nw = np.zeros((nb, ns))
    if has_a_nw:
        for b in range(nb):
            for s in range(ns):
                a_nw[b, s] = w[b, s] / v[b, s]
    v_grid = np.empty(ns)
    v_mean = 0.0
    for s in range(ns):
        v_grid[s] = _grid_mean(ones, v, s)
        v_mean += v_grid[s] * area_weights[s]
    v_mean = v_mean if not (v_mean < _V_MIN) else _V_MIN

    # coupling factors (3.3-3.5)
    if computed_k:
        ct_grid = np.empty(ns)
        a_ref0 = np.empty(ns)
        for s in range(ns):
            ct_grid[s] = _grid_mean(ones, ct, s)
            ct_f = 0.0
            for b in range(nb):
                ct_f += (1.0 / nb) * (ct[b, s] / F[b, s])
            a_ref0[s] = induction_polynomial(_clip(ct_f, -lim, lim))
        lag = np.ones(ns)
        if lag_on:  # tau_1 from the far-wake loading with the previous coupling factors
            k_prev_blade = _blade_average_kernel(k_prev, dT)
            a_prev_mean = 0.0
            for s in range(ns):
                a_prev = induction_polynomial(_clip(_grid_mean(k_prev_blade, ct, s), -lim, lim))
                a_prev_mean += (a_prev * v_grid[s]) * area_weights[s]
            s1, _ = loading_scales(rotor_radius, v_mean, a_prev_mean / v_mean, hawc2_inflow)
            for s in range(ns):
                lag[s] = 1.0 - np.exp(-dt / (tau_shape[0, s] * s1))
        k_sec = _coupling_update_kernel(k_prev, ct_grid, a_ref0, a_nw, lag, lo, hi, lim)
        k_blade = _blade_average_kernel(k_sec, dT)
    else:
        k_sec = np.full((nb, ns), k_fixed)
        k_blade = np.full(nb, k_fixed)

    # quasi-steady far wake on the grid and the dynamic inflow filters (2.12-2.17, 3.6-3.7)
    a_ref, a_fw, u_qs = _quasi_steady_kernel(k_blade, ct, F, v_grid, a_nw, has_a_nw, cq, has_cq,
                                             omega_grid, calc_r, nw, tip_loss_on, lim)
    a_mean = 0.0
    for s in range(ns):
        a_mean += u_qs[0, s] * area_weights[s]
    a_mean /= v_mean  # u_FW,QS / v_inf (2.15-2.16)
    s1, s2 = loading_scales(rotor_radius, v_mean, a_mean, hawc2_inflow)
    taus = grid_out[4:6]
    adapted = grid_out[6]
    for s in range(ns):  # (loops: slice assignment compiles its error message, seconds)
        adapted[s] = adapted_prev[s]
    if adapt:
        adapted_qs = _adapted_weight_kernel(a_ref, a_fw, default_fast)
    fast = np.full(ns, default_fast)
    u_new_fast = grid_out[0:2]
    u_new_slow = grid_out[2:4]
    u_blades = blade_out[0:2]
    power = 0.0
    for s in range(ns):
        taus[0, s] = tau_shape[0, s] * s1
        taus[1, s] = tau_shape[1, s] * s2
        d_fast = np.exp(-dt / taus[0, s])
        d_slow = np.exp(-dt / taus[1, s])
        if adapt:
            adapted[s] = (adapted_prev[s] - adapted_qs[s]) * d_slow + adapted_qs[s]
            fast[s] = 1.0 - adapted[s] if weight_on_slow else adapted[s]
        for c in range(2):
            u1 = (u_fast[c, s] - u_qs[c, s]) * d_fast + u_qs[c, s]
            u2 = (u_slow[c, s] - u_qs[c, s]) * d_slow + u_qs[c, s]
            u_new_fast[c, s] = u1
            u_new_slow[c, s] = u2
            u_dyn = (u1 - u2) * fast[s] + u2  # A_1 u_1 + (1 - A_1) u_2
            if c == 1 and not filter_tangential:
                u_dyn = u_qs[1, s]
            power += u_dyn * u_dyn
            for b in range(nb):
                u_blades[c, b, s] = u_dyn
        for b in range(nb):
            blade_out[3, b, s] = a_ref[s]
            blade_out[4, b, s] = a_fw[s]
            blade_out[6, b, s] = fast[s]
    for b in range(nb):
        k_blade_out[b] = k_blade[b]
        for s in range(ns):
            blade_out[2, b, s] = k_sec[b, s]
    v_min = np.inf
    for b in range(nb):
        for s in range(ns):
            if v[b, s] < v_min or v[b, s] != v[b, s]:  # (NaN stays)
                v_min = v[b, s]
    return a_mean, power, v_min
