"""Validated configuration of MCMPC and RMCMPC (Table 2 defaults, SPEC sections 3-5, 9).

Matrices are stored as tuples of tuples of floats (immutable, hashable,
JSON-friendly); :meth:`MCMPCConfig.array` returns one as a numpy array.
Every bad value raises :class:`ConfigError` naming the field.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from rmcmpc.models import MODELS, QuadrotorParams
from rmcmpc.sampling import NOISE_KINDS

Matrix = tuple[tuple[float, ...], ...]


class ConfigError(ValueError):
    """A configuration value is invalid; the message names the field and the value."""


def _mat(a: object) -> Matrix:
    return tuple(tuple(float(v) for v in row) for row in np.asarray(a, dtype=float))


def _diag(*values: float) -> Matrix:
    return _mat(np.diag(values))


def _default_switching_matrix() -> Matrix:
    return _mat(np.hstack([10.0 * np.eye(3), 8.0 * np.eye(3)]))


PRESETS: Mapping[str, Mapping[str, float | int]] = {
    "paper-literal": {"sigma": 0.1, "iterations": 1},
    "paper-fit": {"sigma": 0.01, "iterations": 3},
}
"""Named readings of the paper's sampling parameters (SPEC section 9):
``paper-literal`` is Table 2 as printed (sigma^2 = 0.01, one pass);
``paper-fit`` reads 0.01 as the standard deviation with 3 sampling iterations."""

DTYPES = ("float64", "float32")
"""Precisions of the rollouts (states, RK4, stage costs); each sample's cost is summed
in float64 (float64) or compensated (float32), the elite update is float64."""


@dataclass(frozen=True)
class MCMPCConfig:
    """Configuration of MCMPC (and the nominal phase of RMCMPC).

    dt: control period [s]; horizon: H prediction steps; samples: P;
    elite: P* lowest-cost samples averaged; sigma: standard deviation of the
    sampled inputs [N m]; iterations: sampling passes per control step (I);
    Q_n (6, 6) and R_n (3, 3): cost weights of Eq. 24 (positive semi-definite);
    model: prediction model, ``rigid6`` (default) or ``lagged9``; params: its
    physical parameters; seed: random seed (int >= 0); noise: ``iid``,
    ``held`` or ``ar1`` (coefficient ar_coeff in (-1, 1)); dtype: one of DTYPES;
    preset: name of the preset the sampling parameters came from, if any.
    """

    dt: float = 0.002
    horizon: int = 100
    samples: int = 500
    elite: int = 10
    sigma: float = 0.1
    iterations: int = 1
    Q_n: Matrix = field(default_factory=lambda: _diag(1e3, 1e3, 1e3, 1.0, 1.0, 1.0))
    R_n: Matrix = field(default_factory=lambda: _diag(1e3, 1e3, 1e3))
    model: str = "rigid6"
    params: QuadrotorParams = field(default_factory=QuadrotorParams)
    seed: int = 0
    noise: str = "iid"
    ar_coeff: float = 0.9
    dtype: str = "float64"
    preset: str | None = None

    _matrices = {"Q_n": ((6, 6), True), "R_n": ((3, 3), True)}

    def __post_init__(self) -> None:
        cls = type(self).__name__

        def fail(name: str, what: str) -> None:
            raise ConfigError(f"{cls}.{name} {what}, got {getattr(self, name)!r}")

        def positive_int(name: str, minimum: int = 1) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < minimum:
                fail(name, f"must be an integer >= {minimum}")
            object.__setattr__(self, name, int(v))

        def positive_float(name: str) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                fail(name, "must be a number")
            if not math.isfinite(float(v)) or float(v) <= 0.0:
                fail(name, "must be a positive finite number")
            object.__setattr__(self, name, float(v))

        positive_float("dt")
        positive_int("horizon")
        positive_int("samples")
        positive_int("elite")
        if self.elite > self.samples:
            raise ConfigError(
                f"{cls}.elite (P* = {self.elite}) must not exceed samples (P = {self.samples})"
            )
        if 2 * self.samples * self.horizon > 2**32:  # the noise counters p 2H + j are 32-bit
            raise ConfigError(
                f"{cls}.samples x horizon (P H = {self.samples * self.horizon}) must not exceed "
                f"2**31, the range of the noise counters"
            )
        positive_float("sigma")
        positive_int("iterations")
        positive_int("seed", 0)
        if self.seed >= 2**63:
            fail("seed", "must be below 2**63")
        if self.model not in MODELS:
            fail("model", f"must be one of {MODELS}")
        if not isinstance(self.params, QuadrotorParams):
            fail("params", "must be a rmcmpc.models.QuadrotorParams")
        if self.noise not in NOISE_KINDS:
            fail("noise", f"must be one of {NOISE_KINDS}")
        a = self.ar_coeff
        if isinstance(a, bool) or not isinstance(a, (int, float, np.floating, np.integer)):
            fail("ar_coeff", "must be a number in (-1, 1)")
        if not (math.isfinite(float(a)) and -1.0 < float(a) < 1.0):
            fail("ar_coeff", "must be a finite number in (-1, 1)")
        object.__setattr__(self, "ar_coeff", float(a))
        if self.dtype not in DTYPES:
            fail("dtype", f"must be one of {DTYPES} (the kernel is compiled for these only)")
        if self.preset is not None and self.preset not in PRESETS:
            fail("preset", f"must be None or one of {tuple(PRESETS)}")
        for name, (shape, psd) in self._matrices.items():
            object.__setattr__(self, name, self._check_matrix(name, shape, psd))

    def _check_matrix(self, name: str, shape: tuple[int, int], psd: bool) -> Matrix:
        cls = type(self).__name__
        value = getattr(self, name)
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError(
                f"{cls}.{name} must be a numeric {shape} matrix, got {value!r}"
            ) from None
        if arr.shape != shape:
            raise ConfigError(f"{cls}.{name} must have shape {shape}, got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ConfigError(f"{cls}.{name} has non-finite entries: {arr.tolist()}")
        if psd:
            scale = max(1.0, float(np.max(np.abs(arr))))
            if not np.allclose(arr, arr.T, rtol=0.0, atol=1e-12 * scale):
                raise ConfigError(f"{cls}.{name} must be symmetric, got {arr.tolist()}")
            lo = float(np.min(np.linalg.eigvalsh(0.5 * (arr + arr.T))))
            if lo < -1e-12 * scale:
                raise ConfigError(
                    f"{cls}.{name} must be positive semi-definite (smallest eigenvalue {lo:.3g})"
                )
        return _mat(arr)

    def array(self, name: str) -> np.ndarray:
        """A matrix field (e.g. ``"Q_n"``) as a float64 numpy array (a copy)."""
        if name not in self._matrices:
            raise KeyError(f"{name!r} is not a matrix field of {type(self).__name__}")
        return np.array(getattr(self, name), dtype=np.float64)

    def to_dict(self) -> dict[str, object]:
        """JSON-serialisable view of every field."""
        out: dict[str, object] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, QuadrotorParams):
                v = dataclasses.asdict(v)
            elif isinstance(v, tuple):
                v = [list(row) for row in v]
            out[f.name] = v
        return out


@dataclass(frozen=True)
class RMCMPCConfig(MCMPCConfig):
    """Configuration of RMCMPC: MCMPC's fields plus the sliding-mode phase.

    Q_s (3, 3) and R_s (3, 3): weights of Eq. 27 (positive semi-definite);
    S_n (3, 6): switching-function matrix of Eq. 28. The s-phase uses the
    same samples P, elite P*, sigma, iterations and noise structure.
    """

    Q_s: Matrix = field(default_factory=lambda: _diag(1.0, 1.0, 1.0))
    R_s: Matrix = field(default_factory=lambda: _diag(10.0, 10.0, 10.0))
    S_n: Matrix = field(default_factory=_default_switching_matrix)

    _matrices = {
        "Q_n": ((6, 6), True),
        "R_n": ((3, 3), True),
        "Q_s": ((3, 3), True),
        "R_s": ((3, 3), True),
        "S_n": ((3, 6), False),
    }


def apply_preset(config: MCMPCConfig, name: str) -> MCMPCConfig:
    """A copy of ``config`` with the sampling parameters of preset ``name`` (see PRESETS)."""
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r}; choose one of {tuple(PRESETS)}")
    return dataclasses.replace(config, preset=name, **PRESETS[name])
