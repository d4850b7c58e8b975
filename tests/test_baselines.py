"""Tests of the classic baselines: linearisation, LQR, SMC, ISMC (method.md section 7).

Pure tests run the controllers against a numpy plant: the plant's own 9-state
model (actuator lag T_a, method.md section 1) with a matched disturbance moment,
integrated with RK4 sub-steps and the command held over each control step.
"""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

from rmcmpc.baselines.ismc import ISMC, ISMCConfig
from rmcmpc.baselines.linearize import linearize, rigid_body_system
from rmcmpc.baselines.lqr import LQR, LQRConfig, design_lqr
from rmcmpc.baselines.smc import SMC, SMCConfig
from rmcmpc.interface import ControllerError, zero_target
from rmcmpc.models import QuadrotorParams, rigid_body_rhs, rk4_step

DEG = np.pi / 180.0
X0_COND1 = np.array([40 * DEG, -30 * DEG, 20 * DEG, 0.0, 0.0, 0.0])
D_CONST = np.full(3, 0.05)
DT = 0.002

#: Chatter bound: std of the step-to-step change of u over the last second [N m].
CHATTER_LIMIT = 2e-3
#: Bound on |u| for SMC and ISMC under condition 2 (40/-30/20 deg, d = 0.05 N m) [N m].
U_BOUND = 0.3


def analytic_jacobian(x: np.ndarray, p: QuadrotorParams) -> tuple[np.ndarray, np.ndarray]:
    """Hand-derived A = df/dx, B = df/du of the rigid-body model at x (any u)."""
    phi, theta = x[0], x[1]
    wx, wy, wz = x[3], x[4], x[5]
    s, c, tt, ct_ = np.sin(phi), np.cos(phi), np.tan(theta), np.cos(theta)
    A = np.zeros((6, 6))
    A[0, 0] = (wy * c - wz * s) * tt
    A[0, 1] = (wy * s + wz * c) / ct_**2
    A[0, 3:] = [1.0, s * tt, c * tt]
    A[1, 0] = -wy * s - wz * c
    A[1, 3:] = [0.0, c, -s]
    A[2, 0] = (wy * c - wz * s) / ct_
    A[2, 1] = (wy * s + wz * c) * np.sin(theta) / ct_**2
    A[2, 3:] = [0.0, s / ct_, c / ct_]
    A[3, 4:] = [(p.J_yy - p.J_zz) * wz / p.J_xx, (p.J_yy - p.J_zz) * wy / p.J_xx]
    A[4, 3] = (p.J_zz - p.J_xx) * wz / p.J_yy
    A[4, 5] = (p.J_zz - p.J_xx) * wx / p.J_yy
    A[5, 3:5] = [(p.J_xx - p.J_yy) * wy / p.J_zz, (p.J_xx - p.J_yy) * wx / p.J_zz]
    B = np.zeros((6, 3))
    B[3:, :] = np.diag([1 / p.J_xx, 1 / p.J_yy, 1 / p.J_zz])
    return A, B


def lagged_plant_run(controller, x0, duration, disturbance, target=zero_target, n_sub=2):
    """Closed loop on the 9-state lagged model with a disturbance; returns (x (N, 9), u (N, 3))."""
    p = QuadrotorParams()

    def f(x: np.ndarray, u: np.ndarray, d: np.ndarray) -> np.ndarray:
        tau = x[6:]
        return np.concatenate([rigid_body_rhs(x[:6], tau + d, p), (u - tau) / p.T_a])

    x = np.concatenate([x0, np.zeros(3)])
    controller.reset(x[:6], 0.0, target)
    n = int(round(duration / DT))
    X, U = np.zeros((n, 9)), np.zeros((n, 3))
    h = DT / n_sub
    for k in range(n):
        u = controller.step(k * DT, x[:6])
        X[k], U[k] = x, u
        d = np.asarray(disturbance(k * DT), dtype=float)
        for _ in range(n_sub):
            k1 = f(x, u, d)
            k2 = f(x + 0.5 * h * k1, u, d)
            k3 = f(x + 0.5 * h * k2, u, d)
            k4 = f(x + h * k3, u, d)
            x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return X, U


def chatter(u: np.ndarray, last_s: float = 1.0) -> np.ndarray:
    """Std of the step-to-step change of u over the last ``last_s`` seconds, per axis [N m]."""
    tail = u[-int(round(last_s / DT)) :]
    return np.diff(tail, axis=0).std(axis=0)


