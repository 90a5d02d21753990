"""A command-line run in a subprocess, waited for until its loop runs (its live line shows)."""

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
