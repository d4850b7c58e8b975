"""Indices of method.md section 6 on signals whose sums and integrals are known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.indices import Indices, compute_indices, format_indices, tracking_error

DT = 0.002
N = 15000
T_END = N * DT
t = np.arange(N) * DT


def _run(err: np.ndarray, u: np.ndarray | None = None) -> Indices:
    """Indices with target 0 and attitude = -err (so e = err)."""
    err = np.broadcast_to(err.reshape(N, -1), (N, 3))
    return compute_indices(t, -err, np.zeros((N, 3)), np.zeros((N, 3)) if u is None else u, DT)


def test_constant_error() -> None:
    c = np.array([0.1, -0.2, 0.3])
    ind = _run(np.tile(c, (N, 1)))
    np.testing.assert_allclose(ind.ise, N * c**2)
    np.testing.assert_allclose(ind.iae, N * np.abs(c))
    np.testing.assert_allclose(ind.itae, DT * np.abs(c) * N * (N - 1) / 2)  # sum of k dt
    integ = ind.get("integral")
    np.testing.assert_allclose(integ["ISE"], T_END * c**2)
    np.testing.assert_allclose(integ["IAE"], T_END * np.abs(c))
    np.testing.assert_allclose(integ["ITAE"], np.abs(c) * T_END**2 / 2, rtol=1e-3)


def test_ramp_error() -> None:
    a = 0.01
    ind = _run(a * t)
    k = np.arange(N, dtype=float)
    # exact sums
    np.testing.assert_allclose(ind.ise, (a * DT) ** 2 * np.sum(k**2))
    np.testing.assert_allclose(ind.iae, a * DT * N * (N - 1) / 2)
    # integrals: int a^2 t^2 = a^2 T^3 / 3, int t * a t = a T^3 / 3, int a t = a T^2 / 2
    integ = ind.get("integral")
    np.testing.assert_allclose(integ["ISE"], a**2 * T_END**3 / 3, rtol=1e-3)
    np.testing.assert_allclose(integ["ITAE"], a * T_END**3 / 3, rtol=1e-3)
    np.testing.assert_allclose(integ["IAE"], a * T_END**2 / 2, rtol=1e-3)


def test_sine_error() -> None:
    w = 2.0
    ind = _run(0.5 * np.sin(w * t))
    integ = ind.get("integral")
    ise = 0.25 * (T_END / 2 - math.sin(2 * w * T_END) / (4 * w))
    np.testing.assert_allclose(integ["ISE"], ise, rtol=1e-3)
    # |sin| over whole and partial periods: int_0^T |sin(w t)| dt
    n_half = math.floor(w * T_END / math.pi)
    rest = w * T_END - n_half * math.pi
    iae = 0.5 * (2 * n_half + (1 - math.cos(rest))) / w
    np.testing.assert_allclose(integ["IAE"], iae, rtol=1e-3)


def test_error_is_wrapped() -> None:
    att = np.array([[-math.pi + 0.01, 0.0, 0.0]])
    tgt = np.array([[math.pi - 0.01, 0.0, 0.0]])
    np.testing.assert_allclose(tracking_error(att, tgt)[0, 0], -0.02, atol=1e-12)
    ind = compute_indices(np.zeros(1), att, tgt, np.zeros((1, 3)), DT)
    np.testing.assert_allclose(ind.ise[0], 0.02**2, rtol=1e-9)


def test_sign_is_target_minus_attitude() -> None:
    e = tracking_error(np.array([[0.1, 0.2, 0.3]]), np.array([[0.0, 0.5, 0.3]]))
    np.testing.assert_allclose(e, [[-0.1, 0.3, 0.0]])


def test_peak_u_per_axis() -> None:
    u = np.zeros((N, 3))
    u[10] = [0.1, -0.3, 0.05]
    u[20] = [-0.15, 0.2, 0.0]
    ind = _run(np.zeros(N), u)
    np.testing.assert_allclose(ind.peak_u, [0.15, 0.3, 0.05])


def test_dict_round_trip_and_labels() -> None:
    ind = _run(0.1 * np.ones(N))
    d = ind.to_dict()
    assert set(d) >= {"per-step", "integral", "peak_abs_u_Nm"}
    assert d["integral"]["ISE"]["phi"] == pytest.approx(d["per-step"]["ISE"]["phi"] * DT)
    back = Indices.from_dict(d)
    np.testing.assert_allclose(back.ise, ind.ise)
    assert "per-step" in format_indices(ind) and "integral" in format_indices(ind, "integral")
    with pytest.raises(ValueError, match="convention"):
        ind.get("trapezoid")


def test_bad_shapes() -> None:
    with pytest.raises(ValueError, match="as many rows"):
        compute_indices(t[:5], np.zeros((4, 3)), np.zeros((5, 3)), np.zeros((5, 3)), DT)


def test_constraint_stats_counts_bounds_and_violations() -> None:
    from cosim.indices import constraint_stats

    outputs = np.zeros((4, 6))
    outputs[1, 0] = 0.9   # |phi| 0.1 over 0.8
    outputs[2, 1] = -1.0  # |theta| 0.2 over
    outputs[3, 4] = 3.0   # omega_y 1.0 over a rate bound of 2
    command = np.array([[0.2, 0.0, 0.0], [-0.2, 0.1, 0.0], [0.1999999, 0.0, -0.3], [0.0, 0, 0]])
    s = constraint_stats(outputs, command, u_min=np.full(3, -0.2), u_max=np.full(3, 0.2),
                         angle_max=0.8, rate_max=np.full(3, 2.0))
    assert s["peak_u"] == {"x": 0.2, "y": 0.1, "z": 0.3}
    assert s["at_bound_share"] == {"x": 0.5, "y": 0.0, "z": 0.25}
    assert s["angle"]["violations"] == 2
    assert s["angle"]["worst_excess"] == pytest.approx(0.2)
    assert s["rate"]["violations"] == 1 and s["rate"]["worst_excess"] == pytest.approx(1.0)
    plain = constraint_stats(outputs, command)
    assert set(plain) == {"steps", "peak_u"}
