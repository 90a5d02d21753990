"""Helpers of the tests that run a loop: a command-line run in a subprocess, waited for until
its loop runs (its live line shows), and what tells a stop a stall of the machine made."""

from __future__ import annotations

import threading
import time


class LiveLine:
    """Reads ``proc``'s stderr in a thread; :meth:`wait` returns once the live line of a
    running loop ("cycles …") is there; :meth:`text` is everything the process said."""

    def __init__(self, proc) -> None:
        self.proc = proc
        self.said: list[bytes] = []
        self.reader = threading.Thread(
            target=lambda: self.said.extend(iter(lambda: proc.stderr.read1(4096), b""))
        )
        self.reader.start()

    def wait(self, timeout: float = 120.0) -> None:
        deadline = time.monotonic() + timeout
        while b"cycles" not in b"".join(self.said):
            assert self.proc.poll() is None, self.text()
            assert time.monotonic() < deadline, f"no live line in {timeout} s: {self.text()}"
            time.sleep(0.1)

    def text(self) -> str:
        return b"".join(self.said).decode()

    def join(self) -> str:
        self.reader.join(timeout=10)
        return self.text()


#: a run that lost this many cycles before it stopped met a stall of the machine
STALL = 10


def stalled(stopped) -> bool:
    """A stop that a stall of this loaded machine makes, whatever the law: the runner's
    watchdogs of a loop falling behind or stalled (cycles lost in a row), the FCI's 20 lost
    cycles in a row (a single stall of the process or of franka-sim longer than 20 ms), or the
    velocity guard in a run that had lost ``STALL`` cycles by then (the start with the unknown
    load is the laws' fastest motion, and a stall in it leaves the arm on its own for tens of
    milliseconds)."""
    lost = stopped.result.metrics.get("lost_cycles", 0) if stopped.result is not None else 0
    return (
        stopped.cause in ("overruns", "lost_cycles")
        or stopped.reflex == "communication_constraints_violation"
        or (stopped.cause == "velocity_guard" and lost >= STALL)
    )
