"""Scenario pieces against method.md section 5 (Eqs. 43-46, Table 3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.scenario import (
    Condition,
    ConstantDisturbance,
    ConstantTarget,
    InitialState,
    NoDisturbance,
    PeriodicDisturbance,
    SinusoidalTarget,
    SquareDisturbance,
    ZeroTarget,
    condition,
)

T = np.linspace(0.0, 7.3, 3651)  # includes non-grid times
D = 0.05
WD = math.pi
WC = math.pi / 3


def test_no_disturbance_is_zero() -> None:
    assert NoDisturbance().is_zero
    np.testing.assert_array_equal(NoDisturbance().values(T), np.zeros((T.size, 3)))


def test_constant_disturbance_eq43() -> None:
    d = ConstantDisturbance()
    assert not d.is_zero
    np.testing.assert_array_equal(d.values(T), np.full((T.size, 3), D))
    np.testing.assert_array_equal(d(3.2), [D, D, D])


def test_periodic_disturbance_eq44() -> None:
    v = PeriodicDisturbance().values(T)
    np.testing.assert_allclose(v[:, 0], D * np.sin(WD * T), atol=1e-15)
    np.testing.assert_allclose(v[:, 1], D * np.cos(WD * T), atol=1e-15)
    np.testing.assert_allclose(v[:, 2], D * np.cos(WD * T), atol=1e-15)


def test_square_disturbance_eq45_away_from_zeros() -> None:
    t = np.array([0.1, 0.4, 0.6, 0.9, 1.1, 1.4, 1.6, 2.7, 3.3])
    v = SquareDisturbance().values(t)
    np.testing.assert_array_equal(v[:, 0], D * np.sign(np.sin(WD * t)))
    np.testing.assert_array_equal(v[:, 1], D * np.sign(np.cos(WD * t)))
    np.testing.assert_array_equal(v[:, 2], D * np.sign(np.cos(WD * t)))
    assert set(np.unique(v)) <= {-D, D}


def test_square_disturbance_sgn0_is_zero_at_exact_crossings() -> None:
    # sin(pi t) = 0 at integer t, cos(pi t) = 0 at half-integers; on the 2 ms grid
    dt = 0.002
    t = np.arange(0, 3001) * dt
    v = SquareDisturbance().values(t)
    zeros_x = np.flatnonzero(v[:, 0] == 0.0)
    zeros_yz = np.flatnonzero(v[:, 1] == 0.0)
    np.testing.assert_array_equal(zeros_x, [0, 500, 1000, 1500, 2000, 2500, 3000])
    np.testing.assert_array_equal(zeros_yz, [250, 750, 1250, 1750, 2250, 2750])
    np.testing.assert_array_equal(v[:, 1], v[:, 2])
    # one step after t = 1 s, sin(pi t) < 0
    assert v[501, 0] == -D and v[499, 0] == D


def test_disturbance_amplitude_validation() -> None:
    with pytest.raises(ValueError, match="three finite numbers"):
        ConstantDisturbance((0.1, 0.2))
    with pytest.raises(ValueError, match="three finite numbers"):
        PeriodicDisturbance((0.1, float("nan"), 0.0))
    assert ConstantDisturbance((0.0, 0.0, 0.0)).is_zero


def test_targets_eq46() -> None:
    np.testing.assert_array_equal(ZeroTarget()(T), np.zeros((T.size, 6)))
    x = SinusoidalTarget()(T)
    assert x.shape == (T.size, 6)
    np.testing.assert_allclose(x[:, 0], math.radians(40) * np.sin(WC * T))
    np.testing.assert_allclose(x[:, 1], math.radians(30) * np.cos(WC * T))
    np.testing.assert_allclose(x[:, 2], math.radians(20) * np.cos(WC * T))
    np.testing.assert_array_equal(x[:, 3:], 0.0)  # target rates are zero
    c = ConstantTarget.from_degrees(10, -5, 0)(np.array([0.0, 1.0]))
    np.testing.assert_allclose(c[:, :3], np.radians([[10, -5, 0], [10, -5, 0]]))


def test_initial_state() -> None:
    s = InitialState.from_degrees(40, -30, 20)
    np.testing.assert_allclose(s.x0, [*np.radians([40, -30, 20]), 0, 0, 0])
    assert not s.is_zero and InitialState().is_zero
    with pytest.raises(ValueError, match="singularity"):
        InitialState.from_degrees(0, 90, 0)


@pytest.mark.parametrize("n", range(1, 9))
def test_paper_conditions_table3(n: int) -> None:
    c = condition(n)
    assert c.number == n
    kinds = [NoDisturbance, ConstantDisturbance, PeriodicDisturbance, SquareDisturbance]
    assert type(c.disturbance) is kinds[(n - 1) % 4]
    if n <= 4:
        assert isinstance(c.target, ZeroTarget)
        np.testing.assert_allclose(c.initial_state.x0, [*np.radians([40, -30, 20]), 0, 0, 0])
    else:
        assert isinstance(c.target, SinusoidalTarget)
        np.testing.assert_array_equal(c.initial_state.x0, np.zeros(6))
    d = c.describe()
    assert d["number"] == n and "disturbance" in d and "target" in d


@pytest.mark.parametrize("bad", [0, 9, -1, 2.5, "3", True])
def test_condition_out_of_range(bad: object) -> None:
    with pytest.raises(ValueError, match="1 to 8"):
        condition(bad)  # type: ignore[arg-type]


def test_compose_new_condition() -> None:
    c = Condition(
        name="tilted gust",
        disturbance=ConstantDisturbance((0.0, 0.08, 0.0)),
        target=ConstantTarget.from_degrees(5, 0, 0),
        initial_state=InitialState.from_degrees(10, 0, 0),
    )
    np.testing.assert_allclose(c.disturbance(1.0), [0.0, 0.08, 0.0])
    with pytest.raises(TypeError, match="Disturbance"):
        Condition(name="bad", disturbance=lambda t: t)  # type: ignore[arg-type]
