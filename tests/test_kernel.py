"""Counter-based noise, polynomial math, and the compiled kernel's building blocks."""

from __future__ import annotations

import contextlib
import os
import zlib

import numpy as np
import pytest
from numba import njit, prange
from scipy import stats

from rmcmpc import kernel, sampling
from rmcmpc.sampling import derive_key, derive_keys, noise, sincos


@njit(cache=True)
def _sincos_array(x):
    out = np.empty((x.size, 2))
    for k in range(x.size):
        s, c = sincos(x[k])
        out[k, 0] = s
        out[k, 1] = c
    return out


def test_polynomial_sincos_matches_libm() -> None:
    x = np.concatenate([np.linspace(-40.0, 40.0, 100_001), [0.0, np.pi / 4, -np.pi / 2, np.pi]])
    out = _sincos_array(x)
    np.testing.assert_allclose(out[:, 0], np.sin(x), rtol=0, atol=4e-16)
    np.testing.assert_allclose(out[:, 1], np.cos(x), rtol=0, atol=4e-16)


@njit(cache=True)
def _rot_array(a, d):
    out = np.empty((a.size, 2))
    for k in range(a.size):
        s, c = sincos(a[k])
        out[k, 0], out[k, 1] = kernel._rot(s, c, d[k])
    return out


def test_rotated_sincos_matches_libm_within_the_fast_path_bound() -> None:
    rng = np.random.default_rng(1)
    a = rng.uniform(-4.0, 4.0, 200_000)
    d = rng.uniform(-kernel._ROT_MAX, kernel._ROT_MAX, a.size)
    d[:4] = [kernel._ROT_MAX, -kernel._ROT_MAX, 0.0, 1e-300]
    out = _rot_array(a, d)
    np.testing.assert_allclose(out[:, 0], np.sin(a + d), rtol=0, atol=5e-16)
    np.testing.assert_allclose(out[:, 1], np.cos(a + d), rtol=0, atol=5e-16)


@njit(cache=True)
def _single_rot_recip_array(s, c, d, r):
    """float32 rotations of (s, c) by d and reciprocals of c refined from r."""
    out = np.empty((s.size, 3), dtype=np.float32)
    for k in range(s.size):
        out[k, 0], out[k, 1] = kernel._rot(s[k], c[k], d[k])
        out[k, 2] = kernel._recip(c[k], r[k])[0]
    return out


def test_float32_rotation_and_reciprocal_are_exact_to_float32_rounding() -> None:
    # float32 takes shorter series than float64 (truncation below 2.5e-10): a term too few
    # shows as an error of 1e-6 and more at the bound
    rng = np.random.default_rng(4)
    a = rng.uniform(-1.5, 1.5, 100_000)
    d = rng.uniform(-kernel._ROT_MAX, kernel._ROT_MAX, a.size)
    d[:2] = [kernel._ROT_MAX, -kernel._ROT_MAX]
    s, c = np.sin(a).astype(np.float32), np.cos(a).astype(np.float32)
    e = rng.uniform(-kernel._REC_MAX, kernel._REC_MAX, a.size)
    e[:2] = [kernel._REC_MAX, -kernel._REC_MAX]
    r = ((1.0 - e) / c.astype(np.float64)).astype(np.float32)  # 1 - c r = e, rounded
    d32 = d.astype(np.float32)
    out = _single_rot_recip_array(s, c, d32, r).astype(np.float64)
    s64, c64, d64 = s.astype(np.float64), c.astype(np.float64), d32.astype(np.float64)
    exact_s = s64 * np.cos(d64) + c64 * np.sin(d64)
    exact_c = c64 * np.cos(d64) - s64 * np.sin(d64)
    ulp = float(np.finfo(np.float32).eps)
    np.testing.assert_allclose(out[:, 0], exact_s, rtol=0, atol=3 * ulp)
    np.testing.assert_allclose(out[:, 1], exact_c, rtol=0, atol=3 * ulp)
    np.testing.assert_allclose(out[:, 2], 1.0 / c64, rtol=4 * ulp)


