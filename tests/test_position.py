"""The position-control parts without a plant: mixer, thrust mapping, model, outer loops,
the cascade's target hand-over and the [position] table's checks."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from cli_run import cli, one_line
from hypothesis import given, settings
from hypothesis import strategies as st

from cosim.controller_config import ConfigError, build_config
from cosim.controllers import make_controller
from rmcmpc.position.cascade import Cascade
from rmcmpc.position.config import PositionConfig
from rmcmpc.position.mixer import Mixer
from rmcmpc.position.model import TranslationModel
from rmcmpc.position.outer import OUTER_LOOPS, hover_at
from rmcmpc.position.thrust import ThrustMapping, body_z

finite = st.floats(-50.0, 50.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(F=st.floats(0.0, 40.0), tx=finite, ty=finite, tz=st.floats(-2.0, 2.0),
       arm=st.floats(0.05, 1.0), k=st.floats(0.001, 0.1))
def test_the_mixer_inverts_its_own_allocation(F: float, tx: float, ty: float, tz: float,
                                              arm: float, k: float) -> None:
    mixer = Mixer(arm=arm, k_yaw=k, f_max=5.0)
    f = mixer.inverse(F, np.array([tx, ty, tz]))
    F2, tau = mixer.allocate(f)
    scale = max(1.0, abs(F), abs(tx) / arm, abs(ty) / arm, abs(tz) / k)
    assert abs(F2 - F) <= 1e-12 * scale
    assert np.allclose(tau, [tx, ty, tz], rtol=0, atol=1e-12 * scale * max(arm, k))
    f_cmd = mixer.command(F, np.array([tx, ty, tz]))
    assert f_cmd.min() >= 0.0 and f_cmd.max() <= 5.0
    inside = (f >= 0) & (f <= 5.0)
    assert np.array_equal(f_cmd[inside], f[inside])  # only what is outside is clipped


def test_the_mixer_follows_the_plus_layout() -> None:
    m = Mixer()
    # more thrust on rotor 2 (left, +y) rolls positive; on rotor 3 (back) pitches positive
    assert m.allocate([0, 1, 0, 0])[1][0] > 0 and m.allocate([0, 0, 1, 0])[1][1] > 0
    assert np.allclose(m.inverse(9.81, np.zeros(3)), 9.81 / 4)


def test_the_thrust_mapping_tilts_towards_the_acceleration_within_its_limit() -> None:
    tm = ThrustMapping(tilt_max=math.radians(30.0))
    F, phi, theta, _ = tm(np.zeros(3), 0.0, np.zeros(3))
    assert (F, phi, theta) == (pytest.approx(9.81), 0.0, 0.0)
    _, phi, theta, f = tm(np.array([1.0, 0.0, 0.0]), 0.0, np.zeros(3))
    assert theta > 0 and phi == pytest.approx(0.0)  # pitch up the nose: +x
    assert body_z(phi, theta, 0.0) @ (f / np.linalg.norm(f)) == pytest.approx(1.0)
    _, phi, theta, _ = tm(np.array([0.0, 1.0, 0.0]), 0.0, np.zeros(3))
    assert phi < 0 and theta == pytest.approx(0.0)  # roll left (negative phi): +y
    _, phi, theta, f = tm(np.array([50.0, 50.0, 0.0]), 0.7, np.zeros(3))
    tilt = math.acos(body_z(phi, theta, 0.7)[2])
    assert tilt == pytest.approx(math.radians(30.0)) and f[2] == pytest.approx(9.81)
    # the thrust is what the measured body z axis can give of the thrust vector
    thrust = tm(np.zeros(3), 0.0, np.array([math.radians(60.0), 0.0, 0.0]))[0]
    assert thrust == pytest.approx(9.81 * 0.5)


@pytest.mark.parametrize("lag", [0.0, 0.2])
def test_the_prediction_matrices_equal_the_step_recursion(lag: float) -> None:
    m = TranslationModel(0.02, lag, 12)
    rng = np.random.default_rng(3)
    z = rng.standard_normal((m.n, 3))
    U = rng.standard_normal((12, 5, 3))
    p, v = m.predict(z, U)
    for j in range(5):
        zz = z.copy()
        for i in range(12):
            zz = m.step(zz, U[i, j])
            assert np.allclose(zz[0], p[i, j]) and np.allclose(zz[1], v[i, j])


SMALL = {"samples": 64, "horizon": 20, "iterations": 2}


@pytest.mark.parametrize("name", list(OUTER_LOOPS))
def test_outer_loops_push_towards_the_reference_and_repeat_with_the_seed(name: str) -> None:
    def run(seed: int) -> np.ndarray:
        ctl = OUTER_LOOPS[name](PositionConfig(seed=seed, **SMALL))
        ctl.reset(np.zeros(6), 0.0, hover_at(np.array([1.0, -1.0, 0.5])))
        return np.array([ctl.step(0.02 * k, np.zeros(6)) for k in range(3)])

    a = run(0)
    assert a[0, 0] > 0 and a[0, 1] < 0 and a[0, 2] > 0
    assert np.array_equal(a, run(0))
    if name != "lqr":
        assert not np.array_equal(a, run(1))


def test_the_rmcmpc_outer_loop_removes_a_constant_wind_offset() -> None:
    """On its own model with a constant extra acceleration (the wind), RMCMPC returns to
    the reference; MCMPC keeps an offset."""
    final = {}
    for name in ("rmcmpc", "mcmpc"):
        cfg = PositionConfig(samples=64, horizon=50, iterations=2)
        ctl = OUTER_LOOPS[name](cfg)
        m = ctl.model
        z = np.zeros((m.n, 3))
        ctl.reset(np.zeros(6), 0.0, hover_at(np.zeros(3)))
        w = np.array([0.5, -0.3, 0.0])  # [m/s^2]
        for k in range(300):
            u = ctl.step(k * cfg.dt, np.concatenate([z[0], z[1]]))
            z = m.step(z, u)
            z[1] += w * cfg.dt
            z[0] += 0.5 * w * cfg.dt ** 2
        final[name] = float(np.linalg.norm(z[0]))
    assert final["rmcmpc"] < 0.03 and final["mcmpc"] > 0.1, final


def test_a_new_attitude_target_reaches_the_attitude_controller_at_once() -> None:
    cfg = PositionConfig(**SMALL)
    cas = Cascade(OUTER_LOOPS["lqr"](cfg), make_controller("lqr"))
    x = np.zeros(15)
    cas.reset(x, 0.0, hover_at(np.array([1.0, 0.0, 0.0])))  # the reference 1 m ahead in x
    f = cas.step(0.0, x)
    assert cas.attitude_target[1] > 0  # pitch up the nose ...
    assert cas.tau[1] > 0  # ... which the attitude controller commands in the same step
    assert f[2] > f[0]  # rotor 3 (back) above rotor 1 (front)
    target = cas.held(np.array([0.0, 0.002, 0.2]))
    assert target.shape == (3, 6) and np.all(target == target[0]) and not target[:, 3:].any()


@pytest.mark.parametrize(("key", "value", "needle"), [
    ("samples", 0, "[position] samples"), ("tilt_max", 2.0, "[position] tilt_max"),
    ("Q_p", [1, -1, 1], "[position] Q_p"), ("lag", -0.1, "[position] lag"),
    ("R", 0, "[position] R"), ("elite", 500, "[position] elite"),
    ("Q_lqr", [1, 0, 1], "[position] Q_lqr"), ("bogus", 1, "[position] bogus"),
    ("horizon", 10**6, "[position] horizon")])
def test_bad_position_values_are_one_line_naming_file_table_and_key(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], key: str, value: object,
        needle: str) -> None:
    f = tmp_path / "c.toml"
    f.write_text(f"[position]\n{key} = {value!r}\n".replace("'", '"'))
    with pytest.raises(ConfigError):
        build_config({"position": {key: value}})
    one_line(*cli(["config", str(f)], capsys), str(f), needle)
    one_line(*cli(["fly", "--scenario", "hover", "--controller", "lqr",
                   "--controller-config", str(f)], capsys), needle)


def test_position_flags_are_checked_and_refused_where_unused(
        capsys: pytest.CaptureFixture[str]) -> None:
    one_line(*cli(["fly", "--scenario", "hover", "--controller", "lqr",
                   "--position-samples", "0"], capsys), "--position-samples")
    one_line(*cli(["fly", "--scenario", "hover", "--controller", "lqr",
                   "--position-sigma", "0.5"], capsys), "--position-sigma", "lqr")
    one_line(*cli(["run", "--controller", "lqr", "--condition", "1",
                   "--position-dt", "0.04"], capsys), "--position-dt")
    one_line(*cli(["fly", "--scenario", "hover", "--controller", "rmcmpc",
                   "--position-dt", "0.003"], capsys), "multiple")


def test_config_print_shows_the_position_table(capsys: pytest.CaptureFixture[str]) -> None:
    from cosim.cli import main

    assert main(["config", "--print"]) == 0
    text = capsys.readouterr().out
    table = text[text.index("[position]"):]
    assert "samples = 200" in table and "lag = 0.25" in table and "Q_lqr = " in table
