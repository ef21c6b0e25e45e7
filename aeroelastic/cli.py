"""Command line: ``aeroelastic {validate,bench,modes,...}``."""
from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from pathlib import Path

from aeroelastic import __version__
from aeroelastic.registry import benchmarks, validation_cases


class _Names:
    """Choices read from a registry only when argparse needs them (checking a value, printing
    help): building the parser imports no validation or benchmark module."""

    def __init__(self, registry, *extra: str):
        self.registry, self.extra = registry, extra

    def __iter__(self):
        return iter((*self.extra, *self.registry.names()))

    def __contains__(self, name) -> bool:
        return name in self.extra or name in self.registry.names()


def _cmd_validate(args: argparse.Namespace) -> int:
    names = validation_cases.names() if args.name == "all" else [args.name]
    for name in names:
        fn = validation_cases.get(name)
        result = fn(Path(args.out), quick=args.quick)
        print(f"{name}: wrote {Path(args.out) / (name + '.json')}")
        summary = {k: v for k, v in result.items() if isinstance(v, (int, float, str, bool))}
        if summary:
            print(json.dumps(summary, indent=2))
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    result = benchmarks.get(args.name)(args)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for k, v in result.items():
            print(f"{k:>32s}: {v}")
    return 0


def _cmd_modes(args: argparse.Namespace) -> int:
    from aeroelastic.modes import run_modes  # Exudyn only when asked for

    return run_modes(args)


def _case_overrides(args: argparse.Namespace) -> list[str]:
    """``--set`` items, and ``--aero`` as ``aero.model`` (giving both is an error)."""
    from aeroelastic.configio import ConfigError, parse_override

    overrides = list(args.set)
    if getattr(args, "aero", None):
        given = [item for item in overrides if parse_override(item)[0] == "aero.model"]
        if given:
            raise ConfigError(f"command line: --aero {args.aero} and --set {given[0]} both "
                              "choose the aerodynamic model; give one of them")
        overrides.append(f"aero.model={args.aero}")
    return overrides


def _cmd_runaway(args: argparse.Namespace) -> int:
    from aeroelastic.config import load_case
    from aeroelastic.runaway import run_runaway

    if args.resume and args.overwrite:
        raise ValueError("command line: --resume and --overwrite exclude each other")
    case = load_case(args.case, _case_overrides(args))
    summary = run_runaway(case, Path(args.out), resume=args.resume, overwrite=args.overwrite,
                          quiet=args.quiet)
    if summary["status"] == "interrupted":
        if args.quiet:
            print(f"aeroelastic: {summary['message']}", file=sys.stderr)
        return 130
    keys = ("status", "critical_rotor_speed_rpm", "critical_rotor_speed_rad_s", "onset_time_s",
            "wind_speed_at_onset_m_s", "flutter_frequency_hz", "mode_type", "simulated_time_s",
            "wall_time_s", "realtime_factor")
    print(json.dumps({k: summary[k] for k in keys}, indent=2))
    if summary["status"] == "diverged":
        print(f"aeroelastic: {summary['message']}", file=sys.stderr)
        return 3
    return 0


