"""The conic solves a step's deadline leaves no time for, run in a process of their own.

A conic solve of one body can cost more than a 1 kHz step's share on a small machine (the
development log has what it cost on the one this was built on), and Clarabel holds Python's lock while it
iterates: on a thread it would stop the steps for a whole solve. So a step that has no time
for one hands the body's problem to :class:`ConicWorker` (one process per controlling
process, started when a controller with a bounded rule gets a deadline, fed through a pipe)
and keeps that body's estimate; a later step of the same body takes the answer, whose face one
face solve on that step's own point makes exact. A hand-over costs the step one pipe write,
taking an answer one read; nothing waits. The process is stopped at exit, and a worker that
died makes every later hand-over a miss, never an error.

:meth:`ConicWorker.start` runs ``serve`` in a new interpreter; it is not for use by hand.
"""

from __future__ import annotations

import atexit
import itertools
import math
import os
import pickle
import select
import struct
import subprocess
import sys
from multiprocessing.connection import Connection
from typing import ClassVar, NamedTuple

import numpy as np

from pinadapt.control.projection.conic import Conic
from pinadapt.control.projection.work import CONIC_MAX_ITER, R10


class _Solution(NamedTuple):
    """What :meth:`Conic.answer` reads of Clarabel's solution."""

    x: np.ndarray
    z: np.ndarray
    s: np.ndarray


#: a message's header: (token, problem id, kind or status, two sizes); its floats follow.
#: Kinds to the process: _PING, _SETUP (a pickled problem follows), _SOLVE (its b follows);
#: statuses back: _SOLVED (x, z, s follow, x and z of the sizes given) or _FAILED
_HEAD = struct.Struct("<qiiii")
_PING, _SETUP, _SOLVE = 0, 1, 2
_SOLVED, _FAILED = 0, 1


class ConicWorker:
    """The process and its pipe (class state: one per controlling process). A problem is
    sent once and named by a small id after; a hand-over and an answer are one raw message
    each (no pickling of arrays), read after a poll of the pipe that allocates nothing."""

    _proc: ClassVar[subprocess.Popen | None] = None
    _out: ClassVar[Connection | None] = None
    _in: ClassVar[Connection | None] = None
    _poll: ClassVar[select.poll | None] = None
    _dead: ClassVar[bool] = False
    _solvers: ClassVar[dict[bytes, tuple[int, Conic]]] = {}  # the steps' side: reads answers
    _sent: ClassVar[set[int]] = set()  # the problems the process has
    _busy: ClassVar[dict[int, int]] = {}  # problem id -> the job it solves
    _results: ClassVar[dict[int, tuple]] = {}
    _tokens = itertools.count(1)
    _ids = itertools.count(1)

    @classmethod
    def start(cls) -> bool:
        """Start the process (once; about a second, for its imports). False if it cannot."""
        if cls._proc is not None or cls._dead:
            return not cls._dead
        r1, w1 = os.pipe()
        r2, w2 = os.pipe()
        try:
            cls._proc = subprocess.Popen(
                [
                    sys.executable,
                    "-c",
                    "import sys; from pinadapt.control.projection.worker import serve; "
                    "serve(int(sys.argv[1]), int(sys.argv[2]))",
                    str(r1),
                    str(w2),
                ],
                pass_fds=(r1, w2),
                stdin=subprocess.DEVNULL,
            )
        except OSError:
            for fd in (r1, w1, r2, w2):
                os.close(fd)
            cls._dead = True
            return False
        os.close(r1)
        os.close(w2)
        cls._out = Connection(w1, readable=False)
        cls._in = Connection(r2, writable=False)
        cls._poll = select.poll()
        cls._poll.register(r2, select.POLLIN | select.POLLHUP)
        atexit.register(cls.stop)
        return True

    @classmethod
    def wait_ready(cls, timeout: float = 10.0) -> bool:
        """Start the process if need be and wait until it answers (its imports done): a
        controller's warm-up calls it, so that the first hand-over of a run is not the one
        that waits for them. False when it does not answer within ``timeout`` [s]."""
        import time

        if cls._out is None and not cls.start():
            return False
        token = next(cls._tokens)
        try:
            cls._out.send_bytes(_HEAD.pack(token, 0, _PING, 0, 0))
        except (OSError, ValueError):
            cls._fail()
            return False
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            cls._drain()
            if cls._results.pop(token, None) is not None:
                return True
            if cls._in is None:
                return False
            time.sleep(0.005)
        return False

    @classmethod
    def stop(cls) -> None:
        """Close the pipe (the process then ends) and reap it."""
        proc, cls._proc = cls._proc, None
        for conn in (cls._out, cls._in):
            if conn is not None:
                conn.close()
        cls._out = cls._in = cls._poll = None
        if proc is not None:
            try:
                proc.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        cls._sent.clear()
        cls._busy.clear()
        cls._results.clear()

    @classmethod
    def prepare(cls, S, lo, hi, off) -> tuple[int, Conic]:
        """The id of one body's problem and the steps' own Conic for it (which reads the
        process's answers), built now, ahead of the first hand-over."""
        key = S.tobytes() + lo.tobytes() + hi.tobytes() + off.tobytes()
        entry = cls._solvers.get(key)
        if entry is None:
            if len(cls._solvers) > 64 and not cls._busy:
                cls._solvers.clear()
            entry = cls._solvers[key] = (next(cls._ids), Conic(S, lo, hi, [(R10, off)]))
        return entry

    @classmethod
    def submit(cls, y, S, lo, hi, off):
        """Hand one body's projection of ``y`` over; the job for :meth:`take`, or None when
        the process is busy with this body already or is not running."""
        if cls._out is None and not cls.start():
            return None
        pid, conic = cls.prepare(S, lo, hi, off)
        cls._drain()
        if pid in cls._busy:
            return None
        token = next(cls._tokens)
        try:
            if pid not in cls._sent:
                data = pickle.dumps((S, lo, hi, off))
                cls._out.send_bytes(_HEAD.pack(token, pid, _SETUP, 0, 0) + data)
            cls._out.send_bytes(_HEAD.pack(token, pid, _SOLVE, 0, 0) + conic._b(y).tobytes())
        except (OSError, ValueError):  # the process is gone
            cls._fail()
            return None
        cls._sent.add(pid)
        cls._busy[pid] = token
        return conic, y.copy(), token

    @classmethod
    def take(cls, job):
        """The answer of a finished hand-over, (x, the solution, whose face
        :meth:`~pinadapt.control.projection.conic.Conic.face` of ``job[0]`` reads), or None
        (no answer: the solve failed or the process is gone), or False while it runs."""
        conic, y, token = job
        cls._drain()
        out = cls._results.pop(token, None)
        if out is None:
            return None if cls._in is None else False
        if out[0] != _SOLVED:
            return None
        sol = _Solution(*out[1:])
        x = conic.answer(y, sol, False)
        return None if x is None else (x, sol)

    @classmethod
    def _drain(cls) -> None:
        conn, poll = cls._in, cls._poll
        try:
            while conn is not None and poll.poll(0):
                msg = conn.recv_bytes()
                token, pid, status, nx, nz = _HEAD.unpack_from(msg)
                if cls._busy.get(pid) == token:
                    del cls._busy[pid]
                if len(cls._results) > 256:  # answers no step came back for (a reset)
                    cls._results.clear()
                if status == _SOLVED and pid:
                    v = np.frombuffer(msg, offset=_HEAD.size)
                    cls._results[token] = (status, v[:nx], v[nx : nx + nz], v[nx + nz :])
                else:
                    cls._results[token] = (status,)
        except (OSError, EOFError):
            cls._fail()

    @classmethod
    def _fail(cls) -> None:
        cls._dead = True
        cls.stop()


