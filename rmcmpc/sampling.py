"""Counter-based Gaussian noise for the Monte Carlo controllers (method.md section 8).

Every normal draw is a pure function of ``(seed, control step, sampling
iteration, phase, sample, horizon index, axis)``: a 64-bit key is derived
from the first four (:func:`derive_key`) and split into two 32-bit subkeys.
The normals of sample p are indexed flat, n = 3 i + axis, and taken in pairs:
pair j (normals 2j, 2j+1) has the counter c = p 2H + j, which two keyed
lowbias32 hashes of a Weyl sequence turn into two uniforms, and Box-Muller into
two normals (:func:`normal_pair`). Because draws depend on no generator state,
they are the same whatever the thread count or the order in which samples are
processed.

Precision: the draws are made in single precision (32-bit integer hashes,
float32 logarithm, square root, sine and cosine), 8 lanes to an AVX2 vector or
16 to an AVX-512 one, and stored as float32. That is what keeps 300,000 draws per RMCMPC step
from costing as much as the rollouts. The radius uniform has 23 bits, so
|e| <= 5.77 (a tail mass of 8e-9 is cut off); the angle has 24 bits. The
rollouts run in the configured dtype, the weights in float64. The polynomials' FMAs are written
out (llvm.fma) and :func:`fill_normals` is compiled without fastmath, so the
scalar path (:func:`noise`, for references) and the kernel's vector path give
the same bits.

:func:`sincos` (float64, for the kernel's states): rounding to a multiple of
pi/2 by the 1.5 * 2**52 trick, Cody-Waite reduction (three parts), fdlibm's
minimax polynomials on [-pi/4, pi/4], quadrant by sign-bit flips; error ~1e-16
for |x| < 1e5. No library calls, so that the kernel vectorises over samples.

Noise structures (``kind``), each with stationary variance 1 per axis
(the controller multiplies by sigma):

* ``iid`` (0): e[p, i, a] = eps[p, i, a].
* ``held`` (1): e[p, i, a] = eps[p, 0, a] for all i.
* ``ar1`` (2): e[p, 0] = eps[p, 0]; e[p, i] = a e[p, i-1] + sqrt(1 - a^2) eps[p, i].
"""

from __future__ import annotations

import math

from rmcmpc import vector_width  # noqa: F401  (before numba is imported)

# isort: split
import numpy as np
from llvmlite import ir as llvm_ir
from numba import njit, types
from numba.extending import intrinsic

from rmcmpc.config import NOISE_KINDS

_MASK64 = (1 << 64) - 1
_S32 = np.uint64(32)
_S62 = np.uint64(62)
_ZERO = np.uint64(0)
_ONE = np.uint64(1)
_TWO = np.uint64(2)
_ROUND52 = 1.5 * 2.0**52

_TWO_OVER_PI = 2.0 / math.pi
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
    return _pass_key(_step_mix(seed, step), iteration, phase)


def derive_keys(seed: int, step: int, iterations: int, phase: int) -> list[np.uint64]:
    """The keys of :func:`derive_key` for iterations 0..iterations-1 of one step and phase
    (the seed's and the step's mixing done once)."""
    z = _step_mix(seed, step)
    return [_pass_key(z, it, phase) for it in range(iterations)]


def _step_mix(seed: int, step: int) -> int:
    return _mix_py(_mix_py(seed + 0x9E3779B97F4A7C15) ^ ((step & _MASK64) * 0xD1B54A32D192ED03))


def _pass_key(z: int, iteration: int, phase: int) -> np.uint64:
    return np.uint64(_mix_py(z ^ (((iteration << 1) | phase) * 0x8CB92BA72F3D8DD7 + 1)))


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


@intrinsic
def _fma32(typingctx, a, b, c):
    """a * b + c rounded once (llvm.fma.f32): the same result in scalar and vector code."""
    if not all(isinstance(v, types.Float) and v.bitwidth == 32 for v in (a, b, c)):
        return None

    def codegen(context, builder, signature, args):
        f32 = llvm_ir.FloatType()
        fn = builder.module.declare_intrinsic("llvm.fma", [f32],
                                              llvm_ir.FunctionType(f32, [f32, f32, f32]))
        return builder.call(fn, list(args))

    return types.float32(types.float32, types.float32, types.float32), codegen


