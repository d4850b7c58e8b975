"""RMCMPC: robust Monte Carlo MPC with an integral sliding surface (method.md section 4).

RMCMPC is two :class:`rmcmpc.phase.SamplingPhase` objects, the nominal phase
(MCMPC's, Table 1 Steps 0-5) and the sliding-mode phase (Steps 6-11), plus
the nominal state x_n (:class:`NominalState`). :meth:`RMCMPC.step` runs, at
control step k with measured x(k) (the items of method.md section 4):

1. U_n* from x(k), exactly as MCMPC (nominal phase, its own mean M_n).
2. Nominal state x_n(k) = RK4(x_n(k-1), u_n*(k-1)), x_n(0) = x(0); never
   reset to the measurement (Eq. 31).
3. Nominal prediction x_n(k+i) from x_n(k) with U_n* (Eq. 30), i = 0..H-1.
4. Sliding-mode samples U_s^p = M_s + sigma e rolled out from x(k) with input
   u_n*(k+i) + u_s^p(k+i) (Eq. 29);
5. s = S_n (x_s - x_n) (Eq. 28), cost J_s (Eq. 27);
6. elite, lambda_s, weights, U_s* (Eq. 32); I passes like the nominal phase.
7. u(k) = u_n*(k) + u_s*(k) (Eq. 33); both means shifted (Eqs. 20-21).

Input bounds (docs/constraints.md) apply to the applied sum: the nominal phase
samples within the box [u_min, u_max], the sliding-mode phase within the box
shifted by u_n* ([u_min - u_n*, u_max - u_n*]: each sample's u_n* + u_s is clipped
onto the box before its rollout), and u(k) is clamped onto the box at the end.
The nominal phase plans a feasible U_n* on its own (its prediction x_n is what the
vehicle could do undisturbed); the sliding-mode phase has the room the nominal plan
leaves, which is small where U_n* is at a bound. State bounds weigh on both phases'
costs.
"""

from __future__ import annotations

import numpy as np

from rmcmpc import kernel
from rmcmpc.config import MCMPCConfig, RMCMPCConfig
from rmcmpc.interface import ControllerError, Target, check_measurement, zero_target
from rmcmpc.phase import PHASE_NOMINAL, PHASE_SLIDING, SamplingPhase
from rmcmpc.sampling_controller import SamplingController


class NominalState:
    """The nominal state x_n, the memory of the integral sliding surface (Eqs. 30-31)."""

    def __init__(self, cfg: MCMPCConfig) -> None:
        self._dt = cfg.dt
        self._model, self._params = kernel.model_constants(cfg.model, cfg.params)
        self.x = np.zeros(kernel.NX)
        self.prediction = np.zeros((cfg.horizon, kernel.NX))
        self._next = np.zeros(kernel.NX)

    def reset(self, x0: np.ndarray) -> None:
        """x_n(0) = x(0)."""
        self.x = np.zeros(kernel.NX)
        self.x[: x0.size] = x0

    def advance(self, u_n_prev: np.ndarray) -> None:
        """x_n(k) = RK4(x_n(k-1), u_n*(k-1)) (Eq. 31); never reset to the measurement."""
        kernel.rk4_point(self._model, self.x, u_n_prev, self._dt, self._params, self._next)
        self.x[:] = self._next

    def predict(self, U_n: np.ndarray) -> np.ndarray:
        """x_n(k+i), i = 0..H-1, from x_n(k) with U_n* (Eq. 30): (H, 6), the rigid-body part."""
        kernel.predict(self._model, self.x, U_n, self._dt, self._params, self.prediction)
        return np.ascontiguousarray(self.prediction[:, :6])


