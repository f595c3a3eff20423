"""Progress of long work on stderr: done / total, rate-based ETA, silenced by ``quiet``.

One line per update on a terminal (rewritten in place with ``\\r``); elsewhere
(logs, pipes) at most one line every ``interval_s`` seconds plus the last one.
"""
from __future__ import annotations

import math
import sys
import time


def format_eta(seconds: float) -> str:
    """H:MM:SS, or '?' before any rate is known."""
    if not math.isfinite(seconds) or seconds < 0:
        return "?"
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


class Progress:
    """Counts ``total`` units of work for ``label`` and reports on stderr."""

    def __init__(self, label: str, total: int, unit: str = "", quiet: bool = False,
                 interval_s: float = 1.0, stream=None):
        self.label, self.total, self.unit, self.quiet = label, int(total), unit, quiet
        self.stream = stream if stream is not None else sys.stderr
        self.interval_s = interval_s
        self.done = 0
        self._t0 = time.perf_counter()
        self._last = -math.inf
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def line(self) -> str:
        """The current progress line (without end of line)."""
        elapsed = time.perf_counter() - self._t0
        eta = (self.total - self.done) * elapsed / self.done if self.done else math.inf
        unit = f" {self.unit}" if self.unit else ""
        return f"[{self.label}] {self.done}/{self.total}{unit} | {elapsed:.0f} s | ETA {format_eta(eta)}"

    def update(self, n: int = 1) -> None:
        """Mark ``n`` more units done."""
        self.done = min(self.total, self.done + n)
        if self.quiet:
            return
        now = time.perf_counter()
        last = self.done >= self.total
        if not (last or self._tty or now - self._last >= self.interval_s):
            return
        self._last = now
        end = "\n" if (last or not self._tty) else ""
        print(("\r" if self._tty else "") + self.line(), end=end, file=self.stream, flush=True)

    def __call__(self, done: int, total: int | None = None) -> None:
        """Callback form: ``done`` units finished so far (of ``total``, if it changed)."""
        if total is not None:
            self.total = int(total)
        self.update(done - self.done)