def _lowbias32(builder, x):
    """Chris Wellons' lowbias32 integer hash (a bijection of 32-bit words), as LLVM IR."""
    i32 = llvm_ir.IntType(32)
    x = builder.xor(x, builder.lshr(x, llvm_ir.Constant(i32, 16)))
    x = builder.mul(x, llvm_ir.Constant(i32, 0x7FEB352D))
    x = builder.xor(x, builder.lshr(x, llvm_ir.Constant(i32, 15)))
    x = builder.mul(x, llvm_ir.Constant(i32, 0x846CA68B))
    return builder.xor(x, builder.lshr(x, llvm_ir.Constant(i32, 16)))


@intrinsic
def _pair_bits(typingctx, c, ka, kb):
    """The uniforms of pair counter c (< 2**32) under the 32-bit subkeys ka, kb.

    w = c * 0x9E3779B9, h1 = h(w + ka), h2 = h(w + kb) (mod 2**32) with h = lowbias32,
    in 32-bit integers (so that they vectorise 8 wide). The Weyl step matters: with
    h(c ^ k) the sign bit of the angle was biased by 3.7 standard errors for some keys
    at the kernel's counter pattern. Returns float32: u1 in [1, 2) from the top 23
    bits of h1, t in [1, 2) from the low 22 bits of h2, swap = bit 30 and neg = bit 31
    of h2 (as 0.0 or 1.0).
    """
    if not all(isinstance(v, types.Integer) for v in (c, ka, kb)):
        return None
    ret = types.UniTuple(types.float32, 4)

    def codegen(context, builder, signature, args):
        i32 = llvm_ir.IntType(32)
        f32 = llvm_ir.FloatType()
        c32, a32, b32 = (builder.trunc(v, i32) if v.type.width > 32 else v for v in args)
        w = builder.mul(c32, llvm_ir.Constant(i32, 0x9E3779B9))  # Weyl: spread the counters
        h1 = _lowbias32(builder, builder.add(w, a32))
        h2 = _lowbias32(builder, builder.add(w, b32))
        one = llvm_ir.Constant(i32, 0x3F800000)
        u1 = builder.or_(builder.lshr(h1, llvm_ir.Constant(i32, 9)), one)
        t = builder.or_(builder.shl(builder.and_(h2, llvm_ir.Constant(i32, 0x3FFFFF)),
                                    llvm_ir.Constant(i32, 1)), one)
        swap = builder.and_(builder.lshr(h2, llvm_ir.Constant(i32, 30)), llvm_ir.Constant(i32, 1))
        neg = builder.lshr(h2, llvm_ir.Constant(i32, 31))
        vals = [builder.bitcast(u1, f32), builder.bitcast(t, f32),
                builder.uitofp(swap, f32), builder.uitofp(neg, f32)]
        return context.make_tuple(builder, ret, vals)

    return ret(c, ka, kb), codegen


@intrinsic
def _split32(typingctx, x):
    """(m, e) with x = m 2**e, m in [1, 2), for a positive normal float32 x (float32 both)."""
    if not isinstance(x, types.Float) or x.bitwidth != 32:
        return None
    ret = types.UniTuple(types.float32, 2)

    def codegen(context, builder, signature, args):
        i32 = llvm_ir.IntType(32)
        f32 = llvm_ir.FloatType()
        b = builder.bitcast(args[0], i32)
        e = builder.sub(builder.lshr(b, llvm_ir.Constant(i32, 23)), llvm_ir.Constant(i32, 127))
        m = builder.or_(builder.and_(b, llvm_ir.Constant(i32, 0x7FFFFF)),
                        llvm_ir.Constant(i32, 0x3F800000))
        return context.make_tuple(builder, ret, [builder.bitcast(m, f32), builder.sitofp(e, f32)])

    return ret(x), codegen