def test_normal_pair_is_box_muller_of_its_uniforms_in_single_precision() -> None:
    """Each pair is (sqrt(-2 ln u1) cos a, sqrt(-2 ln u1) sin a) to float32 rounding, and
    the draws are the same bits whether made one sample at a time or a block at once."""
    key = derive_key(3, 0, 0, 0)
    block = np.empty((20, 16), dtype=np.float32)
    sampling.fill_normals(key, 100, 16, 5, 10, block)
    one = np.empty((20, 1), dtype=np.float32)
    for ln in range(16):
        sampling.fill_normals(key, 100 + ln, 1, 5, 10, one)
        np.testing.assert_array_equal(one[:, 0], block[:, ln])
    z = block.astype(np.float64)
    r2 = z[0::2] ** 2 + z[1::2] ** 2  # -2 ln u1: u1 = exp(-r2 / 2) must be in (0, 1)
    assert np.all(r2 > 0) and np.all(r2 < -2 * np.log(2.0**-24) * (1 + 1e-6))
    assert z.dtype == np.float64 and np.all(np.isfinite(z))


def test_draws_are_the_bits_they_have_been() -> None:
    """Every result depends on the draws: a block's normals hash as they did at abfab2d,
    for odd and even pair counts (the last pair made alone) and the held structure."""
    key = derive_key(5, 11, 2, 1)
    for H, kind, crc in ((7, 0, 0xB0967D93), (8, 0, 0x4EA41465), (100, 0, 0xAB78822D),
                         (100, 1, 0x8139D37E)):
        npair = sampling.pair_count(kind, H)
        raw = np.empty((2 * npair, 32), dtype=np.float32)
        sampling.fill_normals(key, 64, 32, H, npair, raw)
        assert zlib.crc32(raw.tobytes()) == crc, (H, kind)


def test_keys_differ_by_every_counter() -> None:
    keys = {int(derive_key(s, k, i, ph)) for s in (0, 1) for k in (0, 1, 2**40)
            for i in (0, 1) for ph in (0, 1)}
    assert len(keys) == 24
    # the controllers derive a step's keys together: the same keys
    for s, k, ph in ((0, 0, 0), (1, 2**40, 1), (2**63 + 5, 7, 0)):
        assert derive_keys(s, k, 3, ph) == [derive_key(s, k, i, ph) for i in range(3)]
    # and the key of the first pass is what it has been (every result depends on it)
    assert int(derive_key(0, 0, 0, 0)) == 0x2AEA2EC8299DF491


def test_normals_are_standard_normal() -> None:
    e = noise(derive_key(7, 3, 0, 0), 4000, 50, "iid")  # 600,000 draws
    z = e.ravel()
    n = z.size
    se = 1.0 / np.sqrt(n)
    assert abs(z.mean()) < 4 * se
    assert abs(z.var() - 1.0) < 4 * np.sqrt(2.0) * se
    assert abs(stats.skew(z)) < 4 * np.sqrt(6.0) * se
    assert abs(stats.kurtosis(z)) < 4 * np.sqrt(24.0) * se
    assert stats.kstest(z, "norm").pvalue > 1e-3
    # no correlation between axes or neighbouring horizon steps or samples
    for a, b in [(e[:, :, 0], e[:, :, 1]), (e[:, :, 0], e[:, :, 2]),
                 (e[:, 1:, 1], e[:, :-1, 1]), (e[1:, :, 2], e[:-1, :, 2])]:
        assert abs(np.corrcoef(a.ravel(), b.ravel())[0, 1]) < 5 / np.sqrt(a.size)


def _lowbias32(x: np.ndarray) -> np.ndarray:
    x = x ^ (x >> np.uint32(16))
    x = x * np.uint32(0x7FEB352D)
    x = x ^ (x >> np.uint32(15))
    x = x * np.uint32(0x846CA68B)
    return x ^ (x >> np.uint32(16))


