"""Counter-based Gaussian noise for the Monte Carlo controllers (SPEC section 8).

Every normal draw is a pure function of ``(seed, control step, sampling
iteration, phase, sample, horizon index, axis)``: a 64-bit key is derived
from the first four (:func:`derive_key`), and the draw for ``(sample p,
horizon index i)`` hashes the counters ``2 (p H + i) + j`` (j = 0, 1) of that
key with the splitmix64 finaliser. Each 64-bit hash gives two 31-bit uniforms
and, by Box-Muller, two standard normals; axis 0 and 1 come from the first
hash (cos, sin), axis 2 from the second (cos). Because draws depend on no
generator state, they are the same whatever the thread count or the order in
which samples are processed, and the few elite samples' noise can be
regenerated instead of stored.

The transcendental functions are written out as polynomials (no library
calls) so that the compiled kernel vectorises over samples:

* :func:`sincos`: Cody-Waite reduction by pi/2 (three parts) and Taylor
  polynomials of degree 15/16 on [-pi/4, pi/4]; error ~1e-16 for |x| < 1e5.
* :func:`log_unit`: ln x for x in [2**-32, 1], exponent found by branch-free
  rescaling, atanh series on [sqrt(1/2), sqrt(2)); error ~1e-16.

Noise structures (``kind``), each with stationary variance 1 per axis
(the controller multiplies by sigma):

* ``iid`` (0): e[p, i, a] = eps[p, i, a].
* ``held`` (1): e[p, i, a] = eps[p, 0, a] for all i.
* ``ar1`` (2): e[p, 0] = eps[p, 0]; e[p, i] = a e[p, i-1] + sqrt(1 - a^2) eps[p, i].
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

NOISE_KINDS = ("iid", "held", "ar1")
"""Names of the noise structures, in the order of their integer codes."""

_MASK64 = (1 << 64) - 1
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S33 = np.uint64(33)
_S2 = np.uint64(2)
_LOW31 = np.uint64(0x7FFFFFFF)
_ONE = np.uint64(1)
_TWO = np.uint64(2)

_TWO_PI = 2.0 * math.pi
_TWO_OVER_PI = 2.0 / math.pi
# pi/2 in three parts (fdlibm): the first has 33 significant bits, so q * part is exact.
_PIO2_1 = 1.57079632673412561417e00
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_3 = 2.02226624871116645580e-21
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_SQRT_HALF = 0.7071067811865476
_INV_2P31 = 2.0**-31


def noise_code(kind: str) -> int:
    """Integer code of a noise structure name (``iid``, ``held``, ``ar1``)."""
    try:
        return NOISE_KINDS.index(kind)
    except ValueError:
        raise ValueError(f"unknown noise structure {kind!r}; choose one of {NOISE_KINDS}") from None


def _mix_py(z: int) -> int:
    z &= _MASK64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
    return z ^ (z >> 31)


def derive_key(seed: int, step: int, iteration: int, phase: int) -> np.uint64:
    """64-bit stream key of one sampling pass.

    seed: the configured seed; step: control step index k (0 at reset);
    iteration: sampling iteration (0..I-1); phase: 0 for the nominal
    (MCMPC) samples, 1 for RMCMPC's sliding-mode samples.
    """
    z = _mix_py(seed + 0x9E3779B97F4A7C15)
    z = _mix_py(z ^ ((step & _MASK64) * 0xD1B54A32D192ED03))
    z = _mix_py(z ^ (((iteration << 1) | phase) * 0x8CB92BA72F3D8DD7 + 1))
    return np.uint64(z)


@njit(inline="always", cache=True)
def _mix64(z):
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@njit(inline="always", cache=True)
def sincos(x):
    """(sin x, cos x) by Cody-Waite reduction and polynomials; accurate to ~1e-16 for |x| < 1e5."""
    q = np.floor(x * _TWO_OVER_PI + 0.5)
    r = ((x - q * _PIO2_1) - q * _PIO2_2) - q * _PIO2_3
    r2 = r * r
    s = r + r * r2 * (
        -1.0 / 6.0
        + r2
        * (
            1.0 / 120.0
            + r2
            * (
                -1.0 / 5040.0
                + r2
                * (
                    1.0 / 362880.0
                    + r2
                    * (
                        -1.0 / 39916800.0
                        + r2 * (1.0 / 6227020800.0 + r2 * (-1.0 / 1307674368000.0))
                    )
                )
            )
        )
    )
    c = 1.0 + r2 * (
        -0.5
        + r2
        * (
            1.0 / 24.0
            + r2
            * (
                -1.0 / 720.0
                + r2
                * (
                    1.0 / 40320.0
                    + r2
                    * (
                        -1.0 / 3628800.0
                        + r2
                        * (
                            1.0 / 479001600.0
                            + r2 * (-1.0 / 87178291200.0 + r2 * (1.0 / 20922789888000.0))
                        )
                    )
                )
            )
        )
    )
    qm = q - 4.0 * np.floor(q * 0.25)  # quadrant 0..3
    odd = (qm == 1.0) | (qm == 3.0)
    sn = c if odd else s
    cs = s if odd else c
    sn = -sn if qm >= 2.0 else sn
    cs = -cs if (qm == 1.0) | (qm == 2.0) else cs
    return sn, cs


@njit(inline="always", cache=True)
def log_unit(x):
    """Natural log of x in [2**-32, 1], branch-free; accurate to ~1e-16."""
    e = 0.0
    t = x < 2.0**-16
    x = x * 65536.0 if t else x
    e = e - 16.0 if t else e
    t = x < 2.0**-8
    x = x * 256.0 if t else x
    e = e - 8.0 if t else e
    t = x < 2.0**-4
    x = x * 16.0 if t else x
    e = e - 4.0 if t else e
    t = x < 0.25
    x = x * 4.0 if t else x
    e = e - 2.0 if t else e
    t = x < 0.5
    x = x * 2.0 if t else x
    e = e - 1.0 if t else e
    t = x < _SQRT_HALF
    x = x * 2.0 if t else x
    e = e - 1.0 if t else e
    z = (x - 1.0) / (x + 1.0)
    z2 = z * z
    p = 1.0 / 21.0
    p = 1.0 / 19.0 + z2 * p
    p = 1.0 / 17.0 + z2 * p
    p = 1.0 / 15.0 + z2 * p
    p = 1.0 / 13.0 + z2 * p
    p = 1.0 / 11.0 + z2 * p
    p = 1.0 / 9.0 + z2 * p
    p = 1.0 / 7.0 + z2 * p
    p = 1.0 / 5.0 + z2 * p
    p = 1.0 / 3.0 + z2 * p
    lnx = 2.0 * z + 2.0 * z * z2 * p
    return e * _LN2_HI + (e * _LN2_LO + lnx)


@njit(inline="always", cache=True)
def _box_muller(h):
    hi = np.int32(h >> _S33)
    lo = np.int32((h >> _S2) & _LOW31)
    u1 = (np.float64(hi) + 0.5) * _INV_2P31
    u2 = (np.float64(lo) + 0.5) * _INV_2P31
    r = np.sqrt(-2.0 * log_unit(u1))
    s, c = sincos(_TWO_PI * u2 - math.pi)
    return r * c, r * s


@njit(inline="always", cache=True)
def normals3(key, p, i, H):
    """The three standard normals of sample p, horizon index i (0..H-1) under a key."""
    c = np.uint64((p * H + i) * 2)
    h1 = _mix64(key + (c + _ONE) * _GOLDEN)
    h2 = _mix64(key + (c + _TWO) * _GOLDEN)
    z0, z1 = _box_muller(h1)
    z2, _unused = _box_muller(h2)
    return z0, z1, z2


@njit(inline="always", cache=True)
def sample_noise(key, p, H, kind, ar_coeff, out):
    """Fill out (H, 3) with the structured noise of sample p (see the module docstring)."""
    cz = math.sqrt(1.0 - ar_coeff * ar_coeff)
    e0 = 0.0
    e1 = 0.0
    e2 = 0.0
    for i in range(H):
        if kind == 1 and i > 0:
            pass
        else:
            z0, z1, z2 = normals3(key, p, i, H)
            if kind == 2 and i > 0:
                e0 = ar_coeff * e0 + cz * z0
                e1 = ar_coeff * e1 + cz * z1
                e2 = ar_coeff * e2 + cz * z2
            else:
                e0 = z0
                e1 = z1
                e2 = z2
        out[i, 0] = e0
        out[i, 1] = e1
        out[i, 2] = e2


@njit(cache=True)
def _fill_noise(key, samples, H, kind, ar_coeff, out):
    for n in range(samples.size):
        sample_noise(key, samples[n], H, kind, ar_coeff, out[n])


def noise(
    key: np.uint64,
    samples: int | np.ndarray,
    horizon: int,
    kind: str = "iid",
    ar_coeff: float = 0.0,
) -> np.ndarray:
    """Structured unit-variance noise e, shape (n, horizon, 3), of one sampling pass.

    key: from :func:`derive_key`; samples: a count P (samples 0..P-1) or an
    array of sample indices; kind: ``iid``, ``held`` or ``ar1`` (coefficient
    ar_coeff in (-1, 1)). These are exactly the draws the compiled kernel
    makes (to rounding in the last bit), so references can consume them.
    """
    if np.ndim(samples) == 0:
        idx = np.arange(int(samples), dtype=np.int64)
    else:
        idx = np.ascontiguousarray(samples, dtype=np.int64)
    out = np.empty((idx.size, int(horizon), 3))
    _fill_noise(np.uint64(key), idx, np.int64(horizon), np.int64(noise_code(kind)),
                np.float64(ar_coeff), out)
    return out


def standard_normals(key: np.uint64, samples: int, horizon: int) -> np.ndarray:
    """The raw i.i.d. N(0, 1) draws eps, shape (samples, horizon, 3)."""
    return noise(key, samples, horizon, "iid")
