"""Plain numpy reference of one MCMPC / RMCMPC control step (method.md sections 3-4).

Start here to follow the algorithms in code: this module is the readable
version, in the paper's order and with its equation numbers, that
``docs/method.md`` (sections 3 and 4) describes step by step; the compiled
controllers (:mod:`rmcmpc.mcmpc`, :mod:`rmcmpc.rmcmpc`, :mod:`rmcmpc.kernel`)
compute the same thing fast, and the tests hold them to it.

* :func:`shift`: the warm start of the means (Eqs. 20-21; zero means at
  k = 0, Eq. 22, in the classes' constructors);
* :func:`rollout_costs`: RK4 rollouts (Eq. 23) and the costs (Eqs. 24, 27);
* :func:`select`: elite, lambda and weighted mean (Eqs. 25-26, 32);
* :func:`nominal_phase`: MCMPC's U_n* (section 3), :func:`sliding_phase`:
  RMCMPC's U_s* (Eqs. 28-29, 32);
* :class:`ReferenceMCMPC`, :class:`ReferenceRMCMPC`: one control step each,
  with the nominal state (Eq. 31), its prediction (Eq. 30) and u = u_n* + u_s*
  (Eq. 33).

Constraints (docs/constraints.md) as the compiled controllers apply them: each
sample's applied input clipped onto the box before its rollout
(:func:`clip_inputs`), the state-bound penalty in every stage (:func:`state_penalty`),
each pass's U* projected so that base + U* is in the box, and the command clamped.

Written for reading, not speed, straight from the equations, with
:mod:`rmcmpc.models` for the dynamics. It takes the noise as input (e.g. from
``controller.noise(step, iteration, phase)``), so the compiled controllers can
be compared with it draw for draw.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rmcmpc.config import MCMPCConfig, RMCMPCConfig
from rmcmpc.models import rk4_step, wrap_angle


@dataclass
class PhaseResult:
    """Outcome of one sampling pass: U* (H, 3), all costs (P,), elite indices and costs, lambda."""

    U: np.ndarray
    costs: np.ndarray
    elite_idx: np.ndarray
    elite_costs: np.ndarray
    lam: float


def rollout_costs(cfg: MCMPCConfig, x0: np.ndarray, U_applied: np.ndarray, U_cost: np.ndarray,
                  R: np.ndarray, stage_error) -> np.ndarray:
    """J^p = sum_{i=0}^{H-1} stage_error(i, x^p(k+i)) + u^pT R u^p, x^p(k) = x0 (Eqs. 24/27).

    U_applied (P, H, 3): the input the model is driven with; U_cost (P, H, 3):
    the input the R term penalises; stage_error(i, X) -> (P,) the state term.
    """
    P, H, _ = U_applied.shape
    X = np.tile(np.asarray(x0, dtype=float), (P, 1))
    J = np.zeros(P)
    for i in range(H):
        J += stage_error(i, X) + np.einsum("pa,ab,pb->p", U_cost[:, i], R, U_cost[:, i])
        X = rk4_step(cfg.model, X, U_applied[:, i], cfg.dt, cfg.params)
    return J


def clip_inputs(cfg: MCMPCConfig, base: np.ndarray, U: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """(U_applied, U_cost): base + U clipped onto the box [u_min, u_max], and U's part of it,
    U + (U_applied - (base + U)) (U itself where nothing is clipped)."""
    lo, hi = cfg.input_bounds()
    W = base + U
    Ua = np.minimum(np.maximum(W, lo), hi)
    return Ua, U + (Ua - W)


def project(cfg: MCMPCConfig, base: np.ndarray, U: np.ndarray) -> np.ndarray:
    """U* moved so that base + U* lies in the box (U* itself without input bounds)."""
    if not cfg.has_input_bounds:
        return U
    lo, hi = cfg.input_bounds()
    return np.minimum(np.maximum(base + U, lo), hi) - base


def state_penalty(cfg: MCMPCConfig, X: np.ndarray) -> np.ndarray:
    """penalty x sum_j max(0, |x_j| - x_max_j)^2 over phi, theta and the rates, (P,)."""
    smax, pen = cfg.state_bounds()
    j = [0, 1, 3, 4, 5]
    excess = np.maximum(np.abs(X[:, j]) - smax[j], 0.0)
    return pen * np.sum(excess**2, axis=1)


def clamp(cfg: MCMPCConfig, u: np.ndarray) -> np.ndarray:
    """The command u onto the input box."""
    lo, hi = cfg.input_bounds()
    return np.minimum(np.maximum(u, lo), hi)


def select(costs: np.ndarray, U: np.ndarray, elite: int) -> PhaseResult:
    """Elite P*, lambda = sum of elite costs (Eq. 26), weights, U* (Eq. 25/32)."""
    J = np.where(np.isfinite(costs), costs, np.inf)
    order = np.argsort(J, kind="stable")[:elite]
    order = order[np.isfinite(J[order])]
    if order.size == 0:
        raise ValueError("all costs are non-finite")
    Je = J[order]
    lam = float(np.sum(Je))
    w = np.exp(-(Je - Je.min()) / lam) if lam > 0 else np.ones_like(Je)
    Ustar = np.einsum("p,pha->ha", w, U[order]) / np.sum(w)
    return PhaseResult(Ustar, costs, order, Je, lam)


def shift(U: np.ndarray) -> np.ndarray:
    """Drop the first column, repeat the last (Eqs. 20-21)."""
    return np.concatenate([U[1:], U[-1:]], axis=0)


def nominal_phase(cfg: MCMPCConfig, mean: np.ndarray, x: np.ndarray, ref: np.ndarray,
                  noises: list[np.ndarray]) -> PhaseResult:
    """MCMPC's U_n* from measured x with I = len(noises) sampling passes."""
    Q = np.array(cfg.Q_n)

    def stage(i: int, X: np.ndarray) -> np.ndarray:
        e = X[:, :6] - ref[i]
        e[:, :3] = wrap_angle(e[:, :3])
        return np.einsum("pa,ab,pb->p", e, Q, e) + state_penalty(cfg, X)

    res = None
    m = mean
    zero = np.zeros_like(mean)
    for eps in noises:
        U = m[None] + cfg.sigma * eps
        Ua, Uc = clip_inputs(cfg, zero, U)
        res = select(rollout_costs(cfg, x, Ua, Uc, np.array(cfg.R_n), stage), U, cfg.elite)
        res.U = project(cfg, zero, res.U)
        m = res.U
    assert res is not None
    return res


