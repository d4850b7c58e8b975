"""MCMPC: Monte Carlo model predictive control (method.md section 3, Table 1 Steps 0-5).

MCMPC is one :class:`rmcmpc.phase.SamplingPhase`, the nominal phase, on the
shared :class:`rmcmpc.sampling_controller.SamplingController`.
"""

from __future__ import annotations

import numpy as np

from rmcmpc.config import MCMPCConfig
from rmcmpc.interface import Target, zero_target
from rmcmpc.phase import PHASE_NOMINAL, SamplingPhase
from rmcmpc.sampling_controller import SamplingController

__all__ = ["MCMPC"]


class MCMPC(SamplingController):
    """Monte Carlo MPC with the compiled kernel; ``MCMPC(MCMPCConfig(...))``.

    Each step (method.md section 3, items 1-6): the nominal phase from the
    measured state (I sampling passes around the warm-start mean M_n, elite
    average U_n*), command u(k) = U_n*[0], then the shifted U_n* becomes the
    next mean.
    """

    name = "mcmpc"

    def __init__(self, config: MCMPCConfig | None = None) -> None:
        super().__init__(config)
        cfg = self._cfg
        self._nominal = SamplingPhase(cfg, PHASE_NOMINAL, cfg.array("Q_n"), cfg.array("R_n"),
                                      wrap=True, owner=self.name)
        self._no_base = np.zeros((cfg.horizon, 3))

    @property
    def mean_n(self) -> np.ndarray:
        """Current warm-start mean M_n (H, 3) [N m] (a copy)."""
        return self._nominal.mean.copy()

    def reset(self, x0: np.ndarray, t0: float = 0.0, target: Target = zero_target) -> None:
        super().reset(x0, t0, target)
        self._nominal.reset()  # M_n = 0 (Eq. 22)

    def step(self, t: float, x: np.ndarray) -> np.ndarray:
        _, ref = self._begin_step(t, x)
        # 2.-5. sample around M_n (Eqs. 18-19), roll out (Eq. 23), cost (Eq. 24),
        #       elite, lambda and weighted mean U_n* (Eqs. 25-26); I passes
        U_n = self._nominal.optimise(self._x9, self._no_base, ref, self._k,
                                     self._sampling_end())
        u = self._clamp(U_n[0].copy())  # 6. apply u(k) = u_n*(k), within any input box
        self._check_command(u)
        self._diag = {
            "u": u.copy(),
            "u_n": u.copy(),
            "lambda_n": self._nominal.lam,
            "elite_costs_n": self._nominal.elite_costs(),
            "step": float(self._k),
            **self._account((self._nominal,)),
        }
        self._nominal.shift()  # 6./1. the next mean: U_n* shifted (Eqs. 20-21)
        self._k += 1
        return u
