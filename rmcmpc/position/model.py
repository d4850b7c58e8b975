"""The linear translational prediction model of the outer loops (docs/flying.md).

Per world axis, the virtual input u [m/s^2] is the acceleration the outer loop asks of
the attitude loop. With ``lag`` = 0 the model is the double integrator p'' = u
(state (p, v)); with ``lag`` T > 0 the attitude loop is modelled as a first-order lag of
the acceleration, a' = (u - a) / T, p'' = a (state (p, v, a)). Wind and drag are not in
the model (the nominal model; a constant wind force w enters as w / M beside u, the
matching condition that RMCMPC's sliding phase relies on).

One step is the exact zero-order-hold discretisation over dt: z(k+1) = A z(k) + B u(k),
the same for the three axes. :class:`TranslationModel` also holds the prediction
matrices over a horizon of H steps: positions and velocities at steps 1..H are
F z(0) + G U, so a rollout of all samples is one matrix product.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm


def continuous(lag: float) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of one axis: (2, 2), (2, 1) for lag = 0, else (3, 3), (3, 1); lag in s."""
    if lag == 0.0:
        return np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
    return (np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0 / lag]]),
            np.array([[0.0], [0.0], [1.0 / lag]]))


def discretise(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold (A_d, B_d) of (A, B) over dt [s] (the matrix exponential)."""
    n, m = A.shape[0], B.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = expm(M * dt)
    return E[:n, :n], E[:n, n:]


class TranslationModel:
    """The per-axis model of ``lag`` [s] at period ``dt`` [s], with its prediction
    matrices over ``horizon`` steps."""

    def __init__(self, dt: float, lag: float, horizon: int) -> None:
        self.dt, self.lag, self.horizon = float(dt), float(lag), int(horizon)
        self.A_c, self.B_c = continuous(self.lag)
        self.A, self.B = discretise(self.A_c, self.B_c, self.dt)
        self.n = self.A.shape[0]
        H, n = self.horizon, self.n
        # rows i = 0..H-1: the state at step i + 1
        powers = np.empty((H + 1, n, n))  # A^0 .. A^H
        powers[0] = np.eye(n)
        for i in range(H):
            powers[i + 1] = self.A @ powers[i]
        F = powers[1:]
        AB = (powers[:H] @ self.B)[:, :, 0]  # A^k B, k = 0..H-1: (H, n)
        lag = np.arange(H)[:, None] - np.arange(H)[None, :]  # i - j
        G = np.where((lag >= 0)[:, :, None], AB[np.maximum(lag, 0)], 0.0)  # (H, H, n)
        self.F_p, self.F_v = F[:, 0, :], F[:, 1, :]  # (H, n)
        self.G_p, self.G_v = np.ascontiguousarray(G[:, :, 0]), np.ascontiguousarray(G[:, :, 1])

    def step(self, z: np.ndarray, u: np.ndarray) -> np.ndarray:
        """z(k+1) (n, 3) of z(k) (n, 3) (columns: the axes) and u (3,) [m/s^2]."""
        return self.A @ z + self.B @ np.asarray(u, dtype=float).reshape(1, 3)

    def predict(self, z: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions and velocities at steps 1..H from z (n, 3) with inputs U (H, 3) or,
        for P samples at once, (H, P, 3): two arrays of U's shape [m, m/s]. One matrix
        product per sample (numpy's stacked matmul, a small product each: a BLAS call on the
        whole (H, P 3) matrix is threaded and, next to other work, many times slower)."""
        if U.ndim == 2:
            return self.F_p @ z + self.G_p @ U, self.F_v @ z + self.G_v @ U
        Ut = U.transpose(1, 0, 2)  # (P, H, 3), a view
        p = (self.G_p @ Ut).transpose(1, 0, 2) + (self.F_p @ z)[:, None, :]
        v = (self.G_v @ Ut).transpose(1, 0, 2) + (self.F_v @ z)[:, None, :]
        return p, v
