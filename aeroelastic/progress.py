"""A dependency-free progress bar for long batch runs (one line, rewritten in place)."""
from __future__ import annotations

import sys
import time


class Progress:
    """``Progress(total).update(done, **fields)``; prints at most every ``interval`` seconds.

    On a terminal the line is rewritten in place; in a log file (no tty) a new line is written
    every ``log_interval`` seconds, so batch logs stay short.
    """

    def __init__(self, total: float, label: str = "", unit: str = "s", interval: float = 0.5,
                 log_interval: float = 30.0, stream=None, enabled: bool = True):
        self.total = float(total)
        self.label = label
        self.unit = unit
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.interval = interval if self.tty else log_interval
        self.enabled = enabled
        self.t0 = time.perf_counter()
        self._last = -1e9

    def update(self, done: float, force: bool = False, **fields) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last < self.interval:
            return
        self._last = now
        frac = min(max(done / self.total, 0.0), 1.0) if self.total > 0 else 1.0
        elapsed = now - self.t0
        rate = done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - done) / rate if rate > 0 else float("inf")
        width = 24
        bar = "#" * int(frac * width) + "-" * (width - int(frac * width))
        extra = "  ".join(f"{k}={v}" for k, v in fields.items())
        eta_txt = f"{eta:6.0f}s" if eta != float("inf") else "   ?  "
        # simulated seconds per wall second is a realtime factor; other units per hour
        speed = f"{rate:5.2f}x" if self.unit == "s" else f"{3600.0 * rate:5.1f} {self.unit}/h"
        line = (f"{self.label} [{bar}] {done:8.1f}/{self.total:.0f} {self.unit} "
                f"{speed}  eta {eta_txt}  {extra}")
        if self.tty:
            self.stream.write("\r" + line[:200])
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def close(self, message: str = "") -> None:
        if not self.enabled:
            return
        if self.tty:
            self.stream.write("\n")
        if message:
            self.stream.write(message + "\n")
        self.stream.flush()
