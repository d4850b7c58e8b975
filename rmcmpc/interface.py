"""The controller interface every controller of the project shares.

A co-simulation master drives any controller only through this interface:

* ``reset(x0, t0, target)`` once before a run,
* ``step(t, x)`` once per control step (time in s, measured state in, command out),
* ``diagnostics()`` after a step, for logging.

State vectors are ordered as the plant's outputs (method.md section 1):
``phi, theta, psi`` [rad], ``omega_x, omega_y, omega_z`` [rad/s] and, for
controllers that need them (``n_measured == 9``), the actual moments
``tau_x, tau_y, tau_z`` [N m]. Commands are moments ``tau_cmd`` [N m], shape (3,).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable

import numpy as np

#: A reference trajectory: times [s], shape (n,), to targets, shape (n, 6)
#: (angles [rad] then rates [rad/s]). Controllers call it with the times of
#: their horizon, so it must accept an array.
Target = Callable[[np.ndarray], np.ndarray]


def zero_target(t: np.ndarray) -> np.ndarray:
    """The all-zero target (hover), shape (len(t), 6)."""
    return np.zeros((np.size(t), 6))


class ControllerError(RuntimeError):
    """A controller cannot produce a valid command (bad measurement, all costs non-finite)."""


class Controller(ABC):
    """Base class of every controller (MCMPC, RMCMPC, LQR, SMC, ISMC)."""

    #: Short name used on the command line and in results, e.g. ``"rmcmpc"``.
    name: str = "controller"

    @property
    @abstractmethod
    def n_measured(self) -> int:
        """How many plant outputs, in the order above, ``step`` reads: 6 or 9."""

    @property
    @abstractmethod
    def dt(self) -> float:
        """Control (sampling) period [s]."""

    @abstractmethod
    def reset(self, x0: np.ndarray, t0: float = 0.0, target: Target = zero_target) -> None:
        """Start a new run from the measured state ``x0`` at time ``t0`` [s].

        Resets all internal memory (warm-start means, nominal state, integral
        surfaces) and re-seeds any random generator from the configured seed,
        so that two runs after ``reset`` with the same inputs are identical.
        """

    @abstractmethod
    def step(self, t: float, x: np.ndarray) -> np.ndarray:
        """One control step at time ``t`` [s] from the measured state ``x``
        (shape (n_measured,)); returns the commanded moment [N m], shape (3,).

        Raises :class:`ControllerError` for a non-finite measurement or when
        no valid command can be computed; never returns NaN.
        """

    @property
    def deadline(self) -> float | None:
        """The longest a step may take [s], or None (no deadline)."""
        return None

    def set_deadline(self, seconds: float | None) -> None:
        """Bound each later :meth:`step` to ``seconds`` [s] (None: no bound).

        A controller whose step costs far less than a control period needs nothing
        to meet it (the baselines); the sampling controllers sample what fits.
        """
        return None

    def diagnostics(self) -> dict[str, float | np.ndarray]:
        """Internal quantities of the last step, for logging (copies).

        Keys a master understands when present: ``u_n`` and ``u_s`` [N m],
        shape (3,) (RMCMPC's nominal and sliding-mode parts), ``x_n`` (the
        nominal state, shape (6,)), ``lambda_n``, ``lambda_s``, the elite
        costs ``elite_costs_n``, ``elite_costs_s``, and of a sampling controller's
        last step ``samples`` (evaluated, all passes and phases), ``iterations``
        (passes completed with all samples, the fewer of the two phases),
        ``passes`` (passes that moved the mean, on all or some samples),
        ``truncated`` and ``fallback`` (1.0 when a pass was cut short or skipped,
        and when the previous plan was kept).
        """
        return {}

    def describe(self) -> dict[str, object]:
        """JSON-serialisable configuration of this controller, for results."""
        return {"name": self.name}


def check_measurement(x: np.ndarray, n: int) -> np.ndarray:
    """Validate a measured state: shape (n,) or longer, all finite.

    Returns the first n entries as float64.
    """
    arr = np.asarray(x, dtype=np.float64).reshape(-1)
    if arr.size < n:
        raise ControllerError(f"measured state has {arr.size} entries, the controller needs {n}")
    arr = arr[:n]
    if not np.isfinite(arr).all():
        bad = [i for i in range(n) if not np.isfinite(arr[i])]
        raise ControllerError(f"measured state is not finite at index {bad}: {arr.tolist()}")
    return arr
