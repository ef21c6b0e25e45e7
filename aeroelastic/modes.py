"""``aeroelastic modes CASE.toml [--rpm R] [--set key=value] [--json] [--campbell]``.

Natural frequencies and mode shapes of the blade (clamped at the root) and of the rotor (blades
on the free hub, generator behind the flexible shaft), at standstill or rotating at ``--rpm``
(centrifugal stiffening, see :mod:`structures.modal`). Modes are labelled by family and order
("1st flap", "2nd edge", "1st torsion"; rotor modes also "symmetric"/"cyclic", and for cyclic
pairs the ground-frame backward/forward whirling frequencies f -/+ rotor speed).
``--campbell`` writes ``campbell.json`` and ``campbell.png`` to ``--out`` (rotor speed from 0 to
``--rpm``, or to 2 x the case's initial rpm if ``--rpm`` is 0).

The turbine is the case's ``turbine.htc`` (any HAWC2 model); ``[structure]`` keys apply
(``flap_stiffness_factor`` scales I_x, ``torsion_stiffness_factor`` I_p, ...). With
``structure.support = "turbine"`` the rotor modes are those of the whole turbine in the ground
frame (:mod:`structures.turbine_modal`): each with ``pattern`` (symmetric, forward whirl,
backward whirl, tower, drivetrain; ``cyclic`` at standstill), ``tower_share``, its
multi-blade shares and its rotating-frame frequency; tower modes are labelled
``1st tower fore-aft`` / ``1st tower side-side``. Modes whose largest share is below 60 % are
flagged ``mixed`` (label suffix " (mixed)").
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from structures.htc import read_htc
from structures.layout import blade_structure_from_htc, rotor_layout_from_htc
from structures.modal import ModalResult, blade_modes, rotor_modes
from structures.turbine_builder import turbine_layout
from structures.turbine_modal import turbine_modes

#: number of rotor speeds of a Campbell diagram
CAMPBELL_POINTS = 13


def _load(args):
    from aeroelastic.config import load_case

    case = load_case(args.case, list(args.set or []))
    return case


def whirl_frequencies(result: ModalResult) -> list[dict]:
    """Ground-frame frequencies of the rotor modes: cyclic pairs -> BW (f - Omega) and FW
    (f + Omega) whirling modes; symmetric modes unchanged (rigid support)."""
    f_rot = result.rpm / 60.0
    out, seen = [], set()
    for m in result.modes:
        if m.pattern == "cyclic":
            key = (m.family, m.order)
            if key in seen:
                continue
            seen.add(key)
            base = m.label.replace(" cyclic", "")
            out.append({"label": base + " BW", "frequency_hz": abs(m.frequency_hz - f_rot)})
            out.append({"label": base + " FW", "frequency_hz": m.frequency_hz + f_rot})
        elif m.pattern != "rigid":
            out.append({"label": m.label, "frequency_hz": m.frequency_hz})
    return out


def _turbine_rows(result: ModalResult) -> list[dict]:
    """Ground-frame rows of whole-turbine modes (label, frequency, pattern, shares)."""
    return [{"label": m.label, "frequency_hz": m.frequency_hz, "pattern": m.pattern,
             "tower_share": m.tower_share, "rotating_frame_hz": m.rotating_frame_hz}
            for m in result.modes]


def _rotor_result(cfg, htc, layout, blade, rpm, n, with_damping):
    """Rotor modes: the whole turbine (support = "turbine", ground frame, multi-blade) or the
    rotor on the rigid support (rotating frame) and its ground-frame rows."""
    if cfg.support == "turbine":
        r = turbine_modes(blade, cfg, layout, turbine_layout(htc, cfg), rpm=rpm, n_modes=n,
                          with_damping=with_damping)
        return r, _turbine_rows(r)
    r = rotor_modes(blade, cfg, layout, rpm=rpm, n_modes=n, with_damping=with_damping)
    return r, whirl_frequencies(r)


def compute(case, rpm: float, n_modes: int, with_damping: bool | None = None) -> dict:
    cfg = case.structure
    htc = read_htc(case.turbine.htc)
    layout = rotor_layout_from_htc(htc, cfg)
    blade = blade_structure_from_htc(htc, cfg)
    b = blade_modes(blade, cfg, layout, rpm=rpm, n_modes=n_modes, with_damping=with_damping)
    r, ground = _rotor_result(cfg, htc, layout, blade, rpm, 2 * n_modes + 1, with_damping)
    out = {
        "case": str(case.name), "htc": str(case.turbine.htc), "rpm": rpm,
        "n_elements": cfg.n_elements, "support": cfg.support,
        "modes": [m.as_dict() for m in b.modes],
        "rotor_modes": [m.as_dict() for m in r.modes],
        "rotor_modes_ground_frame": ground,
    }
    if cfg.model == "modal":
        out["modal_model"] = modal_model_frequencies(blade, cfg, layout, rpm, b, r)
    return out


def modal_model_frequencies(blade, cfg, layout, rpm: float, beam_blade: ModalResult,
                            beam_rotor: ModalResult) -> dict:
    """``structure.model = "modal"``: the component-mode rotor's blade (hub held) and rotor
    frequencies at ``rpm`` (:func:`structures.modal_rotor.modal_rotor_frequencies`) beside the
    beam model's modes of the same order (both sorted by frequency)."""
    from structures.modal_rotor import ModalRotorModel, modal_rotor_frequencies

    model = ModalRotorModel(blade, cfg, layout, hub="free", rotor_speed_rpm=rpm)
    rows = {}
    for kind, beam in (("blade", beam_blade), ("rotor", beam_rotor)):
        f = modal_rotor_frequencies(model, kind)
        ref = [m for m in beam.modes if m.pattern != "rigid"]
        rows[kind] = [{"label": m.label, "beam_hz": m.frequency_hz, "modal_hz": float(fm),
                       "difference_pct": 100.0 * (float(fm) / m.frequency_hz - 1.0)}
                      for m, fm in zip(ref, f)]
    md = model.modes
    return {"n_modes": md.n_modes - md.n_static, "static_shapes": md.n_static,
            "reference_rpm": md.rpm_ref,
            "blade": rows["blade"], "rotor": rows["rotor"]}


