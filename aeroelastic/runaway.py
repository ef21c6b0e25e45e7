"""The runaway experiment (thesis 6.1, paper IV 3): ramp the wind until the blades flutter.

No generator torque, pitch fixed: the free rotor follows the wind to its terminal speed. The
wind is held, then ramped; the first step after the start-up window in which the rotor slows
down marks the onset of flutter (:mod:`aeroelastic.flutter`); the unstable mode is extracted by
cosine fits when the blade-1 flap tip amplitude first reaches 0.1 m (paper IV 3.2).

Output folder (:mod:`aeroelastic.runfolder`): ``run.h5`` (time series, streamed; radial
distributions at a lower rate; the extracted mode; readable after a kill at any moment),
``summary.json``, ``checkpoint.h5`` (``--resume`` continues from it).

Restart points every ``simulation.restart_interval`` of simulated time: the integrator restarts
there in every run (:meth:`AeroelasticRotor.restart`, round-off level), so that a run resumed
from a checkpoint repeats the uninterrupted run bit for bit. Checkpoints are written at restart
points, at most ``simulation.checkpoint_interval`` simulated and
``simulation.checkpoint_wall_interval`` wall seconds apart. SIGINT / SIGTERM stop the run at the
next restart point with a checkpoint (a second signal: after the current step, keeping the last
checkpoint), ``status = "interrupted"``. A run that blows up (NaN, runaway deflections, a
structural step that does not converge) stops with a message and keeps the data so far
(``status = "diverged"``).
"""
from __future__ import annotations

import json
import math
import os
import signal
import threading
import time
from collections import deque
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aeroelastic import __version__
from aeroelastic.config import CaseConfig, to_table
from aeroelastic.coupling import AeroelasticRotor
from aeroelastic.flutter import (OnsetDetector, SustainedDropDetector, classify_mode, fit_cosine,
                                 fit_fixed_frequency, lowest_clean_fit, pattern_label,
                                 zero_damping_speed)
from aeroelastic.progress import Progress
from aeroelastic.results import StreamWriter, checkpoint_attrs, load_checkpoint, save_checkpoint
from aeroelastic.runfolder import (RESUME_MAY_CHANGE, RunFolderError, case_differences,
                                   check_writable, claimed, describe_differences, with_defaults,
                                   existing_outputs, remove_outputs)
from structures.multiblade import coleman_transform, whirl_shares

MODE_TRIGGER_M = 0.1  # flap tip amplitude at which the mode is extracted (paper IV 3.2)
MODE_WINDOW_S = 0.5
BUFFER_S = 2.0  # rolling buffer of radial data for the mode extraction
BUFFER_FIELDS = ("time", "flap", "edge", "torsion", "induction_axial", "axial_force",
                 "tangential_force")
CHECKPOINT_FORMAT = 2  # 2: exact restart (integrator state, mode buffer, case table)
FINISHED = ("flutter", "no-onset", "diverged")


def _fit_record(g) -> dict | None:
    if g is None:
        return None
    return {"zero_damping_rotor_speed_rpm": g.zero_damping_speed * 30.0 / math.pi,
            "growth_rate_slope_per_rad": g.slope, "windows": g.n_windows,
            "time_s": list(g.t_range), "amplitude_m": list(g.amplitude_range),
            "r_squared": g.r_squared}


class Diverged(RuntimeError):
    pass


