"""Options of the structural model and its time integration (the ``[structure]`` table).

Defaults are the seed's runaway case (Pirrung 2014, chapter 6 / paper IV section 3.1 and 4):
free rotor without generator torque, pitch 0, no gravity, no shaft tilt and no cone ("the
twist and cone of the turbine has been set to zero": the turbine's tilt and cone; the
blade's own twist and structural data are kept as given), HAWC2's structural damping
(``damping_posdef``) and shear flexibility as in the st file.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any


def _check_factor(name: str, v: Any) -> None:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
        raise ValueError(f"structure.{name} must be > 0, got {v!r}")


def _check_bool(prefix: str, name: str, v: Any) -> None:
    if not isinstance(v, bool):
        raise ValueError(f"{prefix}.{name} must be true or false, got {v!r}")


def _check_angle(prefix: str, name: str, v: Any, limit: float) -> None:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
            or abs(v) > limit:
        raise ValueError(f"{prefix}.{name} must be a number in [-{limit:g}, {limit:g}] deg, "
                         f"got {v!r}")


#: shear stiffness multiplier used for ``shear_rigid = true`` (large enough that the clamped
#: NREL 5 MW blade frequencies change < 0.1 % when it is raised further, see tests)
RIGID_SHEAR_FACTOR = 1.0e3


@dataclass(frozen=True)
class StructureConfig:
    """Structural model options; every field is a key of the case file's ``[structure]``.

    Stiffness factors scale the st-file data (the seed's 70-130 % study varies
    ``flap_stiffness_factor`` (I_x) and ``torsion_stiffness_factor`` (I_p)):
    ``edge_stiffness_factor`` scales I_y, ``shear_stiffness_factor`` k_x G A and k_y G A,
    ``axial_stiffness_factor`` E A. ``shear_rigid`` multiplies the shear stiffness by
    :data:`RIGID_SHEAR_FACTOR` (Euler-Bernoulli limit).

    ``cg_offset``: centre of mass where the st file puts it (else on the elastic axis);
    ``elastic_axis_offset``: beam axis through the elastic centre (else on the c2_def line).
    ``damping``: HAWC2 ``damping_posdef`` stiffness-proportional structural damping.
    ``drivetrain_flexible``: generator inertia behind the htc's flexible shaft (torsion only);
    else generator and hub inertia are one rigid body.
    ``n_blades = 0`` and ``blade_body = ""`` take the htc's aero block values.
    ``support``: ``"rigid"`` (the rotor's hub on a rigid revolute joint, the blade-only model)
    or ``"turbine"`` (every main body of the htc: tower, tower top, shaft, hubs, blades with the
    htc's orientation and constraint blocks, :mod:`structures.turbine_builder`); there an htc
    body whose cantilever compliance is below ``rigid_compliance_ratio`` times the compliance of
    the structure it is attached to is modelled as a rigid body.
    ``support_elements``: beam elements per flexible support body (0: one per c2_def interval,
    HAWC2's ``node_distribution c2_def``).
    ``support_stiffness_factor``: scales every stiffness of the support bodies (tower, tower top,
    shaft side of the bearing); a study knob, e.g. to show which rotor-mode shifts are coupling
    with the support (they vanish as the factor grows).
    ``model``: ``"beam"`` (Beam3D blades, :mod:`structures.rotor`) or ``"modal"`` (each blade a
    component-mode body, ``ObjectFFRFreducedOrder``, with the ``n_modes`` lowest modes of the
    beam blade clamped and prestressed at ``modal_reference_rpm``, with
    ``modal_static_shapes`` plus 7 static load shapes, its geometric stiffness scaled with the
    rotor speed squared: :mod:`structures.modal_rotor`). ``modal_reference``: the modes about
    the undeformed blade (``"undeformed"``) or about the beam's deflected equilibrium at the
    torque balance of the case's start wind (``"operating_point"``: mesh, modes and tangent
    stiffness there, :func:`aeroelastic.coupling.operating_point_modes`).
    """

    flap_stiffness_factor: float = 1.0
    edge_stiffness_factor: float = 1.0
    torsion_stiffness_factor: float = 1.0
    shear_stiffness_factor: float = 1.0
    axial_stiffness_factor: float = 1.0
    shear_rigid: bool = False
    n_elements: int = 20
    cg_offset: bool = True
    elastic_axis_offset: bool = True
    damping: bool = True
    gravity: bool = False
    cone_deg: float = 0.0
    tilt_deg: float = 0.0
    pitch_deg: float = 0.0
    drivetrain_flexible: bool = True
    support: str = "rigid"
    rigid_compliance_ratio: float = 1.0e-3
    support_elements: int = 0
    support_stiffness_factor: float = 1.0
    n_blades: int = 0
    blade_body: str = ""
    model: str = "beam"
    n_modes: int = 9
    modal_reference_rpm: float = 12.1
    modal_static_shapes: bool = True
    modal_reference: str = "undeformed"

    def __post_init__(self):
        for k in ("flap_stiffness_factor", "edge_stiffness_factor", "torsion_stiffness_factor",
                  "shear_stiffness_factor", "axial_stiffness_factor"):
            _check_factor(k, getattr(self, k))
        for k in ("shear_rigid", "cg_offset", "elastic_axis_offset", "damping", "gravity",
                  "drivetrain_flexible", "modal_static_shapes"):
            _check_bool("structure", k, getattr(self, k))
        n = self.n_elements
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 1000:
            raise ValueError(f"structure.n_elements must be an integer in 1..1000, got {n!r}")
        _check_angle("structure", "cone_deg", self.cone_deg, 45.0)
        _check_angle("structure", "tilt_deg", self.tilt_deg, 45.0)
        _check_angle("structure", "pitch_deg", self.pitch_deg, 180.0)
        if abs(abs(self.pitch_deg) - 90.0) < 20.0:
            raise ValueError(f"structure.pitch_deg = {self.pitch_deg!r} is within 20 deg of a "
                             "feathered blade, where the Rxyz beam nodes are singular "
                             "(not supported)")
        nb = self.n_blades
        if isinstance(nb, bool) or not isinstance(nb, int) or not 0 <= nb <= 10:
            raise ValueError(f"structure.n_blades must be an integer in 0..10 (0: from the "
                             f"htc), got {nb!r}")
        if not isinstance(self.blade_body, str):
            raise ValueError(f"structure.blade_body must be a string, got {self.blade_body!r}")
        if self.support not in ("rigid", "turbine"):
            raise ValueError(f"structure.support must be 'rigid' or 'turbine', got "
                             f"{self.support!r}")
        _check_factor("rigid_compliance_ratio", self.rigid_compliance_ratio)
        if self.model not in ("beam", "modal"):
            raise ValueError(f"structure.model must be 'beam' or 'modal', got {self.model!r}")
        n = self.n_modes
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 60:
            raise ValueError(f"structure.n_modes must be an integer in 1..60, got {n!r}")
        r = self.modal_reference_rpm
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not math.isfinite(r) \
                or not 0.0 < r <= 100.0:
            raise ValueError(f"structure.modal_reference_rpm must be in (0, 100] rpm, got {r!r}")
        if self.modal_reference not in ("undeformed", "operating_point"):
            raise ValueError("structure.modal_reference must be 'undeformed' or "
                             f"'operating_point', got {self.modal_reference!r}")
        if self.model == "modal" and self.support != "rigid":
            raise ValueError("structure.model = 'modal' needs structure.support = 'rigid' (the "
                             "component-mode blades are not built on the turbine support yet)")
        _check_factor("support_stiffness_factor", self.support_stiffness_factor)
        n = self.support_elements
        if isinstance(n, bool) or not isinstance(n, int) or not 0 <= n <= 200:
            raise ValueError(f"structure.support_elements must be an integer in 0..200 (0: the "
                             f"htc's c2_def sections), got {n!r}")

    @property
    def shear_factor_total(self) -> float:
        return self.shear_stiffness_factor * (RIGID_SHEAR_FACTOR if self.shear_rigid else 1.0)

    @classmethod
    def from_dict(cls, d: dict, prefix: str = "structure") -> "StructureConfig":
        """Build from a TOML table; unknown keys are an error naming the key."""
        names = {f.name for f in fields(cls)}
        for k in d:
            if k not in names:
                raise ValueError(f"{prefix}.{k}: unknown key; valid keys: "
                                 f"{', '.join(sorted(names))}")
        vals = dict(d)
        for f in fields(cls):
            if f.name in vals and f.type in ("float", float) and isinstance(vals[f.name], int) \
                    and not isinstance(vals[f.name], bool):
                vals[f.name] = float(vals[f.name])
        return cls(**vals)


@dataclass(frozen=True)
class SolverOptions:
    """Implicit time integration of the rotor (Exudyn generalized-alpha).

    ``load_coupling = "step"``: the load callback is evaluated once per step with the
    start-of-step state (explicit, one-step lag); ``"newton"``: before every Newton residual
    with the current iterate (implicit in the loads, ~1.6x cost). The Jacobian is updated once
    per step (modified Newton) and does not contain load derivatives.

    ``predictor_loads`` (``"newton"`` only): ``"previous"`` keeps the loads of the last converged
    step for the residual at the predictor (Newton iteration 0) and evaluates the callback from
    iteration 1 on; ``"evaluate"`` evaluates it at the predictor too. The converged state is the
    same (its loads are always evaluated at it); the predictor's velocities are off by the
    centripetal acceleration times dt (0.6 m/s at the tip at 13 rpm, dt 0.01 s), so loads
    evaluated there cost one Newton iteration and one load call more per step.
    """

    dt: float = 0.02
    spectral_radius: float = 0.85
    load_coupling: str = "step"
    newton_relative_tolerance: float = 1e-6
    newton_absolute_tolerance: float = 1e-10
    max_newton_iterations: int = 25
    jacobian_update_per_step: bool = True
    predictor_loads: str = "previous"

    def __post_init__(self):
        if isinstance(self.dt, bool) or not isinstance(self.dt, (int, float)) \
                or not math.isfinite(self.dt) or not 0 < self.dt <= 1.0:
            raise ValueError(f"solver.dt must be in (0, 1] s, got {self.dt!r}")
        r = self.spectral_radius
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not 0.0 <= r <= 1.0:
            raise ValueError(f"solver.spectral_radius must be in [0, 1], got {r!r}")
        if self.load_coupling not in ("step", "newton"):
            raise ValueError(f"solver.load_coupling must be 'step' or 'newton', got "
                             f"{self.load_coupling!r}")
        if self.predictor_loads not in ("previous", "evaluate"):
            raise ValueError(f"solver.predictor_loads must be 'previous' or 'evaluate', got "
                             f"{self.predictor_loads!r}")
        for k in ("newton_relative_tolerance", "newton_absolute_tolerance"):
            v = getattr(self, k)
            if not isinstance(v, (int, float)) or not v > 0:
                raise ValueError(f"solver.{k} must be > 0, got {v!r}")
        n = self.max_newton_iterations
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ValueError(f"solver.max_newton_iterations must be an integer >= 1, got {n!r}")
        _check_bool("solver", "jacobian_update_per_step", self.jacobian_update_per_step)
