"""The conic solves a step's deadline leaves no time for, run in a process of their own.

A conic solve of one body can cost more than a 1 kHz step's share on a small machine (the
development log has what it cost on the one this was built on), and Clarabel holds Python's lock while it
iterates: on a thread it would stop the steps for a whole solve. So a step that has no time
for one hands the body's problem to :class:`ConicWorker` (one process per controlling
process, started when a controller with a bounded rule gets a deadline) and keeps that
body's estimate; a later step of the same body takes the answer, whose face one face solve
on that step's own point makes exact.

A hand-over and an answer go through memory the two processes share (slots of a file
mapped by both), not through a pipe: a write to a pipe whose reader sleeps wakes that
process from the writer's side, which cost the step tens of microseconds, and reading an
answer from a pipe costs a system call or two. The process looks at the slots every
:data:`POLL` seconds while it has had work in the last :data:`ACTIVE` seconds, every :data:`IDLE_POLL`
seconds after that; nothing waits on the steps' side. Each slot's data carries a check
(its sum and the job's token), so that an answer or a problem read while it was being
written is not taken. A pipe still carries each problem's set-up (once) and the warm-up's
ping, and tells the process that its parent is gone. The process is stopped at exit, and a
worker that died makes every later hand-over a miss, never an error.

:meth:`ConicWorker.start` runs ``serve`` in a new interpreter; it is not for use by hand.
"""

from __future__ import annotations

import atexit
import itertools
import math
import mmap
import os
import pickle
import select
import struct
import subprocess
import sys
import tempfile
import time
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


#: a pipe message's header: (token, problem id, kind or status, two sizes); its data follow.
#: Kinds to the process: _PING, _SETUP (a pickled problem follows); back: a ping's answer
_HEAD = struct.Struct("<qiiii")
_PING, _SETUP, _WAKE = 0, 1, 2
_SOLVED = 0

#: the shared slots: each a header of int64 (state, token, problem id, size of b, of x, of z,
#: of s) and _FLOATS float64 (b, or x, z and s; the check last); after the headers, a count
#: of the hand-overs (the process looks at the slots when it changes) and whether the process
#: sleeps on its pipe (a hand-over then also writes to the pipe, which wakes it)
_SLOTS, _INTS, _FLOATS = 32, 8, 128
_FREE, _POSTED, _WORKING, _DONE, _FAILED = 0, 1, 2, 3, 4
_BELL, _ASLEEP = _SLOTS * _INTS, _SLOTS * _INTS + 1  # their places among the int64
_BYTES = ((_SLOTS + 1) * _INTS + _SLOTS * _FLOATS) * 8

#: how often the process looks for work [s] while it has had some in the last
#: :data:`ACTIVE` seconds
POLL = 3e-4
#: how long [s] the process keeps looking every :data:`POLL` seconds after its last work
ACTIVE = 0.25
#: after :data:`ACTIVE` seconds without work the process sleeps on its pipe, for at most
#: this long [s] at a time
IDLE_POLL = 5e-2


def _check(v: np.ndarray, token: int) -> float:
    """The check a slot's data carry: their sum and the job's token."""
    return float(v.sum()) + float(token)


