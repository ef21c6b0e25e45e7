"""The run folder's lifecycle (issue 14 items 1-8): resume only the same case, exact restart,
a run.h5 that survives SIGKILL, clean SIGINT/SIGTERM, folder checks before the model is built,
command-line errors that name the command line, and what the progress output says."""
import io
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from aeroelastic import cli
from aeroelastic.config import load_case
from aeroelastic.progress import Progress
from aeroelastic.runaway import RunawayRun, run_runaway
from aeroelastic.runfolder import RunFolderError, folder_lock
from aeroelastic.turbine import case_data_dir

ROOT = Path(__file__).resolve().parents[1]
CASE = case_data_dir() / "runaway.toml"
TINY = ["aero.n_sections=10", "structure.n_elements=6", "simulation.dt=0.02",
        "simulation.coupling=prestep", "wind.hold_time=1.0", "simulation.output_rate_hz=25",
        "simulation.distribution_rate_hz=5", "simulation.checkpoint_interval=1.0",
        "simulation.restart_interval=0.2"]


def _case(*extra):
    return load_case(CASE, TINY + list(extra))


def _datasets(d: Path) -> dict:
    out = {}
    with h5py.File(d / "run.h5", "r") as f:
        f.visititems(lambda n, o: out.__setitem__(n, o[()]) if isinstance(o, h5py.Dataset) else None)
    return out


def _snapshot(d: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}


def _assert_same_run(a: Path, b: Path) -> None:
    da, db = _datasets(a), _datasets(b)
    assert sorted(da) == sorted(db)
    assert da["timeseries/time"].size > 0
    for name in da:  # bit for bit: the restart points make a resume repeat the run exactly
        np.testing.assert_array_equal(da[name], db[name], err_msg=name)


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    """The uninterrupted 3 s run the interrupted ones are compared with."""
    d = tmp_path_factory.mktemp("whole")
    run_runaway(_case("wind.end_time=3.0"), d, quiet=True)
    return d


# ------------------------------------------------------------ 1, 2: which runs may share a folder
def test_resume_refuses_another_case_naming_the_keys_and_touches_nothing(tmp_path):
    run_runaway(_case("wind.end_time=1.0"), tmp_path, quiet=True)
    before = _snapshot(tmp_path)
    with pytest.raises(RunFolderError) as err:
        run_runaway(_case("wind.end_time=1.0", "aero.model=bem",
                          "structure.flap_stiffness_factor=1.1"), tmp_path, resume=True)
    msg = str(err.value)
    assert "aero.model ('nw' in the checkpoint, 'bem' now)" in msg
    assert "structure.flap_stiffness_factor" in msg and "nothing was changed" in msg
    assert _snapshot(tmp_path) == before
    # the same case, finished: nothing to resume; a fresh run into the folder is refused
    with pytest.raises(RunFolderError, match="the run finished"):
        run_runaway(_case("wind.end_time=1.0"), tmp_path, resume=True)
    with pytest.raises(RunFolderError, match=r"holds the outputs of another run \(run.h5, "
                                             r"summary.json, checkpoint.h5\)"):
        run_runaway(_case("wind.end_time=0.5"), tmp_path)
    assert _snapshot(tmp_path) == before
    # --overwrite replaces it: no checkpoint of the old run is left to be resumed by mistake
    s = run_runaway(_case("wind.end_time=0.1"), tmp_path, overwrite=True, quiet=True)
    assert s["simulated_time_s"] == pytest.approx(0.1)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.h5", "summary.json"]


def test_resume_without_a_checkpoint_says_so_and_creates_nothing(tmp_path):
    with pytest.raises(RunFolderError, match="no checkpoint.h5, nothing to resume"):
        run_runaway(_case("wind.end_time=1.0"), tmp_path / "new", resume=True)
    assert not (tmp_path / "new").exists()


