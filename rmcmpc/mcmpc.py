"""MCMPC: Monte Carlo model predictive control (method.md section 3, Table 1 Steps 0-5).

MCMPC is one :class:`rmcmpc.phase.SamplingPhase`, the nominal phase. This
module also holds :class:`SamplingController`, what MCMPC and RMCMPC share
around their phases: the configuration, the step counter, the measurement and
the target over the horizon, and the interface.
"""

from __future__ import annotations

import numpy as np

from rmcmpc import kernel
from rmcmpc.config import MCMPCConfig
from rmcmpc.interface import Controller, ControllerError, Target, check_measurement, zero_target
from rmcmpc.models import model_state_size
from rmcmpc.phase import PHASE_NOMINAL, PHASE_SLIDING, SamplingPhase
from rmcmpc.sampling import derive_key, noise

__all__ = ["MCMPC", "PHASE_NOMINAL", "PHASE_SLIDING", "SamplingController"]


class SamplingController(Controller):
    """The per-run memory and interface of the sampling controllers (MCMPC, RMCMPC).

    Subclasses build their phases in ``__init__`` and write ``step`` from
    :meth:`_begin_step` (measurement and target) and :meth:`_end_step`.
    """

    config_type: type[MCMPCConfig] = MCMPCConfig

    def __init__(self, config: MCMPCConfig | None = None) -> None:
        cfg = self.config_type() if config is None else config
        if not isinstance(cfg, self.config_type):
            raise TypeError(f"{type(self).__name__} needs an {self.config_type.__name__}, "
                            f"got {type(cfg).__name__}")
        self._cfg = cfg
        self._nx = model_state_size(cfg.model)
        self._x9 = np.zeros(kernel.NX)  # the measured state x(k), padded for the kernel
        self._times = np.arange(cfg.horizon) * cfg.dt
        self._k = -1
        self._target: Target = zero_target
        self._diag: dict[str, float | np.ndarray] = {}

    @property
    def config(self) -> MCMPCConfig:
        """The configuration (frozen)."""
        return self._cfg

    @property
    def n_measured(self) -> int:
        return self._nx

    @property
    def dt(self) -> float:
        return self._cfg.dt

    @property
    def step_index(self) -> int:
        """Index k of the next control step (0 right after reset)."""
        return self._k

    def reset(self, x0: np.ndarray, t0: float = 0.0, target: Target = zero_target) -> None:
        check_measurement(x0, self._nx)
        self._target = target
        self._k = 0
        self._diag = {}

    def diagnostics(self) -> dict[str, float | np.ndarray]:
        return {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in self._diag.items()}

    def describe(self) -> dict[str, object]:
        return {
            "name": self.name,
            "preset": self._cfg.preset,
            "sigma": self._cfg.sigma,
            "iterations": self._cfg.iterations,
            "config": self._cfg.to_dict(),
        }

    def noise(self, step: int, iteration: int, phase: int = PHASE_NOMINAL) -> np.ndarray:
        """Unit-variance noise e (P, H, 3) of one sampling pass, exactly as the kernel draws it."""
        cfg = self._cfg
        return noise(derive_key(cfg.seed, step, iteration, phase), cfg.samples, cfg.horizon,
                     cfg.noise, cfg.ar_coeff)

    def _begin_step(self, t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(x(k) (n_measured,), x_c(k+i) (H, 6)): the checked measurement, also written
        into the kernel's start state, and the target at t + i dt, i = 0..H-1."""
        if self._k < 0:
            raise ControllerError(f"{self.name}: call reset(x0, t0, target) before step()")
        xm = check_measurement(x, self._nx)
        ref = self._reference(t)
        self._x9[: self._nx] = xm
        return xm, ref

    def _check_command(self, u: np.ndarray) -> None:
        if not np.isfinite(u).all():
            raise ControllerError(f"{self.name}: command is not finite at step {self._k}: {u}")

    def _reference(self, t: float) -> np.ndarray:
        t = float(t)
        if not np.isfinite(t):
            raise ControllerError(f"{self.name}: time is not finite: {t!r}")
        try:
            ref = np.asarray(self._target(t + self._times), dtype=np.float64)
        except Exception as exc:  # a user's callable: report it, do not hide it
            raise ControllerError(f"{self.name}: target({t:.6g} + i dt) failed: {exc}") from exc
        if ref.shape != (self._cfg.horizon, 6):
            raise ControllerError(
                f"{self.name}: target must return shape ({self._cfg.horizon}, 6) for the horizon "
                f"times, got {ref.shape}"
            )
        if not np.isfinite(ref).all():
            raise ControllerError(f"{self.name}: target is not finite at t = {t:.6g} s")
        return np.ascontiguousarray(ref)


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
        U_n = self._nominal.optimise(self._x9, self._no_base, ref, self._k)
        u = U_n[0].copy()  # 6. apply u(k) = u_n*(k)
        self._check_command(u)
        self._diag = {
            "u": u.copy(),
            "u_n": u.copy(),
            "lambda_n": self._nominal.lam,
            "elite_costs_n": self._nominal.elite_costs(),
            "step": float(self._k),
        }
        self._nominal.shift()  # 6./1. the next mean: U_n* shifted (Eqs. 20-21)
        self._k += 1
        return u
