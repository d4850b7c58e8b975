"""Integral sliding-mode controller (method.md section 7, the paper's Eqs. 5-9).

    u   = u_n + u_s
    u_n = -K_lqr e                   the LQR law (:mod:`rmcmpc.baselines.lqr`), e = x - x_c wrapped
    s   = S_n e - z                  integral sliding surface, S_n = [10 I3, 8 I3]
    z'  = S_n (f(x) + g u_n - x_c'), z(0) = S_n e(0)   so s(0) = 0
    u_s = -(S_n g)^-1 K sat(s / phi_b)

s measures how far the measured motion has departed from what the model
predicts under u_n alone, so s stays 0 without disturbance (u_s = 0, the
LQR response) and u_s cancels a matched disturbance from the first step on.

Discrete integration of z (once per control step, dt): with the measured x_k
and the nominal input u_n(k) held over the step,

    z_{k+1} = z_k + S_n [(RK4(x_k, u_n(k), dt) - x_k) - (x_c(t_k + dt) - x_c(t_k))]

(RK4 of the rigid-body model, Eq. 23; the target term is exact for the target
sampled at the control instants, angle differences wrapped). Then
s_{k+1} - s_k = S_n (x_{k+1} - RK4(x_k, u_n(k), dt)) exactly: the one-step
prediction error of the nominal model, which u_s drives back to zero.

Default gains and why:

Q, R: those of the LQR baseline (:mod:`rmcmpc.baselines.lqr`; poles at
-3.56 +- 3.51j, -3.39 +- 3.35j, -2.90 +- 2.87j rad/s, zeta 0.71), so that
ISMC = LQR + disturbance rejection and the two are directly comparable.
K = 60 rad/s and phi_b = 2.4 (as in :mod:`rmcmpc.baselines.smc`): K dominates the
disturbance bound 0.05 N m through S_n g (8 d / J = 40, 36.4, 26.7 rad/s,
margins 1.50, 1.65, 2.25), and K / phi_b = 25 rad/s is the bandwidth of the
s-loop inside the layer, which with the plant's 0.02 s actuator lag is
damped at 0.71. Inside the layer u_s acts as an integral action on the
disturbance: a constant matched disturbance is cancelled with zero steady
angle error (z keeps integrating while u_n != 0).

Saturation and anti-windup
--------------------------
With an input box (u_min, u_max) the command u_a = clip(u_n + u_s) is what the
actuator takes. Integrated under u_n, z would then follow a nominal motion the
saturated vehicle cannot make: s would grow by the shortfall S_n g (u_n + u_s -
u_a) dt every saturated step, u_s with it, and after saturation the stored s
would push the vehicle past the target (windup). The rule is conditional
integration of the nominal share: z integrates the nominal model under the part
of the applied command that the nominal law got, u_a - u_s,

    z_{k+1} = z_k + S_n [(RK4(x_k, u_a - u_s, dt) - x_k) - (x_c(t_k + dt) - x_c(t_k))]

which is u_n on every step the box does not clip (the paper's ISMC, to the bit)
and the clipped remainder on a saturated step, so s keeps measuring the
disturbance and the model error, not the saturated actuator's shortfall.

Commands: u_s also compensates what the nominal model leaves out, including
the plant's actuator lag, so the ISMC's peak |u| exceeds the LQR's: measured
on the plant FMU (30 s), 0.214 N m on x in condition 1 (no disturbance; the
LQR alone: 0.175) and 0.246 N m in condition 2 (0.05 N m of it cancels the
disturbance).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rmcmpc.baselines.common import (
    BOUNDARY_LAYER_DEFAULT,
    SWITCHING_GAIN_DEFAULT,
    Matrix,
    RigidBodyBaseline,
    SwitchingConfig,
    SwitchingLaw,
    Vector3,
    describe_lqr,
    lqr_q_default,
    lqr_r_default,
    state_error,
)
from rmcmpc.baselines.lqr import design_lqr
from rmcmpc.config import sliding_matrix_default
from rmcmpc.interface import ControllerError, Target, zero_target
from rmcmpc.models import QuadrotorParams, rk4_step


@dataclass(frozen=True)
class ISMCConfig(SwitchingConfig):
    """Configuration of the ISMC (validated, immutable).

    dt: control period [s] (0.002); params: model inertias; Q (6x6, PSD),
    R (3x3, PD): weights of the nominal LQR law; S_n (3x6): sliding matrix
    (invertible rate block); K (3,) [rad/s] > 0: switching gain; phi_b (3,)
    [rad, units of s] > 0: boundary layer; u_min, u_max (3,) [N m]: the input box
    the command saturates at (None: no bound; anti-windup: module docstring).
    Defaults: module docstring.
    """

    dt: float = 0.002
    params: QuadrotorParams = field(default_factory=QuadrotorParams)
    Q: Matrix = field(default_factory=lqr_q_default)
    R: Matrix = field(default_factory=lqr_r_default)
    S_n: Matrix = field(default_factory=sliding_matrix_default)
    K: Vector3 = SWITCHING_GAIN_DEFAULT
    phi_b: Vector3 = BOUNDARY_LAYER_DEFAULT
    u_min: Vector3 | None = None
    u_max: Vector3 | None = None


class ISMC(RigidBodyBaseline):
    """Integral SMC around the LQR law: u = u_n + u_s (module docstring)."""

    name = "ismc"
    config_type = ISMCConfig

    def __init__(self, config: ISMCConfig | None = None) -> None:
        super().__init__(config)
        c = self.config
        self.K_lqr, self.poles = design_lqr(c.Q, c.R, c.params, "ISMCConfig")
        self.law = SwitchingLaw(c.S_n, c.K, c.phi_b, c.params)
        self._z: np.ndarray | None = None

    def reset(self, x0: np.ndarray, t0: float = 0.0, target: Target = zero_target) -> None:
        xm, x_c = self._start(x0, t0, target)
        self._z = self.law.S @ state_error(xm, x_c)  # z(0) = S_n e(0): s(0) = 0

    def step(self, t: float, x: np.ndarray) -> np.ndarray:
        if self._z is None:
            raise ControllerError("ISMC.step called before reset(x0, t0, target)")
        xm = self._measure(x)
        c = self.config
        x_c, x_c_rate = self._sampler.at(t)
        e = state_error(xm, x_c)
        s = self.law.S @ e - self._z
        u_n = -self.K_lqr @ e
        u_s = self.law.switching(s)
        u = self._saturate(u_n + u_s)
        # z over the coming step: nominal model increment under the nominal share of the
        # applied command (u_n unless the box clips it: anti-windup), minus the target's.
        u_nom = u_n if not self._bounded else np.where(u == u_n + u_s, u_n, u - u_s)
        x_pred = rk4_step("rigid6", xm, u_nom, c.dt, c.params)
        z_next = self._z + self.law.S @ ((x_pred - xm) - x_c_rate * c.dt)
        if not np.all(np.isfinite(z_next)):
            raise ControllerError(f"ISMC: integral surface became non-finite at t = {t} s")
        self._last = {"u_n": u_n, "u_s": u_s, "s": s, "z": self._z.copy()}
        self._z = z_next
        return u

    def diagnostics(self) -> dict[str, float | np.ndarray]:
        """``u_n`` (LQR part) and ``u_s`` (switching part) [N m], ``s`` and ``z`` (3,) [rad]."""
        return super().diagnostics()

    def describe(self) -> dict[str, object]:
        c = self.config
        return {**super().describe(),
                **describe_lqr(c.Q, c.R, self.K_lqr, self.poles, gain="K_lqr"),
                **self.law.describe()}