# ------------------------------------------------------------ 3, 5: stop, resume, same run
def test_sigterm_stops_at_a_restart_point_and_the_resume_repeats_the_run_bit_for_bit(
        tmp_path, whole, monkeypatch, capsys):
    original = RunawayRun._record
    sent = []

    def record(self, writer, step, kin):
        original(self, writer, step, kin)
        if self.rotor.time > 1.3 and not sent:
            sent.append(self.rotor.time)
            os.kill(os.getpid(), signal.SIGTERM)

    monkeypatch.setattr(RunawayRun, "_record", record)
    handler = signal.getsignal(signal.SIGTERM)
    s = run_runaway(_case("wind.end_time=3.0"), tmp_path, quiet=False)
    monkeypatch.setattr(RunawayRun, "_record", original)
    err = capsys.readouterr().err
    assert s["status"] == "interrupted"
    assert s["simulated_time_s"] == pytest.approx(1.4)  # the next restart point
    assert "stopped by SIGTERM at t = 1.40 s" in err and "checkpoint at t = 1.40 s" in err
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "interrupted"
    with h5py.File(tmp_path / "run.h5", "r") as f:
        assert f.attrs["status"] == "interrupted"
        assert f["timeseries/time"][-1] == pytest.approx(1.4)
    assert signal.getsignal(signal.SIGTERM) is handler  # handler given back

    s = run_runaway(_case("wind.end_time=3.0"), tmp_path, resume=True, quiet=False)
    err = capsys.readouterr().err
    assert "resumed from the checkpoint at t = 1.40 s" in err
    assert err.strip().splitlines()[-1].startswith("no onset up to t = 3.00 s")
    assert s["status"] == "no-onset" and s["resumed_from_s"] == pytest.approx(1.4)
    _assert_same_run(whole, tmp_path)


def test_restart_points_change_the_run_by_round_off_only(tmp_path, whole):
    """Against a run that never restarts its integrator (restart interval beyond the end)."""
    run_runaway(_case("wind.end_time=3.0", "simulation.restart_interval=100"), tmp_path, quiet=True)
    a, b = _datasets(whole), _datasets(tmp_path)
    np.testing.assert_allclose(a["timeseries/rotor_speed"], b["timeseries/rotor_speed"],
                               rtol=0, atol=1e-11)
    np.testing.assert_allclose(a["timeseries/tip_flap"], b["timeseries/tip_flap"], rtol=0,
                               atol=1e-11)
    assert not np.array_equal(a["timeseries/tip_flap"], b["timeseries/tip_flap"])  # it did restart


def test_resume_is_exact_with_newton_coupling_turbulence_and_a_disturbance(tmp_path):
    pytest.importorskip("hipersim")
    extra = ["simulation.coupling=newton", "wind.start_speed=8.0", "simulation.checkpoint_interval=0.6",
             f"wind.turbulence.cache_dir='{tmp_path}'", "wind.turbulence.intensity=0.05",
             "wind.turbulence.dx=2.0", "wind.turbulence.ny=17", "wind.turbulence.nz=17",
             "wind.turbulence.dy=8.0", "wind.turbulence.dz=8.0",
             "simulation.disturbance.amplitude=200.0", "simulation.disturbance.start_time=0.5",
             "simulation.disturbance.duration=0.3"]
    run_runaway(_case(*extra, "wind.end_time=2.0"), tmp_path / "whole", quiet=True)
    run_runaway(_case(*extra, "wind.end_time=0.6"), tmp_path / "cut", quiet=True)  # in the pulse
    s = run_runaway(_case(*extra, "wind.end_time=2.0"), tmp_path / "cut", resume=True, quiet=True)
    assert s["resumed_from_s"] == pytest.approx(0.6)
    _assert_same_run(tmp_path / "whole", tmp_path / "cut")
    assert "wind/hub_uvw" in _datasets(tmp_path / "cut")


def test_checkpoints_also_by_wall_clock_time(tmp_path):
    """checkpoint_interval (simulated) far beyond the run: only the wall-clock rule writes one."""
    ck = tmp_path / "by_wall" / "checkpoint.h5"
    run_runaway(_case("wind.end_time=0.6", "simulation.checkpoint_interval=100",
                      "simulation.checkpoint_wall_interval=1e-6"), ck.parent, quiet=True)
    from aeroelastic.results import checkpoint_attrs

    assert checkpoint_attrs(ck)["time"] == pytest.approx(0.6)  # the last restart point
    run_runaway(_case("wind.end_time=0.6", "simulation.checkpoint_interval=100",
                      "simulation.checkpoint_wall_interval=1e6"), tmp_path / "never", quiet=True)
    assert not (tmp_path / "never" / "checkpoint.h5").exists()