def test_normal_pairs_equal_float64_box_muller_of_the_documented_hash() -> None:
    """The draws are sqrt(-2 ln u1) (cos a, sin a) of the uniforms that sampling.py
    documents, to float32 accuracy: this recomputes them in numpy, in float64."""
    key, H, P = derive_key(9, 2, 1, 1), 7, 24
    npair = sampling.pair_count(0, H)
    raw = np.empty((2 * npair, P), dtype=np.float32)
    sampling.fill_normals(key, 0, P, H, npair, raw)
    ka, kb = np.uint32(int(key) & 0xFFFFFFFF), np.uint32(int(key) >> 32)
    c = (np.arange(P)[None, :] * 2 * H + np.arange(npair)[:, None]).astype(np.uint32)
    with np.errstate(over="ignore"):
        w = c * np.uint32(0x9E3779B9)
        h1, h2 = _lowbias32(w + ka), _lowbias32(w + kb)
    u1 = ((h1 >> np.uint32(9)).astype(np.float64) + 0.5) * 2.0**-23
    r = (((h2 & np.uint32(0x3FFFFF)).astype(np.float64) + 0.5) * 2.0**-22 - 0.5) * np.pi / 2
    a = r + np.pi / 2 * ((h2 >> np.uint32(30)) & np.uint32(1)) + np.pi * (h2 >> np.uint32(31))
    rad = np.sqrt(-2.0 * np.log(u1))
    np.testing.assert_allclose(raw[0::2], rad * np.cos(a), rtol=0, atol=2e-6)
    np.testing.assert_allclose(raw[1::2], rad * np.sin(a), rtol=0, atol=2e-6)


def test_normals_have_no_sign_or_angle_bias_under_any_of_several_keys() -> None:
    """A weak hash shows up for some keys only (h(c ^ key) had a 3.7-sigma sign bias for
    one): every key's draws must pass, with the kernel's counter pattern p 2H + j."""
    for seed in range(12):
        e = noise(derive_key(seed, 5, 0, 1), 2000, 50, "iid")
        z = e.ravel()
        assert abs((z < 0).mean() - 0.5) < 4.5 * 0.5 / np.sqrt(z.size), seed
        pairs = e.reshape(2000, -1)
        angle = np.arctan2(pairs[:, 1::2], pairs[:, 0::2]).ravel()
        assert stats.kstest(angle, "uniform", args=(-np.pi, 2 * np.pi)).pvalue > 1e-4, seed
        assert stats.kstest(z, "norm").pvalue > 1e-4, seed


def test_noise_depends_only_on_counters() -> None:
    key = derive_key(1, 2, 0, 1)
    full = noise(key, 40, 9, "ar1", 0.7)
    some = noise(key, np.array([37, 3, 3]), 9, "ar1", 0.7)
    np.testing.assert_array_equal(some, full[[37, 3, 3]])
    other = noise(derive_key(1, 2, 1, 1), 40, 9, "ar1", 0.7)
    assert not np.allclose(full, other)


@pytest.mark.parametrize("a", [0.9, -0.5])
def test_ar1_noise_statistics(a: float) -> None:
    H = 12
    e = noise(derive_key(11, 0, 0, 0), 20_000, H, "ar1", a)
    n = e.shape[0] * 3
    flat = lambda i: e[:, i, :].ravel()  # noqa: E731
    for i in (0, 1, H - 1):
        assert abs(flat(i).mean()) < 4 / np.sqrt(n)
        assert abs(flat(i).var() - 1.0) < 4 * np.sqrt(2.0 / n)  # stationary variance
    for lag in (1, 2, 5):
        r = np.mean([np.corrcoef(flat(i), flat(i + lag))[0, 1] for i in range(H - lag)])
        assert abs(r - a**lag) < 0.02