def serve(read_fd: int, write_fd: int) -> None:
    """The process: each problem's solver made once, then each hand-over solved in turn (a
    ping is answered at once). It runs at the lowest CPU priority: on a machine with fewer
    free cores than busy processes, the control loop (and an arm's server) comes first, and
    a late answer is only a later step's."""
    try:
        os.nice(19)
    except OSError:  # (lowering one's own priority is always allowed; never fatal)
        pass
    from pinadapt.control.threads import one_blas_thread_for_good

    one_blas_thread_for_good()  # its own BLAS threads would compete with the loop for the cores
    inp = Connection(read_fd, writable=False)
    out = Connection(write_fd, readable=False)
    solvers: dict[int, Conic] = {}
    while True:
        try:
            msg = inp.recv_bytes()
        except (EOFError, OSError):
            return
        token, pid, kind, _, _ = _HEAD.unpack_from(msg)
        if kind == _SETUP:
            S, lo, hi, off = pickle.loads(msg[_HEAD.size :])
            solvers[pid] = Conic(S, lo, hi, [(R10, off)])
            continue
        answer = _HEAD.pack(token, pid, _FAILED, 0, 0)
        if kind == _PING:
            answer = _HEAD.pack(token, pid, _SOLVED, 0, 0)
        elif pid in solvers:
            try:
                b = np.frombuffer(msg, offset=_HEAD.size)
                sol = solvers[pid]._solver(b.copy(), CONIC_MAX_ITER, math.inf).solve()
                if str(sol.status) in ("Solved", "AlmostSolved"):
                    x, z = np.asarray(sol.x), np.asarray(sol.z)
                    v = np.concatenate([x, z, np.asarray(sol.s)])
                    answer = _HEAD.pack(token, pid, _SOLVED, x.size, z.size) + v.tobytes()
            except Exception:  # any failure is the step's miss
                pass
        try:
            out.send_bytes(answer)
        except (OSError, ValueError):
            return
