"""The co-simulation master driving the real plant FMU (built by the build script).

The controller side uses small test-local controllers implementing
``rmcmpc.interface.Controller`` (test doubles for the controller only) and
the project's RMCMPC and MCMPC with tiny settings; the plant is always the
real FMU of the ``quadrotor_fmu`` fixture.
"""

from __future__ import annotations

import json
import math
import pickle
from pathlib import Path

import numpy as np
import pytest

from cosim.controller_config import build_config, nest
from cosim.experiment import RunSpec, run_one
from cosim.master import run_closed_loop
from cosim.plant.fmu import FmuPlant
from cosim.results import RunRecord, load_result, save_result
from cosim.scenario import Condition, ConstantDisturbance, InitialState, ZeroTarget, condition
from rmcmpc.interface import Controller, ControllerError, Target, zero_target

DT = 0.002


class PD(Controller):
    """u = Kp wrap(target - angle) - Kd omega; optionally fails at a given step."""

    name = "pd"

    def __init__(self, kp: float = 0.5, kd: float = 0.1, *, fail_at: int | None = None,
                 interrupt_at: int | None = None, const: np.ndarray | None = None) -> None:
        self.kp, self.kd = kp, kd
        self.fail_at, self.interrupt_at, self.const = fail_at, interrupt_at, const
        self.k = 0
        self.target: Target = zero_target
        self.resets: list[np.ndarray] = []

    @property
    def n_measured(self) -> int:
        return 6

    @property
    def dt(self) -> float:
        return DT

    def reset(self, x0: np.ndarray, t0: float = 0.0, target: Target = zero_target) -> None:
        self.k = 0
        self.target = target
        self.resets.append(np.array(x0))

    def law(self, t: float, x: np.ndarray) -> np.ndarray:
        if self.const is not None:
            return self.const.copy()
        ref = self.target(np.array([t]))[0]
        e = np.pi - np.mod(np.pi - (ref[:3] - x[:3]), 2 * np.pi)
        return self.kp * e - self.kd * x[3:6]

    def step(self, t: float, x: np.ndarray) -> np.ndarray:
        if self.fail_at is not None and self.k == self.fail_at:
            raise ControllerError("test failure")
        if self.interrupt_at is not None and self.k == self.interrupt_at:
            raise KeyboardInterrupt
        self.k += 1
        return self.law(t, x)


def _run(fmu: Path, ctrl: Controller, cond: Condition, duration: float, **kw: object):
    return run_closed_loop(FmuPlant(fmu), ctrl, cond, duration=duration, dt=DT, **kw)


def test_closed_loop_pd_records_rows_at_tk(quadrotor_fmu: Path) -> None:
    cond = condition(1)
    ctrl = PD()
    calls: list[int] = []
    r = _run(quadrotor_fmu, ctrl, cond, 0.5, progress=calls.append, seed=7)
    assert r.complete and r.error is None and not r.interrupted
    assert r.n_steps == 250 and r.n_rows == 251  # control rows + final state row
    assert sum(calls) == 250
    np.testing.assert_allclose(r.t, np.arange(251) * DT)
    # row 0 is the initial state read at t = 0; reset got the measured state
    np.testing.assert_allclose(r.outputs[0, :6], cond.initial_state.x0, atol=1e-12)
    np.testing.assert_allclose(ctrl.resets[0], cond.initial_state.x0, atol=1e-12)
    np.testing.assert_allclose(r.outputs[0, 6:], 0.0, atol=1e-12)
    # each command is the law applied to the output recorded in the same row
    for k in (0, 1, 100, 249):
        np.testing.assert_allclose(r.command[k], ctrl.law(r.t[k], r.outputs[k, :6]))
    assert np.all(np.isnan(r.command[250])) and np.all(np.isfinite(r.compute_time[:250]))
    # the PD brings the vehicle toward level
    assert np.all(np.abs(r.outputs[-1, :3]) < 0.5 * np.abs(cond.initial_state.x0[:3]))
    np.testing.assert_array_equal(r.disturbance[:250], 0.0)
    assert r.u_n is None and r.seed == 7
    assert r.plant["guid"] and r.plant["model_name"]
    assert r.timing["master"] >= 0 and r.timing["plant"] > 0
    ind = r.indices()
    assert ind.n_steps == 250 and np.all(ind.ise > 0)
    np.testing.assert_allclose(ind.peak_u, np.nanmax(np.abs(r.command), axis=0))


def test_disturbance_reaches_the_plant(quadrotor_fmu: Path) -> None:
    # at rest with zero command the rates grow as d / J (gyroscopic terms are second order)
    zero_u = np.zeros(3)
    rest = InitialState()
    quiet = Condition("quiet", target=ZeroTarget(), initial_state=rest)
    pushed = Condition("pushed", disturbance=ConstantDisturbance((0.05, -0.02, 0.01)),
                       initial_state=rest)
    a = _run(quadrotor_fmu, PD(const=zero_u), quiet, 0.1)
    b = _run(quadrotor_fmu, PD(const=zero_u), pushed, 0.1)
    np.testing.assert_array_equal(a.outputs, 0.0)
    np.testing.assert_allclose(b.disturbance[:50], np.tile([0.05, -0.02, 0.01], (50, 1)))
    J = np.array([0.010, 0.011, 0.015])
    np.testing.assert_allclose(b.outputs[-1, 3:6], np.array([0.05, -0.02, 0.01]) / J * 0.1,
                               rtol=1e-2)


