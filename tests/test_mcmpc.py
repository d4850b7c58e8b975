"""MCMPC: compiled step against the numpy reference, warm start, seeds, errors."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

from rmcmpc.config import MCMPCConfig, RMCMPCConfig, apply_preset
from rmcmpc.interface import ControllerError
from rmcmpc.mcmpc import MCMPC
from rmcmpc.models import QuadrotorParams, lagged_rhs, rk4_step
from rmcmpc.reference import ReferenceMCMPC, ReferenceRMCMPC, shift
from rmcmpc.rmcmpc import RMCMPC


def moving_target(t: np.ndarray) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    z = np.zeros_like(t)
    return np.stack([0.6 * np.sin(t), 0.4 * np.cos(t), 3.0 * np.cos(t), z, z, z], axis=1)


def run_against_reference(cls, cfg, steps: int = 5) -> float:
    """Largest |u - u_ref| over a few closed-loop steps, reference fed the controller's noise."""
    c = cls(cfg)
    x = np.zeros(c.n_measured)
    x[:6] = [0.7, -0.5, 3.1, 0.3, -0.2, 0.1]
    c.reset(x, 0.0, moving_target)
    ref = ReferenceMCMPC(cfg) if cls is MCMPC else ReferenceRMCMPC(cfg, x)
    err = 0.0
    for k in range(steps):
        t = k * cfg.dt
        u = c.step(t, x)
        target = moving_target(t + np.arange(cfg.horizon) * cfg.dt)
        nn = [c.noise(k, i, 0) for i in range(cfg.iterations)]
        if cls is MCMPC:
            u_ref = ref.step(target, x, nn)
        else:
            ns = [c.noise(k, i, 1) for i in range(cfg.iterations)]
            u_ref = ref.step(target, x, nn, ns)
            d = c.diagnostics()
            np.testing.assert_allclose(d["x_n"], ref.x_n[:6], rtol=0, atol=1e-12)
            np.testing.assert_allclose(d["elite_costs_s"], ref.last_s.elite_costs, rtol=1e-10)
            assert d["lambda_s"] == pytest.approx(ref.last_s.lam, rel=1e-10)
        d = c.diagnostics()
        np.testing.assert_allclose(d["elite_costs_n"], ref.last_n.elite_costs, rtol=1e-10)
        assert d["lambda_n"] == pytest.approx(ref.last_n.lam, rel=1e-10)
        err = max(err, float(np.max(np.abs(u - u_ref))))
        x = rk4_step(cfg.model, x, u + 0.05, cfg.dt, cfg.params)  # a disturbed plant
    return err


@pytest.mark.parametrize("model", ["rigid6", "lagged9"])
@pytest.mark.parametrize("noise", ["iid", "ar1", "held"])
def test_compiled_mcmpc_equals_numpy_reference(model: str, noise: str) -> None:
    cfg = MCMPCConfig(samples=21, horizon=6, elite=4, iterations=2, model=model, noise=noise,
                      ar_coeff=0.6, seed=3)
    assert run_against_reference(MCMPC, cfg) < 1e-10


@pytest.mark.parametrize("model", ["rigid6", "lagged9"])
def test_compiled_rmcmpc_equals_numpy_reference(model: str) -> None:
    cfg = RMCMPCConfig(samples=19, horizon=7, elite=3, iterations=2, model=model, seed=8)
    assert run_against_reference(RMCMPC, cfg) < 1e-10


BOUNDS = {"u_min": (-0.03, -0.05, -0.02), "u_max": (0.02, 0.04, 0.03), "angle_max": 0.5,
          "rate_max": (0.25, 0.3, 0.2), "penalty": 50.0}


@pytest.mark.parametrize("model", ["rigid6", "lagged9"])
@pytest.mark.parametrize("noise", ["iid", "ar1"])
def test_compiled_mcmpc_with_bounds_equals_numpy_reference(model: str, noise: str) -> None:
    """Clipping and penalty in the kernel are the reference's; and they are active."""
    cfg = MCMPCConfig(samples=21, horizon=6, elite=4, iterations=2, model=model, noise=noise,
                      sigma=0.05, ar_coeff=0.6, seed=3, **BOUNDS)
    assert run_against_reference(MCMPC, cfg) < 1e-10
    free = MCMPCConfig(samples=21, horizon=6, elite=4, iterations=2, model=model, noise=noise,
                       sigma=0.05, ar_coeff=0.6, seed=3)
    assert _commands(MCMPC, cfg) != _commands(MCMPC, free)


@pytest.mark.parametrize("model", ["rigid6", "lagged9"])
def test_compiled_rmcmpc_with_bounds_equals_numpy_reference(model: str) -> None:
    cfg = RMCMPCConfig(samples=19, horizon=7, elite=3, iterations=2, model=model, seed=8,
                       sigma=0.05, **BOUNDS)
    assert run_against_reference(RMCMPC, cfg) < 1e-10


