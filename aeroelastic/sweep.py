"""Flutter sweeps: families of runaway cases (thesis Figs 6.3 and 6.5) run on Dask distributed.

A sweep file (TOML) names a base case file and the case keys to vary::

    base = "runaway.toml"                  # relative to the sweep file
    name = "stiffness"                     # optional (default: the file's stem)
    [set]                                  # base-case fields for every case (like --set)
    "wind.ramp_slope" = 0.005
    [axes]                                 # full grid; the last axis varies fastest
    "aero.model" = ["bem", "nw"]
    "structure.flap_stiffness_factor" = [0.7, 1.0, 1.3]
    # or/and an explicit list (with [axes] too: every listed case times the grid)
    [[cases]]
    "aero.model" = "bem"
    name = "my-case"                       # optional case name
    stability = { rpm = "17:22:1" }        # optional, analysis = "stability": this entry's
                                           # own [stability] keys (rpm, f_max)
    [cluster]                              # defaults of the CLI flags
    workers = 2                            # local cluster: single-threaded worker processes
    slurm = false                          # dask-jobqueue SLURMCluster
    queue = "workq"; walltime = "08:00:00"; cores = 4; memory = "8GB"; account = "proj"
    # further Slurm keys: jobs, job_extra_directives, job_script_prologue, python, interface,
    # local_directory, log_directory (see ClusterOptions)

Keys may be quoted (``"aero.model"``) or dotted tables (``aero.model``). Every generated case
is built with :func:`aeroelastic.config.case_from_table` before anything runs, so an unknown
key, an empty axis or a wrong value type fails at once, naming the file and the key. Relative
paths among the axis values are relative to the sweep file.

Each case runs in ``DIR/cases/<name>/`` (name from the axis values, stable, filesystem-safe):
``case.json`` (the case as run), the runaway's ``run.h5``, ``checkpoint.h5``, ``summary.json``
and ``sweep_case.json`` (worker, host, Slurm job id, resume point), or ``failure.json`` (error and traceback). A
case is finished when its ``summary.json`` exists (a stability curve's, written after every
speed, once it says ``complete``); a rerun skips finished cases, resumes
interrupted ones from their checkpoint and retries failed ones. Rows are rebuilt from these
files, so finished cases give identical rows in every rerun.

Status (``sweep.csv`` column ``status``), from the runaway's status:

- ``ok``: flutter onset found (runaway ``flutter``);
- ``no-onset``: the run ended (end speed or end time) without an onset;
- ``failed``: an exception (error text in ``failure.json`` and in ``sweep.h5``), or the runaway
  ``diverged`` (solution blew up) *before* any onset.
- runaway ``diverged`` *after* the onset maps to ``ok``: the onset (the critical speed, at the
  first drop of the rotor speed, thesis 6.1) was found before the growing vibration blew the
  solution up, which is what flutter does; ``sweep.h5`` keeps ``runaway_status = diverged``.

``mode_type`` is the runaway's classification at 0.1 m flap tip amplitude (paper IV 3.2), or
``shifting`` (thesis Fig. 6.5, red: "a whirling mode at small amplitudes, that quickly shifts to
a symmetric mode") when the blade phases at the first 5 mm amplitude (paper IV 4.3: "a very low
flapwise amplitude of 5 mm") show a whirl and the 0.1 m mode is symmetric.
"""
from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
import itertools
import json
import logging
import math
import os
import re
import socket
import sys
import time
import traceback
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, get_args, get_origin, get_type_hints

import numpy as np

from aeroelastic import __version__
from aeroelastic.config import CaseConfig, case_from_table
from aeroelastic.configio import (ConfigError, apply_overrides, build, parse_override, read_toml,
                                 to_table)

__all__ = [
    "CSV_RESULT_COLUMNS", "STATUSES", "ClusterOptions", "Sweep", "SweepCase", "SweepError",
    "SweepFile", "SweepResult", "case_row", "load_sweep", "onset_mode_type", "open_client",
    "read_sweep_csv", "run_case", "run_sweep", "run_sweep_cli", "slurm_job_options",
    "sweep_status", "write_tables",
]

#: fixed result columns of sweep.csv (after ``case`` and one column per axis key)
CSV_RESULT_COLUMNS = ("critical_rotor_speed_rpm", "wind_speed_at_onset_m_s",
                      "flutter_frequency_hz", "mode_type", "wall_time_s", "status")
STATUSES = ("ok", "no-onset", "failed")
#: sweep.csv of ``analysis = "stability"``: per case and mode family (``critical``: the family
#: whose zero crossing is the case's critical rotor speed); status "no-onset": no crossing
STABILITY_CSV_COLUMNS = ("mode", "label", "zero_crossing_rpm", "frequency_at_crossing_hz",
                         "min_damping_ratio", "critical", "critical_rotor_speed_rpm", "status")
#: further per-case columns of sweep.h5 (not in the csv)
H5_EXTRA_COLUMNS = ("runaway_status", "error", "message", "critical_rotor_speed_rad_s",
                    "onset_time_s", "mode_time_s", "runaway_mode_type", "onset_mode_type",
                    "simulated_time_s", "resumed_from_s", "worker", "slurm_job_id", "case_dir")
_FLOAT_COLUMNS = {"critical_rotor_speed_rpm", "wind_speed_at_onset_m_s", "flutter_frequency_hz",
                  "wall_time_s", "critical_rotor_speed_rad_s", "onset_time_s", "mode_time_s",
                  "simulated_time_s", "resumed_from_s"}