# ------------------------------------------------------------ 4, 5: real signals to a real process
def _cli(out: Path, *extra: str) -> subprocess.Popen:
    args = [sys.executable, "-m", "aeroelastic", "runaway", str(CASE), "--out", str(out)]
    for item in TINY + list(extra):
        args += ["--set", item]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen(args, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _wait_for(pred, proc, timeout=300.0):
    t0 = time.monotonic()
    while not pred():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout
        time.sleep(0.05)


def _records(out: Path) -> int:
    try:
        with h5py.File(out / "run.h5", "r") as f:
            return f["timeseries/time"].shape[0] if "timeseries/time" in f else 0
    except OSError:
        return 0


def test_sigkill_at_any_moment_leaves_a_readable_run_file_and_the_resume_is_exact(tmp_path, whole):
    out = tmp_path / "run"
    # run.h5 rewritten after every record: most of the run's wall time is inside a write
    proc = _cli(out, "wind.end_time=3.0", "simulation.output_flush_interval=0")
    _wait_for(lambda: (out / "checkpoint.h5").is_file() and _records(out) > 30, proc)
    time.sleep(np.random.default_rng().uniform(0.0, 0.5))
    proc.kill()
    proc.communicate()
    with h5py.File(out / "run.h5", "r") as f:  # no "bad object header version number"
        t = f["timeseries/time"][:]
        assert t.size > 30 and np.all(np.diff(t) > 0)
        assert f.attrs["status"] == "running"
        for name in f["timeseries"]:
            assert f["timeseries"][name].shape[0] == t.size
    # the killed run's lock is taken over; the resume continues from its last checkpoint
    s = run_runaway(_case("wind.end_time=3.0"), out, resume=True, quiet=True)
    assert s["status"] == "no-onset" and 1.0 <= s["resumed_from_s"] < 3.0
    _assert_same_run(whole, out)


def test_sigint_stops_with_one_line_exit_code_130_and_no_traceback(tmp_path):
    out = tmp_path / "run"
    proc = _cli(out, "wind.end_time=30.0", "simulation.output_flush_interval=0")
    _wait_for(lambda: _records(out) > 5, proc)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 130
    assert "Traceback" not in stderr and "USER FUNCTION" not in stderr
    stopped = [line for line in stderr.splitlines() if "stopped by SIGINT at t = " in line]
    assert len(stopped) == 1 and "continue with --resume" in stopped[0]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    assert summary["checkpoint_time_s"] == pytest.approx(summary["simulated_time_s"])
    with h5py.File(out / "run.h5", "r") as f:
        assert f.attrs["status"] == "interrupted"
    assert not (out / "run.lock").exists()


# ------------------------------------------------------------ 6: the folder, before the model
@pytest.fixture
def no_model(monkeypatch):
    """Fail if a model is built: folder errors must come first."""
    def refuse(*args, **kwargs):
        raise AssertionError("the model was built")

    monkeypatch.setattr("aeroelastic.runaway.AeroelasticRotor", refuse)


def _main(capsys, *args) -> tuple[int, str]:
    rc = cli.main(["runaway", str(CASE), *args])
    return rc, capsys.readouterr().err


def test_out_that_is_a_file_or_not_writable_is_refused_before_the_model(tmp_path, capsys,
                                                                       no_model, monkeypatch):
    f = tmp_path / "file"
    f.write_text("x")
    rc, err = _main(capsys, "--out", str(f))
    assert rc == 2 and f"--out {f}: is a file, not a folder" in err
    rc, err = _main(capsys, "--out", str(f / "sub"))
    assert rc == 2 and f"{f} is a file, not a folder" in err
    monkeypatch.setattr(os, "access", lambda path, mode: False)
    rc, err = _main(capsys, "--out", str(tmp_path / "new"))
    assert rc == 2 and "is not writable" in err and not (tmp_path / "new").exists()


def test_second_run_into_a_locked_folder_is_refused_and_a_dead_lock_taken_over(tmp_path, capsys,
                                                                               no_model):
    (tmp_path / "run.lock").write_text(json.dumps({"host": socket.gethostname(),
                                                   "pid": os.getpid()}))
    (tmp_path / "run.h5").write_text("")  # its outputs: the lock is what is reported
    rc, err = _main(capsys, "--out", str(tmp_path))
    assert rc == 2 and "another run is using this folder" in err
    rc, err = _main(capsys, "--out", str(tmp_path), "--resume")
    assert rc == 2 and "another run is using this folder" in err
    (tmp_path / "run.h5").unlink()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (tmp_path / "run.lock").write_text(json.dumps({"host": socket.gethostname(),
                                                   "pid": dead.pid}))
    with folder_lock(tmp_path):
        assert json.loads((tmp_path / "run.lock").read_text())["pid"] == os.getpid()
    assert not (tmp_path / "run.lock").exists()


def test_an_input_error_while_building_leaves_no_folder(tmp_path, capsys):
    htc = tmp_path / "broken.htc"
    htc.write_text("begin simulation;\n  time_stop 1\nend simulation;\nexit;\n")
    out = tmp_path / "out" / "run"
    rc = cli.main(["runaway", str(CASE), "--out", str(out), "--set", f"turbine.htc={htc}"])
    err = capsys.readouterr().err
    assert rc != 0 and "broken.htc" in err
    assert not out.exists()


# ------------------------------------------------------------ 7: errors name the command line
def test_command_line_errors_name_the_command_line(tmp_path, capsys, no_model):
    out = str(tmp_path / "o")
    rc, err = _main(capsys, "--aero", "bem", "--set", "aero.model=nw", "--out", out)
    assert rc == 2 and "--aero bem and --set aero.model=nw both choose" in err
    rc, err = _main(capsys, "--set", "aero.model=vortex", "--out", out)
    assert rc == 2 and "command line (--set aero.model=vortex): aero.model must be one of" in err
    rc, err = _main(capsys, "--set", "aero.nsections=10", "--out", out)
    assert rc == 2 and "command line (--set aero.nsections=10): unknown key aero.nsections" in err
    assert str(CASE) not in err
    rc, err = _main(capsys, "--set", "turbine.htc=missing.htc", "--out", out)
    assert rc == 2 and "resolved against the case file's folder" in err
    assert str(CASE.parent.resolve()) in err
    assert not Path(out).exists()


def test_a_case_file_error_still_names_the_file(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    htc = CASE.parent / "NREL_5MW_reference_wind_turbine_hs2.htc"
    text = CASE.read_text().replace('"NREL_5MW_reference_wind_turbine_hs2.htc"', f'"{htc}"')
    bad.write_text(text.replace("[wind]", "[wind]\nramp_slop = 1.0"))
    rc = cli.main(["runaway", str(bad), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and f"{bad}: unknown key wind.ramp_slop" in err


def test_plot_of_a_folder_without_run_file_says_so(tmp_path, capsys):
    rc = cli.main(["plot", str(tmp_path)])
    assert rc == 2 and f"{tmp_path}: no run.h5" in capsys.readouterr().err


# ------------------------------------------------------------ 8: progress without a terminal
def test_progress_in_a_log_is_one_readable_line_per_interval():
    stream = io.StringIO()
    prog = Progress(100.0, label="runaway nw", stream=stream, log_interval=0.0, initial=20.0)
    prog.update(40.0, eta="at most", info="18.20 rpm  wind  6.10 m/s")
    prog.update(60.0, total=70.0, eta="left", info="19.54 rpm  wind  7.39 m/s")
    prog.close("flutter onset at 19.54 rpm")
    lines = stream.getvalue().splitlines()
    assert "\r" not in stream.getvalue() and len(lines) == 3
    assert lines[0].startswith("runaway nw: 40.0/100 s") and "at most" in lines[0]
    assert "60.0/70 s" in lines[1] and "19.54 rpm" in lines[1] and "x real time" in lines[1]
    assert "at most" not in lines[1] and "left" in lines[1]
    assert lines[2] == "flutter onset at 19.54 rpm"


def test_a_key_newer_than_the_checkpoint_is_its_default():
    """A checkpoint written before a case key existed ran with that key's default: resuming it
    with the default is the same case, with another value it is not."""
    from aeroelastic.config import CaseConfig, to_table
    from aeroelastic.runfolder import case_differences, with_defaults

    case = _case()
    defaults = to_table(CaseConfig(turbine=case.turbine))
    old = to_table(case)
    del old["structure"]["support_stiffness_factor"]
    assert case_differences(old, to_table(case)) == ["structure.support_stiffness_factor"]
    assert case_differences(with_defaults(old, defaults), to_table(case)) == []
    stiffer = to_table(case)
    stiffer["structure"]["support_stiffness_factor"] = 10.0
    assert case_differences(with_defaults(old, defaults), stiffer) == \
        ["structure.support_stiffness_factor"]