# single-precision constants (np.float32 globals keep numba's arithmetic in float32)
_F_HALF = np.float32(0.5)
_F_ONE = np.float32(1.0)
_F_THREE_HALVES = np.float32(1.5)
_F_M2 = np.float32(-2.0)
_F_SQRT2 = np.float32(math.sqrt(2.0))
_F_PI_2 = np.float32(math.pi / 2.0)
_F_2M23 = np.float32(2.0**-23)
_F_2M24 = np.float32(2.0**-24)
# Cephes logf: ln(1 + x) = x - x^2/2 + x^3 P(x) on [sqrt(1/2) - 1, sqrt(2) - 1]
_FL = tuple(np.float32(v) for v in (7.0376836292e-2, -1.1514610310e-1, 1.1676998740e-1,
                                    -1.2420140846e-1, 1.4249322787e-1, -1.6668057665e-1,
                                    2.0000714765e-1, -2.4999993993e-1, 3.3333331174e-1))
_FL_LN2_HI = np.float32(0.693359375)
_FL_LN2_LO = np.float32(-2.12194440e-4)
# Cephes sinf / cosf on [-pi/4, pi/4]
_FS = tuple(np.float32(v) for v in (-1.9515295891e-4, 8.3321608736e-3, -1.6666654611e-1))
_FC = tuple(np.float32(v)
            for v in (2.443315711809948e-5, -1.388731625493765e-3, 4.166664568298827e-2))


@njit(inline="always", cache=True)
def _log32(u):
    """ln u for a positive normal float32 u (Cephes logf, explicit FMAs; ~1 ulp)."""
    m, e = _split32(u)
    big = m > _F_SQRT2
    m = m * _F_HALF if big else m
    e = e + _F_ONE if big else e
    x = m - _F_ONE
    z = x * x
    # P(x) = sum_k _FL[k] x^(8-k) by Estrin's scheme (depth 4 instead of Horner's 8)
    z2 = z * z
    p01 = _fma32(_FL[0], x, _FL[1])
    p23 = _fma32(_FL[2], x, _FL[3])
    p45 = _fma32(_FL[4], x, _FL[5])
    p67 = _fma32(_FL[6], x, _FL[7])
    p = _fma32(_fma32(_fma32(p01, z, p23), z2, _fma32(p45, z, p67)), x, _FL[8])
    y = _fma32(_FL_LN2_LO, e, (p * x) * z)
    y = _fma32(-_F_HALF, z, y)
    return _fma32(_FL_LN2_HI, e, x + y)


@njit(forceinline=True, cache=True)  # LLVM inlines it: numba inlining five calls is slow
def normal_pair(c, ka, kb):
    """Two independent N(0, 1) draws (float32) of pair counter c under the subkeys
    (ka, kb) of :func:`subkeys`, by Box-Muller: sqrt(-2 ln u1) (cos a, sin a).

    Single precision throughout and FMAs written out, so that the draws are the same
    bits in scalar and vectorised code: the radius uniform has 23 bits (tails to
    5.77 sigma), the angle 24 (a quadrant from 2 bits, 22 within it).
    """
    u1, t, swap, neg = _pair_bits(c, ka, kb)
    u1 = (u1 - _F_ONE) + _F_2M24  # (m + 1/2) 2**-23, in (0, 1)
    rad = np.sqrt(_F_M2 * _log32(u1))
    r = ((t - _F_THREE_HALVES) + _F_2M23) * _F_PI_2  # in (-pi/4, pi/4)
    z = r * r
    s = _fma32(_fma32(_fma32(_FS[0], z, _FS[1]), z, _FS[2]), z * r, r)
    c0 = _fma32(_fma32(_fma32(_FC[0], z, _FC[1]), z, _FC[2]), z * z, _fma32(-_F_HALF, z, _F_ONE))
    a = -s if swap > _F_HALF else c0  # quarter turn: (c, s) -> (-s, c)
    b = c0 if swap > _F_HALF else s
    a = -a if neg > _F_HALF else a  # half turn
    b = -b if neg > _F_HALF else b
    return rad * a, rad * b