class Interrupt:
    """SIGINT / SIGTERM while a run steps: the handler only counts (a signal landing inside
    Exudyn's Python callbacks must not raise there); the run stops at the next restart point
    with a checkpoint after the first, after the current step after a second."""

    def __init__(self):
        self.count = 0
        self.name = ""

    @property
    def pending(self) -> bool:
        return self.count >= 1

    @property
    def now(self) -> bool:
        return self.count >= 2

    def _handler(self, signum, frame) -> None:
        self.count += 1
        self.name = signal.Signals(signum).name

    @contextmanager
    def catching(self):
        if threading.current_thread() is not threading.main_thread():
            yield  # signals reach the main thread only (a sweep worker's thread)
            return
        old = {s: signal.signal(s, self._handler) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield
        finally:
            for s, h in old.items():
                signal.signal(s, h)


@dataclass
class RunState:
    """What the driver itself carries (checkpointed with the structure and aero states)."""

    next_ts: int = 0
    next_dist: int = 0
    onset_time: float = math.nan
    onset_speed: float = math.nan
    onset_wind: float = math.nan
    mode_done: bool = False


def startup_window(case: CaseConfig) -> float:
    """Start-up transients excluded from the onset detection: the hold at constant wind."""
    return max(case.wind.hold_time, 10.0)


class RunawayRun:
    def __init__(self, case: CaseConfig, out_dir: Path, quiet: bool = False):
        self.case = case
        self.out = Path(out_dir)
        self.quiet = quiet
        self.rotor = AeroelasticRotor(case)
        blade = self.rotor.blade
        self._power_arms = (blade.radius_calc, blade.section_width)  # (properties: computed)
        self._flap_limit = 0.5 * blade.rotor_radius  # a larger flap deflection: blown up
        dt = case.simulation.dt
        self.ts_every = max(1, int(round(1.0 / (case.simulation.output_rate_hz * dt))))
        self.dist_every = max(1, int(round(1.0 / (case.simulation.distribution_rate_hz * dt))))
        self.restart_every = max(1, int(round(case.simulation.restart_interval / dt)))
        self.interrupt = Interrupt()
        self.resumed_from: float | None = None
        self.resume_note = ""
        self._checkpoint_at = (0.0, 0.0)  # simulated and wall time of the last checkpoint
        n_buf = int(round(BUFFER_S / (self.ts_every * dt))) + 1
        self.buffer = deque(maxlen=n_buf)
        sim = case.simulation
        self.detector = (OnsetDetector(startup_window(case)) if sim.onset_rule == "first_drop" else
                         SustainedDropDetector(startup_window(case), sim.onset_window, sim.onset_drop))
        self.run_state = RunState()
        self.t_end = case.wind.duration()
        self.mode: dict | None = None
        self.status = "running"
        self.message = ""
        self.output_warning = ""
        self.wall = 0.0
        self.operating_point: dict | None = None

    # ------------------------------------------------------------------ checkpoints
    @property
    def checkpoint_path(self) -> Path:
        return self.out / "checkpoint.h5"

    def _checkpoint_state(self, rotor_state: dict) -> dict:
        """Everything the next step depends on (copies of the integrator's arrays)."""
        return {
            "rotor": rotor_state,
            "detector": self.detector.state(),
            "run": dict(vars(self.run_state)),
            "buffer": {name: np.stack([b[i] for b in self.buffer])
                       for i, name in enumerate(BUFFER_FIELDS)} if self.buffer else {},
            "wall": self.wall,
        }

    def save_checkpoint(self, state: dict) -> None:
        save_checkpoint(self.checkpoint_path, state, attrs=checkpoint_header(self.case, self.rotor.time))
        self._checkpoint_at = (self.rotor.time, self.wall)

    def resume(self) -> bool:
        """Continue from ``checkpoint.h5`` (checked to be of this case by :func:`plan_start`)."""
        if not self.checkpoint_path.is_file():
            return False
        ck = load_checkpoint(self.checkpoint_path)
        self.rotor.restart(ck["rotor"])
        self.detector.restore(ck["detector"])
        for k, v in ck["run"].items():
            setattr(self.run_state, k, type(getattr(RunState(), k))(v))
        buf = ck.get("buffer") or {}
        if buf:
            cols = [buf[name] for name in BUFFER_FIELDS]
            self.buffer.extend(tuple(c[i] if c.ndim > 1 else float(c[i]) for c in cols)
                               for i in range(len(cols[0])))
        self.wall = float(ck["wall"])
        self.resumed_from = self.rotor.time
        self._checkpoint_at = (self.rotor.time, self.wall)
        return True

    def _restart_point(self, writer: StreamWriter) -> None:
        """Every run restarts its integrator here from the state a checkpoint holds (so a
        resume repeats it bit for bit); the checkpoint is written when one is due."""
        sim, t = self.case.simulation, self.rotor.time
        state = self.rotor.checkpoint_state()
        t_ck, wall_ck = self._checkpoint_at
        if (self.interrupt.pending or t - t_ck >= sim.checkpoint_interval - 0.5 * sim.dt
                or self.wall - wall_ck >= sim.checkpoint_wall_interval):
            writer.flush()
            self.save_checkpoint(self._checkpoint_state(state))
        self.rotor.restart(state)

    # ------------------------------------------------------------------ output
    def _metadata(self) -> dict:
        return {"package_version": __version__, "case": to_table(self.case),
                "aero_model": self.case.aero.model, "dt_s": self.case.simulation.dt}

    def _record(self, writer: StreamWriter, step: int, kin) -> None:
        rotor = self.rotor
        t = rotor.time
        loads = rotor.last_loads
        if step % self.ts_every and step % self.dist_every:
            return
        d = rotor.deflections(kin)
        if step % self.ts_every == 0:
            writer.append("timeseries", {
                "time": t,
                "rotor_speed": kin.rotor_speed,
                "azimuth": kin.azimuth,
                "wind_speed": rotor.wind_speed(t),
                "tip_flap": d.flap[:, -1],
                "tip_edge": d.edge[:, -1],
                "tip_torsion": d.torsion[:, -1],
                "aero_power": _power(loads, *self._power_arms, kin.rotor_speed),
            })
            writer.append("wind", {"time": t, "hub_uvw": rotor.hub_wind(t)})  # free wind at the hub
            self.buffer.append((t, d.flap, d.edge, d.torsion,
                                loads.induction_axial, loads.thrust, loads.tangential_force,
                                kin.azimuth))
        if step % self.dist_every == 0:
            writer.append("distributions", {
                "time": t, "flap": d.flap, "edge": d.edge, "torsion": d.torsion,
                "aoa": loads.alpha_eff, "induction_axial": loads.induction_axial,
                "near_wake_axial": loads.w_near_axial, "axial_force": loads.thrust,
                "tangential_force": loads.tangential_force,
                "coupling_factor": loads.coupling_factor,
            })
        flap_max = float(np.max(np.abs(d.flap)))  # NaN if any is (and an overflowing sum)
        if not (math.isfinite(flap_max) and math.isfinite(float(np.sum(loads.force)))):
            raise Diverged(f"non-finite deflection or load at t = {t:.3f} s")
        if flap_max > self._flap_limit:
            raise Diverged(f"tip deflection {flap_max:.1f} m at t = {t:.3f} s")

    # ------------------------------------------------------------------ mode
    def _try_mode(self, writer: StreamWriter) -> None:
        """Paper IV 3.2: fit when the blade-1 flap tip amplitude first reaches 0.1 m."""
        if self.run_state.mode_done or len(self.buffer) < 8:
            return
        t = np.array([b[0] for b in self.buffer])
        sel = t >= t[-1] - MODE_WINDOW_S
        if t[-1] - t[0] < MODE_WINDOW_S or t[-1] < self.detector.startup:
            return
        tip = np.array([b[1][0, -1] for b in self.buffer])[sel]
        if 0.5 * (tip.max() - tip.min()) < 0.8 * MODE_TRIGGER_M:  # cheap pre-check
            return
        fit = fit_cosine(t[sel], tip)
        if fit.amplitude < MODE_TRIGGER_M:
            return
        self.mode = self._extract(t[sel], sel, fit)
        self.run_state.mode_done = True
        writer.write_group("mode", {k: v for k, v in self.mode.items()
                                    if isinstance(v, (np.ndarray, list, float, int))},
                           {"mode_type": self.mode["mode_type"],
                            "mode_pattern": self.mode["mode_pattern"]})

    def _extract(self, t, sel, fit) -> dict:
        names = ("flap", "edge", "torsion", "induction_axial", "axial_force", "tangential_force")
        data = {n: np.stack([b[i + 1] for b in self.buffer])[sel] for i, n in enumerate(names)}
        amp, ph = {}, {}
        for n, y in data.items():
            a, p, _ = fit_fixed_frequency(t, y, fit.frequency_hz)  # [nb, ns]
            amp[n], ph[n] = a, p
        ref_a, ref_p = amp["flap"][0, -1], ph["flap"][0, -1]
        kin_az = self.rotor.model.blade_azimuth0
        sense = 1.0 if self.rotor.model.rotor_speed >= 0 else -1.0
        mode_type = classify_mode(ph["flap"][:, -1], sense * (kin_az - kin_az[0]))
        # multi-blade shares of the flap motion, the phasors referred to the last sample's time
        # and the blade azimuths then (phases at t = 0 would need the azimuth at t = 0, which a
        # ramp's changing rotor speed has moved): the one transform of structures.multiblade
        psi = float([b[7] for b in self.buffer][-1]) + kin_az
        c = amp["flap"] * np.exp(-1j * ph["flap"]) * np.exp(2j * np.pi * fit.frequency_hz * t[-1])
        shares = (whirl_shares(*coleman_transform(c, sense * psi), self.rotor.blade.section_width)
                  if len(kin_az) >= 3 else {"symmetric": math.nan, "forward": math.nan,
                                            "backward": math.nan})
        out = {"time_s": float(t[-1]), "frequency_hz": fit.frequency_hz,
               "symmetric_share": shares["symmetric"], "forward_share": shares["forward"],
               "backward_share": shares["backward"],
               "mode_pattern": pattern_label(shares) if len(kin_az) >= 3 else "",
               "flap_tip_amplitude_m": float(ref_a), "mode_type": mode_type,
               "multiblade_shares": shares,
               "radius_m": self.rotor.blade.radius_calc,
               "blade_flap_tip_phase_deg": wrap_deg(np.rad2deg(ph["flap"][:, -1] - ph["flap"][0, -1]))}
        for n in names:
            out[f"{n}_amplitude"] = amp[n][0] / ref_a
            out[f"{n}_phase_deg"] = wrap_deg(np.rad2deg(ph[n][0] - ref_p))
        return out

    # ------------------------------------------------------------------ main loop
    def _stop_time(self) -> float:
        """End of the run: ``stop_after_onset`` after the onset, later if the mode has not yet
        reached the 0.1 m amplitude of the fit (at most ``mode_wait`` after the onset: slow
        ramps pass the critical speed slowly and the vibration grows slowly), or the case's end."""
        rs, sim = self.run_state, self.case.simulation
        if math.isnan(rs.onset_time):
            return self.t_end
        after = sim.stop_after_onset if rs.mode_done else max(sim.stop_after_onset, sim.mode_wait)
        return min(self.t_end, rs.onset_time + after)

    def _open_output(self, resumed: bool) -> StreamWriter:
        """``run.h5``: new, or (resumed) cut back to the checkpoint's time. A file that a kill
        left unreadable (an older version's run.h5) is moved to ``run.h5.corrupt`` and a new
        one started from the checkpoint: the run goes on, its earlier time series are lost."""
        h5 = self.out / "run.h5"
        flush = self.case.simulation.output_flush_interval
        meta = {**self._metadata(), "status": "running"}
        if not (resumed and h5.exists()):
            return StreamWriter(h5, meta, mode="w", flush_seconds=flush)
        try:
            writer = StreamWriter(h5, meta, mode="a", flush_seconds=flush)
            for group in ("timeseries", "distributions", "wind"):
                writer.truncate(group, "time", self.rotor.time + 1e-9)
            if self.run_state.mode_done:
                mode = writer.read_group("mode")
                if mode is not None:
                    self.mode = {**mode, "mode_type": str(mode.get("mode_type", "")),
                                 "mode_pattern": str(mode.get("mode_pattern", ""))}
            return writer
        except (OSError, KeyError, ValueError) as exc:
            os.replace(h5, h5.with_name("run.h5.corrupt"))
            self.output_warning = (f"warning: run.h5 was unreadable on resume ({exc}); moved to "
                                   f"run.h5.corrupt, time series before t = {self.rotor.time:.2f} s "
                                   "are not in run.h5")
            return StreamWriter(h5, meta, mode="w", flush_seconds=flush)

    def _progress(self) -> Progress:
        prog = Progress(self._stop_time(), label=f"runaway {self.case.aero.model}",
                        enabled=not self.quiet, initial=self.rotor.time)
        if self.resumed_from is not None:
            prog.write(f"resumed from the checkpoint at t = {self.resumed_from:.2f} s (wind "
                       f"{self.rotor.wind_speed(self.resumed_from):.2f} m/s, "
                       f"{self.rotor.model.rotor_speed * 30 / math.pi:.2f} rpm){self.resume_note}")
        return prog

    def _show(self, prog: Progress, kin) -> None:
        rs, t = self.run_state, self.rotor.time
        if not prog.enabled or time.perf_counter() - prog._last < prog.interval:
            return
        # the end is known once the mode is in; before, the run may stop earlier (onset)
        eta = "left" if rs.mode_done or (not math.isnan(rs.onset_time)
                                         and self.case.simulation.mode_wait == 0) else "at most"
        onset = "" if math.isnan(rs.onset_time) else f"  onset {rs.onset_speed * 30 / math.pi:.2f} rpm"
        prog.update(t, total=self._stop_time(), eta=eta,
                    info=f"{kin.rotor_speed * 30 / math.pi:6.2f} rpm  wind "
                         f"{self.rotor.wind_speed(t):5.2f} m/s{onset}")

    def start_at_operating_point(self) -> None:
        """``simulation.start = "operating_point"`` (:func:`start_at_operating_point`)."""
        self.operating_point = start_at_operating_point(self.rotor, self.case)

    def run(self, resume: bool = False) -> dict:
        resumed = resume and self.resume()
        if not resumed and self.case.simulation.start == "operating_point":
            self.start_at_operating_point()
        writer = self._open_output(resumed)
        rs = self.run_state
        prog = self._progress()
        tic = time.perf_counter() - self.wall
        dt = self.case.simulation.dt
        step = int(round(self.rotor.time / dt))
        with self.interrupt.catching():
            try:
                while self.rotor.time < self._stop_time() - 0.5 * dt and not self.interrupt.now:
                    try:
                        kin = self.rotor.step()
                    except RuntimeError as exc:
                        raise Diverged(str(exc)) from None
                    step += 1
                    t = self.rotor.time
                    onset = self.detector.update(t, kin.rotor_speed)
                    if onset is not None and math.isnan(rs.onset_time):
                        rs.onset_time, rs.onset_speed = onset.time, onset.rotor_speed
                        rs.onset_wind = float(self.rotor.wind_speed(onset.time))
                    self._record(writer, step, kin)
                    if step % self.ts_every == 0:
                        self._try_mode(writer)
                    if step % self.restart_every == 0:
                        self.wall = time.perf_counter() - tic
                        self._restart_point(writer)
                        if self.interrupt.pending:
                            break
                    self._show(prog, kin)
                if self.interrupt.pending:
                    self.status = "interrupted"
                    self.message = self._interrupt_message()
                else:
                    self.status = "flutter" if not math.isnan(rs.onset_time) else "no-onset"
                    if rs.onset_time - self.detector.startup < 1.0:
                        self.message = (
                            f"warning: onset {rs.onset_time - self.detector.startup:.2f} s after "
                            "the start-up window: the rotor may still have been settling "
                            "(initial rotor speed above the terminal speed, or the start wind "
                            "already above the flutter speed?)")
            except Diverged as exc:
                self.status = "diverged"
                self.message = f"solution blew up: {exc}; data up to t = {self.rotor.time:.3f} s kept"
                self._onset_at_blow_up()
            except Exception as exc:
                self.status = "failed"
                self.message = f"{type(exc).__name__}: {exc} at t = {self.rotor.time:.3f} s"
                raise
            finally:
                self.wall = time.perf_counter() - tic
                if self.output_warning:
                    self.message = "; ".join(m for m in (self.message, self.output_warning) if m)
                writer.set_attrs(status=self.status)
                writer.close()
                summary = self.summary()
                _write_json(self.out / "summary.json", summary)
                prog.close(self.result_line())
        return summary

    def _onset_at_blow_up(self) -> None:
        """A blow-up after the mode fit (the vibration past 0.1 m: flutter) but before the onset
        rule fired: the rule applied to the data up to the blow-up (``detector.final``)."""
        rs = self.run_state
        if not math.isnan(rs.onset_time) or not rs.mode_done:
            return
        onset = self.detector.final()
        if onset is not None:
            rs.onset_time, rs.onset_speed = onset.time, onset.rotor_speed
            rs.onset_wind = float(self.rotor.wind_speed(onset.time))
            self.message += "; onset from the data up to the blow-up"

    def _interrupt_message(self) -> str:
        t = self.rotor.time
        where = (f"stopped by {self.interrupt.name} at t = {t:.2f} s (wind "
                 f"{self.rotor.wind_speed(t):.2f} m/s, {self.rotor.model.rotor_speed * 30 / math.pi:.2f} rpm)")
        t_ck = self._checkpoint_at[0]
        if self.checkpoint_path.is_file():
            return f"{where}; checkpoint at t = {t_ck:.2f} s: continue with --resume"
        return f"{where}; no checkpoint yet: a resume would start again"

    def result_line(self) -> str:
        """The run's result in one line (the progress output's last line)."""
        rs, t = self.run_state, self.rotor.time
        speed = f"{t:.1f} s simulated in {self.wall:.0f} s"
        if self.wall > 0:
            speed += f" ({t / self.wall:.2f}x real time)"
        if self.status == "interrupted":
            return self.message
        if self.status == "diverged":
            return f"diverged: {self.message}"
        if self.status == "flutter":
            mode = (f", {self.mode['frequency_hz']:.2f} Hz {self.mode['mode_type']}"
                    if self.mode else ", mode not extracted (0.1 m flap tip amplitude not reached)")
            line = (f"flutter onset at {rs.onset_speed * 30 / math.pi:.2f} rpm, t = "
                    f"{rs.onset_time:.2f} s, wind {rs.onset_wind:.2f} m/s{mode}; {speed}")
        else:
            line = (f"no onset up to t = {t:.2f} s (wind {self.rotor.wind_speed(t):.2f} m/s, "
                    f"{self.rotor.model.rotor_speed * 30 / math.pi:.2f} rpm); {speed}")
        return f"{line}; {self.message}" if self.message else line

    def growth_fit(self, pattern: str | None = None):
        """Zero-damping rotor speed from the log envelope of the tip flap vibration, band-passed
        around the extracted mode's frequency (blade frame) when there is one, up to the onset;
        ``pattern``: of its symmetric or cyclic part only (:func:`.flutter.zero_damping_speed`)."""
        import h5py

        try:
            with h5py.File(self.out / "run.h5", "r") as f:
                ts = f["timeseries"]
                t, om, flap = ts["time"][:], ts["rotor_speed"][:], ts["tip_flap"][:]
        except (OSError, KeyError):
            return None
        if t.size < 100:
            return None
        freq = self.mode["frequency_hz"] if self.mode else None
        onset = self.run_state.onset_time
        return zero_damping_speed(t, om, flap, self.detector.startup, mode_frequency=freq,
                                  pattern=pattern, end_time=None if math.isnan(onset) else onset)

    def summary(self) -> dict:
        rs = self.run_state
        crit = rs.onset_speed
        mode = self.mode or {}
        fits = {p: self.growth_fit(p) for p in ("symmetric", "cyclic")}
        pattern, growth = lowest_clean_fit(fits)
        by_pattern = {p: _fit_record(g) for p, g in fits.items()}
        return {
            # the linear answer: where the growth rate of the vibration crosses zero
            "zero_damping_rotor_speed_rpm": (growth.zero_damping_speed * 30.0 / math.pi
                                             if growth else None),
            "zero_damping_rotor_speed_rad_s": growth.zero_damping_speed if growth else None,
            "growth_rate_slope_per_rad": growth.slope if growth else None,
            "growth_fit": ({"windows": growth.n_windows, "time_s": list(growth.t_range),
                            "amplitude_m": list(growth.amplitude_range),
                            "r_squared": growth.r_squared,
                            "band_hz": list(growth.band_hz) if growth.band_hz else None,
                            "pattern": pattern,
                            "rule": "ln A = c + k (int Omega dt - Omega_0 t) over 0.5 s windows "
                                    "of the blade mean (symmetric) and of the rest (cyclic) of "
                                    "the tip flap vibration, band-passed around the mode's "
                                    "frequency, from 300x its noise floor after the start-up "
                                    "window up to 1e-3 m or the onset; the lower Omega_0 of the "
                                    "patterns whose fit has r^2 >= 0.99"}
                           if growth else None),
            # the same fit of the blade-mean (symmetric) and the rest (cyclic, the whirls) of the
            # tip flap: each pattern's own zero damping when it grows before the onset
            "zero_damping_by_pattern": by_pattern,
            "start": self.case.simulation.start,
            "start_operating_point": self.operating_point,
            "mode_symmetric_share": mode.get("symmetric_share"),
            "mode_forward_share": mode.get("forward_share"),
            "mode_backward_share": mode.get("backward_share"),
            "mode_pattern": mode.get("mode_pattern"),
            "status": self.status,
            "message": self.message,
            "critical_rotor_speed_rad_s": None if math.isnan(crit) else crit,
            "critical_rotor_speed_rpm": None if math.isnan(crit) else crit * 30.0 / math.pi,
            "onset_time_s": None if math.isnan(rs.onset_time) else rs.onset_time,
            "wind_speed_at_onset_m_s": None if math.isnan(rs.onset_wind) else rs.onset_wind,
            "flutter_frequency_hz": self.mode["frequency_hz"] if self.mode else None,
            "mode_type": self.mode["mode_type"] if self.mode else None,
            "mode_multiblade_shares": self.mode.get("multiblade_shares") if self.mode else None,
            "mode_time_s": self.mode["time_s"] if self.mode else None,
            "mode_blade_flap_phase_deg": (
                [float(x) for x in self.mode["blade_flap_tip_phase_deg"]] if self.mode else None),
            "aero_model": self.case.aero.model,
            "simulated_time_s": self.rotor.time,
            "wall_time_s": self.wall,
            "realtime_factor": self.rotor.time / self.wall if self.wall > 0 else None,
            "startup_window_s": self.detector.startup,
            "resumed_from_s": self.resumed_from,
            "checkpoint_time_s": self._checkpoint_at[0] if self.checkpoint_path.is_file() else None,
            # steps that converged at the Newton predictor, i.e. on the previous step's loads
            # (predictor_loads = "previous")
            "stale_load_steps": self.rotor.sim.stale_load_steps,
            "onset_rule": self.detector.describe(),
            "case": to_table(self.case),
            "package_version": __version__,
        }


def find_start_point(case: CaseConfig, hold: str = "wind"):
    """The torque balance of ``wind.start_speed`` (``hold = "wind"``, ``initial_rpm`` the first
    guess) or of ``initial_rpm`` (``hold = "rpm"``, the wind found): the stability analysis'
    operating point of the case's ``structure.support`` (on the whole turbine the tower
    deflected too; :func:`aeroelastic.stability.operating_point.operating_point_solver`),
    flexible blades deflected and every aero state settled."""
    from aeroelastic.stability.operating_point import operating_point_solver

    step, linearizer, find = operating_point_solver(case, case.simulation.initial_rpm,
                                                    case.wind.start_speed)
    try:
        op, _ = find(step, case.simulation.initial_rpm, wind0=case.wind.start_speed, hold=hold,
                     linearizer=linearizer)
    finally:
        step.close()
    return op


def start_at_operating_point(rot: AeroelasticRotor, case: CaseConfig, op=None) -> dict:
    """Start ``rot``'s integrator exactly at the operating point ``op`` (default: the torque
    balance of ``wind.start_speed``, :func:`find_start_point`); returns its summary."""
    from aeroelastic.stability.linear import exact_start

    op = op or find_start_point(case)
    rot.model.set_node_loads(op.state.force, op.state.moment)
    exact_start(rot.sim, rot.model, op.state)
    rot.aero_state = op.state.aero
    rot._pending = None
    return {"rotor_speed_rpm": op.rpm, "wind_speed_m_s": op.wind,
            "tip_speed_ratio": op.tip_speed_ratio, "tip_flap_m": op.tip_flap,
            "tip_torsion_deg": math.degrees(op.tip_torsion),
            "newton_iterations": op.iterations, "wall_time_s": op.wall_time}


def wrap_deg(angle):
    """Angles in degrees wrapped to (-180, 180]."""
    return 180.0 - np.mod(180.0 - np.asarray(angle, float), 360.0)


def _power(loads, radius, width, omega: float) -> float:
    """Aerodynamic power [W]: the torque of the tangential forces at the sections' ``radius``
    over their ``width``, times the rotor speed."""
    torque = float(np.sum(loads.tangential_force * radius * width))
    return torque * omega


def _write_json(path: Path, obj: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2))
    os.replace(tmp, path)


