"""``cosim.simulate``: the same data as ``cosim run``, a light ``import cosim``, clear errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cli_run
import numpy as np
import pytest

import cosim

ROOT = Path(__file__).resolve().parents[1]


def _cosim_run(*args: str) -> subprocess.CompletedProcess[str]:
    """``cosim run ARGS`` in this process (tests/cli_run.py), as subprocess.run reports it."""
    return cli_run.run(["run", *args], cwd=ROOT)


def _as_written(x: np.ndarray) -> np.ndarray:
    """The values as ``result.csv`` holds them (12 significant digits)."""
    return np.array([float(f"{v:.12g}") for v in x])


def _assert_same_as_csv(result: cosim.Result, out: Path) -> None:
    csv = out / "result.csv"
    header = csv.read_text().splitlines()[0].split(",")
    assert list(result.data.dtype.names) == header
    written = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
    assert written.shape == (result.data.shape[0], len(header))
    for i, name in enumerate(header):
        if name == "compute_time":
            continue
        np.testing.assert_array_equal(_as_written(result.data[name]), written[:, i],
                                      err_msg=f"column {name}")


@pytest.mark.parametrize(("controller", "flags", "options"), [
    ("lqr", [], {}),
    ("mcmpc", ["--samples", "64", "--horizon", "10"], {"samples": 64, "horizon": 10}),
])
def test_simulate_equals_cosim_run(controller: str, flags: list[str], options: dict,
                                   quadrotor_fmu: Path, tmp_path: Path) -> None:
    # mcmpc: a plant given by path (isolated in both); lqr: the default plant (ours, in-process)
    plant = quadrotor_fmu if controller == "mcmpc" else None
    result = cosim.simulate(controller, 2, duration=0.1, seed=3, plant=plant, **options)
    plant_flag = ["--plant", str(quadrotor_fmu)] if plant is not None else []
    proc = _cosim_run("--controller", controller, "--condition", "2", "--duration", "0.1",
                      "--seed", "3", *flags, *plant_flag, "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    _assert_same_as_csv(result, tmp_path)
    assert result.complete and result.error is None
    # the indices as cosim run prints them, both conventions
    assert result.format_indices() in proc.stdout
    assert set(result.indices) >= {"per-step", "integral", "peak_abs_u_Nm"}
    per_step = result.indices["per-step"]["ISE"]["phi"]
    assert result.indices["integral"]["ISE"]["phi"] == pytest.approx(per_step * 0.002)
    assert result.data.shape[0] == 51  # 50 control steps and the final state row


def test_result_config_plot_and_save(tmp_path: Path) -> None:
    result = cosim.simulate("mcmpc", 1, duration=0.02, seed=1, samples=32, horizon=5,
                            preset="paper-literal")
    sampling = result.config["sampling"]
    assert (sampling["samples"], sampling["horizon"]) == (32, 5)
    assert (sampling["preset"], sampling["sigma"], sampling["iterations"]) == (
        "paper-literal", 0.1, 1)
    assert "u_n_x" not in result.data.dtype.names  # MCMPC has no u_n/u_s parts
    fig = result.plot()
    assert len(fig.axes) == 2  # attitude and command
    folder = result.save(tmp_path / "run")
    assert (folder / "result.csv").is_file() and (folder / "run.json").is_file()


def test_controller_file_under_the_options(tmp_path: Path) -> None:
    path = tmp_path / "vehicle.toml"
    path.write_text("[model]\nJ_xx = 0.013\n\n[sampling]\nsamples = 24\nhorizon = 8\n")
    result = cosim.simulate("mcmpc", 1, duration=0.01, controller_config=path, horizon=5)
    assert result.config["model"]["J_xx"] == 0.013
    assert (result.config["sampling"]["samples"], result.config["sampling"]["horizon"]) == (24, 5)
    assert result.config["file"]["path"] == str(path)
    assert repr(result) == "Result(controller='mcmpc', condition=1, seed=0, rows=6, complete=True)"


def test_rmcmpc_reports_its_parts() -> None:
    result = cosim.simulate("rmcmpc", 2, duration=0.01, samples=16, horizon=4)
    names = result.data.dtype.names
    assert {"u_n_x", "u_s_z"} <= set(names)
    k = result.run.n_steps
    u = result.data["u_x"][:k]
    np.testing.assert_allclose(u, result.data["u_n_x"][:k] + result.data["u_s_x"][:k],
                               rtol=0, atol=1e-15)
    assert len(result.plot().axes) == 3


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"samplez": 10}, "samplez: unknown controller option (did you mean samples"),
    ({"samples": 0}, "samples:"),
    ({"controller": "lqr", "sigma": 0.1}, "does not take option(s) sigma"),
    ({"controller": "pid"}, "unknown controller 'pid'"),
    ({"condition": 9}, "condition must be 1-8"),
    ({"seed": -1}, "seed must be"),
    ({"duration": 0.001}, "duration"),
])
def test_bad_arguments_are_named(kwargs: dict, message: str) -> None:
    args = {"controller": "mcmpc", "condition": 1, "duration": 0.01, **kwargs}
    with pytest.raises(ValueError) as info:
        cosim.simulate(**args)
    assert message in str(info.value)


def test_import_cosim_is_light() -> None:
    code = ("import cosim, sys; from cosim import simulate, Result; "
            "print('numba' in sys.modules, 'fmpy' in sys.modules, 'matplotlib' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, check=True).stdout
    assert out.split() == ["False", "False", "False"]


def test_unknown_attribute() -> None:
    with pytest.raises(AttributeError, match="no attribute 'simulat'"):
        cosim.simulat  # noqa: B018


def test_example_runs(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / "simulate.py"),
                           "--duration", "0.05", "--out", str(tmp_path)],
                          capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "rmcmpc: 26 rows" in proc.stdout and "mcmpc: 26 rows" in proc.stdout
    assert (tmp_path / "rmcmpc.png").stat().st_size > 0
