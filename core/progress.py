"""Progress display for long runs, on standard error, shown only after a few seconds."""

from __future__ import annotations

import sys
import time


class Progress:
    """Callable ``progress(t, t_end)``: prints how far a run is, once it has taken ``delay`` s.

    On a terminal the line is rewritten in place; otherwise a line is printed every
    ``interval`` seconds.
    """

    def __init__(self, label: str, delay: float = 2.0, interval: float = 10.0, stream=None):
        self.label = label
        self.delay = delay
        self.interval = interval
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()
        self._last = -float("inf")
        self._shown = False

    def __call__(self, t: float, t_end: float) -> None:
        now = time.perf_counter()
        elapsed = now - self.start
        tty = self.stream.isatty()
        if elapsed < self.delay or (not tty and now - self._last < self.interval):
            return
        self._last = now
        frac = t / t_end if t_end > 0 else 1.0
        eta = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
        text = (
            f"[{self.label}] t = {t:.6g} / {t_end:g} ({100 * frac:.0f} %), "
            f"{elapsed:.0f} s, ~{eta:.0f} s left"
        )
        self.stream.write(("\r" + text) if tty else text + "\n")
        self.stream.flush()
        self._shown = True

    def done(self) -> None:
        if self._shown and self.stream.isatty():
            self.stream.write("\n")
            self.stream.flush()