# ---------------------------------------------------------------- linearisation


def test_linearisation_at_hover_matches_analytic_jacobian() -> None:
    p = QuadrotorParams()
    lin = linearize(p)
    A, B = analytic_jacobian(np.zeros(6), p)
    np.testing.assert_allclose(lin.A, A, atol=1e-6)
    np.testing.assert_allclose(lin.B, B, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(lin.C, np.eye(6))
    np.testing.assert_allclose(lin.D, np.zeros((6, 3)))
    # the hover structure itself: a double integrator per axis
    np.testing.assert_allclose(lin.A[:3, 3:], np.eye(3), atol=1e-6)
    np.testing.assert_allclose(lin.B[3:], np.diag([100.0, 1 / 0.011, 1 / 0.015]), rtol=1e-6)


def test_linearisation_away_from_hover_matches_analytic_jacobian() -> None:
    p = QuadrotorParams(J_xx=0.02, J_yy=0.011, J_zz=0.03)
    x = np.array([0.4, -0.3, 0.2, 0.5, -0.7, 0.9])
    lin = linearize(p, x, np.array([0.01, -0.02, 0.03]))
    A, B = analytic_jacobian(x, p)
    np.testing.assert_allclose(lin.A, A, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(lin.B, B, rtol=1e-5, atol=1e-6)


def test_rigid_body_system_is_the_models_rhs() -> None:
    p = QuadrotorParams()
    sys = rigid_body_system(p)
    assert isinstance(sys, ct.NonlinearIOSystem)
    assert sys.ninputs == 3 and sys.nstates == 6 and sys.noutputs == 6
    x = np.array([0.1, 0.2, -0.3, 1.0, -2.0, 0.5])
    u = np.array([0.01, 0.02, -0.03])
    np.testing.assert_allclose(sys.dynamics(0.0, x, u), rigid_body_rhs(x, u, p))


def test_linearize_rejects_bad_operating_points() -> None:
    with pytest.raises(ValueError, match="x_eq must be 6"):
        linearize(None, np.zeros(5))
    with pytest.raises(ValueError, match="u_eq must be 3"):
        linearize(None, np.zeros(6), np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="singularity"):
        linearize(None, np.array([0.0, np.pi / 2, 0, 0, 0, 0]))


# ---------------------------------------------------------------- LQR


def test_lqr_closed_loop_is_stable_and_poles_are_the_documented_ones() -> None:
    ctrl = LQR()
    lin = linearize()
    eig = np.linalg.eigvals(lin.A - lin.B @ ctrl.K)
    assert np.all(eig.real < 0)
    np.testing.assert_allclose(np.sort_complex(eig), np.sort_complex(ctrl.poles), atol=1e-8)
    # the poles stated in rmcmpc/baselines/lqr.py's docstring
    documented = np.array([-3.558 + 3.513j, -3.390 + 3.352j, -2.899 + 2.875j])
    upper = np.sort_complex(eig[eig.imag > 0])
    np.testing.assert_allclose(upper, np.sort_complex(documented), atol=2e-3)
    zeta = -eig.real / np.abs(eig)
    assert np.all(zeta > 0.7)
    # the sampled loop (ZOH at dt) is stable too
    sysd = ct.c2d(ct.ss(lin.A, lin.B, np.eye(6), 0), DT, method="zoh")
    assert np.max(np.abs(np.linalg.eigvals(sysd.A - sysd.B @ ctrl.K))) < 1.0
    # angle gain 0.25 N m/rad: a 40 deg error asks for 0.175 N m (< 0.2, the paper's range)
    np.testing.assert_allclose(np.diag(ctrl.K[:, :3]), 0.25, rtol=1e-6)


def test_lqr_law_tracks_the_target_with_wrapped_angles() -> None:
    ctrl = LQR()

    def target(t: np.ndarray) -> np.ndarray:
        out = np.zeros((np.size(t), 6))
        out[:, 2] = np.pi - 0.05  # yaw target just below +pi
        return out

    ctrl.reset(np.zeros(6), 0.0, target)
    x = np.array([0.0, 0.0, -np.pi + 0.05, 0.0, 0.0, 0.0])  # 0.1 rad from the target, wrapped
    u = ctrl.step(0.0, x)
    np.testing.assert_allclose(u, -ctrl.K @ np.array([0, 0, 0.1, 0, 0, 0]), atol=1e-12)


def test_lqr_peak_command_within_paper_range() -> None:
    X, U = lagged_plant_run(LQR(), X0_COND1, 1.0, lambda t: np.zeros(3))
    assert np.max(np.abs(U)) < 0.2


# ---------------------------------------------------------------- gains validation


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: LQRConfig(Q=-np.eye(6)), r"LQRConfig\.Q must be positive semi-definite"),
        (lambda: LQRConfig(Q=np.eye(5)), r"LQRConfig\.Q must have shape \(6, 6\)"),
        (lambda: LQRConfig(R=np.eye(6)), r"LQRConfig\.R must have shape \(3, 3\)"),
        (lambda: LQRConfig(R=np.zeros((3, 3))), r"LQRConfig\.R must be positive definite"),
        (lambda: LQRConfig(R=[[1, 2, 0], [0, 1, 0], [0, 0, 1]]), r"LQRConfig\.R must be symm"),
        (lambda: LQRConfig(Q="big"), r"LQRConfig\.Q must be a 6x6 matrix"),
        (lambda: LQRConfig(dt=-0.002), r"LQRConfig\.dt must be a positive"),
        (lambda: SMCConfig(K=-1.0), r"SMCConfig\.K must be positive"),
        (lambda: SMCConfig(K=(60.0, 60.0)), r"SMCConfig\.K must be a positive number or 3"),
        (lambda: SMCConfig(phi_b=0.0), r"SMCConfig\.phi_b must be positive"),
        (lambda: SMCConfig(phi_b=[1.0, np.inf, 1.0]), r"SMCConfig\.phi_b must be positive"),
        (lambda: SMCConfig(S_n=np.ones((3, 3))), r"SMCConfig\.S_n must have shape \(3, 6\)"),
        (
            lambda: SMCConfig(S_n=np.hstack([10 * np.eye(3), np.zeros((3, 3))])),
            r"SMCConfig\.S_n gives a singular S_n g",
        ),
        (lambda: SMCConfig(params="table2"), r"SMCConfig\.params must be a QuadrotorParams"),
        (lambda: ISMCConfig(K=[60.0, -1.0, 60.0]), r"ISMCConfig\.K must be positive"),
        (lambda: ISMCConfig(Q=np.diag([1, 1, 1, 1, 1, -1.0])), r"ISMCConfig\.Q must be positive"),
        (lambda: ISMCConfig(phi_b=np.ones((3, 1))), r"ISMCConfig\.phi_b must be a positive"),
    ],
)
def test_bad_gains_are_rejected_with_a_clear_message(make, match) -> None:
    with pytest.raises(ValueError, match=match):
        make()