class RMCMPC(SamplingController):
    """Robust MCMPC; ``RMCMPC(RMCMPCConfig(...))``."""

    name = "rmcmpc"
    config_type = RMCMPCConfig

    def __init__(self, config: RMCMPCConfig | None = None) -> None:
        super().__init__(config)
        cfg = self._cfg
        S = self._S_n = cfg.array("S_n")
        W_s = S.T @ cfg.array("Q_s") @ S  # s^T Q_s s = z^T (S^T Q_s S) z
        self._nominal = SamplingPhase(cfg, PHASE_NOMINAL, cfg.array("Q_n"), cfg.array("R_n"),
                                      wrap=True, owner=self.name)
        self._sliding = SamplingPhase(cfg, PHASE_SLIDING, W_s, cfg.array("R_s"), wrap=False,
                                      owner=self.name)
        self._x_n = NominalState(cfg)
        self._u_n_prev = np.zeros(3)
        self._no_base = np.zeros((cfg.horizon, 3))

    @property
    def config(self) -> RMCMPCConfig:  # type: ignore[override]
        """The configuration (frozen)."""
        return self._cfg  # type: ignore[return-value]

    @property
    def mean_n(self) -> np.ndarray:
        """Current warm-start mean M_n (H, 3) [N m] (a copy)."""
        return self._nominal.mean.copy()

    @property
    def mean_s(self) -> np.ndarray:
        """Current warm-start mean M_s (H, 3) [N m] (a copy)."""
        return self._sliding.mean.copy()

    @property
    def nominal_state(self) -> np.ndarray:
        """The nominal state x_n of the last step (n_measured,) (a copy)."""
        return self._x_n.x[: self._nx].copy()

    def reset(self, x0: np.ndarray, t0: float = 0.0, target: Target = zero_target) -> None:
        super().reset(x0, t0, target)
        self._nominal.reset()  # M_n = 0 (Eq. 22)
        self._sliding.reset()  # M_s = 0 (Eq. 22)
        self._x_n.reset(check_measurement(x0, self._nx))  # x_n(0) = x(0)
        self._u_n_prev = np.zeros(3)

    def step(self, t: float, x: np.ndarray) -> np.ndarray:
        xm, ref = self._begin_step(t, x)
        end = self._sampling_end()  # under a deadline: the nominal phase samples in the
        half = None if end is None else (self._t_entry + end) / 2  # first half of the budget
        # 1. U_n* from the measured state, as MCMPC (Eqs. 18-26)
        U_n = self._nominal.optimise(self._x9, self._no_base, ref, self._k, half)
        # 2. nominal state x_n(k) (Eq. 31); x_n(0) = x(0) was set by reset
        if self._k > 0:
            self._x_n.advance(self._u_n_prev)
        if not np.isfinite(self._x_n.x).all():
            raise ControllerError(f"{self.name}: nominal state is not finite at step {self._k}")
        # 3. nominal prediction x_n(k+i) (Eq. 30)
        x_nom = self._x_n.predict(U_n)
        # 4.-6. U_s* around M_s from the measured state with input u_n* + u_s (Eq. 29),
        #       s = S_n (x_s - x_n) (Eq. 28), cost (Eq. 27), elite and weights (Eq. 32)
        U_s = self._sliding.optimise(self._x9, U_n, x_nom, self._k, end)
        # 7. apply u(k) = u_n*(k) + u_s*(k) (Eq. 33), within any input box
        u = self._clamp(U_n[0] + U_s[0])
        self._check_command(u)
        self._diag = {
            "u": u.copy(),
            "u_n": U_n[0].copy(),
            "u_s": U_s[0].copy(),
            "x_n": self._x_n.x[:6].copy(),
            "s": self._S_n @ (xm[:6] - self._x_n.x[:6]),
            "lambda_n": self._nominal.lam,
            "lambda_s": self._sliding.lam,
            "elite_costs_n": self._nominal.elite_costs(),
            "elite_costs_s": self._sliding.elite_costs(),
            "step": float(self._k),
            **self._account((self._nominal, self._sliding)),
        }
        self._u_n_prev = U_n[0].copy()  # for the next step's Eq. 31
        self._nominal.shift()  # warm start of both means (Eqs. 20-21)
        self._sliding.shift()
        self._k += 1
        return u
