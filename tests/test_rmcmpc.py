"""RMCMPC specifics: the nominal state x_n (method.md section 4.1) and the step's diagnostics."""

from __future__ import annotations

import numpy as np

from rmcmpc.config import RMCMPCConfig
from rmcmpc.models import QuadrotorParams, rk4_step
from rmcmpc.rmcmpc import RMCMPC


def test_nominal_state_evolves_by_eq_31_and_is_never_reset() -> None:
    cfg = RMCMPCConfig(samples=24, horizon=6, elite=3, seed=2)
    c = RMCMPC(cfg)
    x = np.array([0.4, -0.2, 0.1, 0.0, 0.0, 0.0])
    c.reset(x)
    p = QuadrotorParams()
    x_n_expected = x.copy()  # x_n(0) = x(0)
    u_n_prev = None
    for k in range(8):
        u = c.step(k * cfg.dt, x)
        d = c.diagnostics()
        if u_n_prev is not None:
            x_n_expected = rk4_step("rigid6", x_n_expected, u_n_prev, cfg.dt, p)
        np.testing.assert_allclose(d["x_n"], x_n_expected, rtol=0, atol=1e-13)
        np.testing.assert_allclose(u, d["u_n"] + d["u_s"], rtol=0, atol=1e-15)
        np.testing.assert_allclose(d["s"], np.array(cfg.S_n) @ (x - d["x_n"]), atol=1e-12)
        assert d["lambda_s"] > 0 and d["elite_costs_s"].shape == (3,)
        u_n_prev = d["u_n"]
        # the plant is pushed away from the nominal model: x_n must not follow it
        x = rk4_step("rigid6", x, u + np.array([0.2, -0.2, 0.1]), cfg.dt, p)
    assert np.max(np.abs(x - c.diagnostics()["x_n"])) > 1e-4
    # reset restarts the nominal state from the new initial state
    c.reset(np.zeros(6))
    c.step(0.0, np.zeros(6))
    np.testing.assert_array_equal(c.diagnostics()["x_n"], np.zeros(6))
