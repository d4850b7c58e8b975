"""RMCMPC: robust Monte Carlo MPC with an integral sliding surface (method.md section 4).

Step order at control step k with measured x(k):

1. U_n* from x(k), exactly as MCMPC (nominal phase, its own mean M_n).
2. Nominal state x_n(k) = RK4(x_n(k-1), u_n*(k-1)), x_n(0) = x(0); never
   reset to the measurement (Eq. 31).
3. Nominal prediction x_n(k+i) from x_n(k) with U_n* (Eq. 30), i = 0..H-1.
4. s-phase: samples U_s^p = M_s + sigma e rolled out from x(k) with input
   u_n*(k+i) + u_s^p(k+i) (Eq. 29), s = S_n (x_s - x_n) (Eq. 28), cost Eq. 27,
   elite, lambda_s, weights, U_s* (Eq. 32); I passes like the nominal phase.
5. u(k) = u_n*(k) + u_s*(k) (Eq. 33); both means shifted.
"""

from __future__ import annotations

import numpy as np

from rmcmpc import kernel
from rmcmpc.config import RMCMPCConfig
from rmcmpc.interface import ControllerError, Target, check_measurement, zero_target
from rmcmpc.mcmpc import MCMPC, PHASE_NOMINAL, PHASE_SLIDING, _SamplingPass, _shift


class RMCMPC(MCMPC):
    """Robust MCMPC; ``RMCMPC(RMCMPCConfig(...))``."""

    name = "rmcmpc"

    def __init__(self, config: RMCMPCConfig | None = None) -> None:
        cfg = RMCMPCConfig() if config is None else config
        if not isinstance(cfg, RMCMPCConfig):
            raise TypeError(f"RMCMPC needs an RMCMPCConfig, got {type(cfg).__name__}")
        super().__init__(cfg)
        S = cfg.array("S_n")
        W_s = S.T @ cfg.array("Q_s") @ S  # s^T Q_s s = z^T (S^T Q_s S) z
        self._sliding = _SamplingPass(cfg, W_s, cfg.array("R_s"), wrap=False)
        self._mean_s = np.zeros((cfg.horizon, 3))
        self._x_n = np.zeros(kernel.NX)
        self._u_n_prev = np.zeros(3)
        self._pred = np.zeros((cfg.horizon, kernel.NX))
        self._next = np.zeros(kernel.NX)

    @property
    def config(self) -> RMCMPCConfig:  # type: ignore[override]
        """The configuration (frozen)."""
        return self._cfg  # type: ignore[return-value]

    @property
    def mean_s(self) -> np.ndarray:
        """Current warm-start mean M_s (H, 3) [N m] (a copy)."""
        return self._mean_s.copy()

    @property
    def nominal_state(self) -> np.ndarray:
        """The nominal state x_n of the last step (n_measured,) (a copy)."""
        return self._x_n[: self._nx].copy()

    def reset(self, x0: np.ndarray, t0: float = 0.0, target: Target = zero_target) -> None:
        super().reset(x0, t0, target)
        self._mean_s = np.zeros((self._cfg.horizon, 3))
        self._x_n = np.zeros(kernel.NX)
        self._x_n[: self._nx] = check_measurement(x0, self._nx)
        self._u_n_prev = np.zeros(3)

    def step(self, t: float, x: np.ndarray) -> np.ndarray:
        if self._k < 0:
            raise ControllerError(f"{self.name}: call reset(x0, t0, target) before step()")
        cfg = self._cfg
        xm = check_measurement(x, self._nx)
        ref = self._reference(t)
        self._x9[: self._nx] = xm
        # 1. nominal input sequence from the measured state
        U_n = self._optimise(PHASE_NOMINAL, self._nominal, self._mean_n, self._zeros_h3, ref)
        # 2. nominal state (Eq. 31); x_n(0) = x(0) was set by reset
        if self._k > 0:
            kernel.rk4_point(self._model, self._x_n, self._u_n_prev, cfg.dt, self._params,
                             self._next)
            self._x_n[:] = self._next
        if not np.all(np.isfinite(self._x_n)):
            raise ControllerError(f"{self.name}: nominal state is not finite at step {self._k}")
        # 3. nominal prediction (Eq. 30)
        kernel.predict(self._model, self._x_n, U_n, cfg.dt, self._params, self._pred)
        ref_s = np.ascontiguousarray(self._pred[:, :6])
        # 4. sliding-mode phase around M_s from the measured state
        U_s = self._optimise(PHASE_SLIDING, self._sliding, self._mean_s, U_n, ref_s)
        u = U_n[0] + U_s[0]
        if not np.all(np.isfinite(u)):
            raise ControllerError(f"{self.name}: command is not finite at step {self._k}: {u}")
        self._diag = {
            "u": u.copy(),
            "u_n": U_n[0].copy(),
            "u_s": U_s[0].copy(),
            "x_n": self._x_n[:6].copy(),
            "s": cfg.array("S_n") @ (xm[:6] - self._x_n[:6]),
            "lambda_n": float(self._nominal.lam),
            "lambda_s": float(self._sliding.lam),
            "elite_costs_n": self._nominal.elite_cost[: self._nominal.n_used].copy(),
            "elite_costs_s": self._sliding.elite_cost[: self._sliding.n_used].copy(),
            "step": float(self._k),
        }
        self._u_n_prev = U_n[0].copy()
        self._mean_n = _shift(U_n)
        self._mean_s = _shift(U_s)
        self._k += 1
        return u
