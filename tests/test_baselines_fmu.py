"""The baselines against the real plant FMU, through the co-simulation master.

Condition 2 of method.md section 5 (initial 40/-30/20 deg, constant matched
disturbance 0.05 N m on every axis, zero target), 4 s instead of 30 s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.master import run_closed_loop
from cosim.plant.fmu import FmuPlant
from cosim.scenario import condition
from rmcmpc.baselines.ismc import ISMC
from rmcmpc.baselines.lqr import LQR
from rmcmpc.baselines.smc import SMC

DT = 0.002
DURATION = 4.0
#: Chatter bound: std of the step-to-step change of u over the last second [N m].
CHATTER_LIMIT = 2e-3
#: Bound on |u| for SMC and ISMC under condition 2 [N m].
U_BOUND = 0.3


@pytest.fixture(scope="module")
def condition2_runs(quadrotor_fmu: Path) -> dict[str, object]:
    """One 4 s run of each baseline on condition 2 (shared by the tests below)."""
    runs = {}
    for ctrl in (LQR(), SMC(), ISMC()):
        result = run_closed_loop(FmuPlant(quadrotor_fmu), ctrl, condition(2), duration=DURATION)
        assert result.complete, result.error
        runs[ctrl.name] = result
    return runs


def _steady_error(result) -> np.ndarray:
    """Mean |attitude - target| over the last second, per angle [rad]."""
    n = result.n_steps
    e = result.attitude[:n] - result.target[:n, :3]
    return np.abs(e[-int(round(1.0 / DT)) :]).mean(axis=0)


def test_ismc_steady_error_is_far_below_lqr_under_constant_disturbance(condition2_runs) -> None:
    err_lqr = _steady_error(condition2_runs["lqr"])
    err_ismc = _steady_error(condition2_runs["ismc"])
    # LQR: offset d / K_angle = 0.05 N m / 0.25 N m/rad = 0.2 rad on every axis
    np.testing.assert_allclose(err_lqr, 0.2, rtol=0.05)
    assert np.all(err_ismc < err_lqr / 20), (err_ismc, err_lqr)


@pytest.mark.parametrize("name", ["smc", "ismc"])
def test_sliding_modes_stay_bounded_and_do_not_chatter_on_the_fmu(condition2_runs, name) -> None:
    result = condition2_runs[name]
    u = result.command[: result.n_steps]
    assert np.max(np.abs(u)) < U_BOUND
    tail = u[-int(round(1.0 / DT)) :]
    assert np.all(np.diff(tail, axis=0).std(axis=0) < CHATTER_LIMIT)
    # the master logged the two parts of the command
    assert result.u_n is not None and result.u_s is not None
    np.testing.assert_allclose(result.u_n[: result.n_steps] + result.u_s[: result.n_steps], u)


def test_ismc_switching_part_cancels_the_disturbance(condition2_runs) -> None:
    result = condition2_runs["ismc"]
    u_s = result.u_s[: result.n_steps]
    np.testing.assert_allclose(u_s[-int(round(1.0 / DT)) :].mean(axis=0), -0.05, atol=2e-3)