def sliding_phase(cfg: RMCMPCConfig, mean_s: np.ndarray, U_n: np.ndarray, x: np.ndarray,
                  x_nom: np.ndarray, noises: list[np.ndarray]) -> PhaseResult:
    """RMCMPC's U_s* from measured x, nominal input U_n* and nominal prediction x_nom (H, 6)."""
    S = np.array(cfg.S_n)
    Qs = np.array(cfg.Q_s)

    def stage(i: int, X: np.ndarray) -> np.ndarray:
        s = (X[:, :6] - x_nom[i]) @ S.T  # Eq. 28
        return np.einsum("pa,ab,pb->p", s, Qs, s) + state_penalty(cfg, X)

    res = None
    m = mean_s
    for eps in noises:
        Us = m[None] + cfg.sigma * eps
        Ua, Uc = clip_inputs(cfg, U_n[None], Us)  # u_n* + u_s within the box
        J = rollout_costs(cfg, x, Ua, Uc, np.array(cfg.R_s), stage)
        res = select(J, Us, cfg.elite)
        res.U = project(cfg, U_n, res.U)
        m = res.U
    assert res is not None
    return res


@dataclass
class ReferenceMCMPC:
    """Step-by-step numpy MCMPC; ``step(ref, x, noises) -> u`` with ref (H, 6)."""

    cfg: MCMPCConfig
    mean_n: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.mean_n = np.zeros((self.cfg.horizon, 3))

    def step(self, ref: np.ndarray, x: np.ndarray, noises_n: list[np.ndarray]) -> np.ndarray:
        res = nominal_phase(self.cfg, self.mean_n, x, ref, noises_n)
        self.last_n = res
        self.mean_n = shift(res.U)
        return clamp(self.cfg, res.U[0].copy())


@dataclass
class ReferenceRMCMPC:
    """Step-by-step numpy RMCMPC; ``step(ref, x, noises_n, noises_s) -> u``."""

    cfg: RMCMPCConfig
    x0: np.ndarray

    def __post_init__(self) -> None:
        H = self.cfg.horizon
        self.mean_n = np.zeros((H, 3))
        self.mean_s = np.zeros((H, 3))
        self.x_n = np.array(self.x0, dtype=float)  # x_n(0) = x(0)
        self.u_n_prev: np.ndarray | None = None

    def step(self, ref: np.ndarray, x: np.ndarray, noises_n: list[np.ndarray],
             noises_s: list[np.ndarray]) -> np.ndarray:
        cfg = self.cfg
        res_n = nominal_phase(cfg, self.mean_n, x, ref, noises_n)
        if self.u_n_prev is not None:  # Eq. 31, never reset to the measurement
            self.x_n = rk4_step(cfg.model, self.x_n, self.u_n_prev, cfg.dt, cfg.params)
        pred = [self.x_n]
        for i in range(cfg.horizon - 1):  # Eq. 30
            pred.append(rk4_step(cfg.model, pred[-1], res_n.U[i], cfg.dt, cfg.params))
        x_nom = np.array(pred)[:, :6]
        res_s = sliding_phase(cfg, self.mean_s, res_n.U, x, x_nom, noises_s)
        self.last_n, self.last_s = res_n, res_s
        self.u_n_prev = res_n.U[0].copy()
        self.mean_n = shift(res_n.U)
        self.mean_s = shift(res_s.U)
        return clamp(cfg, res_n.U[0] + res_s.U[0])