def test_held_and_iid_noise_statistics() -> None:
    H = 10
    held = noise(derive_key(5, 0, 0, 0), 20_000, H, "held")
    iid = noise(derive_key(5, 0, 0, 0), 20_000, H, "iid")
    np.testing.assert_array_equal(held, np.repeat(held[:, :1], H, axis=1))
    np.testing.assert_array_equal(held[:, 0], iid[:, 0])  # the same first draw
    n = held.shape[0] * 3
    assert abs(held.mean()) < 4 / np.sqrt(n) and abs(held[:, 0].var() - 1) < 4 * np.sqrt(2 / n)
    for lag in (1, 4):
        r = np.corrcoef(iid[:, :-lag].ravel(), iid[:, lag:].ravel())[0, 1]
        assert abs(r) < 4 / np.sqrt(iid[:, :-lag].size)


def _kernel_costs(model: int, x0, mean, base, ref, wrap, W, R, sigma, kind, a, key, P, dt=0.002,
                  dtype="float64", bounds=kernel.NO_BOUNDS):
    params = np.array([0.010, 0.011, 0.015, 0.02])
    H = mean.shape[0]
    buf, nbuf, costs = kernel.buffers(P, H, dtype)
    x9 = np.zeros(kernel.NX)
    x9[: x0.size] = x0
    kernel.rollout_costs(np.int64(model), x9, mean, base, ref, float(wrap), W, R, float(sigma),
                         np.int64(kind), float(a), key, np.int64(sampling.pair_count(kind, H)),
                         params, float(dt), buf, nbuf, costs, bounds=bounds)
    return costs[:P]


def _normals(key, P: int, H: int) -> np.ndarray:
    """The noise buffer of one i.i.d. pass over P samples, as the kernel fills it."""
    _, nbuf, _ = kernel.buffers(P, H)
    for blk in range(nbuf.shape[0]):
        sampling.fill_normals(key, blk * kernel.LANES, kernel.LANES, H,
                              sampling.pair_count(0, H), nbuf[blk])
    return nbuf


@pytest.mark.parametrize("dtype", ["float64", "float32"])
def test_scratch_rows_start_on_cache_lines_and_never_4k_apart(dtype) -> None:
    """Every scratch row of every block and every noise row starts on a cache line, and
    no two rows of a block are a multiple of 4 KiB apart (kernel.ROW_STRIDES: a pass took
    up to 1.15x as long otherwise)."""
    for P, H in ((1, 1), (500, 100), (77, 13)):
        buf, nbuf, _ = kernel.buffers(P, H, dtype)
        row = kernel.row_stride(dtype) * buf.itemsize
        starts = [buf[blk].ctypes.data + r * row for blk in range(buf.shape[0])
                  for r in range(kernel.NROWS)]
        assert all(a % kernel.CACHE_LINE == 0 for a in starts)
        assert all(nbuf[blk, r].ctypes.data % kernel.CACHE_LINE == 0
                   for blk in range(nbuf.shape[0]) for r in range(nbuf.shape[1]))
        assert all(k * row % 4096 for k in range(1, kernel.NROWS))