#: flap tip amplitude at which the onset mode is classified (paper IV 4.3 / Fig. 8: 5 mm)
ONSET_MODE_TRIGGER_M = 0.005
MODE_WINDOW_S = 0.5  # cosine-fit window (paper IV 3.2)
_SAFE = re.compile(r"[^A-Za-z0-9._=+-]")
#: what dask.utils.parse_bytes (dask-jobqueue's memory) accepts with a unit
_MEMORY = re.compile(r"\d+(\.\d+)?\s*([kmgtp]i?b?|b)", re.IGNORECASE)
_MAX_NAME = 150


class SweepError(ConfigError):
    """A sweep file, its cases or the cluster request is invalid (raised before any case runs)."""


# ---------------------------------------------------------------------------- sweep file
@dataclass(frozen=True)
class ClusterOptions:
    """Where the cases run (``[cluster]`` of the sweep file; the CLI flags override it).

    Default: a ``LocalCluster`` with one single-threaded worker process per core (``workers``,
    capped at the number of pending cases). ``scheduler``: address of a running Dask scheduler
    (its workers must import this package and see the output folder). ``slurm``: a
    dask-jobqueue ``SLURMCluster``: ``jobs`` batch jobs (default: enough for every pending
    case), each with ``cores`` single-threaded workers, ``memory`` (per job, as ``--mem``),
    ``walltime``, in partition ``queue`` charged to ``account``. ``job_extra_directives`` are
    further ``#SBATCH`` options (written without the ``#SBATCH``, e.g. ``"--qos=normal"``),
    ``job_script_prologue`` shell lines run before the worker starts (``module load ...``,
    ``source venv/bin/activate``), ``python`` the workers' interpreter (default: the one
    running the sweep), ``interface`` the network interface the scheduler and the workers use
    (e.g. ``"ib0"``), ``local_directory`` the workers' scratch folder, ``log_directory`` where
    the jobs' stdout/stderr go (relative to the sweep file; default: the current folder).
    """

    workers: int = 0  # 0: os.cpu_count()
    scheduler: str = ""
    slurm: bool = False
    queue: str = ""
    walltime: str = ""
    cores: int = 1
    memory: str = ""
    jobs: int = 0
    account: str = ""
    job_extra_directives: tuple[str, ...] = ()
    job_script_prologue: tuple[str, ...] = ()
    python: str = ""
    interface: str = ""
    local_directory: str = ""
    log_directory: Path | None = None

    def __post_init__(self):
        for k in ("workers", "jobs"):
            if getattr(self, k) < 0:
                raise ConfigError(f"cluster.{k} must be >= 0, got {getattr(self, k)}")
        if self.cores < 1:
            raise ConfigError(f"cluster.cores must be >= 1, got {self.cores}")
        if self.walltime and not re.fullmatch(r"(\d+-)?\d{1,3}(:\d{2}){0,2}", self.walltime):
            raise ConfigError(f"cluster.walltime must look like HH:MM:SS, got {self.walltime!r}")
        if self.memory and not _MEMORY.fullmatch(self.memory):
            raise ConfigError(f"cluster.memory must be an amount with a unit like \"4GB\" or "
                              f"\"3500MiB\", got {self.memory!r}")
        for k in ("queue", "account", "interface"):
            if re.search(r"\s", getattr(self, k)):
                raise ConfigError(f"cluster.{k} must be one name without spaces, "
                                  f"got {getattr(self, k)!r}")
        for i, d in enumerate(self.job_extra_directives):
            if not d.startswith("-"):
                raise ConfigError(f"cluster.job_extra_directives[{i}] must be an sbatch option "
                                  f"like \"--qos=normal\" (without '#SBATCH'), got {d!r}")


@dataclass(frozen=True)
class SweepFile:
    """The sweep file's top-level table, as written (validated further by :func:`load_sweep`)."""

    base: Path
    name: str = ""
    axes: Any = None  # table: case key -> list of values
    cases: Any = None  # array of tables: case key -> value (+ optional name)
    set: Any = None  # table: case key -> value, for every case
    cluster: ClusterOptions = field(default_factory=ClusterOptions)
    # "runaway" (one runaway per case) or "stability" (a stability curve per case, issue 10)
    analysis: str = "runaway"
    stability: Any = None  # table: rpm = "START:STOP:STEP", f_max = 8.0 (analysis = "stability")


@dataclass(frozen=True)
class SweepCase:
    """One generated case: its folder name, its axis values and the validated case config."""

    name: str
    columns: tuple[tuple[str, Any], ...]  # (axis key, value) for every axis column
    case: CaseConfig
    analysis: str = "runaway"
    rpm: str = "14:26:0.5"  # stability: rotor speeds
    f_max: float = 8.0  # stability: highest mode frequency [Hz]


@dataclass(frozen=True)
class Sweep:
    path: Path
    name: str
    axis_keys: tuple[str, ...]
    cases: tuple[SweepCase, ...]
    cluster: ClusterOptions
    overrides: tuple[str, ...]  # --set given on the command line
    text: str  # the sweep file as read (recorded in sweep.h5)
    base_path: Path
    analysis: str = "runaway"


def _flatten(table: dict, prefix: str = "") -> list[tuple[str, Any]]:
    """Nested tables -> dotted keys (``{"aero": {"model": x}}`` and ``{"aero.model": x}``)."""
    out = []
    for k, v in table.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict):
            out.extend(_flatten(v, key))
        else:
            out.append((key, v))
    return out


