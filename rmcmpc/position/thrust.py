"""From a desired acceleration to collective thrust and attitude targets (docs/flying.md).

World frame z up, ZYX Euler angles (R = Rz(psi) Ry(theta) Rx(phi)), body z the thrust
axis. The outer loop asks for the acceleration a_des (3,) [m/s^2] in the world frame;
the thrust vector that gives it is f = M (a_des + g e3). This module

1. limits it: the vertical part a_z + g to [``lift_min``, ``lift_max``] (the vehicle never
   asks for less than ``lift_min`` g of lift nor more than its rotors give), then the
   horizontal part so that the tilt of f from the vertical is at most ``tilt_max``
   (the vertical part keeps priority: height is held first);
2. turns the direction z_d = f / |f| into roll and pitch targets for the commanded yaw
   psi_d: with v = Rz(-psi_d) z_d = (sin(theta) cos(phi), -sin(phi), cos(theta) cos(phi)),
   phi_d = asin(-v_y) and theta_d = atan2(v_x, v_z);
3. gives the collective thrust F = f . z_b, f projected onto the *measured* body z axis
   z_b = R e3 (the share of f the vehicle can produce in its present attitude; at the
   target attitude F = |f|), clipped to [0, F_max].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rmcmpc import validate as v

G = 9.81
"""Gravity [m/s^2], the full-vehicle plant's."""


def body_z(phi: float, theta: float, psi: float) -> np.ndarray:
    """The body z axis in the world frame, R e3 (3,), of ZYX Euler angles [rad]."""
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array([cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf])


@dataclass(frozen=True)
class ThrustMapping:
    """The thrust-vector mapping: ``mass`` M [kg], ``g`` [m/s^2], ``tilt_max`` [rad]
    (below pi/2), ``thrust_max`` F_max [N], ``lift_min`` and ``lift_max`` as fractions
    of g (the vertical acceleration a_z + g is kept within [lift_min g, lift_max g])."""

    mass: float = 1.0
    g: float = G
    tilt_max: float = math.radians(30.0)
    thrust_max: float = 20.0
    lift_min: float = 0.2
    lift_max: float = 1.8

    def __post_init__(self) -> None:
        for name, unit in (("mass", "kg"), ("g", "m/s^2"), ("tilt_max", "rad"),
                           ("thrust_max", "N"), ("lift_min", ""), ("lift_max", "")):
            object.__setattr__(self, name, v.positive_float(f"ThrustMapping.{name}",
                                                            getattr(self, name), unit))
        if self.tilt_max >= math.pi / 2:
            v.fail("ThrustMapping.tilt_max", "must be below pi/2 rad", self.tilt_max)
        if self.lift_min >= self.lift_max:
            v.fail("ThrustMapping.lift_min", "must be below lift_max", self.lift_min)

    def limit(self, a_des: np.ndarray) -> np.ndarray:
        """The thrust vector per mass a_des + g e3 (3,) [m/s^2] after the limits (item 1)."""
        a = np.asarray(a_des, dtype=float).reshape(3)
        if not np.isfinite(a).all():
            raise ValueError(f"desired acceleration is not finite: {a.tolist()}")
        up = min(max(a[2] + self.g, self.lift_min * self.g), self.lift_max * self.g)
        h = math.hypot(a[0], a[1])
        h_max = up * math.tan(self.tilt_max)
        scale = 1.0 if h <= h_max else h_max / h
        return np.array([a[0] * scale, a[1] * scale, up])

    def attitude(self, f_per_mass: np.ndarray, psi_d: float) -> tuple[float, float]:
        """(phi_d, theta_d) [rad] that point body z along ``f_per_mass`` (3,) at yaw psi_d."""
        z = np.asarray(f_per_mass, dtype=float) / float(np.linalg.norm(f_per_mass))
        c, s = math.cos(psi_d), math.sin(psi_d)
        vx, vy, vz = c * z[0] + s * z[1], -s * z[0] + c * z[1], z[2]
        return math.asin(max(-1.0, min(1.0, -vy))), math.atan2(vx, vz)

    def __call__(self, a_des: np.ndarray, psi_d: float,
                 euler: np.ndarray) -> tuple[float, float, float, np.ndarray]:
        """(F [N], phi_d, theta_d [rad], the limited a_des + g e3 (3,) [m/s^2]) for the
        desired acceleration ``a_des`` (3,), yaw target ``psi_d`` [rad] and the measured
        attitude ``euler`` (phi, theta, psi) [rad]."""
        f = self.limit(a_des)
        phi_d, theta_d = self.attitude(f, psi_d)
        F = self.mass * float(f @ body_z(*(float(e) for e in euler[:3])))
        return min(max(F, 0.0), self.thrust_max), phi_d, theta_d, f
