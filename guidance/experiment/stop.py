"""The two-Ctrl-C rule of a sweep: the first SIGINT finishes the runs in flight and stops, the
second stops now; every finished row is kept either way (each is committed as it arrives).

``StopRequest`` counts the presses and the driver (``runner.run_sweep``) looks at the count
between its waits, which are short (``runner.POLL_S``) for that reason. The handler only
counts: a handler that printed could land inside another write to the same stream (Python
raises a reentrant-call error there), and one that raised could land between a row's insert
and its commit; so the driver, not the handler, says what happens and stops the work.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager


class StopRequest:
    """Ctrl-C presses: ``finishing`` after the first, ``now`` after the second."""

    def __init__(self) -> None:
        self.presses = 0

    def press(self, signum: int | None = None, frame=None) -> None:
        """One Ctrl-C (a SIGINT handler, or called for a KeyboardInterrupt caught)."""
        self.presses += 1

    @property
    def finishing(self) -> bool:
        return self.presses >= 1

    @property
    def now(self) -> bool:
        return self.presses >= 2

    @contextmanager
    def on_sigint(self) -> Iterator[StopRequest]:
        """SIGINT counted by ``press`` meanwhile, the previous handler back afterwards. Off the
        main thread (where Python cannot set handlers) nothing is installed: a Ctrl-C there is
        a KeyboardInterrupt in the main thread, which the driver counts if it sees one."""
        if threading.current_thread() is not threading.main_thread():
            yield self
            return
        previous = signal.signal(signal.SIGINT, self.press)
        try:
            yield self
        finally:
            signal.signal(signal.SIGINT, previous)
