"""The paper's §6 setup as one object: the reference arm, its unknowns, its gains and bounds, its
initial state and its payload. Its reference model and scenarios are the simulation's
(:mod:`pinadapt.sim.scenarios`).

:data:`PAPER` is what the study, the CLI, the sweeps, :func:`pinadapt.sim.simulate` and the
defaults use when the arm is the paper's two-link arm; every other arm, a 2-DOF one included,
gets the generic defaults of :mod:`pinadapt.control.defaults`. The arm is recognised by what its URDF
holds (:attr:`pinadapt.Robot.arm`), so a copy of the shipped file under another name is the
paper's arm too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["PAPER", "PaperPreset"]


@dataclass(frozen=True)
class PaperPreset:
    """The numbers of §6 that the paper gives (or that its figures imply).

    ``unknowns``: θ1 = m2, θ2 = m2 l_c2² + I2, θ3 = m2 l_c2 of link 2 (Pinocchio's columns
    ``m``, ``I_yy``, ``mc_x``). The linear gains P_ll = P_cc = 10 I, Γ = 40 I give Λ = 4 I and
    K = P_ll + P_cc Γ⁻¹ P_cc = 12.5 I. ``theta_bar`` is Fig. 4 i)'s Θ̄, the upper bounds of the
    bounded rules; θ1 and θ2 cannot be negative. The indirect law (§3.2 gives no gains) uses
    least squares with P(0) = ``indirect_p0`` / E[‖W_j‖²] per column and bounded-gain
    forgetting ``indirect_forgetting`` [1/s].
    """

    arm: str = "two-link"
    body: str = "link2"
    columns: tuple[str, ...] = ("m", "I_yy", "mc_x")
    P_ll: float = 10.0
    P_cc: float = 10.0
    Gamma: float = 40.0
    K_d: float = 4.0
    P_s: float = 4.0
    Gamma_1: float = 2.0
    Gamma_1_combined: float = 1.0  # Fig. 6 i)
    delta: float = 1e-3
    theta_bar: tuple[float, ...] = (32.0, 6.0, 13.0)
    theta_min: tuple[float, ...] = (0.0, 0.0, -13.0)
    indirect_p0: float = 90.0
    indirect_forgetting: float = 1.0
    q0: tuple[float, ...] = (-math.pi / 2, 0.57)
    payload_time: float = 1.0
    dt: float = 0.002
    T: float = 20.0

    # ------------------------------------------------------------------ which runs it covers
    @property
    def unknowns(self) -> dict[str, tuple[str, ...]]:
        return {self.body: self.columns}

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f"{self.body}.{c}" for c in self.columns)

    def is_arm(self, robot) -> bool:
        """Whether ``robot`` is the paper's arm (by its URDF's content)."""
        return getattr(robot, "arm", None) == self.arm

    def applies(self, params) -> bool:
        """Whether ``params`` are the §6 setup: the paper's arm and its three unknowns, where
        every default is the paper's own number."""
        return self.is_arm(params.robot) and params.names == self.names

    # ------------------------------------------------------------------ its numbers
    def options(self, law: str | None = None) -> dict[str, Any]:
        """The §6 gains of ``law`` (scalars are multiples of the identity)."""
        combined = law in ("combined", "combined-robust")
        K = self.P_ll + self.P_cc**2 / self.Gamma
        return {
            "P_ll": self.P_ll,
            "P_cc": self.P_cc,
            "Gamma": self.Gamma,
            "K_d": self.K_d,
            "P_s": self.P_s,
            "Gamma_1": self.Gamma_1_combined if combined else self.Gamma_1,
            "delta": self.delta,
            "theta_bar": np.array(self.theta_bar),
            # beyond the paper (§5.2 gives no c, c_0): the generic rule 0.1 · mean(diag K)
            "c": 0.1 * K,
            "c_0": 0.1 * K,
        }

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) bounds of the bounded rules: Θ̄ above, θ1, θ2 ≥ 0, θ3 ≥ −Θ̄3."""
        return np.array(self.theta_min), np.array(self.theta_bar)

    def payload(self):
        """The §6 payload (robots/two_link_payload.toml)."""
        from pinadapt.model.loading import reference_payload

        return reference_payload()


#: The §6 setup.
PAPER = PaperPreset()
