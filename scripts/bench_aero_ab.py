"""The aero step of this tree against an older commit, in one process (loaded-machine safe).

``python scripts/bench_aero_ab.py REV [--batches 40]``: exports ``aeroelastic/`` and
``cases/`` of git revision ``REV`` to ``$TMPDIR/bench_aero_ab_<commit>`` (kept for numba's
cache), imports that package under the
name ``aeroelastic_before`` (its ``aeroelastic.`` imports renamed), builds both rotor models on
the same rigid NREL 5 MW rotor as ``aeroelastic bench aero`` (3 x 40 sections, 8 m/s, 9.2 rpm,
dt 0.02 s) and times batches of 100 steps alternately, so that both see the same machine load.
Prints, for bem and nw, the largest load difference after the 500-step warm-up (0 when the
change keeps the results to the bit) and the median and best per-step wall and CPU time of
each, and the ratio this tree / ``REV``. The first run of an exported revision compiles its
numba kernels (minutes on a loaded machine).
"""
from __future__ import annotations

import argparse
import importlib
import re
import subprocess
import sys
import tarfile
import tempfile
import time
from io import BytesIO
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OLD = "aeroelastic_before"
RPM = np.pi / 30.0
DT = 0.02


def export(rev: str, dest: Path, packages=("aeroelastic",)) -> None:
    """``packages`` and ``cases/`` of ``rev`` into ``dest``, each package renamed to
    ``<name>_before`` (its imports of all of them renamed alike)."""
    data = subprocess.run(["git", "-C", str(ROOT), "archive", rev, *packages, "cases"],
                          check=True, capture_output=True).stdout
    with tarfile.open(fileobj=BytesIO(data)) as tar:
        tar.extractall(dest, filter="data")
    for name in packages:
        (dest / name).rename(dest / f"{name}_before")
    for name in packages:
        for py in (dest / f"{name}_before").rglob("*.py"):
            text = py.read_text()
            for other in packages:
                text = re.sub(rf"\b{other}\.", f"{other}_before.", text)
                text = re.sub(rf"\bfrom {other} import\b", f"from {other}_before import", text)
                text = re.sub(rf"^import {other}\b", f"import {other}_before", text, flags=re.M)
            py.write_text(text)


def model(package: str, name: str):
    prescribed = importlib.import_module(f"{package}.aero.prescribed")
    rotor = importlib.import_module(f"{package}.aero.rotor")
    runs = importlib.import_module(f"{package}.validation._rotor_runs")
    blade = runs.nrel5mw_blade(40)
    rot = prescribed.PrescribedRotor(blade, 3, omega=prescribed.constant(9.2 * RPM),
                                     wind_speed=prescribed.constant(8.0))
    kins = [rot.kinematics(i * DT) for i in range(2601)]
    m = rotor.RotorAero(blade, 3, rotor.RotorAeroOptions(model=name))
    state = m.initial_state(kins[0])
    for i in range(1, 501):
        loads, state = m.step(state, kins[i], DT)
    return m, state, kins, loads


def compare(name: str, batches: int) -> None:
    runs = {"before": model(OLD, name), "after": model("aeroelastic", name)}
    diff = float(np.max(np.abs(runs["before"][3].force - runs["after"][3].force)))
    print(f"{name}: max |force difference| after 500 steps {diff:.3g} N/m")
    wall = {k: [] for k in runs}
    cpu = {k: [] for k in runs}
    states = {k: v[1] for k, v in runs.items()}
    for b in range(batches):
        first = 501 + (b % 20) * 100
        for key in (("before", "after") if b % 2 == 0 else ("after", "before")):
            m, _, kins, _ = runs[key]
            s = states[key]
            t, c = time.perf_counter(), time.process_time()
            for i in range(first, first + 100):
                _, s = m.step(s, kins[i], DT)
            wall[key].append((time.perf_counter() - t) * 1e4)
            cpu[key].append((time.process_time() - c) * 1e4)
            states[key] = s
    for key in runs:
        print(f"{name} {key}: wall median {np.median(wall[key]):.1f} best {min(wall[key]):.1f} "
              f"us/step, CPU median {np.median(cpu[key]):.1f} best {min(cpu[key]):.1f}")
    print(f"{name} after / before: wall {np.median(wall['after']) / np.median(wall['before']):.3f}, "
          f"CPU {np.median(cpu['after']) / np.median(cpu['before']):.3f} (medians)", flush=True)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("rev", help="git revision to compare with")
    p.add_argument("--batches", type=int, default=40)
    args = p.parse_args()
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", args.rev], check=True,
                            capture_output=True, text=True).stdout.strip()
    dest = Path(tempfile.gettempdir()) / f"bench_aero_ab_{commit[:12]}"  # kept: numba's cache
    if not (dest / OLD).is_dir():
        dest.mkdir(exist_ok=True)
        export(commit, dest)
    sys.path.insert(0, str(dest))
    for name in ("bem", "nw"):
        compare(name, args.batches)


if __name__ == "__main__":
    main()