def _commands(cls, cfg, steps: int = 4) -> list[list[float]]:
    c = cls(cfg)
    x = np.zeros(c.n_measured)
    x[:6] = [0.7, -0.5, 3.1, 0.3, -0.2, 0.1]
    c.reset(x, 0.0, moving_target)
    return [c.step(k * cfg.dt, x).tolist() for k in range(steps)]


@pytest.mark.parametrize("cls", [MCMPC, RMCMPC])
def test_every_applied_input_lies_within_random_bounds(cls) -> None:
    """A property over random boxes, states and disturbances: u_min <= u <= u_max, and
    the box is reached (so the test would see a command outside it)."""
    rng = np.random.default_rng(11)
    at_bound = 0
    cfg_type = MCMPCConfig if cls is MCMPC else RMCMPCConfig
    for trial in range(6):
        lo = -rng.uniform(0.005, 0.08, 3)
        hi = rng.uniform(0.005, 0.08, 3)
        cfg = cfg_type(samples=40, horizon=8, elite=5, iterations=2, sigma=0.1, seed=trial,
                       u_min=tuple(lo), u_max=tuple(hi))
        c = cls(cfg)
        x = np.zeros(c.n_measured)
        x[:6] = rng.uniform(-1.0, 1.0, 6)
        c.reset(x, 0.0, moving_target)
        for k in range(10):
            u = c.step(k * cfg.dt, x)
            assert np.all(u >= lo) and np.all(u <= hi), (trial, k, u, lo, hi)
            at_bound += int(np.sum((u == lo) | (u == hi)))
            d = rng.uniform(-0.2, 0.2, 3)
            x = rk4_step(cfg.model, x, u + d, cfg.dt, cfg.params)
    assert at_bound > 0


@pytest.mark.parametrize("cls", [MCMPC, RMCMPC])
def test_inputs_stay_within_the_bounds_under_a_tight_deadline(cls) -> None:
    """The anytime path (block launches, truncated passes, a kept plan) keeps the box too."""
    cfg_type = MCMPCConfig if cls is MCMPC else RMCMPCConfig
    lo, hi = (-0.01, -0.02, -0.015), (0.02, 0.01, 0.015)
    cfg = cfg_type(samples=256, horizon=20, elite=4, iterations=3, sigma=0.1, seed=2,
                   u_min=lo, u_max=hi)
    c = cls(cfg)
    x = np.array([0.7, -0.5, 0.3, 0.3, -0.2, 0.1])
    c.reset(x, 0.0, moving_target)
    for k in range(3):  # compile and learn the launch time without a deadline
        c.step(k * cfg.dt, x)
    c.set_deadline(1e-4)
    truncated = 0
    for k in range(3, 40):
        u = c.step(k * cfg.dt, x)
        assert np.all(np.array(lo) <= u) and np.all(u <= np.array(hi)), (k, u)
        truncated += int(c.diagnostics()["truncated"])
        x = rk4_step(cfg.model, x, u, cfg.dt, cfg.params)
    assert truncated > 0  # the deadline did cut passes short


def test_warm_start_shift() -> None:
    cfg = MCMPCConfig(samples=16, horizon=5, elite=3, seed=1)
    c = MCMPC(cfg)
    x = np.array([0.3, 0.1, -0.2, 0.0, 0.0, 0.0])
    c.reset(x)
    np.testing.assert_array_equal(c.mean_n, np.zeros((5, 3)))  # Eq. 22
    ref = ReferenceMCMPC(cfg)
    u = c.step(0.0, x)
    ref.step(np.zeros((5, 6)), x, [c.noise(0, 0)])
    U = ref.last_n.U
    np.testing.assert_allclose(u, U[0], atol=1e-12)
    np.testing.assert_allclose(c.mean_n, np.vstack([U[1:], U[-1:]]), atol=1e-12)
    np.testing.assert_array_equal(shift(np.arange(6.0).reshape(3, 2)), [[2, 3], [4, 5], [4, 5]])


def closed_loop_commands(cls, seed: int) -> np.ndarray:
    """Commands (6, 3) of a short closed loop of ``cls`` on the rigid-body model."""
    cfg_cls = MCMPCConfig if cls is MCMPC else RMCMPCConfig
    c = cls(cfg_cls(samples=40, horizon=8, elite=4, iterations=2, seed=seed))
    x = np.array([0.5, -0.3, 0.2, 0.0, 0.1, 0.0])
    c.reset(x)
    out = []
    for k in range(6):
        u = c.step(k * 0.002, x)
        out.append(u)
        x = rk4_step("rigid6", x, u, 0.002, QuadrotorParams())
    return np.array(out)


@pytest.mark.parametrize("cls", [MCMPC, RMCMPC])
def test_same_seed_same_commands_other_seed_differs(cls) -> None:
    a = closed_loop_commands(cls, 5)
    np.testing.assert_array_equal(a, closed_loop_commands(cls, 5))
    assert np.max(np.abs(a - closed_loop_commands(cls, 6))) > 1e-4