def _check_case_key(key: str, where: str) -> None:
    """The dotted key names a field of :class:`CaseConfig` (walks the dataclass tree)."""
    cls, done = CaseConfig, []
    parts = key.split(".")
    if key == "name":
        raise SweepError(f"{where}: 'name' is set by the sweep (case names come from the axes)")
    for i, part in enumerate(parts):
        fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
        if part not in fields:
            owner = ".".join(done) or "the case"
            raise SweepError(f"{where}: unknown case key '{key}' ('{part}' is not a field of "
                             f"{owner}; known: {', '.join(sorted(fields))})")
        done.append(part)
        if i == len(parts) - 1:
            return
        tp = get_type_hints(cls)[part]
        subs = [a for a in (get_args(tp) if get_origin(tp) is not None else (tp,))
                if dataclasses.is_dataclass(a)]
        if not subs:
            raise SweepError(f"{where}: unknown case key '{key}' ('{'.'.join(done)}' is a value, "
                             "not a table)")
        cls = subs[0]


def _lookup(table: dict, key: str) -> Any:
    node = table
    for p in key.split("."):
        node = node[p]
    return node


def _format_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return Path(v).stem if ("/" in v or os.sep in v) else v
    return hashlib.sha1(json.dumps(v, sort_keys=True, default=str).encode()).hexdigest()[:8]


def _digest(values: list[tuple[str, Any]]) -> str:
    return hashlib.sha1(json.dumps(values, sort_keys=True, default=str).encode()).hexdigest()[:8]


def _case_name(values: list[tuple[str, Any]], short: dict[str, str]) -> str:
    if not values:
        return "base"
    name = "__".join(f"{short[k]}={_format_value(v)}" for k, v in values)
    name = _SAFE.sub("_", name)
    if len(name) > _MAX_NAME:
        name = f"{name[:_MAX_NAME - 10]}~{_digest(values)}"
    return name


def _short_keys(keys: list[str]) -> dict[str, str]:
    """Last key component, unless two axes share it (then the full dotted key)."""
    last = [k.rsplit(".", 1)[-1] for k in keys]
    return {k: (s if last.count(s) == 1 else k) for k, s in zip(keys, last)}


