"""Shared pieces of the classic baselines (LQR, SMC, ISMC; method.md section 7).

* Validation of their configurations (:class:`BaselineConfig`, with
  :mod:`rmcmpc.validate`, the helper the sampling configurations use too: one
  clear ``ConfigError`` naming the field, the expected shape and the value)
  and the default gains LQR, SMC and ISMC have in common;
* the control-affine split ``x' = f(x) + g u`` of the rigid-body model and
  the wrapped state error x - x_c;
* the switching law of SMC and ISMC (:class:`SwitchingLaw`);
* the target sampler and :class:`RigidBodyBaseline`, the base class of the three,
  with the saturation of the command at the input bounds ``u_min``, ``u_max``
  (the box of MCMPC and RMCMPC; None: no bound).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from rmcmpc.interface import Controller, ControllerError, Target, check_measurement, zero_target
from rmcmpc.models import QuadrotorParams, rigid_body_rhs, wrap_angle
from rmcmpc.validate import (
    ConfigError,
    Matrix,
    Vector3,
    diag_matrix,
    finite_vector3,
    matrix,
    positive_float,
    positive_vector3,
)

SWITCHING_GAIN_DEFAULT: Vector3 = (60.0, 60.0, 60.0)
"""Default switching gain K [rad/s] of SMC and ISMC (dominates 0.05 N m, see the SMC's doc)."""

BOUNDARY_LAYER_DEFAULT: Vector3 = (2.4, 2.4, 2.4)
"""Default boundary-layer width phi_b [rad, units of s] of SMC and ISMC (K/phi_b = 25 rad/s)."""


class BaselineConfig:
    """Base of the baselines' frozen configuration dataclasses: validated on construction.

    Every configuration has ``dt`` [s] > 0 and ``params``; those with ``Q``
    and ``R`` have them checked as LQR weights (:func:`check_lqr_weights`),
    those with ``S_n`` have ``S_n``, ``K`` and ``phi_b`` checked as a switching
    law (:func:`check_switching`). The canonical values (floats, nested tuples)
    replace the given ones; a bad value raises ``ConfigError`` naming
    ``<ConfigClass>.<field>``.
    """

    def __post_init__(self) -> None:
        c: Any = self
        owner = type(self).__name__
        names = {f.name for f in dataclasses.fields(c)}
        values: dict[str, object] = {"dt": positive_float(f"{owner}.dt", c.dt, "s"),
                                     "params": check_params(owner, c.params)}
        if "Q" in names:
            values["Q"], values["R"] = check_lqr_weights(owner, c.Q, c.R)
        if "S_n" in names:
            values["S_n"], values["K"], values["phi_b"] = check_switching(
                owner, c.S_n, c.K, c.phi_b, c.params)
        values["u_min"], values["u_max"] = check_input_bounds(owner, c.u_min, c.u_max)
        for name, value in values.items():
            object.__setattr__(self, name, value)


class SwitchingConfig(BaselineConfig):
    """Base of the SMC's and the ISMC's configurations (fields ``S_n``, ``K``, ``phi_b``)."""

    def dominated_disturbance(self) -> np.ndarray:
        """Largest constant matched disturbance [N m] per axis that K dominates."""
        return dominated_disturbance(self.S_n, self.K, self.params)  # type: ignore[attr-defined]


def check_input_bounds(owner: str, u_min: object, u_max: object
                       ) -> tuple[Vector3 | None, Vector3 | None]:
    """u_min, u_max [N m]: each None (no bound) or a number or 3; u_min < u_max per axis."""
    lo = None if u_min is None else finite_vector3(f"{owner}.u_min", u_min, "N m")
    hi = None if u_max is None else finite_vector3(f"{owner}.u_max", u_max, "N m")
    if lo is not None and hi is not None:
        for axis, a, b in zip("xyz", lo, hi, strict=True):
            if not a < b:
                raise ConfigError(f"{owner}.u_min must be below u_max on every axis; on {axis} "
                                  f"u_min = {a:g} >= u_max = {b:g} N m")
    return lo, hi


def check_params(owner: str, params: object) -> QuadrotorParams:
    """The physical parameters must be a :class:`QuadrotorParams`."""
    if not isinstance(params, QuadrotorParams):
        raise ConfigError(f"{owner}.params must be a QuadrotorParams, got {type(params).__name__}")
    return params


def lqr_q_default() -> Matrix:
    """Q = Table 2's Q_n = diag(1e3, 1e3, 1e3, 1, 1, 1) [1/rad^2, s^2/rad^2]."""
    return diag_matrix([1e3, 1e3, 1e3, 1.0, 1.0, 1.0])


def lqr_r_default() -> Matrix:
    """R = 1.6e4 I3 [1/(N m)^2]: angle gain 0.25 N m/rad, 0.175 N m for 40 deg (module doc)."""
    return diag_matrix([1.6e4, 1.6e4, 1.6e4])


def check_lqr_weights(owner: str, Q: object, R: object) -> tuple[Matrix, Matrix]:
    """LQR weights: Q (6, 6) symmetric PSD, R (3, 3) symmetric PD, as nested tuples."""
    return (matrix(f"{owner}.Q", Q, (6, 6), definite="psd"),
            matrix(f"{owner}.R", R, (3, 3), definite="pd"))


def check_switching(owner: str, S_n: object, K: object, phi_b: object,
                    params: QuadrotorParams) -> tuple[Matrix, Vector3, Vector3]:
    """S_n (3, 6) with S_n g invertible, K (3,) [rad/s] > 0, phi_b (3,) [rad] > 0."""
    S = matrix(f"{owner}.S_n", S_n, (3, 6))
    check_sliding_matrix(owner, S, params)
    return (S, positive_vector3(f"{owner}.K", K, "rad/s"),
            positive_vector3(f"{owner}.phi_b", phi_b, "rad"))


def check_sliding_matrix(owner: str, S: Matrix, params: QuadrotorParams) -> None:
    """S_n g must be invertible (well conditioned) so that the switching term exists."""
    Sg = np.asarray(S) @ input_matrix(params)
    cond = np.linalg.cond(Sg)
    if not np.isfinite(cond) or cond > 1e8:
        raise ConfigError(
            f"{owner}.S_n gives a singular S_n g (condition number {cond:.3g}); its rate block "
            f"S_n[:, 3:] must be invertible, got {np.asarray(S).tolist()}"
        )


def input_matrix(params: QuadrotorParams) -> np.ndarray:
    """g of the rigid-body model, x' = f(x) + g u: [[0], [diag(1/J)]], shape (6, 3) [1/(kg m^2)].

    The moment enters the rate equations only, so g does not depend on x.
    """
    g = np.zeros((6, 3))
    g[3, 0] = 1.0 / params.J_xx
    g[4, 1] = 1.0 / params.J_yy
    g[5, 2] = 1.0 / params.J_zz
    return g


def drift(x: np.ndarray, params: QuadrotorParams) -> np.ndarray:
    """f(x) of the rigid-body model (its right-hand side at u = 0), shape (6,)."""
    return rigid_body_rhs(x, np.zeros(3), params)


def state_error(x: np.ndarray, x_c: np.ndarray) -> np.ndarray:
    """x - x_c on the six rigid-body states [rad, rad/s], angle errors wrapped to (-pi, pi].

    The baselines' error, state minus target; not :func:`cosim.indices.tracking_error`
    (target minus attitude, the indices' sign).
    """
    e = np.asarray(x, dtype=float) - np.asarray(x_c, dtype=float)
    e[:3] = wrap_angle(e[:3])
    return e


def sat(v: np.ndarray) -> np.ndarray:
    """Unit saturation, the boundary-layer replacement of sign()."""
    return np.clip(v, -1.0, 1.0)


def dominated_disturbance(S_n: Matrix, K: Vector3, params: QuadrotorParams) -> np.ndarray:
    """The constant matched disturbance moment [N m] per axis a switching gain K dominates.

    |(S_n g)^-1 K| on each axis: the switching term's largest moment. A
    disturbance d is dominated on an axis when |d_i| is below this value.
    """
    Sg = np.asarray(S_n) @ input_matrix(params)
    return np.abs(np.linalg.solve(Sg, np.asarray(K)))


class SwitchingLaw:
    """The pieces SMC and ISMC share: S_n, (S_n g)^-1 and the saturated switching term."""

    def __init__(self, S_n: Matrix, K: Vector3, phi_b: Vector3, params: QuadrotorParams) -> None:
        self.S = np.asarray(S_n, dtype=float)
        self.K = np.asarray(K, dtype=float)
        self.phi_b = np.asarray(phi_b, dtype=float)
        self.params = params
        self.g = input_matrix(params)
        self.Sg_inv = np.linalg.inv(self.S @ self.g)

    def surface_poles(self) -> np.ndarray:
        """Poles [rad/s] of the angle error on s = 0 (linearised at hover): eig(-S_rate^-1 S_angle).

        Table 2's S_n = [10 I3, 8 I3] gives -1.25 on every axis (time constant 0.8 s).
        """
        return np.linalg.eigvals(-np.linalg.solve(self.S[:, 3:], self.S[:, :3]))

    def switching(self, s: np.ndarray) -> np.ndarray:
        """u_sw = -(S_n g)^-1 K sat(s / phi_b) [N m], shape (3,)."""
        return -self.Sg_inv @ (self.K * sat(s / self.phi_b))

    def describe(self) -> dict[str, object]:
        """The law for ``describe()``: ``S_n``, ``K`` [rad/s], ``phi_b``, the surface poles
        [rad/s] and the dominated disturbance [N m]."""
        poles = self.surface_poles()
        dominated = dominated_disturbance(self.S, self.K, self.params)
        return {
            "S_n": to_jsonable(self.S),
            "K": to_jsonable(self.K),
            "phi_b": to_jsonable(self.phi_b),
            "surface_poles_re": to_jsonable(poles.real),
            "surface_poles_im": to_jsonable(poles.imag),
            "dominated_disturbance": to_jsonable(dominated),
        }


def describe_lqr(Q: Matrix, R: Matrix, K: np.ndarray, poles: np.ndarray,
                 gain: str = "K") -> dict[str, object]:
    """An LQR law for ``describe()``: the weights, the gain (under the key ``gain``,
    [N m per rad, rad/s]) and the closed-loop poles [rad/s]."""
    return {"Q": to_jsonable(Q), "R": to_jsonable(R), gain: to_jsonable(K),
            "poles_re": to_jsonable(poles.real), "poles_im": to_jsonable(poles.imag)}


class TargetSampler:
    """Reads a :data:`~rmcmpc.interface.Target` at t and t + dt, checking what it returns.

    ``at(t)`` returns ``(x_c(t), x_c'(t))`` with x_c' the forward difference
    ``(x_c(t + dt) - x_c(t)) / dt`` (angle differences wrapped): the change of
    the target over the coming hold interval, which is what a discrete
    equivalent control must compensate.
    """

    def __init__(self, target: Target, dt: float, owner: str) -> None:
        if not callable(target):
            raise ControllerError(
                f"{owner}: target must be callable (times -> (n, 6)), got {target!r}"
            )
        self._target = target
        self._dt = dt
        self._owner = owner

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Target [rad, rad/s] and its forward-difference derivative at time t [s], each (6,)."""
        times = np.array([t, t + self._dt])
        try:
            xc = np.asarray(self._target(times), dtype=float)
        except ControllerError:
            raise
        except Exception as exc:  # a user callable: report it in one line
            raise ControllerError(f"{self._owner}: target({times.tolist()}) failed: {exc}") from exc
        if xc.shape != (2, 6):
            raise ControllerError(
                f"{self._owner}: target(times of shape (2,)) must return shape (2, 6), "
                f"got {xc.shape}"
            )
        if not np.all(np.isfinite(xc)):
            raise ControllerError(
                f"{self._owner}: target at t = {t} s is not finite: {xc.tolist()}"
            )
        rate = state_error(xc[1], xc[0]) / self._dt
        return xc[0].copy(), rate


class RigidBodyBaseline(Controller):
    """What LQR, SMC and ISMC share: the six rigid-body states at ``config.dt``,
    the checked target sampler and the diagnostics of the last step."""

    #: The configuration dataclass of the subclass (its default when none is given).
    config_type: type = BaselineConfig

    def __init__(self, config: object | None = None) -> None:
        if config is None:
            config = self.config_type()
        if not isinstance(config, self.config_type):
            raise TypeError(f"{type(self).__name__} needs an {self.config_type.__name__}, "
                            f"got {type(config).__name__}")
        self.config: Any = config
        self._owner = type(self).__name__
        self._sampler = TargetSampler(zero_target, self.dt, self._owner)
        self._last: dict[str, np.ndarray] = {}
        c = self.config
        self._lo = np.full(3, -np.inf) if c.u_min is None else np.array(c.u_min)
        self._hi = np.full(3, np.inf) if c.u_max is None else np.array(c.u_max)
        self._bounded = c.u_min is not None or c.u_max is not None

    @property
    def n_measured(self) -> int:
        return 6

    @property
    def dt(self) -> float:
        return self.config.dt  # type: ignore[attr-defined]

    def reset(self, x0: np.ndarray, t0: float = 0.0, target: Target = zero_target) -> None:
        self._start(x0, t0, target)

    def _start(self, x0: np.ndarray, t0: float, target: Target) -> tuple[np.ndarray, np.ndarray]:
        """Common part of ``reset``: checks x0 and the target now (not at the first step).

        Returns the measured state (6,) and the target x_c(t0) (6,).
        """
        xm = check_measurement(x0, 6)
        self._sampler = TargetSampler(target, self.dt, self._owner)
        x_c, _ = self._sampler.at(t0)
        self._last = {}
        return xm, x_c

    def _saturate(self, u: np.ndarray) -> np.ndarray:
        """The command u (3,) [N m] clipped onto the box [u_min, u_max] (u without bounds)."""
        if not self._bounded:
            return u
        return np.minimum(np.maximum(u, self._lo), self._hi)

    def _measure(self, x: np.ndarray) -> np.ndarray:
        """The measured rigid-body state (6,), refused at the Euler singularity."""
        xm = check_measurement(x, 6)
        if abs(np.cos(xm[1])) < 1e-6:
            raise ControllerError(
                f"{self._owner}: theta = {xm[1]} rad is at the Euler singularity (90 deg)"
            )
        return xm

    def diagnostics(self) -> dict[str, float | np.ndarray]:
        return {k: v.copy() for k, v in self._last.items()}

    def describe(self) -> dict[str, object]:
        """``name``, ``dt`` [s] and ``params``; each baseline adds its gains."""
        return {**super().describe(), "dt": self.dt,
                "params": dataclasses.asdict(self.config.params)}  # type: ignore[attr-defined]


def to_jsonable(m: object) -> object:
    """Nested tuples / arrays to nested lists of floats, for ``describe()``."""
    return np.asarray(m, dtype=float).tolist()