def _cmd_stability(args: argparse.Namespace) -> int:
    from aeroelastic.config import load_case
    from aeroelastic.stability.analysis import parse_rpm_range, run_stability_cli

    overrides = list(args.set)
    if args.aero:
        overrides.append(f"aero.model={args.aero}")
    case = load_case(args.case, overrides)
    rpms = parse_rpm_range(args.rpm)
    summary = run_stability_cli(case, rpms, Path(args.out), f_max=args.f_max, quiet=args.quiet,
                                method=args.method)
    keys = ("critical_rotor_speed_rpm", "critical_mode", "critical_frequency_hz",
            "critical_wind_speed_m_s", "message")
    print(json.dumps({k: summary.get(k) for k in keys}, indent=2))
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from aeroelastic.plots import plot_dirs

    for path in plot_dirs([Path(d) for d in args.dirs], Path(args.out) if args.out else None):
        print(f"wrote {path}")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from aeroelastic.sweep import run_sweep_cli

    return run_sweep_cli(args)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="aeroelastic",
        description="Flutter of wind-turbine blades: an Exudyn flexible rotor coupled to the "
                    "near/far wake aerodynamic model of Pirrung (2014); the runaway experiment, "
                    "its sweeps, plots, modes, validation cases and benchmarks.")
    p.add_argument("--version", action="version", version=f"aeroelastic {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    v = sub.add_parser("validate", help="run one of the seed's validation cases")
    v.add_argument("name", choices=_Names(validation_cases, "all"), help="case name, or 'all'")
    v.add_argument("--out", default="out/validate", help="output directory")
    v.add_argument("--quick", action="store_true", help="shorter run (coarser, for tests)")
    v.set_defaults(func=_cmd_validate)

    b = sub.add_parser("bench", help="benchmarks: aero | structure | coupled")
    b.add_argument("name", choices=_Names(benchmarks), help="benchmark")
    b.add_argument("--json", action="store_true", help="print JSON")
    b.add_argument("--repeat", type=int, default=5, help="repetitions (median reported)")
    b.add_argument("--seconds", type=float, default=None, help="simulated seconds (coupled)")
    b.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="coupled: override a field of the baseline case; structure: a "
                        "structure.* key (repeatable)")
    b.add_argument("--method", choices=["dense", "matrix-free"], default=None,
                   help="stability: eigen-solution method (default dense)")
    b.set_defaults(func=_cmd_bench)

    m = sub.add_parser("modes", help="natural frequencies and mode shapes of blade and rotor")
    m.add_argument("case", help="case TOML file (e.g. cases/nrel5mw/runaway.toml)")
    m.add_argument("--rpm", type=float, default=0.0, help="rotor speed [rpm]")
    m.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a case field (repeatable)")
    m.add_argument("--json", action="store_true", help="print JSON")
    m.add_argument("--campbell", action="store_true", help="Campbell diagram (PNG + JSON)")
    m.add_argument("--out", default="out/modes", help="output directory for --campbell")
    m.add_argument("--n-modes", type=int, default=10)
    m.set_defaults(func=_cmd_modes)

    r = sub.add_parser("runaway", help="runaway flutter simulation of a case")
    r.add_argument("case", help="case TOML file (e.g. cases/nrel5mw/runaway.toml)")
    r.add_argument("--aero", choices=["bem", "nw"], help="aerodynamic model (the same as --set aero.model=...; give one of them)")
    r.add_argument("--out", required=True, help="output directory (run.h5, summary.json)")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a case field (repeatable)")
    r.add_argument("--resume", action="store_true",
                   help="continue from DIR/checkpoint.h5 (same case, --aero and --set)")
    r.add_argument("--overwrite", action="store_true",
                   help="replace the outputs of an earlier run in DIR")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=_cmd_runaway)

    sw = sub.add_parser("sweep", help="a family of runaway cases (stiffness, ramp studies) on Dask")
    sw.add_argument("sweep", help="sweep TOML file (e.g. cases/nrel5mw/sweep_stiffness.toml)")
    sw.add_argument("--out", required=True, help="output directory (one run folder per case)")
    sw.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a field of the base case for every case (repeatable)")
    sw.add_argument("--scheduler", default=None, help="address of a running Dask scheduler")
    sw.add_argument("--workers", type=int, default=None,
                    help="local cluster: number of single-threaded workers (default: cores)")
    sw.add_argument("--slurm", action="store_true", help="run on SLURM via dask-jobqueue")
    sw.add_argument("--queue", default=None, help="SLURM partition (with --slurm)")
    sw.add_argument("--account", default=None, help="SLURM account to charge (with --slurm)")
    sw.add_argument("--walltime", default=None, help="SLURM walltime per job, e.g. 04:00:00")
    sw.add_argument("--memory", default=None, help="SLURM memory per job, e.g. 4GB")
    sw.add_argument("--cores", type=int, default=None,
                    help="SLURM cores per job (one single-threaded worker each)")
    sw.add_argument("--jobs", type=int, default=None,
                    help="SLURM jobs (default: enough for every pending case)")
    sw.add_argument("--quiet", action="store_true", help="no progress output (batch)")
    sw.set_defaults(func=_cmd_sweep)

    st = sub.add_parser("stability", help="damping and frequency of the coupled modes vs rotor "
                        "speed (linearised runaway step at its operating points)")
    st.add_argument("case", help="case TOML file (e.g. cases/nrel5mw/runaway.toml)")
    st.add_argument("--aero", choices=["bem", "nw"], help="aerodynamic model (overrides aero.model)")
    st.add_argument("--rpm", default="14:26:0.5",
                    help="rotor speeds START:STOP:STEP (inclusive) or a comma list [rpm]")
    st.add_argument("--out", required=True,
                    help="output directory (stability.h5, stability.csv, summary.json)")
    st.add_argument("--f-max", type=float, default=8.0, help="highest mode frequency [Hz]")
    st.add_argument("--method", choices=["dense", "matrix-free"], default="dense",
                    help="dense (default): the blade-pattern blocks column by column, one coupled "
                         "step per state of a blade (eigenvalues by LAPACK, or ARPACK for the "
                         "large nw blocks); matrix-free: ARPACK with products by finite "
                         "differences of the coupled step (agrees; more steps here, README)")
    st.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a case field (repeatable)")
    st.add_argument("--quiet", action="store_true", help="no progress lines")
    st.set_defaults(func=_cmd_stability)

    pl = sub.add_parser("plot", help="plots of runaway run folders (or a sweep folder)")
    pl.add_argument("dirs", nargs="+", help="run (or sweep) output directories")
    pl.add_argument("--out", default=None, help="where to write the PNGs (default: first DIR)")
    pl.set_defaults(func=_cmd_plot)
    return p


def _terminate(signum, frame):
    raise KeyboardInterrupt  # SIGTERM outside a run's own handler: as Ctrl-C, exit code 130


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminate) if main_thread else None
    try:
        return args.func(args)
    except (KeyError, ValueError, FileNotFoundError) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"aeroelastic: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # before a run's own handler (model building) or outside a run
        print("aeroelastic: interrupted", file=sys.stderr)
        return 130
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
