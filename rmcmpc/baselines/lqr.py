"""LQR baseline (method.md section 7): state feedback on the model linearised at hover.

Design: :func:`rmcmpc.baselines.linearize.linearize` (python-control's linearisation of
the rigid-body ``NonlinearIOSystem``) at x = 0, u = 0, then ``control.lqr``
with the weights Q (6x6) and R (3x3). Law, tracking the target:

    u = -K (x - x_c)        (angle errors wrapped; the target rates are zero, method.md section 5)

Default weights and why:

Q = diag(1e3, 1e3, 1e3, 1, 1, 1) is Table 2's Q_n. Table 2's R_n = 1e3 I3 is
*not* kept: with it the angle gain is sqrt(q/r) = 1 N m/rad, so the 40 deg
initial roll error of conditions 1-4 asks for 0.70 N m, 3.5 times the ~0.2
N m the paper's figures show. R = 1.6e4 I3 gives the angle gain
sqrt(1e3 / 1.6e4) = 0.25 N m/rad on every axis: 0.175 N m for 40 deg
(below 0.2 N m), 0.131 N m for 30 deg. Per axis the hover model is a double
integrator J e'' = u, for which LQR gives K = [sqrt(q/r), sqrt(2 J sqrt(q/r) +
q_w/r)] and damping zeta^2 = 1/2 + q_w / (4 r J sqrt(q/r)) >= 1/2; with these
weights (computed by the library, see :func:`design_lqr`):

    axis   K_angle [N m/rad]  K_rate [N m s/rad]  poles [rad/s]            w_n    zeta
    x      0.2500             0.07115             -3.558 +- 3.513j          5.000  0.712
    y      0.2500             0.07458             -3.390 +- 3.352j          4.767  0.711
    z      0.2500             0.08696             -2.899 +- 2.875j          4.082  0.710

(about 4 % overshoot, 2 % settling in 1.1-1.4 s). A constant matched disturbance
d = 0.05 N m leaves the steady angle error d / 0.25 = 0.20 rad (11.5 deg):
LQR has no integral action, which is what the ISMC adds.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control as ct
import numpy as np

from rmcmpc.baselines.common import (
    BaselineConfig,
    Matrix,
    RigidBodyBaseline,
    Vector3,
    check_lqr_weights,
    describe_lqr,
    lqr_q_default,
    lqr_r_default,
    state_error,
)
from rmcmpc.baselines.linearize import linearize
from rmcmpc.interface import check_measurement
from rmcmpc.models import QuadrotorParams


@dataclass(frozen=True)
class LQRConfig(BaselineConfig):
    """Configuration of the LQR baseline (validated, immutable).

    dt: control period [s] (Table 2: 0.002); params: the model's inertias;
    Q (6x6, symmetric PSD) and R (3x3, symmetric PD): LQR weights on
    (angle errors [rad], rate errors [rad/s]) and on the moment [N m].
    u_min, u_max (3,) [N m]: the input box the command saturates at (None: no bound).
    Defaults and their reasoning: see the module docstring.
    """

    dt: float = 0.002
    params: QuadrotorParams = field(default_factory=QuadrotorParams)
    Q: Matrix = field(default_factory=lqr_q_default)
    R: Matrix = field(default_factory=lqr_r_default)
    u_min: Vector3 | None = None
    u_max: Vector3 | None = None


def design_lqr(
    Q: object, R: object, params: QuadrotorParams | None = None, owner: str = "LQR"
) -> tuple[np.ndarray, np.ndarray]:
    """LQR gain on the hover linearisation: returns (K (3, 6) [N m per rad, rad/s], poles (6,)).

    Uses python-control: ``linearize`` of the rigid-body system at hover, then
    ``control.lqr(A, B, Q, R)``. The poles are the eigenvalues of A - B K
    [rad/s], as the library returns them. Raises ``ValueError`` for bad
    weights or when the Riccati equation has no stabilising solution.
    """
    q, r = check_lqr_weights(owner, Q, R)
    sys = linearize(params)
    try:
        K, _S, E = ct.lqr(sys.A, sys.B, np.asarray(q), np.asarray(r))
    except Exception as exc:  # slycot/scipy errors are not user-readable
        raise ValueError(f"{owner}: LQR design failed for Q={q}, R={r}: {exc}") from exc
    K = np.asarray(K, dtype=float)
    E = np.asarray(E)
    if not np.all(np.isfinite(K)) or np.max(E.real) >= 0:
        raise ValueError(f"{owner}: LQR design gives no stabilising gain (poles {E.tolist()})")
    return K, E


class LQR(RigidBodyBaseline):
    """LQR attitude controller: u = -K (x - x_c), K from :func:`design_lqr`."""

    name = "lqr"
    config_type = LQRConfig

    def __init__(self, config: LQRConfig | None = None) -> None:
        super().__init__(config)
        self.K, self.poles = design_lqr(
            self.config.Q, self.config.R, self.config.params, "LQRConfig"
        )

    def step(self, t: float, x: np.ndarray) -> np.ndarray:
        xm = check_measurement(x, 6)  # u = -K e has no singularity of its own
        x_c, _ = self._sampler.at(t)
        e = state_error(xm, x_c)
        u = self._saturate(-self.K @ e)
        self._last = {"e": e}
        return u

    def diagnostics(self) -> dict[str, float | np.ndarray]:
        """``e``: the wrapped tracking error x - x_c of the last step, (6,) [rad, rad/s]."""
        return super().diagnostics()

    def describe(self) -> dict[str, object]:
        return {**super().describe(), **describe_lqr(self.config.Q, self.config.R, self.K,
                                                     self.poles)}
