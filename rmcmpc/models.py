"""Prediction models of the controllers (method.md section 2), plain numpy.

These are the reference implementations: readable, vectorised over leading
axes, and the ground truth the compiled kernel is tested against.

* ``rigid_body_rhs``: 6 states ``(phi, theta, psi, wx, wy, wz)``, the input
  acts directly as the moment (tau = u, d = 0). The default model.
* ``lagged_rhs``: 9 states, the plant's model with its first-order actuator
  lag ``tau' = (u - tau) / Ta`` (d = 0).

One discrete step is classic RK4 over dt with the input held (Eq. 23).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class QuadrotorParams:
    """Physical parameters of the quadrotor (Table 2).

    J_xx, J_yy, J_zz: principal moments of inertia [kg m^2];
    T_a: actuator time constant [s]; mass [kg] and arm [m] are documented
    only (they do not enter the rotational dynamics).
    """

    J_xx: float = 0.010
    J_yy: float = 0.011
    J_zz: float = 0.015
    T_a: float = 0.02
    mass: float = 1.0
    arm: float = 0.3

    def __post_init__(self) -> None:
        for name in ("J_xx", "J_yy", "J_zz", "T_a", "mass", "arm"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ValueError(
                    f"QuadrotorParams.{name} must be a positive finite number, got {value!r}"
                )


MODELS = ("rigid6", "lagged9")
"""Names of the prediction models: ``rigid6`` (default) and ``lagged9``."""


def model_state_size(model: str) -> int:
    """Number of states of a prediction model (6 or 9)."""
    if model == "rigid6":
        return 6
    if model == "lagged9":
        return 9
    raise ValueError(f"unknown prediction model {model!r}; choose one of {MODELS}")


def _rigid_body_rates(x: np.ndarray, tau: np.ndarray, p: QuadrotorParams) -> np.ndarray:
    phi, theta = x[..., 0], x[..., 1]
    wx, wy, wz = x[..., 3], x[..., 4], x[..., 5]
    sphi, cphi = np.sin(phi), np.cos(phi)
    ctheta, ttheta = np.cos(theta), np.tan(theta)
    dx = np.empty(x.shape[:-1] + (6,), dtype=np.result_type(x, tau))
    dx[..., 0] = wx + wy * sphi * ttheta + wz * cphi * ttheta
    dx[..., 1] = wy * cphi - wz * sphi
    dx[..., 2] = (wy * sphi + wz * cphi) / ctheta
    dx[..., 3] = ((p.J_yy - p.J_zz) * wy * wz + tau[..., 0]) / p.J_xx
    dx[..., 4] = ((p.J_zz - p.J_xx) * wx * wz + tau[..., 1]) / p.J_yy
    dx[..., 5] = ((p.J_xx - p.J_yy) * wx * wy + tau[..., 2]) / p.J_zz
    return dx


def rigid_body_rhs(x: np.ndarray, u: np.ndarray, p: QuadrotorParams) -> np.ndarray:
    """Time derivative of the 6-state rigid-body model; x (..., 6), u (..., 3) [N m]."""
    return _rigid_body_rates(x, u, p)


def lagged_rhs(x: np.ndarray, u: np.ndarray, p: QuadrotorParams) -> np.ndarray:
    """Time derivative of the 9-state model with actuator lag; x (..., 9), u (..., 3) [N m]."""
    tau = x[..., 6:9]
    return np.concatenate([_rigid_body_rates(x, tau, p), (u - tau) / p.T_a], axis=-1)


def rhs(model: str, x: np.ndarray, u: np.ndarray, p: QuadrotorParams) -> np.ndarray:
    """Time derivative of the named prediction model."""
    if model == "rigid6":
        return rigid_body_rhs(x, u, p)
    if model == "lagged9":
        return lagged_rhs(x, u, p)
    raise ValueError(f"unknown prediction model {model!r}; choose one of {MODELS}")


def rk4_step(model: str, x: np.ndarray, u: np.ndarray, dt: float, p: QuadrotorParams) -> np.ndarray:
    """One classic RK4 step of length dt [s] with the input u held (Eq. 23)."""
    k1 = rhs(model, x, u, p)
    k2 = rhs(model, x + 0.5 * dt * k1, u, p)
    k3 = rhs(model, x + 0.5 * dt * k2, u, p)
    k4 = rhs(model, x + dt * k3, u, p)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles [rad] to (-pi, pi]."""
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)
