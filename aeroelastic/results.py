"""Results streamed to HDF5 as a run goes (constant memory), with metadata; checkpoints.

``StreamWriter`` keeps one resizable, chunked dataset per quantity and group; ``append`` adds one
record (a dict of scalars or arrays) to a buffer in memory, flushed every few seconds of wall
time (or when ``flush_every`` records are buffered), so memory stays flat however long the run.
HDF5 is not crash safe (a process killed while the file is open for writing can leave it
unreadable: "bad object header version number"), so the file is closed between flushes and a
flush never writes into it: it writes a copy (``NAME.tmp``: copy, append, close) that replaces
the file by an atomic rename. At every moment, a kill included, the file is complete with the
records up to the last flush. Checkpoints (nested dataclass states as HDF5 groups) are written
the same way.
"""
from __future__ import annotations

import dataclasses
import json
import os
import shutil
import time
from pathlib import Path
from typing import Any, Callable

import h5py
import numpy as np

CHUNK_ROWS = 256
#: HDF5 forgets freed space when a file is closed, so every append (copy, reopen, resize) leaked
#: the rewritten last chunk of every dataset: a run.h5 grew to 5x its data (62 MB for 12 MB) and
#: every flush copied that. Persisting the free-space manager lets the reopened file reuse it.
PERSISTENT_FREE_SPACE = {"fs_strategy": "fsm", "fs_persist": True}


class StreamWriter:
    """Append-only time series in groups of an HDF5 file that a kill cannot corrupt.

    ``mode="w"`` starts a new file, ``"a"`` appends to an existing one (an unreadable file
    raises ``OSError``). Records, groups (:meth:`write_group`) and attributes
    (:meth:`set_attrs`) are buffered and written together at the next flush: every
    ``flush_seconds`` of wall time, when ``flush_every`` records of a group are buffered, on
    :meth:`flush` and on :meth:`close`.
    """

    def __init__(self, path: Path, metadata: dict | None = None, mode: str = "w",
                 flush_every: int = 5000, flush_seconds: float = 10.0):
        self.path = Path(path)
        self.tmp_path = self.path.with_name(self.path.name + ".tmp")
        self.flush_every = int(flush_every)
        self.flush_seconds = float(flush_seconds)
        self._buffers: dict[str, dict[str, list]] = {}
        self._groups: dict[str, tuple[dict, dict]] = {}
        self._attrs: dict[str, Any] = {}
        self._last_flush = time.monotonic()
        self._open = True
        if mode == "w":
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._rewrite(lambda f: None, new=True)
        elif mode == "a":
            with h5py.File(self.path, "r"):
                pass
        else:
            raise ValueError(f"StreamWriter mode must be 'w' or 'a', got {mode!r}")
        if metadata:
            self.set_attrs(**metadata)

    # ------------------------------------------------------------------ buffering
    def append(self, group: str, record: dict[str, Any]) -> None:
        buf = self._buffers.setdefault(group, {})
        for key, value in record.items():
            buf.setdefault(key, []).append(np.asarray(value, dtype=float))
        if len(next(iter(buf.values()))) >= self.flush_every \
                or time.monotonic() - self._last_flush >= self.flush_seconds:
            self.flush()

    def write_group(self, name: str, datasets: dict[str, Any], attrs: dict | None = None) -> None:
        """A group of fixed datasets (e.g. the extracted mode), written at the next flush."""
        self._groups[name] = (dict(datasets), dict(attrs or {}))

    def set_attrs(self, **attrs) -> None:
        self._attrs.update(attrs)

    # ------------------------------------------------------------------ writing
    def _pending(self) -> bool:
        return bool(self._attrs or self._groups or any(
            v and next(iter(v.values())) for v in self._buffers.values()))

    def flush(self) -> None:
        self._last_flush = time.monotonic()
        if self._open and self._pending():
            self._rewrite(self._write_pending)

    def _write_pending(self, f: h5py.File) -> None:
        for key, value in self._attrs.items():
            f.attrs[key] = value if isinstance(value, (int, float, str)) else json.dumps(value)
        self._attrs.clear()
        for name, (datasets, attrs) in self._groups.items():
            if name in f:
                del f[name]
            g = f.create_group(name)
            for k, v in datasets.items():
                g.create_dataset(k, data=np.asarray(v))
            for k, v in attrs.items():
                g.attrs[k] = v
        self._groups.clear()
        for group, buf in self._buffers.items():
            if not buf or not next(iter(buf.values())):
                continue
            g = f.require_group(group)
            for key, values in buf.items():
                block = np.stack(values)
                if key not in g:
                    g.create_dataset(key, data=block, maxshape=(None,) + block.shape[1:],
                                     chunks=(CHUNK_ROWS,) + block.shape[1:],
                                     compression="gzip", compression_opts=3)
                else:
                    ds = g[key]
                    n = ds.shape[0]
                    ds.resize(n + block.shape[0], axis=0)
                    ds[n:] = block
                values.clear()

    def _rewrite(self, edit: Callable[[h5py.File], None], new: bool = False) -> None:
        """Copy the file, edit the copy, rename it over the file (atomic)."""
        if new or not self.path.exists():
            with h5py.File(self.tmp_path, "w", **PERSISTENT_FREE_SPACE) as f:
                edit(f)
        else:
            shutil.copyfile(self.path, self.tmp_path)
            with h5py.File(self.tmp_path, "a") as f:
                edit(f)
        os.replace(self.tmp_path, self.path)

    def truncate(self, group: str, key: str, t_max: float) -> None:
        """Drop records with ``key`` > t_max in ``group`` (used when resuming a checkpoint)."""
        self.flush()

        def cut(f: h5py.File) -> None:
            if group not in f or key not in f[group]:
                return
            g = f[group]
            n = int(np.searchsorted(g[key][:], t_max, side="right"))
            for name in g:
                g[name].resize(n, axis=0)

        self._rewrite(cut)

    def read_group(self, name: str) -> dict | None:
        """Datasets and attributes of a group as written so far (None if there is none)."""
        with h5py.File(self.path, "r") as f:
            if name not in f:
                return None
            g = f[name]
            out = {k: g[k][()] for k in g}
            out.update({k: (v.decode() if isinstance(v, bytes) else v) for k, v in g.attrs.items()})
            return out

    def close(self) -> None:
        if self._open:
            self.flush()
            self._open = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_group(path: Path, group: str) -> dict[str, np.ndarray]:
    with h5py.File(path, "r") as f:
        return {k: f[group][k][:] for k in f[group]}