def test_periodic_disturbance_recorded(quadrotor_fmu: Path) -> None:
    r = _run(quadrotor_fmu, PD(), condition(3), 0.1)
    t = r.t[: r.n_steps]
    np.testing.assert_allclose(r.disturbance[: r.n_steps, 0], 0.05 * np.sin(math.pi * t))
    np.testing.assert_allclose(r.disturbance[: r.n_steps, 1], 0.05 * np.cos(math.pi * t))


def test_plant_failure_mid_run_keeps_partial_result(quadrotor_fmu: Path, tmp_path: Path) -> None:
    # a large pitch moment drives theta through the +-90 deg singularity: the plant must fail
    tilted = Condition("tilted", initial_state=InitialState.from_degrees(0, 60, 0))
    r = _run(quadrotor_fmu, PD(const=np.array([0.0, 3.0, 0.0])), tilted, 1.0)
    assert not r.complete and not r.interrupted
    assert r.error is not None and "plant error at t =" in r.error
    assert 0.0 < r.error_time < 1.0
    assert 0 < r.n_steps < 500
    assert np.all(np.isfinite(r.outputs[: r.n_steps]))
    assert r.outputs[r.n_steps - 1, 1] > math.radians(80)
    assert "singularity" in r.error  # the FMU's own logged message
    save_result(r, tmp_path)
    meta = json.loads((tmp_path / "run.json").read_text())
    assert meta["complete"] is False and meta["error"] == r.error
    assert meta["divergence"].startswith("incomplete")
    assert load_result(tmp_path).n_steps == r.n_steps


def test_controller_error_keeps_rows(quadrotor_fmu: Path) -> None:
    r = _run(quadrotor_fmu, PD(fail_at=20), condition(1), 0.2)
    assert not r.complete and "controller error at t = 0.04 s: test failure" in r.error
    assert r.n_steps == 20 and r.n_rows == 21  # the last read outputs are the final state row
    assert np.all(np.isnan(r.command[20])) and np.all(np.isfinite(r.outputs[20]))


def test_keyboard_interrupt_keeps_rows(quadrotor_fmu: Path) -> None:
    r = _run(quadrotor_fmu, PD(interrupt_at=10), condition(2), 0.2)
    assert r.interrupted and not r.complete and "interrupted" in r.error
    assert r.n_steps == 10


def test_bad_arguments(quadrotor_fmu: Path) -> None:
    plant = FmuPlant(quadrotor_fmu)
    with pytest.raises(ValueError, match="duration"):
        run_closed_loop(plant, PD(), condition(1), duration=0.0)
    with pytest.raises(ValueError, match="dt"):
        run_closed_loop(plant, PD(), condition(1), duration=0.1, dt=0.001)
    plant.close()


def test_run_one_is_picklable_and_saves(quadrotor_fmu: Path, tmp_path: Path) -> None:
    spec = RunSpec(controller="mcmpc", condition=2, plant=str(quadrotor_fmu), duration=0.02,
                   seed=3, options=build_config(nest({"samples": 32, "horizon": 8})),
                   out_dir=str(tmp_path / "c2"), figure=False)
    assert pickle.loads(pickle.dumps(spec)) == spec
    rec = run_one(spec)
    assert isinstance(rec, RunRecord) and pickle.loads(pickle.dumps(rec)).seed == 3
    assert rec.complete and rec.indices is not None and rec.indices.n_steps == 10
    meta = json.loads((tmp_path / "c2" / "run.json").read_text())
    assert meta["controller"] == "mcmpc" and meta["seed"] == 3
    assert meta["preset"] == "paper-fit"


@pytest.mark.parametrize("name", ["rmcmpc", "mcmpc"])
def test_sampling_controllers_closed_loop(quadrotor_fmu: Path, name: str) -> None:
    from cosim.controllers import make_controller

    cond = condition(1)
    runs = [
        _run(quadrotor_fmu, make_controller(name, seed=1, samples=32, horizon=8), cond, 0.1)
        for _ in range(2)
    ]
    r = runs[0]
    assert r.complete and r.n_steps == 50
    assert np.all(np.isfinite(r.command[:50])) and np.any(r.command[:50] != 0)
    np.testing.assert_array_equal(r.outputs, runs[1].outputs)  # same seed, same trajectory
    assert r.controller_config.get("preset") == "paper-fit"
    if name == "rmcmpc":
        assert r.u_n is not None and r.u_s is not None
        np.testing.assert_allclose(r.u_n[:50] + r.u_s[:50], r.command[:50], atol=1e-12)
    # from phi = +40 deg the controller commands a negative roll moment and the roll rate follows
    assert np.mean(r.command[:50, 0]) < 0 and r.outputs[-1, 3] < 0