def load_sweep(path: str | Path, overrides: list[str] | None = None) -> Sweep:
    """Read and validate a sweep file; every case is built (nothing runs). Errors name the key."""
    path = Path(path)
    text = path.read_text() if path.is_file() else None
    if text is None:
        raise FileNotFoundError(f"{path}: no such sweep file")
    raw = read_toml(path)
    src = str(path)
    spec = build(SweepFile, raw, source=src, base_dir=path.parent.resolve())
    base_path = Path(spec.base).resolve()
    if not base_path.is_file():
        raise SweepError(f"{src}: base: no such case file {spec.base}")

    # base case: its own file's errors name that file; then [set] and --set on top
    base_raw = read_toml(base_path)
    base_raw.setdefault("name", base_path.stem)
    base_case = case_from_table(base_raw, source=str(base_path), base_dir=base_path.parent)
    base_table = to_table(base_case)  # paths absolute (base_path is resolved)

    sets: list[tuple[str, Any]] = []
    if spec.set is not None:
        if not isinstance(spec.set, dict):
            raise SweepError(f"{src}: 'set' must be a table of case keys")
        sets = _flatten(spec.set)
        for k, _ in sets:
            _check_case_key(k, f"{src} [set]")
    cli: list[tuple[str, Any]] = []
    for item in overrides or []:
        k, v = parse_override(item)
        _check_case_key(k, f"--set {item}")
        cli.append((k, v))
    base_table = apply_overrides(base_table, sets + cli)
    case_from_table(base_table, source=f"{src} [set]/--set", base_dir=path.parent.resolve())

    # axes (grid) and/or explicit cases
    axes: list[tuple[str, list]] = []
    if spec.axes is not None:
        if not isinstance(spec.axes, dict):
            raise SweepError(f"{src}: 'axes' must be a table: case key = [values]")
        for k, vals in _flatten(spec.axes):
            where = f"{src} [axes] {k}"
            _check_case_key(k, f"{src} [axes]")
            if not isinstance(vals, list):
                raise SweepError(f"{where}: an axis must be a list of values, got {vals!r}")
            if not vals:
                raise SweepError(f"{where}: empty axis")
            if len({json.dumps(v, sort_keys=True, default=str) for v in vals}) != len(vals):
                raise SweepError(f"{where}: duplicate values {vals}")
            axes.append((k, vals))
    listed: list[tuple[str, list[tuple[str, Any]]]] = []  # (explicit name, values)
    if spec.cases is not None:
        if not isinstance(spec.cases, list) or not all(isinstance(c, dict) for c in spec.cases):
            raise SweepError(f"{src}: 'cases' must be an array of tables ([[cases]])")
        if not spec.cases:
            raise SweepError(f"{src}: [[cases]] is empty")
        for i, entry in enumerate(spec.cases):
            entry = dict(entry)
            cname = entry.pop("name", "")
            stab_of_entry = entry.pop("stability", None)
            if stab_of_entry is not None and not isinstance(stab_of_entry, dict):
                raise SweepError(f"{src} [[cases]] #{i + 1}: stability must be a table "
                                 "(rpm, f_max)")
            if not isinstance(cname, str) or (cname and _SAFE.search(cname)):
                raise SweepError(f"{src} [[cases]] #{i + 1}: name must be a filesystem-safe "
                                 f"string (letters, digits, ._=+-), got {cname!r}")
            vals = _flatten(entry)
            for k, _ in vals:
                _check_case_key(k, f"{src} [[cases]] #{i + 1}")
            listed.append((cname, vals, stab_of_entry or {}))
    if not axes and not listed:
        raise SweepError(f"{src}: no cases: give [axes] (a grid) or [[cases]] (a list)")

    axis_keys = [k for k, _ in axes]
    for _, vals, _ in listed:
        for k, _ in vals:
            if k in axis_keys and any(k == a for a, _ in axes):
                raise SweepError(f"{src}: key '{k}' is both in [axes] and in [[cases]]")
            if k not in axis_keys:
                axis_keys.append(k)
    for k, _ in cli:  # [set] is the default of every case; a case's own value wins
        if k in axis_keys:
            raise SweepError(f"--set {k}: this key is varied by the sweep {src}")
    short = _short_keys(axis_keys)

    grid = [list(zip([k for k, _ in axes], combo)) for combo in
            itertools.product(*[v for _, v in axes])] if axes else [[]]
    entries = [(i, n, v) for i, (n, v, _) in enumerate(listed)] if listed else [(None, "", [])]
    generated = []
    entry_of_case = []  # index into listed (its own [stability] table), or None
    for (i_entry, cname, lvals), gvals in itertools.product(entries, grid):
        entry_of_case.append(i_entry)
        values = lvals + gvals
        where = f"{src} [[cases]]" if lvals else f"{src} [axes]"
        table = apply_overrides(base_table, values)
        table["name"] = ""
        case = case_from_table(table, source=where, base_dir=path.parent.resolve())
        generated.append((cname, values, case))

    names = [c or _case_name(sorted(v, key=lambda kv: axis_keys.index(kv[0])), short)
             for c, v, _ in generated]
    for name in set(names):
        idx = [i for i, n in enumerate(names) if n == name]
        if len(idx) > 1:
            tables = {json.dumps(to_table(generated[i][2]), sort_keys=True) for i in idx}
            if len(tables) < len(idx) or generated[idx[0]][0]:
                raise SweepError(f"{src}: cases {sorted(idx)} give the same case '{name}'")
            for i in idx:
                names[i] = f"{name}~{_digest(generated[i][1])}"

    if spec.analysis not in ("runaway", "stability"):
        raise SweepError(f"{src}: analysis must be 'runaway' or 'stability', got {spec.analysis!r}")
    rpm, f_max = _stability_options(spec.stability or {}, f"{src} [stability]", spec.analysis,
                                    ("14:26:0.5", 8.0))
    per_entry = [_stability_options(st, f"{src} [[cases]] #{i + 1} stability", spec.analysis,
                                    (rpm, f_max)) for i, (_, _, st) in enumerate(listed)]
    cases = []
    for name, (_, values, case), i_entry in zip(names, generated, entry_of_case):
        c_rpm, c_fmax = (rpm, f_max) if i_entry is None else per_entry[i_entry]
        case = dataclasses.replace(case, name=name)
        given = dict(values)
        cols = tuple((k, given[k] if k in given else _lookup(to_table(case), k)) for k in axis_keys)
        cases.append(SweepCase(name=name, columns=cols, case=case, analysis=spec.analysis,
                               rpm=c_rpm, f_max=c_fmax))
    return Sweep(path=path, name=spec.name or path.stem, axis_keys=tuple(axis_keys),
                 cases=tuple(cases), cluster=spec.cluster, overrides=tuple(overrides or ()),
                 text=text, base_path=base_path, analysis=spec.analysis)


def _stability_options(table: dict, where: str, analysis: str,
                       default: tuple[str, float]) -> tuple[str, float]:
    """``rpm`` and ``f_max`` of a ``[stability]`` table (the sweep's, or one ``[[cases]]``
    entry's on top of it), checked."""
    unknown = set(table) - {"rpm", "f_max"}
    if unknown:
        raise SweepError(f"{where}: unknown keys {sorted(unknown)} (rpm, f_max)")
    if table and analysis != "stability":
        raise SweepError(f"{where}: only with analysis = \"stability\"")
    rpm = str(table.get("rpm", default[0]))
    f_max = float(table.get("f_max", default[1]))
    if analysis == "stability":
        from aeroelastic.stability.analysis import parse_rpm_range

        try:
            parse_rpm_range(rpm)
        except ValueError as exc:
            raise SweepError(f"{where} rpm: {exc}") from None
    return rpm, f_max


# ---------------------------------------------------------------------------- one case
def sweep_status(summary: dict) -> tuple[str, str]:
    """(sweep status, error text) from a runaway summary (mapping in the module docstring)."""
    st = summary.get("status")
    has_onset = summary.get("critical_rotor_speed_rpm") is not None
    if st is None and "modes" in summary:  # a stability summary (issue 10)
        return ("ok" if has_onset else "no-onset"), ""
    if st == "flutter" or (st == "diverged" and has_onset):
        return "ok", ""
    if st == "no-onset":
        return "no-onset", ""
    if st == "diverged":
        return "failed", summary.get("message") or "solution blew up before the onset"
    return "failed", f"unknown runaway status {st!r}"


def _blade_offsets(n_blades: int, rotor_speed: float) -> np.ndarray:
    """Blade azimuth offsets in the sense used by the runaway's classification
    (structures.rotor: blade k at azimuth0 - 2 pi k / n_blades; signed by the rotation)."""
    sense = 1.0 if rotor_speed >= 0 else -1.0
    return sense * (-2.0 * np.pi * np.arange(n_blades) / n_blades)