# ---------------------------------------------------------------- checkpoints
def _store(group: h5py.Group, obj) -> None:
    if dataclasses.is_dataclass(obj):
        group.attrs["__dataclass__"] = f"{type(obj).__module__}:{type(obj).__qualname__}"
        for f in dataclasses.fields(obj):
            _store_value(group, f.name, getattr(obj, f.name))
    elif isinstance(obj, dict):
        group.attrs["__dict__"] = 1
        for k, v in obj.items():
            _store_value(group, str(k), v)
    else:
        raise TypeError(f"cannot checkpoint {type(obj)}")


def _store_value(group: h5py.Group, name: str, value) -> None:
    if value is None:
        group.attrs[f"none:{name}"] = 1
    elif dataclasses.is_dataclass(value) or isinstance(value, dict):
        _store(group.create_group(name), value)
    elif isinstance(value, (bool, np.bool_)):
        group.attrs[f"bool:{name}"] = int(value)
    elif isinstance(value, str):
        group.attrs[f"str:{name}"] = value
    else:
        group.create_dataset(name, data=np.asarray(value))


def _load(group: h5py.Group):
    import importlib

    values = {}
    for name, item in group.items():
        values[name] = _load(item) if isinstance(item, h5py.Group) else (
            item[()] if item.shape == () else item[:]
        )
    for key, v in group.attrs.items():
        if key.startswith("none:"):
            values[key[5:]] = None
        elif key.startswith("bool:"):
            values[key[5:]] = bool(v)
        elif key.startswith("str:"):
            values[key[4:]] = str(v)
    if "__dataclass__" in group.attrs:
        mod, qual = str(group.attrs["__dataclass__"]).split(":")
        cls = importlib.import_module(mod)
        for part in qual.split("."):
            cls = getattr(cls, part)
        return cls(**values)
    return values


def save_checkpoint(path: Path, state: dict, attrs: dict | None = None) -> None:
    """Write ``state`` (dict of dataclasses, arrays, scalars) atomically; ``attrs`` (strings,
    numbers) go to the file's attributes (:func:`checkpoint_attrs` reads them alone)."""
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    with h5py.File(tmp, "w") as f:
        _store(f, state)
        for k, v in (attrs or {}).items():
            f.attrs[f"meta:{k}"] = v
    tmp.replace(path)


def checkpoint_attrs(path: Path) -> dict:
    """The ``attrs`` a checkpoint was saved with."""
    with h5py.File(path, "r") as f:
        return {k[5:]: (v.decode() if isinstance(v, bytes) else v)
                for k, v in f.attrs.items() if k.startswith("meta:")}


def load_checkpoint(path: Path) -> dict:
    with h5py.File(path, "r") as f:
        return _load(f)
