"""The 6-state rigid-body model as a python-control system, and its linearisation.

The baselines (LQR, SMC, ISMC; method.md section 7) are designed with
python-control: :func:`rigid_body_system` wraps
:func:`rmcmpc.models.rigid_body_rhs` (method.md section 2: inputs are the moments
``tau_x, tau_y, tau_z`` [N m], states ``phi, theta, psi`` [rad],
``omega_x, omega_y, omega_z`` [rad/s], all states are outputs) in a
``control.NonlinearIOSystem``, and :func:`linearize` linearises it with the
library's own ``linearize`` (numerical differentiation). At hover (x = 0,
u = 0) the result is a double integrator per axis,
``A = [[0, I3], [0, 0]]``, ``B = [[0], [diag(1/J)]]``.
"""

from __future__ import annotations

import control as ct
import numpy as np

from rmcmpc.models import QuadrotorParams, rigid_body_rhs

STATE_NAMES = ("phi", "theta", "psi", "omega_x", "omega_y", "omega_z")
"""State (and output) names of the rigid-body system, in the plant's order."""

INPUT_NAMES = ("tau_x", "tau_y", "tau_z")
"""Input names of the rigid-body system: the moments [N m]."""


def rigid_body_system(params: QuadrotorParams | None = None) -> ct.NonlinearIOSystem:
    """The rigid-body model of method.md section 2 (tau = u, d = 0) as a python-control system.

    ``params`` gives the inertias [kg m^2] (default: Table 2). The update
    function is :func:`rmcmpc.models.rigid_body_rhs`; the outputs are the six
    states (full-state measurement).
    """
    p = params if params is not None else QuadrotorParams()
    if not isinstance(p, QuadrotorParams):
        raise TypeError(f"params must be a QuadrotorParams, got {type(p).__name__}")

    def updfcn(t: float, x: np.ndarray, u: np.ndarray, _params: dict) -> np.ndarray:
        return rigid_body_rhs(np.asarray(x, dtype=float), np.asarray(u, dtype=float), p)

    def outfcn(t: float, x: np.ndarray, u: np.ndarray, _params: dict) -> np.ndarray:
        return np.asarray(x, dtype=float)

    return ct.nlsys(
        updfcn,
        outfcn,
        inputs=list(INPUT_NAMES),
        outputs=list(STATE_NAMES),
        states=list(STATE_NAMES),
        name="quadrotor_rigid_body",
    )


def linearize(
    params: QuadrotorParams | None = None,
    x_eq: np.ndarray | None = None,
    u_eq: np.ndarray | None = None,
) -> ct.StateSpace:
    """Linearise the rigid-body model with python-control at ``(x_eq, u_eq)``.

    Defaults to hover, x_eq = 0 (6,) [rad, rad/s] and u_eq = 0 (3,) [N m].
    Returns a continuous-time ``control.StateSpace`` with A (6, 6), B (6, 3),
    C = I6, D = 0. Raises ``ValueError`` for a wrongly shaped or non-finite
    operating point, or one at the Euler singularity |theta| = 90 deg.
    """
    x0 = np.zeros(6) if x_eq is None else np.asarray(x_eq, dtype=float)
    u0 = np.zeros(3) if u_eq is None else np.asarray(u_eq, dtype=float)
    if x0.shape != (6,) or not np.all(np.isfinite(x0)):
        raise ValueError(f"x_eq must be 6 finite numbers [rad, rad/s], got {x0.tolist()}")
    if u0.shape != (3,) or not np.all(np.isfinite(u0)):
        raise ValueError(f"u_eq must be 3 finite numbers [N m], got {u0.tolist()}")
    if abs(np.cos(x0[1])) < 1e-6:
        raise ValueError(f"x_eq has theta = {x0[1]!r} rad, the Euler singularity (90 deg)")
    return rigid_body_system(params).linearize(x0, u0)