_ON_TWO_THREADS = """
import sys
import numba
import numpy as np
sys.path.insert(0, sys.argv[1])
from test_mcmpc import MCMPC, RMCMPC, closed_loop_commands
assert numba.get_num_threads() == 2, numba.get_num_threads()
np.save(sys.argv[2], np.stack([closed_loop_commands(cls, 5) for cls in (MCMPC, RMCMPC)]))
"""


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="one core: two kernel threads cannot run")
def test_commands_are_bit_identical_on_one_and_two_threads(tmp_path: Path) -> None:
    # two threads in a fresh process (NUMBA_NUM_THREADS is read once, at numba's import),
    # one thread here: 40 samples are 5 blocks of 8, which the two threads share
    out = tmp_path / "two_threads.npy"
    env = {**os.environ, "NUMBA_NUM_THREADS": "2"}
    done = subprocess.run([sys.executable, "-c", _ON_TWO_THREADS, str(Path(__file__).parent),
                           str(out)], env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    numba.set_num_threads(1)
    try:
        one = np.stack([closed_loop_commands(cls, 5) for cls in (MCMPC, RMCMPC)])
    finally:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    np.testing.assert_array_equal(np.load(out), one)


@pytest.mark.parametrize("cls", [MCMPC, RMCMPC])
def test_bad_measurement_and_lost_model_raise(cls) -> None:
    c = cls(RMCMPCConfig(samples=16, horizon=4, elite=2))
    with pytest.raises(ControllerError, match="reset"):
        c.step(0.0, np.zeros(6))
    c.reset(np.zeros(6))
    with pytest.raises(ControllerError, match="not finite at index \\[4\\]"):
        c.step(0.0, np.array([0, 0, 0, 0, np.nan, 0.0]))
    with pytest.raises(ControllerError, match="non-finite costs"):
        c.step(0.0, np.array([0, 0, 0, 1e200, 1e200, 1e200]))
    c.reset(np.zeros(6), 0.0, lambda t: np.zeros((3, 6)))
    with pytest.raises(ControllerError, match="shape"):
        c.step(0.0, np.zeros(6))


def test_describe_records_sampling_parameters() -> None:
    from rmcmpc.config import apply_preset

    c = RMCMPC(apply_preset(RMCMPCConfig(samples=16, horizon=4), "paper-fit"))
    d = c.describe()
    assert (d["name"], d["preset"], d["sigma"], d["iterations"]) == ("rmcmpc", "paper-fit", 0.01, 3)
    import json

    json.dumps(d)
    assert MCMPC().describe()["preset"] is None
    assert RMCMPC(RMCMPCConfig(model="lagged9", samples=8, elite=2, horizon=2)).n_measured == 9


def _disturbed_plant_step(x: np.ndarray, u: np.ndarray, d: np.ndarray, dt: float) -> np.ndarray:
    """RK4 of the 9-state plant (method.md section 1) with a matched disturbance moment d."""
    p = QuadrotorParams()
    J = np.array([p.J_xx, p.J_yy, p.J_zz])

    def f(z: np.ndarray) -> np.ndarray:
        dz = lagged_rhs(z, u, p)
        dz[3:6] += d / J
        return dz

    k1 = f(x)
    k2 = f(x + 0.5 * dt * k1)
    k3 = f(x + 0.5 * dt * k2)
    k4 = f(x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_rmcmpc_removes_the_offset_of_mcmpc_under_constant_disturbance() -> None:
    # one thread: results do not depend on it (tested above), and a small P gains
    # nothing from a second thread on a shared machine
    numba.set_num_threads(1)
    try:
        _offset_removal()
    finally:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


def _offset_removal() -> None:
    # paper-fit sampling (sigma 0.01, I = 3): with Table 2's sigma = 0.1 and only 48
    # samples the sliding-mode phase is so noisy that whether RMCMPC holds the
    # attitude over 2 s depends on the seed (seeds 1-3 tried: one of them lost it)
    d = np.array([0.05, 0.05, 0.05])
    steps = 1000
    errors = {}
    for cls, cfg_cls in ((MCMPC, MCMPCConfig), (RMCMPC, RMCMPCConfig)):
        c = cls(apply_preset(cfg_cls(samples=48, horizon=40, elite=5, seed=1), "paper-fit"))
        x = np.zeros(9)
        x[:3] = np.radians([10.0, -10.0, 5.0])
        c.reset(x[:6])
        angles = []
        for k in range(steps):
            u = c.step(k * 0.002, x[:6])
            x = _disturbed_plant_step(x, u, d, 0.002)
            angles.append(x[:3])
        tail = np.array(angles[int(0.6 * steps):])
        errors[cls.name] = float(np.linalg.norm(tail.mean(axis=0)))
    assert errors["mcmpc"] > np.radians(5.0), errors  # MCMPC keeps an offset
    assert errors["rmcmpc"] < errors["mcmpc"] / 3, errors