def test_unstabilisable_design_is_rejected() -> None:
    # Q = 0 on every state: the Riccati solution is 0, the poles sit at 0 (not stabilising)
    with pytest.raises(ValueError, match="no stabilising gain|LQR design failed"):
        design_lqr(np.zeros((6, 6)), np.eye(3))


def test_configs_are_frozen_and_store_tuples() -> None:
    c = SMCConfig(K=50.0)
    assert c.K == (50.0, 50.0, 50.0)
    with pytest.raises(AttributeError):
        c.K = (1.0, 1.0, 1.0)  # type: ignore[misc]
    assert isinstance(ISMCConfig().Q, tuple)


def test_default_switching_gain_dominates_the_disturbance_bound() -> None:
    for cfg in (SMCConfig(), ISMCConfig()):
        dom = cfg.dominated_disturbance()
        # J K / 8 = 0.075, 0.0825, 0.1125 N m: margins 1.5, 1.65, 2.25 over 0.05 N m
        np.testing.assert_allclose(dom, [0.075, 0.0825, 0.1125], rtol=1e-9)
        assert np.all(dom >= 1.5 * 0.05 - 1e-12)


# ---------------------------------------------------------------- controller behaviour


def test_bad_measurement_target_and_order_are_reported() -> None:
    for ctrl in (LQR(), SMC(), ISMC()):
        with pytest.raises(ControllerError, match="not finite"):
            ctrl.reset(np.array([0, np.nan, 0, 0, 0, 0.0]))
        with pytest.raises(ControllerError, match=r"must return shape \(2, 6\)"):
            ctrl.reset(np.zeros(6), 0.0, lambda t: np.zeros((np.size(t), 3)))
        ctrl.reset(np.zeros(6))
        with pytest.raises(ControllerError, match="needs 6"):
            ctrl.step(0.0, np.zeros(4))
    with pytest.raises(ControllerError, match="before reset"):
        ISMC().step(0.0, np.zeros(6))