def _views(buf) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(the slots' headers, their data, [the count of hand-overs, whether the process
    sleeps])."""
    ints = np.frombuffer(buf, dtype=np.int64, count=(_SLOTS + 1) * _INTS)
    dat = np.frombuffer(buf, dtype=np.float64, offset=(_SLOTS + 1) * _INTS * 8)
    return ints[:_BELL].reshape(_SLOTS, _INTS), dat.reshape(_SLOTS, _FLOATS), ints[_BELL:][:2]


class ConicWorker:
    """The process, the slots it shares with this one and its pipe (class state: one per
    controlling process). A problem is sent once through the pipe and named by a small id
    after; a hand-over writes the problem's b into a free slot, an answer is read from it."""

    _proc: ClassVar[subprocess.Popen | None] = None
    _out: ClassVar[Connection | None] = None
    _in: ClassVar[Connection | None] = None
    _poll: ClassVar[select.poll | None] = None
    _map: ClassVar[mmap.mmap | None] = None
    _hdr: ClassVar[np.ndarray | None] = None
    _dat: ClassVar[np.ndarray | None] = None
    _bell: ClassVar[np.ndarray | None] = None
    _next: ClassVar[int] = 0  # the slot the next hand-over tries first
    _dead: ClassVar[bool] = False
    _solvers: ClassVar[dict[bytes, tuple[int, Conic]]] = {}  # the steps' side: reads answers
    _sent: ClassVar[set[int]] = set()  # the problems the process has
    _busy: ClassVar[dict[int, tuple[int, int]]] = {}  # problem id -> (token, slot) it solves
    _results: ClassVar[dict[int, tuple]] = {}  # pings answered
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
            shm = "/dev/shm" if os.path.isdir("/dev/shm") else None
            with tempfile.TemporaryFile(dir=shm) as f:  # unnamed: gone with both processes
                os.ftruncate(f.fileno(), _BYTES)
                cls._map = mmap.mmap(f.fileno(), _BYTES)
                fd = os.dup(f.fileno())
            try:
                cls._proc = subprocess.Popen(
                    [
                        sys.executable,
                        "-c",
                        "import sys; from pinadapt.control.projection.worker import serve; "
                        "serve(*map(int, sys.argv[1:]))",
                        str(r1),
                        str(w2),
                        str(fd),
                    ],
                    pass_fds=(r1, w2, fd),
                    stdin=subprocess.DEVNULL,
                )
            finally:
                os.close(fd)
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
        cls._hdr, cls._dat, cls._bell = _views(cls._map)
        atexit.register(cls.stop)
        return True

    @classmethod
    def wait_ready(cls, timeout: float = 10.0) -> bool:
        """Start the process if need be and wait until it answers (its imports done): a
        controller's warm-up calls it, so that the first hand-over of a run is not the one
        that waits for them. False when it does not answer within ``timeout`` [s]."""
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
        cls._hdr = cls._dat = cls._bell = None
        if cls._map is not None:
            try:
                cls._map.close()
            except BufferError:  # a view of it is still held somewhere: left to the collector
                pass
            cls._map = None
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
        the process is busy with this body already, has no free slot, or is not running."""
        if cls._out is None and not cls.start():
            return None
        pid, conic = cls.prepare(S, lo, hi, off)
        hdr = cls._hdr
        busy = cls._busy.get(pid)
        if busy is not None:
            token, slot = busy
            if hdr[slot, 1] == token and hdr[slot, 0] in (_POSTED, _WORKING):
                return None
            del cls._busy[pid]
        slot = cls._next
        for _ in range(_SLOTS):  # the next slot not being solved (an answer no step took
            if hdr[slot, 0] not in (_POSTED, _WORKING):  # for is written over)
                break
            slot = (slot + 1) % _SLOTS
        else:
            return None
        cls._next = (slot + 1) % _SLOTS
        token = next(cls._tokens)
        if pid not in cls._sent:
            try:
                data = pickle.dumps((S, lo, hi, off))
                cls._out.send_bytes(_HEAD.pack(token, pid, _SETUP, 0, 0) + data)
            except (OSError, ValueError):  # the process is gone
                cls._fail()
                return None
            cls._sent.add(pid)
        n = conic._c.size
        row = cls._dat[slot]
        b = conic._b(y, row[:n])
        row[-1] = _check(b, token)
        h = hdr[slot]
        h[1], h[2], h[3] = token, pid, n
        h[0] = _POSTED  # last: the process takes the slot once this is set
        bell = cls._bell
        bell[0] += 1
        if bell[1]:  # the process sleeps on its pipe (no work for ACTIVE seconds): wake it
            try:
                cls._out.send_bytes(_HEAD.pack(token, pid, _WAKE, 0, 0))
            except (OSError, ValueError):
                cls._fail()
                return None
        cls._busy[pid] = (token, slot)
        return conic, y.copy(), token, slot

    @classmethod
    def ready(cls, job) -> bool:
        """Whether ``job``'s answer (or its failure) is there to take."""
        hdr = cls._hdr
        if hdr is None:
            return True
        _, _, token, slot = job
        return not (hdr[slot, 1] == token and hdr[slot, 0] in (_POSTED, _WORKING))

    @classmethod
    def take(cls, job):
        """The answer of a finished hand-over, (x, the solution, whose face
        :meth:`~pinadapt.control.projection.conic.Conic.face` of ``job[0]`` reads), or None
        (no answer: the solve failed, the slot was written over, or the process is gone), or
        False while it runs."""
        conic, y, token, slot = job
        hdr = cls._hdr
        if hdr is None:
            return None
        h = hdr[slot]
        if h[1] != token:
            return None
        state = h[0]
        if state == _POSTED or state == _WORKING:
            if cls._poll.poll(0):  # the process closed its end: it is gone
                cls._drain()
                return None if cls._in is None else False
            return False
        nx, nz, ns = int(h[4]), int(h[5]), int(h[6])
        h[0] = _FREE
        if cls._busy.get(int(h[2]), (0,))[0] == token:
            del cls._busy[int(h[2])]
        if state != _DONE:
            return None
        v = cls._dat[slot, : nx + nz + ns].copy()
        if nx + nz + ns >= _FLOATS or cls._dat[slot, -1] != _check(v, token):
            return None  # read while it was being written: not this job's answer
        sol = _Solution(v[:nx], v[nx : nx + nz], v[nx + nz :])
        x = conic.answer(y, sol, False)
        return None if x is None else (x, sol)

    @classmethod
    def _drain(cls) -> None:
        conn, poll = cls._in, cls._poll
        try:
            while conn is not None and poll.poll(0):
                msg = conn.recv_bytes()
                token = _HEAD.unpack_from(msg)[0]
                if len(cls._results) > 256:
                    cls._results.clear()
                cls._results[token] = (_SOLVED,)
        except (OSError, EOFError):
            cls._fail()

    @classmethod
    def _fail(cls) -> None:
        cls._dead = True
        cls.stop()


