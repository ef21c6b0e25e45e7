"""Diagnostic: the modal rotor about the beam's *loaded* equilibrium (centrifugal + the
aerodynamic node loads of a beam runaway's checkpoint) instead of the undeformed blade, then the
runaway of the case with it.

    python scripts/modal_loaded_basis.py BEAM_RUN_DIR CASE.toml OUT_DIR [--aero bem] [--set K=V ...]

``BEAM_RUN_DIR/checkpoint.h5`` (a ``structure.model = "beam"`` runaway of the same case) gives
the node loads of blade 1 and the rotor speed (the reference speed). The FFRF mesh and the
equivalent beam nodes sit at the beam's deflected, twisted equilibrium under those loads; modes,
static shapes and the tangent stiffness are the beam's there (only its centrifugal geometric
stiffness is scaled with ``Omega^2``); a constant modal force holds that state in equilibrium
at the reference speed and loads (``structures.modal_rotor.component_modes(node_loads=...)``).
Not a model option: it tests whether the geometric nonlinearity of the deflected blade (which
the linear modal model about the undeformed blade lacks) explains a difference to the beam.
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("beam_run")
    ap.add_argument("case")
    ap.add_argument("out")
    ap.add_argument("--aero", default="bem")
    ap.add_argument("--set", action="append", default=[])
    args = ap.parse_args()

    import structures.modal_rotor as mr
    from aeroelastic.cli import main as cli
    from aeroelastic.config import load_case
    from aeroelastic.results import load_checkpoint
    from structures.htc import read_htc, rot_x
    from structures.layout import blade_structure_from_htc, rotor_layout_from_htc
    from structures.rotor import build_rotor

    state = load_checkpoint(Path(args.beam_run) / "checkpoint.h5")["rotor"]["structure"]
    case = load_case(args.case, [*args.set, "structure.model=beam"])
    beam = build_rotor(case.turbine.htc, case.structure, hub="free")
    h = beam._hub_index
    psi, omega = float(state["q"][h + 3]), float(state["q_t"][h + 3])
    R = rot_x(-psi)  # blade 1 back to azimuth 0
    force = np.asarray(state["node_force"])[0] @ R.T
    moment = np.asarray(state["node_moment"])[0] @ R.T
    rpm = omega * 30.0 / math.pi
    cfg = load_case(args.case, [*args.set, "structure.model=modal"]).structure
    htc = read_htc(case.turbine.htc)
    modes = mr.component_modes(blade_structure_from_htc(htc, cfg), cfg,
                               rotor_layout_from_htc(htc, cfg), rpm_ref=rpm,
                               node_loads=(force, moment))
    print(f"basis about the loaded state of t = {float(state['time']):.2f} s, {rpm:.3f} rpm; "
          f"frequencies {np.round(modes.frequency_hz, 4).tolist()} Hz", flush=True)
    mr.component_modes = lambda *a, **k: modes
    return cli(["runaway", args.case, "--aero", args.aero, "--out", args.out, "--overwrite",
                *sum((["--set", s] for s in args.set), []), "--set", "structure.model=modal",
                "--set", f"structure.modal_reference_rpm={rpm}"])


if __name__ == "__main__":
    raise SystemExit(main())
