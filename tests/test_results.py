"""Streaming HDF5 output and checkpoints of nested dataclass states."""
from dataclasses import dataclass

import numpy as np

from aeroelastic.results import StreamWriter, load_checkpoint, read_group, save_checkpoint


@dataclass(frozen=True)
class Inner:
    x: np.ndarray
    flag: bool


@dataclass(frozen=True)
class Outer:
    inner: Inner
    other: object
    value: float


def test_stream_writer_appends_in_blocks_and_truncates(tmp_path):
    path = tmp_path / "run.h5"
    with StreamWriter(path, metadata={"case": {"a": 1}}, flush_every=7) as w:
        for i in range(50):
            w.append("ts", {"time": i * 0.1, "tip": np.array([i, -i, 2 * i])})
        w.truncate("ts", "time", 2.05)
        w.append("ts", {"time": 2.1, "tip": np.array([0, 0, 0])})
    data = read_group(path, "ts")
    np.testing.assert_allclose(data["time"], np.arange(22) * 0.1)
    assert data["tip"].shape == (22, 3) and data["tip"][5, 2] == 10.0


def test_checkpoint_round_trip_of_nested_states(tmp_path):
    state = {"t": 3.5, "rotor": Outer(Inner(np.arange(6.0).reshape(2, 3), True), None, 2.0),
             "aero": {"w": np.ones((3, 4))}}
    save_checkpoint(tmp_path / "c.h5", state)
    back = load_checkpoint(tmp_path / "c.h5")
    assert back["t"] == 3.5 and back["rotor"].inner.flag is True and back["rotor"].other is None
    np.testing.assert_array_equal(back["rotor"].inner.x, state["rotor"].inner.x)
    np.testing.assert_array_equal(back["aero"]["w"], np.ones((3, 4)))


def test_many_flushes_do_not_grow_the_file_beyond_its_data(tmp_path):
    """Every flush rewrites the last, partly filled chunk of each dataset; the file must reuse
    the freed space (without it this file grew to 18 MB for 0.23 MB of data)."""
    import h5py

    path = tmp_path / "run.h5"
    rng = np.random.default_rng(0)
    with StreamWriter(path, flush_every=10) as w:
        for i in range(2000):
            w.append("ts", {"time": i * 0.01, "tip": rng.random(3)})
            if i % 10 == 0:
                w.append("dist", {"flap": rng.random((3, 40))})
    with h5py.File(path, "r") as f:
        data = sum(f[g][k].id.get_storage_size() for g in f for k in f[g])
    assert data > 0 and path.stat().st_size < 2.0 * data + 64 * 1024
