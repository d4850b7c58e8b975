"""The one place where numbers the user gives are parsed and bounded: command-line flags,
plant and controller maps, controller files and campaign files.

Every number is bounded to what the code can represent, and so is every quantity derived
from them: the control steps of a run (duration / dt), the communication steps per
control period (dt / step), the timeouts, the counts. A value out of bounds raises
:class:`LimitError` (a ValueError), one line naming the key, the limit and the value
(shortened when it is hundreds of digits long).

The primitives (:func:`real`, :func:`integer`) live in :mod:`rmcmpc.validate`, which the
controllers' own configurations use too; this module re-exports them with the bounds of
the co-simulation.
"""

from __future__ import annotations

import math

from rmcmpc.validate import INT_LIMIT, ConfigError, shown, to_float

MAX_CONTROL_STEPS = 10**12
"""Control steps of one run (duration / dt); the memory check refuses far fewer on most
machines (:func:`cosim.preflight.check_run_memory`)."""

MAX_SUBSTEPS = 10**5
"""Communication steps of the FMU per control period (dt / step)."""

MAX_TIMEOUT = 7 * 86400.0
"""Longest timeout [s] (``--step-timeout``): a week; the operating system's timers take
no more than about 2**31 s and a thread's wait no more than ``threading.TIMEOUT_MAX``."""

MAX_COUNT = INT_LIMIT
"""Largest count (``--seeds``, ``--workers``, samples, horizon, ...): 2**31 - 1."""

MAX_SEED = 2**63 - 1
"""Largest seed (the samplers' hash is 64-bit)."""

MAX_RUNS = 100_000
"""Runs of one ``cosim table`` or campaign (conditions x controllers x seeds x settings)."""


class LimitError(ConfigError):
    """A number outside what the code can represent (one line: key, limit, value)."""


def real(label: str, value: object, *, lo: float | None = None, hi: float | None = None,
         lo_open: bool = True, unit: str = "") -> float:
    """``value`` (a number, or a number's text) as a finite float in the bounds; bools,
    lists and other text are refused."""
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            raise LimitError(f"{label} {shown(value)} is not a number") from None
    x = to_float(value)
    u = f" {unit}" if unit else ""
    if x is None or not math.isfinite(x):
        raise LimitError(f"{label} must be a finite number{u}, got {shown(value)}")
    if lo is not None and (x < lo or (lo_open and x == lo)):
        raise LimitError(f"{label} must be {'>' if lo_open else '>='} {lo:g}{u}, "
                         f"got {shown(value)}")
    if hi is not None and x > hi:
        raise LimitError(f"{label} must be at most {hi:g}{u}, got {shown(value)}")
    return x


def integer(label: str, value: object, *, lo: int = 0, hi: int = MAX_COUNT) -> int:
    """``value`` (an int, or an int's text) within ``[lo, hi]``; bools and floats refused."""
    if isinstance(value, str):
        try:
            value = int(value.strip())
        except ValueError:
            raise LimitError(f"{label} {shown(value)} is not an integer") from None
    if isinstance(value, bool) or not isinstance(value, int):
        raise LimitError(f"{label} must be an integer, got {shown(value)}")
    if value < lo:
        raise LimitError(f"{label} must be an integer >= {lo}, got {shown(value)}")
    if value > hi:
        raise LimitError(f"{label} must be at most {hi}, got {shown(value)}")
    return value


def control_steps(duration: float, dt: float, label: str = "--duration") -> int:
    """The control steps of ``duration`` [s] at ``dt`` [s]: at least 1, at most
    :data:`MAX_CONTROL_STEPS`."""
    ratio = duration / dt if dt > 0 else math.inf
    if not math.isfinite(ratio) or ratio > MAX_CONTROL_STEPS + 0.5:
        raise LimitError(f"{label} {duration:g}: {duration:g} s / {dt:g} s is more than the "
                         f"limit of {MAX_CONTROL_STEPS:.0e} control steps")
    return int(round(ratio))


def substeps(dt: float, step: float, label: str = "--step") -> int:
    """Communication steps of ``step`` [s] per control period ``dt`` [s] (at most
    :data:`MAX_SUBSTEPS`); whether dt is a multiple of step is checked elsewhere."""
    ratio = dt / step if step > 0 else math.inf
    if not math.isfinite(ratio) or ratio > MAX_SUBSTEPS + 0.5:
        raise LimitError(f"{label} {step:g}: the control period {dt:g} s would take "
                         f"{ratio:.3g} communication steps, more than the limit of "
                         f"{MAX_SUBSTEPS:.0e}")
    return int(round(ratio))