@intrinsic
def _lane_counter(typingctx, c0, ln, stride):
    """c0 + ln * stride mod 2**32 in 32-bit integers (uint32)."""
    if not all(isinstance(v, types.Integer) for v in (c0, ln, stride)):
        return None

    def codegen(context, builder, signature, args):
        i32 = llvm_ir.IntType(32)
        a, b, s = (builder.trunc(v, i32) if v.type.width > 32 else v for v in args)
        return builder.add(a, builder.mul(b, s))

    return types.uint32(c0, ln, stride), codegen


_LOW32 = np.uint64(0xFFFFFFFF)
_ONE32 = np.uint32(1)


@njit(inline="always", cache=True)
def subkeys(key):
    """The two 32-bit subkeys of a 64-bit pass key (uint32)."""
    return np.uint32(key & _LOW32), np.uint32(key >> _S32)


@njit(cache=True)
def pair_count(kind: int, horizon: int) -> int:
    """Normal pairs drawn per sample: ceil(3H / 2), or 2 for the held structure (kind 1)."""
    return 2 if int(kind) == 1 else (3 * int(horizon) + 1) // 2


@njit(cache=True)
def fill_normals(key, p0, n, H, npair, out):
    """The i.i.d. normals of samples p0 .. p0 + n - 1: out[2j + t, l] = normal 2j + t of
    sample p0 + l (flat index 3 i + axis), pairs j < npair; out float32 (>= 2 npair, >= n).

    Pair j of sample p has counter p 2H + j (mod 2**32). Compiled without fastmath and
    called, not inlined, by the kernel, so every caller gets the same bits.

    Pairs j .. j + 3 are made in one loop over the lanes: four independent chains of a
    vector in flight, since one pair's chain (hash, logarithm, square root) is longer than
    a core's reorder window holds (the bits do not depend on it). The lane counters are
    computed in 32-bit integers: numba's own arithmetic widens them to 64 bits, a slower
    vector multiply.
    """
    ka, kb = subkeys(key)
    stride = np.uint32(2 * H)
    j = 0
    while j + 3 < npair:
        c0 = np.uint32((p0 * 2 * H + j) & 0xFFFFFFFF)
        for ln in range(n):
            c = _lane_counter(c0, ln, stride)
            z0, z1 = normal_pair(c, ka, kb)
            z2, z3 = normal_pair(c + _ONE32, ka, kb)
            z4, z5 = normal_pair(c + np.uint32(2), ka, kb)
            z6, z7 = normal_pair(c + np.uint32(3), ka, kb)
            out[2 * j, ln] = z0
            out[2 * j + 1, ln] = z1
            out[2 * j + 2, ln] = z2
            out[2 * j + 3, ln] = z3
            out[2 * j + 4, ln] = z4
            out[2 * j + 5, ln] = z5
            out[2 * j + 6, ln] = z6
            out[2 * j + 7, ln] = z7
        j += 4
    while j < npair:
        c0 = np.uint32((p0 * 2 * H + j) & 0xFFFFFFFF)
        for ln in range(n):
            z0, z1 = normal_pair(_lane_counter(c0, ln, stride), ka, kb)
            out[2 * j, ln] = z0
            out[2 * j + 1, ln] = z1
        j += 1


@njit(cache=True)
def _fill_noise(key, samples, H, kind, ar_coeff, out):
    """out (n, H, 3): the structured noise of the listed samples (see the module docstring)."""
    npair = pair_count(kind, H)
    raw = np.empty((2 * npair, 1), dtype=np.float32)
    cz = math.sqrt(1.0 - ar_coeff * ar_coeff)
    for k in range(samples.size):
        fill_normals(key, samples[k], 1, H, npair, raw)
        for i in range(H):
            for a in range(3):
                if kind == 1:
                    out[k, i, a] = raw[a, 0]
                elif kind == 2 and i > 0:
                    out[k, i, a] = ar_coeff * out[k, i - 1, a] + cz * raw[3 * i + a, 0]
                else:
                    out[k, i, a] = raw[3 * i + a, 0]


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

