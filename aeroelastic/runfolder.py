"""The run folder of a runaway run: what may be written into it, by whom, and what a resume
may continue.

A run folder holds one run: ``run.h5``, ``summary.json``, ``checkpoint.h5`` (and plots). A new
run refuses a folder with another run's outputs unless told to overwrite them; a resume refuses
a checkpoint of another case, naming the keys that differ; ``run.lock`` keeps a second process
out while a run is going (a lock left by a killed process on this host is taken over). Every
check happens before the model is built, and a folder this module created is removed again if
the run fails before writing anything into it.
"""
from __future__ import annotations

import json
import os
import socket
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

#: files a runaway run writes (``*.tmp``: a write in progress, ``run.h5.corrupt``: moved aside)
OUTPUTS = ("run.h5", "summary.json", "checkpoint.h5", "run.h5.tmp", "checkpoint.h5.tmp",
           "run.h5.corrupt", "runaway_speeds.png", "runaway_onset.png", "runaway_mode.png")
#: case keys that decide only when a run stops or how often it saves: a resume may change them
#: (e.g. to run a finished case on); every other key changes the simulated history
RESUME_MAY_CHANGE = ("wind.end_time", "wind.end_speed", "simulation.stop_after_onset",
                     "simulation.mode_wait", "simulation.checkpoint_interval",
                     "simulation.checkpoint_wall_interval", "simulation.output_flush_interval")
LOCK = "run.lock"


class RunFolderError(ValueError):
    """The output folder cannot take this run (a clear message, nothing touched)."""


def check_writable(out: Path) -> None:
    """``out`` must be a folder (or not exist yet) in which files can be created, and not in
    use by another run."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise RunFolderError(f"--out {out}: is a file, not a folder")
    parent = out
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise RunFolderError(f"--out {out}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise RunFolderError(f"--out {out}: {parent} is not writable")
    held = live_lock(out) if out.is_dir() else None
    if held:
        raise RunFolderError(f"{out}: another run is using this folder ({out / LOCK}: {held}); "
                             "wait for it, or remove the lock file if that process is gone")


def existing_outputs(out: Path) -> list[str]:
    out = Path(out)
    return [name for name in OUTPUTS if (out / name).exists()]


def remove_outputs(out: Path) -> None:
    for name in existing_outputs(out):
        (Path(out) / name).unlink()


def flatten(table: dict, prefix: str = "") -> dict:
    """Nested case table -> ``{"a.b": value}``."""
    flat = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


def with_defaults(old: dict, defaults: dict) -> dict:
    """``old`` with the keys it lacks taken from ``defaults`` (a checkpoint written before a
    case key existed ran with that key's default)."""
    out = dict(old)
    for key, value in defaults.items():
        if key not in out:
            out[key] = value
        elif isinstance(value, dict) and isinstance(out[key], dict):
            out[key] = with_defaults(out[key], value)
    return out


def case_differences(old: dict, new: dict) -> list[str]:
    """Dotted keys whose values differ between two case tables (missing keys included)."""
    a, b = flatten(old), flatten(new)
    return sorted(k for k in set(a) | set(b) if a.get(k, _MISSING) != b.get(k, _MISSING))


_MISSING = object()


def describe_differences(old: dict, new: dict, keys: list[str]) -> str:
    a, b = flatten(old), flatten(new)
    shown = [f"{k} ({a.get(k, '(not set)')!r} in the checkpoint, {b.get(k, '(not set)')!r} now)"
             for k in keys]
    return "; ".join(shown)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def live_lock(out: Path, name: str = LOCK) -> dict | None:
    """The holder (host, pid) of a lock on ``out`` whose process is alive (else None)."""
    try:
        held = json.loads((Path(out) / name).read_text())
    except (OSError, ValueError):
        return None
    if held.get("host") == socket.gethostname() and isinstance(held.get("pid"), int) \
            and not _pid_alive(held["pid"]):
        return None
    return held


@contextmanager
def folder_lock(out: Path, name: str = LOCK, what: str = "run") -> Iterator[None]:
    """``out/name`` (host and pid) while the block runs: a second process on the same folder
    is refused. A lock left by a dead process on this host (a killed run) is taken over."""
    out = Path(out)
    lock = out / name
    me = {"host": socket.gethostname(), "pid": os.getpid()}
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except PermissionError:
            raise RunFolderError(f"--out {out}: is not writable") from None
        except FileExistsError:
            try:
                held = json.loads(lock.read_text())
            except (OSError, ValueError):
                held = {}
            if held.get("host") == me["host"] and isinstance(held.get("pid"), int) \
                    and not _pid_alive(held["pid"]):
                lock.unlink(missing_ok=True)  # stale: its process was killed
                continue
            raise RunFolderError(
                f"{out}: another {what} is using this folder ({lock}: {held or 'unreadable'}); "
                "wait for it, or remove the lock file if that process is gone") from None
        with os.fdopen(fd, "w") as f:
            json.dump(me, f)
        break
    try:
        yield
    finally:
        lock.unlink(missing_ok=True)


@contextmanager
def claimed(out: Path) -> Iterator[None]:
    """Create ``out`` if needed and lock it for the block; a folder created here and left
    empty (the run failed before writing) is removed again."""
    out = Path(out)
    check_writable(out)
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunFolderError(f"--out {out}: cannot create the folder ({exc.strerror})") from None
    try:
        with folder_lock(out):
            yield
    finally:
        if created and out.is_dir() and not any(out.iterdir()):
            out.rmdir()