def onset_mode_type(run_h5: Path, start_time: float, end_time: float,
                    trigger: float = ONSET_MODE_TRIGGER_M) -> str | None:
    """Mode at the first 0.5 s window after ``start_time`` where the blade-1 flap tip cosine
    amplitude reaches ``trigger`` (5 mm), from the blades' flap tip phases; None if none."""
    import h5py

    from aeroelastic.flutter import classify_mode, fit_cosine, fit_fixed_frequency

    with h5py.File(run_h5, "r") as f:
        if "timeseries" not in f:
            return None
        ts = f["timeseries"]
        t = ts["time"][:]
        sel = (t >= start_time) & (t <= end_time)
        if np.count_nonzero(sel) < 16:
            return None
        t = t[sel]
        flap = ts["tip_flap"][:][sel]
        omega = float(np.mean(ts["rotor_speed"][:][sel]))
    n = int(round(MODE_WINDOW_S / np.median(np.diff(t))))
    if n < 8 or t.size < n:
        return None
    win = np.lib.stride_tricks.sliding_window_view(flap[:, 0], n)
    half_ptp = 0.5 * (win.max(axis=1) - win.min(axis=1))
    stride = max(1, n // 10)  # try windows 0.05 s apart (as flutter.first_window_above)
    last = -stride
    for i in np.flatnonzero(half_ptp >= 0.8 * trigger):  # cheap pre-check, then fit
        if i - last < stride:
            continue
        last = i
        tw, yw = t[i:i + n], flap[i:i + n]
        fit = fit_cosine(tw, yw[:, 0])
        if fit.amplitude >= trigger:
            _, phases, _ = fit_fixed_frequency(tw, yw, fit.frequency_hz)
            return classify_mode(phases, _blade_offsets(flap.shape[1], omega))
    return None


def _read_json(p: Path) -> dict | None:
    try:
        return json.loads(p.read_text())
    except (OSError, ValueError):
        return None  # absent, or cut short by a kill: not finished


def case_row(sc: SweepCase, case_dir: Path) -> dict | None:
    """The table row of a case from its folder; None if the case has not finished (or failed)."""
    case_dir = Path(case_dir)
    row: dict[str, Any] = {"case": sc.name, **dict(sc.columns)}
    row.update({k: None for k in CSV_RESULT_COLUMNS + H5_EXTRA_COLUMNS})
    row["case_dir"] = str(case_dir)
    summary = _read_json(case_dir / "summary.json")
    task = _read_json(case_dir / "sweep_case.json") or {}
    row["worker"] = task.get("worker")
    row["resumed_from_s"] = task.get("resumed_from_s")
    row["slurm_job_id"] = task.get("slurm_job_id")
    if summary is None:
        failure = _read_json(case_dir / "failure.json")
        if failure is None:
            return None
        row.update(status="failed", error=failure.get("error", ""), runaway_status="exception",
                   wall_time_s=failure.get("wall_time_s"), worker=failure.get("worker"),
                   slurm_job_id=failure.get("slurm_job_id"))
        return row
    status, error = sweep_status(summary)
    if sc.analysis == "stability":
        row.update(status=status, error=error, message=summary.get("message") or "",
                   critical_rotor_speed_rpm=summary.get("critical_rotor_speed_rpm"),
                   critical_rotor_speed_rad_s=summary.get("critical_rotor_speed_rad_s"),
                   wind_speed_at_onset_m_s=summary.get("critical_wind_speed_m_s"),
                   flutter_frequency_hz=summary.get("critical_frequency_hz"),
                   mode_type=summary.get("critical_mode"),
                   wall_time_s=float(sum(summary.get("wall_time_per_rotor_speed_s") or [0.0])))
        row["mode_rows"] = [
            {"mode": m["mode"], "label": m.get("label_at_crossing", m["label"]),
             "zero_crossing_rpm": (m["zero_crossings_rpm"] or [None])[0],
             "frequency_at_crossing_hz": m.get("frequency_at_crossing_hz"),
             "min_damping_ratio": m["min_damping_ratio"],
             "critical": m["mode"] == summary.get("critical_mode_family")}
            for m in summary.get("modes", [])]
        return row
    row.update({k: summary.get(k) for k in ("critical_rotor_speed_rpm", "wind_speed_at_onset_m_s",
                                            "flutter_frequency_hz", "wall_time_s",
                                            "critical_rotor_speed_rad_s", "onset_time_s",
                                            "mode_time_s", "simulated_time_s")})
    row.update(status=status, error=error, runaway_status=summary.get("status"),
               runaway_mode_type=summary.get("mode_type"), message=summary.get("message") or "")
    final = summary.get("mode_type")
    early = None
    if final and (case_dir / "run.h5").is_file():
        early = onset_mode_type(case_dir / "run.h5", float(summary.get("startup_window_s") or 0.0),
                                float(summary.get("mode_time_s") or math.inf))
    row["onset_mode_type"] = early
    row["mode_type"] = ("shifting" if final == "symmetric" and early and "whirling" in early
                        else final)
    return row


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return f"pid {os.getpid()}"


def case_finished(case_dir: Path) -> bool:
    """A ``summary.json`` that is not a stability curve's partial one (``complete`` false while
    its speeds are still running)."""
    s = _read_json(case_dir / "summary.json")
    return s is not None and s.get("complete", True) is not False


def run_case(sc: SweepCase, case_dir: str | Path) -> dict:
    """Dask task: run (or resume) one runaway case in its folder; return its row.

    Exceptions are recorded in ``failure.json`` and returned as a ``failed`` row.
    """
    from aeroelastic.results import checkpoint_attrs
    from aeroelastic.runaway import run_runaway

    d = Path(case_dir)
    d.mkdir(parents=True, exist_ok=True)
    (d / "failure.json").unlink(missing_ok=True)
    (d / "case.json").write_text(json.dumps(to_table(sc.case), indent=1))
    resumed_from = None
    if (d / "checkpoint.h5").is_file():
        try:
            resumed_from = float(checkpoint_attrs(d / "checkpoint.h5")["time"])
        except Exception:  # a broken checkpoint: the runaway will say so
            resumed_from = None
    record = {"worker": _worker_name(), "pid": os.getpid(), "host": socket.gethostname(),
              "slurm_job_id": os.environ.get("SLURM_JOB_ID"), "resumed_from_s": resumed_from,
              "started": time.strftime("%Y-%m-%dT%H:%M:%S")}
    tic = time.perf_counter()
    try:
        if sc.analysis == "stability":
            from aeroelastic.stability.analysis import parse_rpm_range, run_stability_cli

            run_stability_cli(sc.case, parse_rpm_range(sc.rpm), d, f_max=sc.f_max, quiet=True)
        else:
            run_runaway(sc.case, d, start="auto", quiet=True)  # resume if there is a checkpoint
    except Exception as exc:  # recorded; the other cases go on
        _write_json(d / "failure.json", {
            "error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc(),
            "wall_time_s": time.perf_counter() - tic, **record})
    else:
        _write_json(d / "sweep_case.json", {**record, "wall_time_s": time.perf_counter() - tic})
    return case_row(sc, d)


def _write_json(p: Path, obj: dict) -> None:
    tmp = p.with_suffix(".tmp")
    tmp.write_text(json.dumps(obj, indent=1, default=str))
    os.replace(tmp, p)


# ---------------------------------------------------------------------------- tables
def _csv_cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    if isinstance(v, (list, dict)):
        return json.dumps(v, sort_keys=True)
    return str(v)


def write_tables(sweep: Sweep, rows: list[dict], out_dir: Path) -> tuple[Path, Path]:
    """``sweep.csv`` (fixed columns) and ``sweep.h5`` (same rows, more columns, metadata)."""
    import h5py

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cols = ["case", *sweep.axis_keys, *CSV_RESULT_COLUMNS]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    if sweep.analysis == "stability":  # one row per case and mode family
        mcols = ["case", *sweep.axis_keys, *STABILITY_CSV_COLUMNS]
        w.writerow(mcols)
        for r in rows:
            for mr in r.get("mode_rows") or [{}]:
                full = {**r, **mr}
                w.writerow([_csv_cell(full.get(c)) for c in mcols])
    else:
        w.writerow(cols)
        for r in rows:
            w.writerow([_csv_cell(r.get(c)) for c in cols])
    csv_path, h5_path = out / "sweep.csv", out / "sweep.h5"
    tmp = csv_path.with_suffix(".csv.tmp")
    tmp.write_text(buf.getvalue())
    os.replace(tmp, csv_path)

    tmp = h5_path.with_suffix(".h5.tmp")
    by_name = {c.name: c for c in sweep.cases}
    with h5py.File(tmp, "w") as f:
        f.attrs.update({
            "sweep_file": sweep.text, "sweep_path": str(sweep.path.resolve()),
            "sweep_name": sweep.name, "base_case_path": str(sweep.base_path),
            "package_version": __version__, "axis_keys": json.dumps(list(sweep.axis_keys)),
            "overrides": json.dumps(list(sweep.overrides)), "csv_columns": json.dumps(cols),
            "n_cases_total": len(sweep.cases),
            "status_rule": "ok: onset found (also runaway 'diverged' after the onset); "
                           "no-onset: finished without onset; failed: exception, or diverged "
                           "before the onset",
        })
        g = f.create_group("cases")
        str_dt = h5py.string_dtype()
        for c in ["case", *sweep.axis_keys, *CSV_RESULT_COLUMNS, *H5_EXTRA_COLUMNS]:
            vals = [r.get(c) for r in rows]
            if c in _FLOAT_COLUMNS:
                g.create_dataset(c, data=np.array([np.nan if v is None else float(v)
                                                   for v in vals], dtype=float))
            elif vals and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                              for v in vals):
                g.create_dataset(c, data=np.array(vals, dtype=float))
            else:
                g.create_dataset(c, data=[_csv_cell(v) for v in vals], dtype=str_dt)
        g.create_dataset("case_table", dtype=str_dt, data=[
            json.dumps(to_table(by_name[r["case"]].case), sort_keys=True) for r in rows])
    os.replace(tmp, h5_path)
    return csv_path, h5_path