def test_ismc_without_disturbance_is_the_lqr_on_the_nominal_model() -> None:
    """On its own model (rigid6 RK4, no disturbance) the integral surface stays 0: u_s = 0."""
    p = QuadrotorParams()
    lqr, ismc = LQR(), ISMC()
    x_l = x_i = X0_COND1.copy()
    lqr.reset(x_l)
    ismc.reset(x_i)
    for k in range(500):
        u_l = lqr.step(k * DT, x_l)
        u_i = ismc.step(k * DT, x_i)
        diag = ismc.diagnostics()
        assert np.max(np.abs(diag["s"])) < 1e-9
        np.testing.assert_allclose(u_i, u_l, atol=1e-9)
        np.testing.assert_allclose(diag["u_n"] + diag["u_s"], u_i)
        x_l = rk4_step("rigid6", x_l, u_l, DT, p)
        x_i = rk4_step("rigid6", x_i, u_i, DT, p)


def test_smc_reaches_and_stays_in_the_boundary_layer_on_the_model() -> None:
    """Rigid model with d = 0.05 N m: |s| decreases to the layer, then stays inside."""
    p = QuadrotorParams()
    ctrl = SMC()
    x = X0_COND1.copy()
    ctrl.reset(x)
    s_hist = []
    for k in range(1000):
        u = ctrl.step(k * DT, x)
        s_hist.append(ctrl.diagnostics()["s"])
        x = rk4_step("rigid6", x, u + D_CONST, DT, p)
    s = np.abs(np.array(s_hist))
    phi_b = np.array(ctrl.config.phi_b)
    for i in range(3):
        outside = s[:, i] > phi_b[i]
        if outside.any():
            last_out = np.nonzero(outside)[0][-1]
            assert np.all(np.diff(s[: last_out + 1, i]) < 0)  # reaching: |s| strictly decreasing
        entered = np.argmax(~outside)
        assert entered < 500  # within 1 s
        assert np.all(~outside[entered:])
    # steady state inside the layer: s = phi_b (S_n g d) / K, 8 d / J = 40, 36.4, 26.7 rad/s
    expected = phi_b * 8 * 0.05 / np.array([p.J_xx, p.J_yy, p.J_zz]) / 60.0
    np.testing.assert_allclose(s[-1], expected, rtol=2e-2)


@pytest.mark.parametrize("ctor", [SMC, ISMC], ids=["smc", "ismc"])
def test_sliding_modes_do_not_chatter_with_the_boundary_layer(ctor) -> None:
    """Lagged 9-state plant, condition 2 (40/-30/20 deg, d = 0.05 N m), 3 s."""
    X, U = lagged_plant_run(ctor(), X0_COND1, 3.0, lambda t: D_CONST)
    assert np.all(np.isfinite(U))
    assert np.max(np.abs(U)) < U_BOUND
    assert np.all(chatter(U) < CHATTER_LIMIT), chatter(U)
    # the chatter measure detects chatter: a thin layer (sign-like) exceeds the limit
    X_thin, U_thin = lagged_plant_run(
        ctor(config=(SMCConfig if ctor is SMC else ISMCConfig)(phi_b=0.05)),
        X0_COND1,
        3.0,
        lambda t: D_CONST,
    )
    assert np.all(chatter(U_thin) > CHATTER_LIMIT), chatter(U_thin)


def test_ismc_removes_the_constant_disturbance_offset_of_lqr_pure() -> None:
    X_l, _ = lagged_plant_run(LQR(), X0_COND1, 4.0, lambda t: D_CONST)
    X_i, _ = lagged_plant_run(ISMC(), X0_COND1, 4.0, lambda t: D_CONST)
    err_l = np.abs(X_l[-500:, :3]).mean(axis=0)
    err_i = np.abs(X_i[-500:, :3]).mean(axis=0)
    np.testing.assert_allclose(err_l, 0.2, rtol=0.05)  # d / K_angle = 0.05 / 0.25 rad
    assert np.all(err_i < err_l / 20)


