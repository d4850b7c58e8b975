"""MCMPC: Monte Carlo model predictive control (method.md section 3, Table 1 Steps 0-5).

The rollouts run in the compiled kernel (:mod:`rmcmpc.kernel`); this module
holds the per-run memory (warm-start mean, step counter) and the interface.
"""

from __future__ import annotations

import numpy as np

from rmcmpc import kernel
from rmcmpc.config import MCMPCConfig
from rmcmpc.interface import Controller, ControllerError, Target, check_measurement, zero_target
from rmcmpc.models import model_state_size
from rmcmpc.sampling import derive_key, noise, noise_code

PHASE_NOMINAL = 0
PHASE_SLIDING = 1


class _SamplingPass:
    """Buffers and constants of one phase's sampling passes (one per controller phase)."""

    def __init__(self, cfg: MCMPCConfig, W: np.ndarray, R: np.ndarray, wrap: bool) -> None:
        H, P = cfg.horizon, cfg.samples
        self.W = np.ascontiguousarray(W, dtype=np.float64)
        self.R = np.ascontiguousarray(R, dtype=np.float64)
        self.wrap = 1.0 if wrap else 0.0
        self.buf, self.nbuf, self.costs = kernel.buffers(P, H, cfg.dtype)
        self.out_mean = np.empty((H, 3))
        self.scratch = np.empty((H, 3))
        self.elite_idx = np.zeros(cfg.elite, dtype=np.int64)
        self.elite_cost = np.zeros(cfg.elite)
        self.lam = np.nan
        self.n_used = 0


class MCMPC(Controller):
    """Monte Carlo MPC with the compiled kernel; ``MCMPC(MCMPCConfig(...))``.

    Each step: I sampling passes around the warm-start mean M_n from the
    measured state, elite average U_n*, command u(k) = U_n*[0], then the
    shifted U_n* becomes the next mean.
    """

    name = "mcmpc"

    def __init__(self, config: MCMPCConfig | None = None) -> None:
        cfg = MCMPCConfig() if config is None else config
        if not isinstance(cfg, MCMPCConfig):
            raise TypeError(f"{type(self).__name__} needs an MCMPCConfig, got {type(cfg).__name__}")
        self._cfg = cfg
        self._model = np.int64(kernel.MODEL_CODES[cfg.model])
        self._nx = model_state_size(cfg.model)
        p = cfg.params
        self._params = np.array([p.J_xx, p.J_yy, p.J_zz, p.T_a])
        self._kind = np.int64(noise_code(cfg.noise))
        self._zeros_h3 = np.zeros((cfg.horizon, 3))
        self._nominal = _SamplingPass(cfg, cfg.array("Q_n"), cfg.array("R_n"), wrap=True)
        self._x9 = np.zeros(kernel.NX)
        self._times = np.arange(cfg.horizon) * cfg.dt
        self._k = -1
        self._target: Target = zero_target
        self._mean_n = np.zeros((cfg.horizon, 3))
        self._diag: dict[str, float | np.ndarray] = {}

    # ---- interface -------------------------------------------------------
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

    def reset(self, x0: np.ndarray, t0: float = 0.0, target: Target = zero_target) -> None:
        x = check_measurement(x0, self._nx)
        self._target = target
        self._t0 = float(t0)
        self._k = 0
        self._mean_n = np.zeros((self._cfg.horizon, 3))
        self._x_reset = x.copy()
        self._diag = {}

    def step(self, t: float, x: np.ndarray) -> np.ndarray:
        if self._k < 0:
            raise ControllerError(f"{self.name}: call reset(x0, t0, target) before step()")
        xm = check_measurement(x, self._nx)
        ref = self._reference(t)
        self._x9[: self._nx] = xm
        u_n = self._optimise(PHASE_NOMINAL, self._nominal, self._mean_n, self._zeros_h3, ref)
        if not np.all(np.isfinite(u_n[0])):
            raise ControllerError(f"{self.name}: command is not finite at step {self._k}: {u_n[0]}")
        self._diag = {
            "u": u_n[0].copy(),
            "u_n": u_n[0].copy(),
            "lambda_n": float(self._nominal.lam),
            "elite_costs_n": self._nominal.elite_cost[: self._nominal.n_used].copy(),
            "step": float(self._k),
        }
        self._mean_n = _shift(u_n)
        self._k += 1
        return u_n[0].copy()

    def diagnostics(self) -> dict[str, float | np.ndarray]:
        return {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in self._diag.items()}

    def describe(self) -> dict[str, object]:
        cfg = self._cfg.to_dict()
        return {
            "name": self.name,
            "preset": self._cfg.preset,
            "sigma": self._cfg.sigma,
            "iterations": self._cfg.iterations,
            "config": cfg,
        }

    # ---- inspection (tests, references) -----------------------------------
    @property
    def step_index(self) -> int:
        """Index k of the next control step (0 right after reset)."""
        return self._k

    @property
    def mean_n(self) -> np.ndarray:
        """Current warm-start mean M_n (H, 3) [N m] (a copy)."""
        return self._mean_n.copy()

    def noise(self, step: int, iteration: int, phase: int = PHASE_NOMINAL) -> np.ndarray:
        """Unit-variance noise e (P, H, 3) of one sampling pass, exactly as the kernel draws it."""
        cfg = self._cfg
        return noise(derive_key(cfg.seed, step, iteration, phase), cfg.samples, cfg.horizon,
                     cfg.noise, cfg.ar_coeff)

    # ---- internals ----------------------------------------------------------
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
        if not np.all(np.isfinite(ref)):
            raise ControllerError(f"{self.name}: target is not finite at t = {t:.6g} s")
        return np.ascontiguousarray(ref)

    def _optimise(self, phase: int, sp: _SamplingPass, mean: np.ndarray, base: np.ndarray,
                  ref: np.ndarray) -> np.ndarray:
        """I sampling passes of one phase from the measured state; returns U* (H, 3)."""
        cfg = self._cfg
        lam, n_used, it = kernel.optimise_phase(
            self._model, self._x9, mean, base, ref, sp.wrap, sp.W, sp.R, cfg.sigma, self._kind,
            cfg.ar_coeff, np.int64(cfg.seed), np.int64(self._k), np.int64(phase),
            np.int64(cfg.iterations), np.int64(cfg.samples), np.int64(cfg.elite), self._params,
            cfg.dt, sp.buf, sp.nbuf, sp.costs, sp.out_mean, sp.elite_idx, sp.elite_cost, sp.scratch)
        if n_used == 0:
            which = "nominal" if phase == PHASE_NOMINAL else "sliding-mode"
            raise ControllerError(
                f"{self.name}: all {cfg.samples} {which} rollouts have non-finite costs at "
                f"step {self._k} (sampling iteration {it}); the predicted state left the "
                f"model's domain (|theta| -> 90 deg?)"
            )
        sp.lam, sp.n_used = float(lam), int(n_used)
        return sp.out_mean.copy()


def _shift(U: np.ndarray) -> np.ndarray:
    """Warm start (Eqs. 20-21): drop the first column, repeat the last."""
    out = np.empty_like(U)
    out[:-1] = U[1:]
    out[-1] = U[-1]
    return out