def read_sweep_csv(path: Path) -> tuple[list[str], list[dict]]:
    """(axis keys, rows) of a sweep.csv; numbers as floats (NaN when empty), text as str."""
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        cols = reader.fieldnames or []
        rows = list(reader)
    axis = [c for c in cols if c != "case" and c not in CSV_RESULT_COLUMNS]
    out = []
    for r in rows:
        conv = {}
        for k, v in r.items():
            if k in _FLOAT_COLUMNS:
                conv[k] = float(v) if v else math.nan
            elif k in axis:
                try:
                    conv[k] = float(v)
                except ValueError:
                    conv[k] = v
            else:
                conv[k] = v
        out.append(conv)
    return axis, out


# ---------------------------------------------------------------------------- cluster
def slurm_job_options(options: ClusterOptions) -> dict[str, Any]:
    """Keyword arguments of dask-jobqueue's ``SLURMCluster`` (and ``SLURMJob``) from the
    ``[cluster]`` options: ``cores`` single-threaded worker processes per job."""
    kw: dict[str, Any] = {"cores": options.cores, "processes": options.cores}
    for k in ("queue", "walltime", "memory", "account", "python", "interface",
              "local_directory"):
        if getattr(options, k):
            kw[k] = getattr(options, k)
    if options.log_directory is not None:
        kw["log_directory"] = str(options.log_directory)
    if options.job_extra_directives:
        kw["job_extra_directives"] = list(options.job_extra_directives)
    if options.job_script_prologue:
        kw["job_script_prologue"] = list(options.job_script_prologue)
    return kw