def test_controllers_are_deterministic_after_reset() -> None:
    for ctrl in (LQR(), SMC(), ISMC()):
        runs = []
        for _ in range(2):
            _, U = lagged_plant_run(ctrl, X0_COND1, 0.2, lambda t: D_CONST)
            runs.append(U)
        np.testing.assert_array_equal(runs[0], runs[1])


def test_describe_is_json_serialisable() -> None:
    import json

    for ctrl in (LQR(), SMC(), ISMC()):
        d = ctrl.describe()
        assert d["name"] == ctrl.name
        json.dumps(d)


def test_baselines_are_registered_for_the_command_line() -> None:
    from cosim.controllers import controller_names, make_controller

    for name, cls in (("lqr", LQR), ("smc", SMC), ("ismc", ISMC)):
        assert name in controller_names()
        ctrl = make_controller(name, dt=0.004)
        assert isinstance(ctrl, cls) and ctrl.dt == 0.004
        with pytest.raises(ValueError, match="does not take option"):
            make_controller(name, sigma=0.1)


# ---------------------------------------------------------------- input bounds


@pytest.mark.parametrize("make", [
    lambda lo, hi: LQR(LQRConfig(u_min=lo, u_max=hi)),
    lambda lo, hi: SMC(SMCConfig(u_min=lo, u_max=hi)),
    lambda lo, hi: ISMC(ISMCConfig(u_min=lo, u_max=hi)),
])
def test_every_applied_input_lies_within_random_bounds(make) -> None:
    """A property over random boxes, initial states and constant disturbances on the lagged
    model: u_min <= u <= u_max at every step, and the box is reached."""
    rng = np.random.default_rng(7)
    at_bound = 0
    for _ in range(5):
        lo = tuple(-rng.uniform(0.01, 0.15, 3))
        hi = tuple(rng.uniform(0.01, 0.15, 3))
        x0 = np.concatenate([rng.uniform(-0.8, 0.8, 3), rng.uniform(-1.0, 1.0, 3)])
        d = rng.uniform(-0.05, 0.05, 3)
        _, u = lagged_plant_run(make(lo, hi), x0, 0.4, lambda _t, d=d: d)
        low, high = np.array(lo), np.array(hi)
        assert np.all(u >= low) and np.all(u <= high)
        at_bound += int(np.sum((u == low) | (u == high)))
    assert at_bound > 0


def test_bad_input_bounds_are_rejected_with_a_clear_message() -> None:
    with pytest.raises(ValueError, match=r"LQRConfig.u_min must be below u_max on every axis; "
                                         r"on z u_min = 0.3 >= u_max = 0.2 N m"):
        LQRConfig(u_min=(-0.1, -0.1, 0.3), u_max=0.2)
    with pytest.raises(ValueError, match=r"ISMCConfig.u_max must be finite on every axis"):
        ISMCConfig(u_max=np.inf)


def test_saturated_ismc_does_not_wind_up_its_integral_surface() -> None:
    """On its own model (rigid6, no disturbance) with a box the LQR part exceeds for a second,
    the surface stays at 0 (conditional integration of the nominal share u_a - u_s), where
    integrating under u_n would have stored the saturated actuator's shortfall in s."""
    p = QuadrotorParams()
    box = 0.02
    ismc = ISMC(ISMCConfig(u_min=-box, u_max=box))
    S = ismc.law.S
    x = X0_COND1.copy()
    ismc.reset(x)
    z_windup = S @ x  # z(0) = S_n e(0), integrated under u_n (no anti-windup)
    saturated, s_windup = 0, 0.0
    for k in range(1500):
        u = ismc.step(k * DT, x)
        diag = ismc.diagnostics()
        assert np.max(np.abs(diag["s"])) < 1e-9
        s_windup = max(s_windup, float(np.max(np.abs(S @ x - z_windup))))
        z_windup = z_windup + S @ (rk4_step("rigid6", x, diag["u_n"], DT, p) - x)
        saturated += int(np.any(np.abs(u) == box))
        x = rk4_step("rigid6", x, u, DT, p)
    assert saturated > 200  # the box was active for a good part of the run
    assert s_windup > 1.0  # what the surface would have stored without the rule [rad]
    assert np.max(np.abs(x[:3])) < 0.05  # and the saturated ISMC still reaches the target
