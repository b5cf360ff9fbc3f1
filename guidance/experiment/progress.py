"""Progress on standard error (a sweep's runs, the planner bench's states): a bar with rate and
ETA on a terminal (tqdm when it is installed, a one-line fallback otherwise), a quiet line every
10% or minute when not."""

from __future__ import annotations

import os
import sys
import time


def _hms(seconds: float) -> str:
    s = int(round(max(0.0, seconds)))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


class Progress:
    """``update(n)`` as items (``unit``: runs by default) finish, ``note(text)`` for a message,
    ``close()`` at the end."""

    def __init__(self, total: int, stream=None, tty: bool | None = None,
                 prefix: str = "experiment", quiet_every_s: float = 60.0, unit: str = "run"):
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty() if tty is None else tty
        self.total = total
        self.done = 0
        self.prefix = prefix
        self.unit = unit
        self.t0 = time.perf_counter()
        self.quiet_every_s = quiet_every_s
        self._last_line_t = self.t0
        self._last_decile = 0
        self._bar = None
        self._fallback_t = 0.0
        self.info = ""
        if self.tty and total > 0:
            try:
                from tqdm import tqdm
                try:                      # a pty that reports no width: a fixed one
                    cols = os.get_terminal_size(self.stream.fileno()).columns
                except (OSError, ValueError, AttributeError):
                    cols = 0
                width = {"dynamic_ncols": True} if cols > 0 else {"ncols": 100, "nrows": 24}
                self._bar = tqdm(total=total, file=self.stream, unit=unit, smoothing=0.05,
                                 desc=prefix, **width)
            except ImportError:
                self._bar = None

    def status(self) -> str:
        el = time.perf_counter() - self.t0
        rate = self.done / el if el > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        pct = 100.0 * self.done / self.total if self.total else 100.0
        eta_s = _hms(eta) if eta == eta else "?"
        return (f"{self.prefix}: {self.done}/{self.total} {self.unit}s ({pct:.0f}%), "
                f"{rate:.2f} {self.unit}s/s, elapsed {_hms(el)}, ETA {eta_s}"
                + (f", {self.info}" if self.info else ""))

    def update(self, n: int = 1, info: str = "") -> None:
        """``n`` more done; ``info``: what to show beside the count (a live figure)."""
        self.done += n
        self.info = info or self.info
        now = time.perf_counter()
        if self._bar is not None:
            if info:
                self._bar.set_postfix_str(info, refresh=False)
            self._bar.update(n)
        elif self.tty:
            if now - self._fallback_t > 0.2 or self.done == self.total:
                self._fallback_t = now
                self.stream.write("\r" + self.status() + "\x1b[K")
                self.stream.flush()
        else:
            decile = int(10 * self.done / self.total) if self.total else 10
            if decile > self._last_decile or now - self._last_line_t >= self.quiet_every_s:
                self._last_decile = max(decile, self._last_decile)
                self._last_line_t = now
                print(self.status(), file=self.stream, flush=True)

    def note(self, text: str) -> None:
        if self._bar is not None:
            self._bar.write(f"{self.prefix}: {text}", file=self.stream)
        else:
            if self.tty:
                self.stream.write("\r\x1b[K")
            print(f"{self.prefix}: {text}", file=self.stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
        elif self.tty and self.total:
            self.stream.write("\n")
            self.stream.flush()