def campbell_diagram(case, rpm_max: float, n_modes: int, out: Path) -> dict:
    cfg = case.structure
    htc = read_htc(case.turbine.htc)
    layout = rotor_layout_from_htc(htc, cfg)
    blade = blade_structure_from_htc(htc, cfg)
    rpms = np.linspace(0.0, rpm_max, CAMPBELL_POINTS)
    blade_rows, rotor_rows = [], []
    for rpm in rpms:
        b = blade_modes(blade, cfg, layout, rpm=float(rpm), n_modes=n_modes, with_damping=False)
        _, ground = _rotor_result(cfg, htc, layout, blade, float(rpm), 2 * n_modes + 1, False)
        blade_rows.append({m.label: m.frequency_hz for m in b.modes})
        rotor_rows.append({d["label"]: d["frequency_hz"] for d in ground})
    data = {"rpm": rpms.tolist(), "blade": _columns(blade_rows), "rotor": _columns(rotor_rows),
            "support": cfg.support}
    out.mkdir(parents=True, exist_ok=True)
    (out / "campbell.json").write_text(json.dumps(data, indent=2))
    _plot(data, out / "campbell.png")
    return data


def _columns(rows: list[dict]) -> dict:
    labels: list[str] = []
    for r in rows:
        labels += [k for k in r if k not in labels]
    return {k: [r.get(k, float("nan")) for r in rows] for k in labels}


def _plot(data: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rpm = np.array(data["rpm"])
    fig, axes = plt.subplots(1, 2, figsize=(12, 5), sharey=True)
    support = data.get("support", "rigid")
    for ax, key, title in ((axes[0], "blade", "blade (rotating frame)"),
                           (axes[1], "rotor", f"rotor (ground frame, {support} support)")):
        for label, f in data[key].items():
            bw = label.endswith("BW") or "backward" in label
            fw = label.endswith("FW") or "forward" in label
            style = "--" if bw else (":" if fw else "-")
            ax.plot(rpm, f, style, label=label)
        for k in (1, 3, 6, 9):
            ax.plot(rpm, k * rpm / 60.0, color="0.7", lw=0.8)
            ax.text(rpm[-1], k * rpm[-1] / 60.0, f"{k}P", color="0.5", fontsize=7)
        ax.set_xlabel("rotor speed [rpm]")
        ax.set_title(title)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, ncol=2)
    axes[0].set_ylabel("frequency [Hz]")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _print_table(res: dict) -> None:
    print(f"{res['case']}: {res['htc']}  rotor speed {res['rpm']:g} rpm, "
          f"{res['n_elements']} elements per blade")
    print("blade, clamped at the root:")
    for m in res["modes"]:
        z = f"  zeta {100 * m['damping_ratio']:.2f} %" if "damping_ratio" in m else ""
        print(f"  {m['label']:<16s} {m['frequency_hz']:8.4f} Hz{z}")
    if res.get("support") == "turbine":
        print("whole turbine (ground frame; rotating-frame frequency, tower share):")
        for m in res["rotor_modes"]:
            print(f"  {m['label']:<34s} {m['frequency_hz']:8.4f} Hz  "
                  f"({m['rotating_frame_hz']:.4f} Hz, tower {m['tower_share']:.2f})")
        return
    print("rotor on the free hub (rotating frame):")
    for m in res["rotor_modes"]:
        print(f"  {m['label']:<26s} {m['frequency_hz']:8.4f} Hz")
    mm = res.get("modal_model")
    if mm:
        print(f"modal model ({mm['n_modes']} modes + {mm['static_shapes']} static shapes per "
              f"blade, reference {mm['reference_rpm']:g} rpm): beam / modal")
        for kind in ("blade", "rotor"):
            for row in mm[kind]:
                print(f"  {kind} {row['label']:<26s} {row['beam_hz']:8.4f} {row['modal_hz']:8.4f} "
                      f"Hz ({row['difference_pct']:+.3f} %)")


def run_modes(args: argparse.Namespace) -> int:
    """Entry point of ``aeroelastic modes`` (parser in :mod:`aeroelastic.cli`)."""
    if args.rpm < 0 or not math.isfinite(args.rpm):
        raise ValueError(f"--rpm must be >= 0, got {args.rpm}")
    if args.n_modes < 1:
        raise ValueError(f"--n-modes must be >= 1, got {args.n_modes}")
    case = _load(args)
    res = compute(case, float(args.rpm), int(args.n_modes))
    if args.campbell:
        rpm_max = float(args.rpm) if args.rpm > 0 else 2.0 * float(
            getattr(case.simulation, "initial_rpm", 12.1) or 12.1)
        out = Path(args.out)
        campbell_diagram(case, rpm_max, min(int(args.n_modes), 8), out)
        res["campbell"] = {"json": str(out / "campbell.json"), "png": str(out / "campbell.png")}
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        _print_table(res)
        if args.campbell:
            print(f"Campbell diagram: {res['campbell']['png']}, {res['campbell']['json']}")
    return 0