def checkpoint_header(case: CaseConfig, t: float) -> dict:
    """What identifies a checkpoint without loading it: format, case table, htc, time."""
    return {"format": CHECKPOINT_FORMAT, "case": json.dumps(to_table(case)), "time": float(t),
            "htc": str(Path(case.turbine.htc).resolve())}


def plan_start(case: CaseConfig, out: Path, start: str) -> tuple[bool, str]:
    """Decide, reading only, whether the run resumes; refuse what would mix runs.

    ``start``: ``"new"`` (a folder with another run's outputs is refused), ``"overwrite"``,
    ``"resume"`` (needs a checkpoint of this case: every key but :data:`RESUME_MAY_CHANGE`
    equal), ``"auto"`` (resume if there is a checkpoint, else overwrite: the sweep's cases).
    Returns (resume, note on the run-control keys a resume changes).
    """
    out = Path(out)
    ck = out / "checkpoint.h5"
    if start == "auto":
        start = "resume" if ck.is_file() else "overwrite"
    if start == "new":
        found = existing_outputs(out)
        if found:
            raise RunFolderError(
                f"{out} holds the outputs of another run ({', '.join(found)}): continue it with "
                "--resume, replace it with --overwrite, or choose another --out")
        return False, ""
    if start == "overwrite":
        return False, ""
    if start != "resume":
        raise ValueError(f"start must be new, overwrite, resume or auto, got {start!r}")
    if not ck.is_file():
        raise RunFolderError(f"{out}: no checkpoint.h5, nothing to resume (run without --resume "
                             "to start; a run writes its first checkpoint after "
                             f"{case.simulation.restart_interval:g} s simulated)")
    try:
        head = checkpoint_attrs(ck)
    except OSError as exc:
        raise RunFolderError(f"{ck}: unreadable ({exc})") from None
    if head.get("format") != CHECKPOINT_FORMAT:
        raise RunFolderError(f"{ck} was written by an older version (no exact restart state): "
                             "it cannot be continued; start again with --overwrite")
    new = to_table(case)
    old = with_defaults(json.loads(head["case"]), to_table(CaseConfig(turbine=case.turbine)))
    diffs = case_differences(old, new)
    if head.get("htc") != str(Path(case.turbine.htc).resolve()) and "turbine.htc" not in diffs:
        diffs.append("turbine.htc")
    hard = [k for k in diffs if k not in RESUME_MAY_CHANGE]
    if hard:
        raise RunFolderError(
            f"{ck} is a checkpoint of another case: {describe_differences(old, new, hard)}. "
            "Resume with the case file, --aero and --set of that run, or start a new run "
            "(--overwrite, or another --out); nothing was changed")
    summary = out / "summary.json"
    if not diffs and summary.is_file():
        try:
            status = json.loads(summary.read_text()).get("status")
        except ValueError:
            status = None
        if status in FINISHED:
            raise RunFolderError(
                f"{out}: the run finished (status {status}); nothing to resume (to run it on, "
                "resume with a later wind.end_time / wind.end_speed / "
                "simulation.stop_after_onset; to run it again, --overwrite)")
    note = f"; changed: {describe_differences(old, new, diffs)}" if diffs else ""
    return True, note


def run_runaway(case: CaseConfig, out_dir: Path, resume: bool = False, quiet: bool = False,
                overwrite: bool = False, start: str | None = None) -> dict:
    """Run (or resume) a runaway case in ``out_dir``; see :func:`plan_start` for ``start``
    (default from ``resume`` / ``overwrite``). Folder errors raise :class:`RunFolderError`
    before the model is built."""
    start = start or ("resume" if resume else "overwrite" if overwrite else "new")
    out = Path(out_dir)
    check_writable(out)
    resumed, note = plan_start(case, out, start)
    with claimed(out):
        if not resumed:
            remove_outputs(out)
        run = RunawayRun(case, out, quiet=quiet)
        run.resume_note = note
        try:
            return run.run(resume=resumed)
        finally:
            run.rotor.close()
