"""What a run keeps of its controller, whoever drives it (``simulate`` or the arm runner): the
law's signals sample by sample, its final estimate, and the names of the run's columns."""

from __future__ import annotations

import numpy as np

from pinadapt.errors import PinadaptError

__all__ = ["IN_RESULT", "SignalRecorder", "final_estimate", "result_names"]

#: signals a Result already holds as arrays of its own
IN_RESULT = frozenset({"e", "de", "tau"})


class SignalRecorder:
    """The law's signals, one row per sample, in arrays made at the first sample. A pinadapt
    law names its signals (``signal_names``), which are read as attributes (no dictionary of
    copies per sample); another controller's ``signals()`` dictionary is read instead."""

    def __init__(self, controller, n: int, names: tuple[str, ...] | None = None) -> None:
        self.controller = controller
        self.n = n
        self.names = names
        if names is not None:
            self.names = tuple(x for x in names if x not in IN_RESULT)
        self.buffers: dict[str, np.ndarray] = {}
        self._rows: list = []

    def take(self, k: int) -> None:
        """Row ``k`` from the controller's last step."""
        c = self.controller
        if self.names is not None:
            if not self.buffers:
                for name in self.names:
                    val = getattr(c, name)
                    self.buffers[name] = np.full((self.n, *np.shape(val)), np.nan)
                self._rows = [(self.buffers[name], name) for name in self.names]
            for buf, name in self._rows:
                buf[k] = getattr(c, name)
        elif hasattr(c, "signals"):
            for name, val in c.signals().items():
                if name in IN_RESULT:
                    continue
                if name not in self.buffers:
                    self.buffers[name] = np.full((self.n, *np.shape(val)), np.nan)
                self.buffers[name][k] = val

    def arrays(self, rows) -> dict[str, np.ndarray]:
        """The recorded rows (a count from the start, or an index array)."""
        if isinstance(rows, (int, np.integer)):
            return {k: v[:rows] for k, v in self.buffers.items()}
        return {k: v[rows] for k, v in self.buffers.items()}


def final_estimate(controller) -> dict | None:
    """The controller's estimate per unknown body as plain dicts, when it has one."""
    fn = getattr(controller, "estimate", None)
    if fn is None:
        return None
    try:
        est = fn()
    except PinadaptError:  # a law without Θ̂, or base parameters
        return None
    return {body: {k: v.to_dict() for k, v in parts.items()} for body, parts in est.items()}


def result_names(robot, params) -> dict:
    """A Result's ``names``: the joints, each joint's configuration size, Θ's columns."""
    return {
        "joints": list(robot.joint_names),
        "joint_nq": [int(robot.model.nqs[j]) for j in range(1, robot.model.njoints)],
        "parameters": list(params.names) if params is not None else [],
    }