def serve(read_fd: int, write_fd: int, map_fd: int) -> None:
    """The process: each problem's solver made once (its set-up from the pipe), then each
    posted slot solved in turn, the oldest first; a ping is answered at once. It runs at the
    lowest CPU priority: on a machine with fewer free cores than busy processes, the control
    loop (and an arm's server) comes first, and a late answer is only a later step's."""
    try:
        os.nice(19)
    except OSError:  # (lowering one's own priority is always allowed; never fatal)
        pass
    from pinadapt.control.threads import one_blas_thread_for_good

    one_blas_thread_for_good()  # its own BLAS threads would compete with the loop for the cores
    inp = Connection(read_fd, writable=False)
    out = Connection(write_fd, readable=False)
    buf = mmap.mmap(map_fd, _BYTES)
    os.close(map_fd)
    hdr, dat, _ = _views(buf)
    bell = memoryview(buf).cast("q")  # its scalar reads cost far less than an array's
    pipe = select.poll()
    pipe.register(read_fd, select.POLLIN | select.POLLHUP)
    idle_ms = max(1, round(1e3 * IDLE_POLL))
    solvers: dict[int, Conic] = {}
    last_work = -math.inf
    seen = -1
    clock = time.monotonic
    while True:
        rung = bell[_BELL]
        if rung == seen:  # no hand-over since the slots were last looked at
            if clock() - last_work < ACTIVE:
                time.sleep(POLL)
                wait = 0
            else:  # asleep on the pipe: a hand-over writes to it (and it looks anyway)
                bell[_ASLEEP] = 1
                wait = idle_ms if bell[_BELL] == seen else 0
        else:
            wait = 0
        try:
            while pipe.poll(wait):  # set-ups, pings, wake-ups (and the parent's end: EOF)
                wait = 0
                msg = inp.recv_bytes()
                token, pid, kind, _, _ = _HEAD.unpack_from(msg)
                if kind == _SETUP:
                    S, lo, hi, off = pickle.loads(msg[_HEAD.size :])
                    solvers[pid] = Conic(S, lo, hi, [(R10, off)])
                elif kind == _PING:
                    out.send_bytes(_HEAD.pack(token, 0, _SOLVED, 0, 0))
        except (EOFError, OSError):
            return
        bell[_ASLEEP] = 0
        rung = bell[_BELL]
        posted = np.flatnonzero(hdr[:, 0] == _POSTED)
        if not posted.size:
            seen = rung
            continue
        slot = int(posted[np.argmin(hdr[posted, 1])])
        h = hdr[slot]
        token, pid, n = int(h[1]), int(h[2]), int(h[3])
        if pid not in solvers:  # its set-up still on the way in the pipe: read next time
            time.sleep(POLL)
            continue
        b = dat[slot, :n].copy() if n < _FLOATS else None
        if b is None or dat[slot, -1] != _check(b, token):
            # a slot is posted only once written, so a bad check is a bad problem (a value
            # that is not a number, say): that job fails, the others go on
            h[0] = _FAILED
            continue
        h[0] = _WORKING
        last_work = clock()
        state = _FAILED
        try:
            sol = solvers[pid]._solver(b, CONIC_MAX_ITER, math.inf).solve()
            if str(sol.status) in ("Solved", "AlmostSolved"):
                x, z, sv = np.asarray(sol.x), np.asarray(sol.z), np.asarray(sol.s)
                v = np.concatenate([x, z, sv])
                if v.size < _FLOATS:
                    dat[slot, : v.size] = v
                    dat[slot, -1] = _check(v, token)
                    h[4], h[5], h[6] = x.size, z.size, sv.size
                    state = _DONE
        except Exception:  # any failure is the step's miss
            pass
        h[0] = state  # last: the steps take the answer once this is set