@contextmanager
def open_client(options: ClusterOptions, n_pending: int, quiet: bool = False) -> Iterator:
    """A Dask client on a running scheduler, a SLURM cluster or a local cluster."""
    from distributed import Client, LocalCluster

    level = logging.ERROR if quiet else logging.WARNING
    if options.scheduler:
        client = Client(options.scheduler)
        try:
            yield client
        finally:
            client.close()
        return
    if options.slurm:
        try:
            from dask_jobqueue import SLURMCluster
        except ImportError:
            raise SweepError("--slurm needs dask-jobqueue: pip install 'aeroelastic[slurm]'") from None
        kw = slurm_job_options(options)
        try:
            import dask

            # any free port for the dashboard (8787 may be taken by another sweep), unless the
            # user's dask config (jobqueue.slurm.scheduler-options) says otherwise
            sched = {"dashboard_address": ":0",
                     **dask.config.get("jobqueue.slurm.scheduler-options", {})}
            cluster = SLURMCluster(**kw, scheduler_options=sched)
        except ValueError as exc:  # e.g. no memory given and none configured
            raise SweepError(f"[cluster] / --slurm: {exc}") from None
        jobs = options.jobs or math.ceil(n_pending / options.cores)
        cluster.scale(jobs=min(jobs, math.ceil(n_pending / options.cores)))
    else:
        n = min(options.workers or os.cpu_count() or 1, max(n_pending, 1))
        # any free port for the scheduler's http server (the dashboard, if bokeh is installed)
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=level)
    try:
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


# ---------------------------------------------------------------------------- the sweep
@dataclass(frozen=True)
class SweepResult:
    rows: tuple[dict, ...]  # in sweep order, one per finished or failed case
    csv_path: Path
    h5_path: Path
    ran: tuple[str, ...]  # cases run (or resumed) now
    skipped: tuple[str, ...]  # finished before

    @property
    def n_failed(self) -> int:
        return sum(r["status"] == "failed" for r in self.rows)


def _check_existing(sweep: Sweep, out: Path) -> None:
    """A case folder from an earlier run must hold the same case (else its results lie)."""
    for sc in sweep.cases:
        old = _read_json(out / "cases" / sc.name / "case.json")
        if old is None:
            continue
        new = json.loads(json.dumps(to_table(sc.case)))
        try:  # fields added to the case since (absent from the old case.json) take defaults
            old = json.loads(json.dumps(to_table(case_from_table(old, source=str(out)))))
        except Exception:  # noqa: BLE001 - not buildable by this version: compare as stored
            pass
        diff = [k for k, _ in _flatten(new) if _get(old, k) != _get(new, k)]
        if diff:
            raise SweepError(
                f"{out / 'cases' / sc.name}: was run with a different case ({', '.join(diff[:5])} "
                "differ); use another --out or remove that folder")


def _get(table: dict, key: str) -> Any:
    try:
        return _lookup(table, key)
    except (KeyError, TypeError):
        return "<missing>"


def _case_line(row: dict, i: int, n: int) -> str:
    def f(v, fmt):
        return "-" if v is None else format(v, fmt)

    txt = (f"[{i}/{n}] {row['case']}: {row['status']}  "
           f"crit {f(row['critical_rotor_speed_rpm'], '.3f')} rpm  "
           f"{f(row['flutter_frequency_hz'], '.2f')} Hz  {row['mode_type'] or '-'}  "
           f"({f(row['wall_time_s'], '.0f')} s)")
    if row["status"] == "failed" and row.get("error"):
        txt += f"  error: {str(row['error']).splitlines()[0][:160]}"
    elif row.get("message"):  # e.g. the runaway's warning of an onset right after start-up
        txt += f"  {str(row['message']).splitlines()[0][:160]}"
    return txt


def run_sweep(sweep: Sweep, out_dir: str | Path, *, client=None,
              cluster: ClusterOptions | None = None, quiet: bool = False,
              stream=None) -> SweepResult:
    """Run the sweep's missing cases on Dask; skip finished ones; write sweep.csv / sweep.h5.

    ``client``: an existing ``distributed.Client`` (else one is opened from ``cluster``, default
    the sweep file's ``[cluster]``). Tables are rewritten after every finished case, so an
    interrupted sweep leaves the rows done so far. A second sweep on the same folder is refused
    while this one runs (``DIR/sweep.lock``).
    """
    out = Path(out_dir)
    stream = stream or sys.stderr
    with _folder_lock(out):
        return _run_sweep(sweep, out, client, cluster, quiet, stream)


