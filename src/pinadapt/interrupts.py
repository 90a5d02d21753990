"""SIGINT and SIGTERM caught as a flag that a loop reads at points of its own choosing.

A Python signal handler runs between bytecodes of the main thread. Code that waits in C
(pyzmq's ``recv`` and ``poll`` among it) may run the handler inside its own retry loop and
drop the exception it raised; a handler that only records the signal cannot be lost that
way. The loop calls :meth:`Interrupts.check` (or reads :attr:`Interrupts.caught`) where
stopping is safe.
"""

from __future__ import annotations

import signal
import threading


class Interrupts:
    """Catches SIGINT and SIGTERM while in use (``with Interrupts() as stop:``); the previous
    handlers are restored on the way out. Only in the main thread, where Python delivers
    signals; elsewhere it does nothing and ``caught`` stays empty."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.caught = ""  #: the name of the first signal caught ("SIGINT", "SIGTERM") or ""
        self._old: dict = {}

    def install(self) -> None:
        if threading.current_thread() is not threading.main_thread():
            return
        for sig in self.SIGNALS:
            self._old[sig] = signal.signal(sig, self._catch)

    def restore(self) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old.clear()

    def check(self) -> None:
        """Raise what the signal caught would have raised without this class: KeyboardInterrupt
        for SIGINT, SystemExit(128 + 15) for SIGTERM; nothing if none was caught."""
        if self.caught == "SIGINT":
            raise KeyboardInterrupt
        if self.caught:
            raise SystemExit(128 + signal.Signals[self.caught].value)

    def _catch(self, signum, frame) -> None:
        if not self.caught:
            self.caught = signal.Signals(signum).name

    def __enter__(self) -> Interrupts:
        self.install()
        return self

    def __exit__(self, *exc) -> None:
        self.restore()
