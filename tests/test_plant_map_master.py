"""Third-party plant FMUs through the master (cosim.master.run_closed_loop).

* The degree-valued plant with other names and no disturbance inputs, run
  with its plant map, gives our FMU's trajectory on the same scenario.
* The mismatch plant (inertias +30 %, actuator lag 0.03 s) is our FMU with
  those parameters, and RMCMPC and MCMPC run against it on conditions 1, 2.
* A failing plant ends the run with the time, the variable and its log,
  keeping the partial result.

Tiny sampling controllers (P = 64, H = 10, I = 1) and 0.3-0.5 s runs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from third_party.fmus import MAPS, build_all

from cosim.controllers import make_controller
from cosim.master import run_closed_loop
from cosim.plant.fmu import FmuPlant, PlantLoadError
from cosim.plant.maps import PlantMap
from cosim.scenario import condition

TINY = {"samples": 64, "horizon": 10, "iterations": 1, "sigma": 0.01}
MISMATCH_START = {"J_xx": 0.013, "J_yy": 0.0143, "J_zz": 0.0195, "T_a": 0.03}


@pytest.fixture(scope="module")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return build_all(tmp_path_factory.mktemp("master_fmus"))


def run(plant: FmuPlant, name: str, cond: int, duration: float, seed: int = 0):  # noqa: ANN201
    ctrl = make_controller(name, seed=seed, **TINY)  # type: ignore[arg-type]
    return run_closed_loop(plant, ctrl, condition(cond), duration=duration, seed=seed)


def test_deg_plant_gives_our_trajectory(fmus: dict[str, Path], quadrotor_fmu: Path) -> None:
    ours = run(FmuPlant(quadrotor_fmu), "mcmpc", 1, 0.5)
    theirs = run(FmuPlant(fmus["deg"], PlantMap.from_toml(MAPS["deg"])), "mcmpc", 1, 0.5)
    assert ours.complete and theirs.complete, (ours.error, theirs.error)
    assert theirs.n_steps == ours.n_steps == 250
    np.testing.assert_allclose(theirs.outputs[0, :3], np.radians([40, -30, 20]), atol=1e-12)
    # Same RK4, same inputs: only the deg <-> rad round trips differ (~1e-16),
    # which the closed loop carries along without growing past 1e-9.
    diff = np.abs(theirs.outputs[:, :6] - ours.outputs[:, :6])
    assert diff.max() < 1e-9, diff.max(axis=0)
    np.testing.assert_allclose(theirs.command, ours.command, atol=1e-9)
    assert np.all(np.isnan(theirs.outputs[:, 6:]))  # no actuator outputs
    assert np.abs(ours.outputs[-1, :3] - ours.outputs[0, :3]).max() > 0.01  # it moved


def test_deg_plant_refuses_a_disturbed_condition(fmus: dict[str, Path]) -> None:
    plant = FmuPlant(fmus["deg"], PlantMap.from_toml(MAPS["deg"]))
    ctrl = make_controller("mcmpc", **TINY)  # type: ignore[arg-type]
    with pytest.raises(PlantLoadError, match="maps no disturbance inputs") as info:
        run_closed_loop(plant, ctrl, condition(2), duration=0.1)
    assert str(MAPS["deg"]) in str(info.value)


def test_mismatch_plant_is_our_fmu_with_mismatched_parameters(
    fmus: dict[str, Path], quadrotor_fmu: Path
) -> None:
    pm = PlantMap.from_toml(MAPS["mismatch"])
    theirs = run(FmuPlant(fmus["mismatch"], pm), "mcmpc", 2, 0.3)
    ours = run(FmuPlant(quadrotor_fmu, start_values=MISMATCH_START), "mcmpc", 2, 0.3)
    nominal = run(FmuPlant(quadrotor_fmu), "mcmpc", 2, 0.3)
    assert theirs.complete and ours.complete and nominal.complete
    np.testing.assert_allclose(theirs.outputs, ours.outputs, atol=1e-9)
    assert np.abs(theirs.outputs - nominal.outputs).max() > 1e-3  # the mismatch shows


def test_rmcmpc_and_mcmpc_on_the_mismatch_plant(fmus: dict[str, Path]) -> None:
    pm = PlantMap.from_toml(MAPS["mismatch"])
    table = {}
    for cond in (1, 2):
        for name in ("rmcmpc", "mcmpc"):
            result = run(FmuPlant(fmus["mismatch"], pm), name, cond, 0.5)
            assert result.complete, result.error
            assert result.divergence() is None
            ind = result.indices().get("per-step")
            table[(cond, name)] = ind
            for key in ("ISE", "ITAE", "IAE"):
                assert np.all(np.isfinite(ind[key])) and np.all(ind[key] > 0)
            assert result.u_n is not None if name == "rmcmpc" else True
    for key, ind in sorted(table.items()):
        print(key, {k: np.round(v, 4).tolist() for k, v in ind.items() if k in ("ISE", "IAE")})
    # the disturbance is felt: condition 2 differs from condition 1
    assert not np.allclose(table[(2, "mcmpc")]["IAE"], table[(1, "mcmpc")]["IAE"])


def test_failing_plant_keeps_the_partial_result(fmus: dict[str, Path]) -> None:
    pm = PlantMap.from_dict(
        {
            "outputs": {k: k for k in ("phi", "theta", "psi", "omega_x", "omega_y", "omega_z")},
            "inputs": {f"tau_cmd_{a}": f"tau_cmd_{a}" for a in "xyz"},
        },
        source="faulty-map",
    )
    plant = FmuPlant(fmus["faulty"], pm, start_values={"fail_at": 0.1})
    result = run(plant, "mcmpc", 5, 0.5)
    assert not result.complete
    assert "solver failure at t = 0.098 s" in result.error
    assert result.error_time == pytest.approx(0.098)
    assert 45 <= result.n_steps <= 50
    assert np.all(np.isfinite(result.outputs[: result.n_steps, :6]))

    plant = FmuPlant(fmus["faulty"], pm, start_values={"nan_at": 0.05})
    result = run(plant, "mcmpc", 5, 0.5)
    assert not result.complete
    assert "output theta" in result.error and "is nan" in result.error
    assert result.error_time == pytest.approx(0.05)

    with pytest.raises(PlantLoadError, match="non-zero attitude"):
        run(FmuPlant(fmus["faulty"], pm), "mcmpc", 1, 0.1)


def test_cli_run_with_a_plant_map(
    fmus: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from cosim.cli import main

    common = ["run", "--controller", "mcmpc", "--duration", "0.04", "--samples", "32",
              "--horizon", "8", "--plant", str(fmus["deg"]), "--out", str(tmp_path / "r")]
    assert main([*common, "--condition", "1", "--plant-map", str(MAPS["deg"])]) == 0
    assert (tmp_path / "r" / "result.csv").exists()
    capsys.readouterr()
    # a disturbed condition the map cannot serve: one line, exit 2, before any step
    assert main([*common, "--condition", "2", "--plant-map", str(MAPS["deg"])]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "maps no disturbance inputs" in err
    # a third-party FMU without its map
    assert main([*common, "--condition", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "no variable 'phi'" in err and "--plant-map" in err
    # a broken map
    bad = tmp_path / "bad.toml"
    bad.write_text('[outputs]\nphi = { name = "att.roll", scale = 0 }\n')
    assert main([*common, "--condition", "1", "--plant-map", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert str(bad) in err and "[outputs] phi: scale must be a finite non-zero number" in err
