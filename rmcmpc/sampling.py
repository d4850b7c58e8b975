"""Counter-based Gaussian noise for the Monte Carlo controllers (SPEC section 8).

Every normal draw is a pure function of ``(seed, control step, sampling
iteration, phase, sample, horizon index, axis)``: a 64-bit key is derived
from the first four (:func:`derive_key`). The normals of sample p are indexed
flat, n = 3 i + axis, and taken in pairs: pair j (normals 2j, 2j+1) hashes the
counter ``p 2H + j + 1`` added (times the golden-ratio increment) to the key
with the splitmix64 finaliser, and Box-Muller turns the 64-bit hash into two
normals (:func:`normal_pair`). The compiled kernel forms key + c * increment
as a sum of a per-step and a per-lane offset (:func:`counter_offset`,
:func:`normal_pair_offset`), the same number modulo 2**64 with one 64-bit
multiply (emulated on AVX2) fewer per pair. Because draws depend on no generator state,
they are the same whatever the thread count or the order in which samples are
processed, and the few elite samples' noise can be regenerated instead of
stored.

The transcendental functions are written out as polynomials on bit patterns
(no library calls) so that the compiled kernel vectorises over samples:

* :func:`sincos`: rounding to a multiple of pi/2 by the 1.5 * 2**52 trick,
  Cody-Waite reduction (three parts), fdlibm's minimax polynomials on
  [-pi/4, pi/4], quadrant by sign-bit flips; error ~1e-16 for |x| < 1e5.
* :func:`log_unit`: ln x from the exponent bits and an atanh series of the
  mantissa on [sqrt(1/2), sqrt(2)); error ~1e-16 for normal x.

Noise structures (``kind``), each with stationary variance 1 per axis
(the controller multiplies by sigma):

* ``iid`` (0): e[p, i, a] = eps[p, i, a].
* ``held`` (1): e[p, i, a] = eps[p, 0, a] for all i.
* ``ar1`` (2): e[p, 0] = eps[p, 0]; e[p, i] = a e[p, i-1] + sqrt(1 - a^2) eps[p, i].
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir as llvm_ir
from numba import njit, types
from numba.extending import intrinsic

NOISE_KINDS = ("iid", "held", "ar1")
"""Names of the noise structures, in the order of their integer codes."""

_MASK64 = (1 << 64) - 1
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_KSTEP = np.uint64(0xD1B54A32D192ED03)
_KITER = np.uint64(0x8CB92BA72F3D8DD7)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S32 = np.uint64(32)
_S52 = np.uint64(52)
_S62 = np.uint64(62)
_ZERO = np.uint64(0)
_ONE = np.uint64(1)
_TWO = np.uint64(2)
_LOW30 = np.uint64(0x3FFFFFFF)
_BIT30 = np.uint64(1 << 30)
_BIT31 = np.uint64(1 << 31)
_MANT = np.uint64(0x000FFFFFFFFFFFFF)
_ONE_BITS = np.uint64(0x3FF0000000000000)
_MAGIC52_BITS = np.uint64(0x4330000000000000)
_MAGIC52 = 2.0**52
_ROUND52 = 1.5 * 2.0**52

_TWO_OVER_PI = 2.0 / math.pi
_PI_2 = 0.5 * math.pi
# pi/2 in three parts (fdlibm): the first has 33 significant bits, so q * part is exact.
_PIO2_1 = 1.57079632673412561417e00
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_3 = 2.02226624871116645580e-21
_PIO2_2T = _PIO2_2 + _PIO2_3
# minimax polynomial coefficients of fdlibm's __kernel_sin / __kernel_cos on [-pi/4, pi/4]
_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10
_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_SQRT2 = math.sqrt(2.0)
_INV_2P32 = 2.0**-32
_INV_2P30 = 2.0**-30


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


@njit(cache=True)
def derive_key_compiled(seed, step, iteration, phase):
    """:func:`derive_key` inside compiled code (same value, uint64 arithmetic)."""
    z = _mix64(np.uint64(seed) + _GOLDEN)
    z = _mix64(z ^ (np.uint64(step) * _KSTEP))
    return _mix64(z ^ (np.uint64((iteration << 1) | phase) * _KITER + _ONE))


@intrinsic
def _f64_bits(typingctx, x):
    """Bit pattern of a float64 as uint64 (an LLVM bitcast; vectorises)."""
    if not isinstance(x, types.Float) or x.bitwidth != 64:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], llvm_ir.IntType(64))

    return types.uint64(types.float64), codegen


@intrinsic
def _bits_f64(typingctx, b):
    """The float64 with bit pattern b (uint64)."""
    if not isinstance(b, types.Integer) or b.bitwidth != 64:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], llvm_ir.DoubleType())

    return types.float64(b), codegen


@njit(inline="always", cache=True)
def _mix64(z):
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@njit(inline="always", cache=True)
def _u32_to_f64(m):
    """float64(m) for 0 <= m < 2**52 (uint64), by the 2**52 magic number."""
    return _bits_f64(m | _MAGIC52_BITS) - _MAGIC52


@njit(inline="always", cache=True)
def _sin_poly(r, r2):
    """sin r on |r| <= pi/4 (minimax coefficients of fdlibm's __kernel_sin)."""
    r4 = r2 * r2
    p = (_S1 + r2 * _S2) + r4 * ((_S3 + r2 * _S4) + r4 * (_S5 + r2 * _S6))
    return r + (r * r2) * p


@njit(inline="always", cache=True)
def _cos_poly(r2):
    """cos r on |r| <= pi/4 (minimax coefficients of fdlibm's __kernel_cos)."""
    r4 = r2 * r2
    p = (_C1 + r2 * _C2) + r4 * ((_C3 + r2 * _C4) + r4 * (_C5 + r2 * _C6))
    return (1.0 - 0.5 * r2) + r4 * p


@njit(inline="always", cache=True)
def sincos(x):
    """(sin x, cos x) by Cody-Waite reduction and polynomials; accurate to ~1e-16 for |x| < 1e5."""
    t = x * _TWO_OVER_PI + _ROUND52  # round to the nearest multiple of pi/2
    q = _f64_bits(t)
    qf = t - _ROUND52
    r = (x - qf * _PIO2_1) - qf * _PIO2_2T
    r2 = r * r
    s = _sin_poly(r, r2)
    c = _cos_poly(r2)
    odd = (q & _ONE) != _ZERO
    sn = c if odd else s
    cs = s if odd else c
    # quadrant q: sin = (s, c, -s, -c), cos = (c, -s, -c, s): flip the sign bits
    sn = _bits_f64(_f64_bits(sn) ^ ((q & _TWO) << _S62))
    cs = _bits_f64(_f64_bits(cs) ^ (((q + _ONE) & _TWO) << _S62))
    return sn, cs


@njit(inline="always", cache=True)
def log_unit(x):
    """Natural log of a positive normal float64 x (used for x in (0, 1]); ~1e-16."""
    b = _f64_bits(x)
    e = _u32_to_f64(b >> _S52) - 1023.0
    f = _bits_f64((b & _MANT) | _ONE_BITS)  # in [1, 2)
    big = f > _SQRT2
    f = f * 0.5 if big else f
    e = e + 1.0 if big else e
    z = (f - 1.0) / (f + 1.0)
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
    lnf = 2.0 * z + 2.0 * z * z2 * p
    return e * _LN2_HI + (e * _LN2_LO + lnf)


@njit(inline="always", cache=True)
def normal_pair(key, c):
    """Two independent N(0, 1) draws from counter c (uint64) under key, by Box-Muller.

    The hash's high 32 bits give the radius uniform u1 = (m + 1/2) 2**-32, the
    low 32 bits the angle: 2 bits choose the quadrant, 30 bits r in (-pi/4, pi/4).
    """
    return normal_pair_offset(key + c * _GOLDEN)


@njit(inline="always", cache=True)
def counter_offset(c):
    """c * golden-ratio increment (mod 2**64) for counter c (uint64): the kernel adds
    the per-lane and per-step parts of key + c * increment instead of multiplying."""
    return c * _GOLDEN


@njit(inline="always", cache=True)
def normal_pair_offset(z):
    """:func:`normal_pair` from z = key + c * golden-ratio increment (uint64)."""
    h = _mix64(z)
    u1 = (_u32_to_f64(h >> _S32) + 0.5) * _INV_2P32
    rad = np.sqrt(-2.0 * log_unit(u1))
    r = ((_u32_to_f64(h & _LOW30) + 0.5) * _INV_2P30 - 0.5) * _PI_2
    r2 = r * r
    s = _sin_poly(r, r2)
    c0 = _cos_poly(r2)
    rot = (h & _BIT30) != _ZERO  # rotate by 90 deg: (c, s) -> (-s, c)
    a = -s if rot else c0
    b = c0 if rot else s
    sign = (h & _BIT31) << _S32  # rotate by 180 deg: bit 31 into the sign bits
    a = _bits_f64(_f64_bits(a) ^ sign)
    b = _bits_f64(_f64_bits(b) ^ sign)
    return rad * a, rad * b


@njit(inline="always", cache=True)
def pair_counter(p, j, H):
    """Counter of pair j (0 <= j < 2H) of sample p: normals 2j, 2j+1 of the flat (i, axis) index."""
    return np.uint64(p * 2 * H + j + 1)


@njit(inline="always", cache=True)
def normals3(key, p, i, H):
    """The three standard normals of sample p, horizon index i (0..H-1): flat indices 3i..3i+2."""
    n = 3 * i
    j = n >> 1
    x0, x1 = normal_pair(key, pair_counter(p, j, H))
    y0, y1 = normal_pair(key, pair_counter(p, j + 1, H))
    if n & 1 == 0:
        return x0, x1, y0
    return x1, y0, y1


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
