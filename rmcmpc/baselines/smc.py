"""Conventional sliding-mode controller (method.md section 7) with a boundary layer.

Surface, on the wrapped tracking error e = x - x_c (six rigid-body states):

    s = S_n e,                   S_n = [10 I3, 8 I3] (Table 2),  s in rad

Control, from the control-affine rigid-body model x' = f(x) + g u
(g = [[0], [diag(1/J)]], :mod:`rmcmpc.baselines.common`):

    u_eq = -(S_n g)^-1 S_n (f(x) - x_c')          equivalent control (s' = 0)
    u_sw = -(S_n g)^-1 K sat(s / phi_b)           switching term, boundary layer phi_b
    u    = u_eq + u_sw

With this u the model gives s' = -K sat(s / phi_b) + S_n g d, so the switching
gain K [rad/s] must exceed |S_n g d| = 8 |d_i| / J_i on every axis.

x_c' (the target's derivative) is taken as the forward difference of the
``Target`` callable over one control step, (x_c(t + dt) - x_c(t)) / dt: the
change of the surface over the coming hold interval. The paper writes the
target rates as zero (method.md section 5), so x_c' has non-zero angle components only
for the moving target; on s = 0 the angles then follow the target through the
first-order lag e_angle' = -1.25 e_angle that S_n imposes (time constant 0.8 s).

Default gains and why:

* K = 60 rad/s on every axis dominates the disturbance bound 0.05 N m of
  Table 2 through S_n g: 8 * 0.05 / J = 40, 36.4, 26.7 rad/s for the x, y, z
  axes, margins 1.50, 1.65, 2.25. In moments the switching term reaches at
  most (S_n g)^-1 K = J K / 8 = 0.075, 0.0825, 0.1125 N m
  (:meth:`SMCConfig.dominated_disturbance`).
* phi_b = 2.4 (rad, in units of s) on every axis. Inside the layer the
  switching term is linear and s' = -(K / phi_b) s: phi_b sets that
  bandwidth, a = K / phi_b = 25 rad/s. The plant's actuator lag T_a = 0.02 s
  (unmodelled here) closes that loop as T_a s^2 + s + a, damping
  1 / (2 sqrt(T_a a)) = 0.71 at a = 25 rad/s; a thinner layer (larger a)
  trades steadier rejection for ringing, and a -> infinity (sign) chatters at
  the actuator. A constant d = 0.05 N m is held inside the layer at
  |s| = phi_b * 8 d / (J K) = 1.6 (x axis), a steady angle error of
  s / 10 = 0.16 rad; the SMC's steady error under a constant disturbance is
  thus set by the layer, not removed (the ISMC's integral surface does that).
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
    drift,
    state_error,
)
from rmcmpc.config import sliding_matrix_default
from rmcmpc.models import QuadrotorParams

SWITCHING_MARGIN = 1.5
"""Margin of the design rule: K = 1.5 x the largest axis requirement |S_n g| d (Table 2: 60)."""


def auto_switching_gain(S_n: Matrix, B: np.ndarray, bound: float,
                        margin: float = SWITCHING_MARGIN) -> Vector3:
    """The design rule's switching gain K [rad/s], the same on every axis.

    ``B`` (6, 3): the input matrix of the linearised rigid-body model
    [1/(kg m^2)]; ``bound`` [N m]: the matched disturbance per axis to
    dominate. A disturbance d with |d_j| <= bound enters s' as S_n B d, at
    most ``r_i = bound * sum_j |(S_n B)_ij|`` on axis i; K = ``margin`` x
    max_i r_i, rounded to 6 significant digits (Table 2's vehicle, 0.05 N m
    and margin 1.5 give exactly 60 rad/s: r = 40, 36.4, 26.7).
    """
    need = bound * np.abs(np.asarray(S_n, dtype=float) @ np.asarray(B, dtype=float)).sum(axis=1)
    k = float(f"{margin * float(np.max(need)):.6g}")
    if not k > 0:
        raise ValueError(f"the switching-gain rule gives K = {k} rad/s (disturbance bound "
                         f"{bound} N m); give switching_gain explicitly")
    return (k, k, k)


def auto_boundary_layer(K: Vector3, T_a: float) -> Vector3:
    """The design rule's boundary layer phi_b = 2 K T_a per axis [rad, units of s].

    Inside the layer s' = -(K / phi_b) s; with the actuator lag T_a [s] that
    loop is T_a s^2 + s + a, a = K / phi_b, damped at 1 / sqrt(2) for
    a = 1 / (2 T_a). Rounded to 6 significant digits (Table 2: 2.4).
    """
    return tuple(float(f"{2.0 * k * T_a:.6g}") for k in K)  # type: ignore[return-value]


@dataclass(frozen=True)
class SMCConfig(SwitchingConfig):
    """Configuration of the conventional SMC (validated, immutable).

    dt: control period [s] (0.002); params: model inertias; S_n (3x6): the
    sliding matrix, its rate block must be invertible; K (3,) [rad/s]: the
    switching gain, positive; phi_b (3,) [rad, units of s]: boundary-layer
    widths, positive. A scalar K or phi_b applies to all three axes. u_min, u_max
    (3,) [N m]: the input box the command saturates at (None: no bound).
    Defaults and their reasoning: module docstring.
    """

    dt: float = 0.002
    params: QuadrotorParams = field(default_factory=QuadrotorParams)
    S_n: Matrix = field(default_factory=sliding_matrix_default)
    K: Vector3 = SWITCHING_GAIN_DEFAULT
    phi_b: Vector3 = BOUNDARY_LAYER_DEFAULT
    u_min: Vector3 | None = None
    u_max: Vector3 | None = None


class SMC(RigidBodyBaseline):
    """Conventional SMC with boundary layer: u = u_eq + u_sw (module docstring)."""

    name = "smc"
    config_type = SMCConfig

    def __init__(self, config: SMCConfig | None = None) -> None:
        super().__init__(config)
        c = self.config
        self.law = SwitchingLaw(c.S_n, c.K, c.phi_b, c.params)

    def step(self, t: float, x: np.ndarray) -> np.ndarray:
        xm = self._measure(x)
        x_c, x_c_dot = self._sampler.at(t)
        s = self.law.S @ state_error(xm, x_c)
        u_eq = -self.law.Sg_inv @ (self.law.S @ (drift(xm, self.config.params) - x_c_dot))
        u_sw = self.law.switching(s)
        u = self._saturate(u_eq + u_sw)
        # u_n / u_s: the master logs these keys as the two parts of the command
        self._last = {"s": s, "u_eq": u_eq, "u_sw": u_sw, "u_n": u_eq, "u_s": u_sw}
        return u

    def diagnostics(self) -> dict[str, float | np.ndarray]:
        """``s`` (3,) [rad]; ``u_eq`` and ``u_sw`` [N m], also as ``u_n`` and ``u_s``."""
        return super().diagnostics()

    def describe(self) -> dict[str, object]:
        return {**super().describe(), **self.law.describe()}
