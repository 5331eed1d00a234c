"""Progress for long commands: one line per phase, and a reminder at least every few seconds.

:class:`Phases` prints a line when a phase starts (``[  12 s] estimating: ekf``) and, from a
background thread, ``[  17 s] ... still estimating: ekf (5 s so far)`` whenever a phase has
been silent for :data:`HEARTBEAT_S` seconds, so that a user (or a log file) always sees
what is running, also where the work itself has no progress hook (JSBSim's loop, numba
compiling the filter). On a terminal a ``rich`` spinner shows the current phase as well.
"""

from __future__ import annotations

import threading
import time
from types import TracebackType
from typing import Any

HEARTBEAT_S = 5.0
"""Longest silence (s) of a phase before a reminder line is printed."""


class Phases:
    """Context manager: ``step(text)`` starts a phase; a thread reminds every ``interval`` s.

    Parameters
    ----------
    console
        A ``rich.console.Console`` (quiet consoles print nothing).
    interval
        Seconds of silence before a reminder line.
    spinner
        Also show a ``rich`` status spinner (only where the console is a terminal).
    """

    def __init__(self, console: Any, interval: float = HEARTBEAT_S, spinner: bool = True) -> None:
        self.console = console
        self.interval = float(interval)
        self.start = time.perf_counter()
        self._text = ""
        self._since = self.start
        self._last_line = self.start
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._status: Any = None
        self._spinner = spinner and bool(getattr(console, "is_terminal", False))

    def elapsed(self) -> float:
        """Seconds since the context was entered."""
        return time.perf_counter() - self.start

    def _line(self, text: str) -> None:
        self.console.print(f"[{self.elapsed():5.0f} s] {text}", highlight=False, markup=False)
        self._last_line = time.perf_counter()

    def step(self, text: str) -> None:
        """Start a phase: print it, and remind of it while it lasts."""
        with self._lock:
            self._text = text
            self._since = time.perf_counter()
            self._line(text)
            if self._status is not None:
                self._status.update(text)

    def note(self, text: str) -> None:
        """A line within the current phase (resets the reminder clock)."""
        with self._lock:
            self._line(text)

    def _run(self) -> None:
        while not self._stop.wait(0.25):
            with self._lock:
                now = time.perf_counter()
                if self._text and now - self._last_line >= self.interval:
                    self._line(f"... still {self._text} ({now - self._since:.0f} s so far)")

    def __enter__(self) -> Phases:
        if self._spinner:
            self._status = self.console.status("starting", spinner="dots")
            self._status.__enter__()
        self._thread = threading.Thread(target=self._run, name="vairdata-progress", daemon=True)
        self._thread.start()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self._status is not None:
            self._status.__exit__(exc_type, exc, tb)