def test_kernel_wraps_angle_errors_and_weights_inputs() -> None:
    """H = 1: the cost is the stage cost of the measured state plus the input term."""
    x0 = np.array([3.0, -3.1, 0.2, 0.5, 0.0, -0.1])
    ref = np.array([[-3.0, 3.1, 0.0, 0.0, 0.1, 0.0]])
    W = np.diag([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    W[0, 3] = W[3, 0] = 0.5
    R = np.diag([1.0, 2.0, 3.0])
    key = derive_key(0, 0, 0, 0)
    mean = np.array([[0.1, -0.2, 0.3]])
    J = _kernel_costs(0, x0, mean, np.zeros((1, 3)), ref, 1.0, W, R, 0.05, 0, 0.0, key, 5)
    v = mean + 0.05 * noise(key, 5, 1)[:, 0]
    d = x0 - ref[0]
    d[:3] = (d[:3] + np.pi) % (2 * np.pi) - np.pi  # 6.0 -> 6 - 2 pi, -6.2 -> -6.2 + 2 pi
    expected = d @ W @ d + np.einsum("pa,ab,pb->p", v, R, v)
    np.testing.assert_allclose(J, expected, rtol=1e-13)
    J_nowrap = _kernel_costs(0, x0, mean, np.zeros((1, 3)), ref, 0.0, W, R, 0.05, 0, 0.0, key, 5)
    d = x0 - ref[0]
    np.testing.assert_allclose(J_nowrap, d @ W @ d + np.einsum("pa,ab,pb->p", v, R, v), rtol=1e-13)
    # W above couples angle 0 with rate 0 only (the kernel's short form); a W and an R
    # with couplings across axes take the full quadratic forms
    W[1, 5] = W[5, 1] = -0.7
    W[0, 2] = W[2, 0] = 0.3
    R[0, 2] = R[2, 0] = 0.4
    J_full = _kernel_costs(0, x0, mean, np.zeros((1, 3)), ref, 0.0, W, R, 0.05, 0, 0.0, key, 5)
    np.testing.assert_allclose(J_full, d @ W @ d + np.einsum("pa,ab,pb->p", v, R, v), rtol=1e-13)


def test_elite_selection_lambda_weights_by_hand() -> None:
    costs = np.array([5.0, 1.0, np.inf, 3.0, np.nan, 2.0, 2.0, 9.0])
    H, sigma = 3, 0.2
    key = derive_key(4, 1, 0, 0)
    mean = np.arange(9.0).reshape(H, 3) / 10
    out = np.empty((H, 3))
    idx = np.empty(3, dtype=np.int64)
    ec = np.empty(3)
    nbuf = _normals(key, 8, H)
    lam, n_used = kernel.elite_update(costs, np.int64(8), np.int64(3), nbuf, np.int64(0), 0.0,
                                      sigma, mean, out, idx, ec, np.empty((H, 3)))
    assert n_used == 3
    assert idx.tolist() == [1, 5, 6]  # lowest finite costs, ties by sample index
    assert ec.tolist() == [1.0, 2.0, 2.0]
    assert lam == 5.0  # lambda = sum of the elite costs
    w = np.array([1.0, np.exp(-1 / 5), np.exp(-1 / 5)])  # exp(-(J - Jmin) / lambda)
    U = mean + sigma * noise(key, np.array([1, 5, 6]), H)
    np.testing.assert_allclose(out, np.einsum("p,pha->ha", w, U) / w.sum(), rtol=1e-14)
    # fewer finite costs than P*: the finite ones are used; none finite: reported
    lam, n_used = kernel.elite_update(np.array([np.nan, 4.0, np.inf] + [np.nan] * 5),
                                      np.int64(8), np.int64(3), nbuf, np.int64(0), 0.0, sigma,
                                      mean, out, idx, ec, np.empty((H, 3)))
    assert (n_used, lam, idx[0]) == (1, 4.0, 1)
    lam, n_used = kernel.elite_update(np.full(8, np.nan), np.int64(8), np.int64(3), nbuf,
                                      np.int64(0), 0.0, sigma, mean, out, idx, ec,
                                      np.empty((H, 3)))
    assert n_used == 0


def test_elite_all_zero_costs_gives_equal_weights() -> None:
    key = derive_key(0, 0, 0, 0)
    mean = np.zeros((2, 3))
    out = np.empty((2, 3))
    lam, n_used = kernel.elite_update(np.zeros(8), np.int64(8), np.int64(4), _normals(key, 8, 2),
                                      np.int64(0), 0.0, 0.1, mean, out, np.empty(4, dtype=np.int64),
                                      np.empty(4), np.empty((2, 3)))
    assert lam == 0.0 and n_used == 4
    np.testing.assert_allclose(out, 0.1 * noise(key, 4, 2).mean(axis=0), rtol=1e-14)


def test_noise_kind_codes() -> None:
    assert [sampling.noise_code(k) for k in sampling.NOISE_KINDS] == [0, 1, 2]
    with pytest.raises(ValueError, match="unknown noise structure 'x'"):
        sampling.noise_code("x")


FLOAT32_RTOL = 2e-4
"""Documented agreement of the float32 rollouts' costs with float64 (relative, each
sample), over H = 12 steps from steep states (theta = 1.2 rad); see docs/performance.md."""


@pytest.mark.parametrize("dtype", ["float64", "float32"])
@pytest.mark.parametrize("model", ["rigid6", "lagged9"])
@pytest.mark.parametrize(("rates", "sigma"), [
    ([1.0, -0.5, 0.3], 0.1),  # small angle increments: rotated sin/cos (fast path)
    ([100.0, -80.0, 5.0], 0.1),  # > _ROT_MAX per step in every lane: exact fallback
    ([6.0, -4.0, 1.0], 40.0),  # some blocks' steps fall back, others not
])
def test_kernel_costs_equal_numpy_rollouts_fast_and_fallback(model, rates, sigma, dtype) -> None:
    from rmcmpc.models import QuadrotorParams, rk4_step, wrap_angle

    P, H, dt = 24, 12, 0.002
    x0 = np.zeros(9 if model == "lagged9" else 6)
    x0[:6] = [0.4, 1.2, -2.0, *rates]  # theta = 1.2 rad: tan and 1/cos are steep there
    if model == "lagged9":
        x0[6:] = [0.01, -0.02, 0.005]
    rng = np.random.default_rng(3)
    mean = 0.05 * rng.standard_normal((H, 3))
    base = 0.02 * rng.standard_normal((H, 3))
    ref = 0.1 * rng.standard_normal((H, 6))
    W = np.diag([5.0, 4.0, 3.0, 0.2, 0.3, 0.1])
    W[1, 4] = W[4, 1] = 0.05
    R = np.diag([1.0, 2.0, 0.5])
    key = derive_key(2, 1, 0, 0)
    J = _kernel_costs(kernel.MODEL_CODES[model], x0, mean, base, ref, 1.0, W, R, sigma, 0, 0.0,
                      key, P, dt, dtype)
    p = QuadrotorParams(J_xx=0.010, J_yy=0.011, J_zz=0.015, T_a=0.02)
    U = mean + sigma * noise(key, P, H)
    X = np.tile(x0, (P, 1))
    expected = np.zeros(P)
    for i in range(H):
        e = X[:, :6] - ref[i]
        e[:, :3] = wrap_angle(e[:, :3])
        expected += np.einsum("pa,ab,pb->p", e, W, e) + np.einsum("pa,ab,pb->p", U[:, i], R,
                                                                  U[:, i])
        X = rk4_step(model, X, base[i] + U[:, i], dt, p)
    assert np.all(np.isfinite(expected))
    np.testing.assert_allclose(J, expected, rtol=1e-11 if dtype == "float64" else FLOAT32_RTOL)
    if dtype == "float32":  # and it did run in single precision
        assert np.max(np.abs(J / expected - 1.0)) > 1e-9


@pytest.mark.parametrize("dtype", ["float64", "float32"])
@pytest.mark.parametrize("model", ["rigid6", "lagged9"])
@pytest.mark.parametrize(("rates", "sigma"), [
    ([1.0, -0.5, 0.3], 0.1),  # fast path
    ([6.0, -4.0, 1.0], 40.0),  # some blocks' steps fall back, others not
])
def test_kernel_costs_with_bounds_equal_numpy_rollouts_of_clipped_inputs(model, rates, sigma,
                                                                         dtype) -> None:
    """Each input base + U clipped onto the box before the model sees it, the R term on
    U's part of the clipped input, the state penalty on |phi|, |theta|, |omega|."""
    from rmcmpc.models import QuadrotorParams, rk4_step, wrap_angle

    P, H, dt = 40, 12, 0.002
    x0 = np.zeros(9 if model == "lagged9" else 6)
    x0[:6] = [0.4, 0.9, -2.0, *rates]
    if model == "lagged9":
        x0[6:] = [0.01, -0.02, 0.005]
    rng = np.random.default_rng(5)
    mean = 0.05 * rng.standard_normal((H, 3))
    base = 0.02 * rng.standard_normal((H, 3))
    ref = 0.1 * rng.standard_normal((H, 6))
    W = np.diag([5.0, 4.0, 3.0, 0.2, 0.3, 0.1])
    R = np.diag([1.0, 2.0, 0.5])
    key = derive_key(4, 2, 1, 0)
    lo, hi = np.array([-0.06, -0.2, -0.03]), np.array([0.05, 0.02, 0.1])
    smax = np.array([0.5, 0.85, np.inf, 2.0, 3.0, np.inf])
    bounds = kernel.Bounds(lo, hi, smax, 7.5)
    J = _kernel_costs(kernel.MODEL_CODES[model], x0, mean, base, ref, 1.0, W, R, sigma, 0, 0.0,
                      key, P, dt, dtype, bounds)
    free = _kernel_costs(kernel.MODEL_CODES[model], x0, mean, base, ref, 1.0, W, R, sigma, 0,
                         0.0, key, P, dt, dtype)
    p = QuadrotorParams(J_xx=0.010, J_yy=0.011, J_zz=0.015, T_a=0.02)
    U = mean + sigma * noise(key, P, H)
    X = np.tile(x0, (P, 1))
    expected = np.zeros(P)
    clipped = 0
    for i in range(H):
        e = X[:, :6] - ref[i]
        e[:, :3] = wrap_angle(e[:, :3])
        w = base[i] + U[:, i]
        ua = np.minimum(np.maximum(w, lo), hi)
        uc = U[:, i] + (ua - w)
        clipped += int(np.sum(ua != w))
        excess = np.maximum(np.abs(X[:, [0, 1, 3, 4, 5]]) - smax[[0, 1, 3, 4, 5]], 0.0)
        expected += (np.einsum("pa,ab,pb->p", e, W, e) + np.einsum("pa,ab,pb->p", uc, R, uc)
                     + 7.5 * np.sum(excess**2, axis=1))
        X = rk4_step(model, X, ua, dt, p)
    assert np.all(np.isfinite(expected)) and clipped > P * H  # the box was active
    np.testing.assert_allclose(J, expected, rtol=1e-11 if dtype == "float64" else FLOAT32_RTOL)
    assert np.max(np.abs(J - free) / free) > 1e-3  # and the bounds changed the costs


def test_a_pass_with_bounds_in_several_launches_gives_the_bits_of_one() -> None:
    """The anytime path launches block ranges; with bounds each block still depends on its
    own samples only."""
    P, H = 5 * kernel.LANES, 10
    rng = np.random.default_rng(9)
    x9 = np.zeros(kernel.NX)
    x9[:6] = [0.6, -0.4, 0.2, 1.0, -0.5, 0.3]
    mean, base = 0.02 * rng.standard_normal((H, 3)), 0.01 * rng.standard_normal((H, 3))
    bounds = kernel.Bounds(np.full(3, -0.03), np.full(3, 0.02),
                           np.array([0.5, 0.5, np.inf, 1.0, 1.0, 1.0]), 100.0)
    out = []
    for split in ((0, 5), (0, 2), (2, 3), (3, 5)):
        if split[0] == 0:
            buf, nbuf, costs = kernel.buffers(P, H)
            out.append(costs)
        kernel.rollout_costs(np.int64(0), x9, mean, base, np.zeros((H, 6)), 1.0,
                             np.eye(6), np.eye(3), 0.05, np.int64(0), 0.0, derive_key(1, 2, 0, 1),
                             np.int64(sampling.pair_count(0, H)),
                             np.array([0.010, 0.011, 0.015, 0.02]), 0.002, buf, nbuf, costs,
                             blocks=split, bounds=bounds)
    np.testing.assert_array_equal(out[0], out[1])


@njit(parallel=True, cache=True)
def _products(a, b):
    out = np.empty_like(a)
    for k in prange(a.size):
        out[k] = a[k] * b[k]
    return out


def test_float32_pass_leaves_ieee_denormals_to_every_thread() -> None:
    """The float32 fast path flushes denormals to zero only while it runs (the MXCSR of each
    thread is restored): afterwards numpy on the calling thread and numba's worker threads
    still produce float32 denormals."""
    a = np.full(64, 1e-30, dtype=np.float32)
    b = np.full(64, 1e-10, dtype=np.float32)  # a b = 1e-40 < 1.2e-38: a denormal
    assert np.all(_products(a, b) > 0.0)
    x0 = np.array([0.3, -0.2, 0.1, 0.0, 0.0, 0.0])  # at rest: the flushed terms occur
    H = 8
    J = _kernel_costs(0, x0, np.zeros((H, 3)), np.zeros((H, 3)), np.zeros((H, 6)), 1.0,
                      np.eye(6), np.eye(3), 0.01, 0, 0.0, derive_key(5, 0, 0, 0), 96,
                      dtype="float32")
    assert np.all(np.isfinite(J))
    assert a[0] * b[0] > 0.0
    assert np.all(_products(a, b) > 0.0)


def _pass_in_child(conn) -> None:
    x0 = np.array([0.3, -0.2, 0.1, 1.0, -0.5, 0.2])
    H = 6
    J = _kernel_costs(0, x0, 0.01 * np.ones((H, 3)), np.zeros((H, 3)), np.zeros((H, 6)), 1.0,
                      np.eye(6), np.eye(3), 0.01, 0, 0.0, derive_key(6, 0, 0, 0), 40)
    conn.send((kernel._Fork.after_omp, J))
    conn.close()


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_kernel_runs_in_a_child_forked_after_a_parallel_launch() -> None:
    """GNU OpenMP aborts a forked child at its first parallel launch: the kernel runs its
    serial entry there, with the same costs."""
    import multiprocessing

    import numba

    x0 = np.array([0.3, -0.2, 0.1, 1.0, -0.5, 0.2])
    H = 6
    J = _kernel_costs(0, x0, 0.01 * np.ones((H, 3)), np.zeros((H, 3)), np.zeros((H, 6)), 1.0,
                      np.eye(6), np.eye(3), 0.01, 0, 0.0, derive_key(6, 0, 0, 0), 40)
    parent, child = multiprocessing.Pipe(duplex=False)
    p = multiprocessing.get_context("fork").Process(target=_pass_in_child, args=(child,))
    p.start()
    child.close()  # the child's end: recv sees EOF when the child dies
    got = None
    if parent.poll(300):  # a cold cache compiles the serial entry in the child
        with contextlib.suppress(EOFError):
            got = parent.recv()
    p.join(10)
    if p.is_alive():
        p.kill()
    assert got is not None, f"the forked child sent nothing (exit code {p.exitcode})"
    after_omp, J_child = got
    assert after_omp == (numba.threading_layer() == "omp")
    np.testing.assert_array_equal(J_child, J)


def test_kernel_entries_are_compiled_without_the_gil() -> None:
    """Every entry of the kernel runs with the GIL released (numba ``nogil``). What it
    buys is a speed (a step in a Dask worker, whose event loop thread competes for the
    GIL, was 25 % slower without it; ``benchmarks/worker_step.py`` measures it), so this
    guards the setting itself."""
    assert len(kernel._ROLLOUTS) == 4  # (rigid6, lagged9) x (parallel, serial)
    for entry in kernel._ROLLOUTS.values():
        assert entry.targetoptions.get("nogil") is True, entry


def test_controllers_in_two_python_threads_equal_sequential_runs() -> None:
    """The parallel kernel is entered by one Python thread at a time (LAUNCH_LOCK: the
    workqueue layer is not re-entrant)."""
    import threading

    from rmcmpc.config import RMCMPCConfig
    from rmcmpc.rmcmpc import RMCMPC

    def run(seed: int, out: dict) -> None:
        c = RMCMPC(RMCMPCConfig(samples=24, horizon=6, elite=3, seed=seed))
        x = np.array([0.3, -0.2, 0.1, 0.0, 0.0, 0.0])
        c.reset(x)
        out[seed] = np.array([c.step(k * 0.002, x) for k in range(20)])

    sequential: dict = {}
    run(1, sequential)
    run(2, sequential)
    threaded: dict = {}
    threads = [threading.Thread(target=run, args=(s, threaded)) for s in (1, 2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for s in (1, 2):
        np.testing.assert_array_equal(threaded[s], sequential[s])