@contextmanager
def _folder_lock(out: Path) -> Iterator[None]:
    """``DIR/sweep.lock`` (host and pid) for the sweep's lifetime: a second sweep on the same
    folder would run the same cases into the same files. A lock left by a dead process on this
    host (a killed sweep) is taken over (:func:`aeroelastic.runfolder.folder_lock`)."""
    from aeroelastic.runfolder import RunFolderError, folder_lock

    out.mkdir(parents=True, exist_ok=True)
    lock = folder_lock(out, name="sweep.lock", what="sweep")
    try:
        lock.__enter__()
    except RunFolderError as exc:
        raise SweepError(str(exc)) from None
    try:
        yield
    finally:
        lock.__exit__(None, None, None)


def _run_sweep(sweep: Sweep, out: Path, client, cluster, quiet: bool, stream) -> SweepResult:
    from aeroelastic.progress import Progress

    _check_existing(sweep, out)
    dirs = {sc.name: out / "cases" / sc.name for sc in sweep.cases}
    rows: dict[str, dict] = {}
    for sc in sweep.cases:
        r = case_row(sc, dirs[sc.name]) if case_finished(dirs[sc.name]) else None
        if r is not None:
            rows[sc.name] = r
    skipped = tuple(rows)
    pending = [sc for sc in sweep.cases if sc.name not in rows]

    def ordered() -> list[dict]:
        return [rows[sc.name] for sc in sweep.cases if sc.name in rows]

    csv_path, h5_path = write_tables(sweep, ordered(), out)
    if not quiet and skipped:
        print(f"sweep {sweep.name}: {len(skipped)} of {len(sweep.cases)} cases finished before, "
              "skipped", file=stream)
    ran = []
    if pending:
        cm = _nullcontext(client) if client is not None else open_client(
            cluster or sweep.cluster, len(pending), quiet)
        with cm as cl:
            from distributed import as_completed

            prog = Progress(len(pending), label=f"sweep {sweep.name}", unit="cases",
                            stream=stream, enabled=not quiet)
            token = hashlib.sha1(f"{out.resolve()}{time.time()}".encode()).hexdigest()[:6]
            futures = {cl.submit(run_case, sc, str(dirs[sc.name]), key=task_key(i, token, sc.name),
                                 pure=False): sc for i, sc in enumerate(pending)}
            counts = {s: 0 for s in STATUSES}
            try:
                for k, fut in enumerate(as_completed(futures), start=1):
                    sc = futures[fut]
                    try:
                        row = fut.result()
                    except Exception as exc:  # e.g. KilledWorker: recorded, the rest goes on
                        dirs[sc.name].mkdir(parents=True, exist_ok=True)
                        _write_json(dirs[sc.name] / "failure.json", {
                            "error": f"{type(exc).__name__}: {exc}", "wall_time_s": None,
                            "worker": "", "traceback": traceback.format_exc()})
                        row = case_row(sc, dirs[sc.name])
                    rows[sc.name] = row
                    ran.append(sc.name)
                    counts[row["status"]] += 1
                    csv_path, h5_path = write_tables(sweep, ordered(), out)
                    if not quiet:
                        if prog.tty:
                            stream.write("\r\x1b[K")
                        stream.write(_case_line(row, k, len(pending)) + "\n")
                        prog.update(k, force=True, **counts)
            finally:
                for fut in futures:
                    if not fut.done():
                        fut.cancel()
                prog.close()
    return SweepResult(rows=tuple(ordered()), csv_path=csv_path, h5_path=h5_path,
                       ran=tuple(ran), skipped=skipped)


def task_key(index: int, token: str, case_name: str) -> str:
    """Dask key of a case. Every case falls in one task group (``dask.utils.key_split`` gives
    ``runaway_case``): a group of independent tasks larger than the cluster is queued on the
    scheduler and handed to workers as they free up. One group per case (the case name first)
    made the scheduler assign all cases at submission, and a worker whose cases finished early
    idled while the other still had a queue."""
    return f"runaway_case-{index:04d}-{token}-{case_name}"


@contextmanager
def _nullcontext(x):
    yield x


def run_sweep_cli(args) -> int:
    """``aeroelastic sweep SWEEP.toml --out DIR [--set K=V] [--scheduler A | --slurm ...]``."""
    sweep = load_sweep(args.sweep, list(getattr(args, "set", None) or []))
    opts = sweep.cluster
    flags = {k: getattr(args, k, None) for k in ("scheduler", "workers", "queue", "walltime",
                                                  "cores", "memory", "account", "jobs")}
    try:
        opts = dataclasses.replace(opts, **{k: v for k, v in flags.items() if v is not None},
                                   slurm=opts.slurm or bool(getattr(args, "slurm", False)))
    except ConfigError as exc:
        raise SweepError(f"command line: {exc}") from None
    if opts.slurm and not opts.scheduler:
        try:
            import dask_jobqueue  # noqa: F401
        except ImportError:
            raise SweepError("--slurm needs dask-jobqueue: pip install 'aeroelastic[slurm]'") from None
    quiet = bool(getattr(args, "quiet", False))
    try:
        result = run_sweep(sweep, Path(args.out), cluster=opts, quiet=quiet)
    except KeyboardInterrupt:
        print(f"aeroelastic sweep: interrupted; rerun the same command to finish "
              f"(finished cases are kept, interrupted ones resume from their checkpoint)",
              file=sys.stderr)
        return 130
    print(f"wrote {result.csv_path} and {result.h5_path}: {len(result.rows)} of "
          f"{len(sweep.cases)} cases ({len(result.ran)} run now, {len(result.skipped)} skipped, "
          f"{result.n_failed} failed)")
    return 1 if result.n_failed else 0
