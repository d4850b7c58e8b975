"""Tests of :class:`cosim.plant.vehicle.FullVehiclePlant` on our ``QuadrotorFull`` FMU
(built once per session in conftest), FMI 2.0 and 3.0, run for real through fmpy."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from cosim.plant.fmu import PlantRuntimeError
from cosim.plant.maps import PlantMap
from cosim.plant.names import PlantLoadError
from cosim.plant.vehicle import FullVehiclePlant, allocation_matrix, default_full_vehicle_fmu

HOVER = 1.0 * 9.81 / 4.0  # M g / 4 [N]
DT = 0.01


def fly(plant: FullVehiclePlant, steps: int, f_cmd, wind=(0.0, 0.0, 0.0), d=(0.0, 0.0, 0.0),
        t0: float = 0.0) -> np.ndarray:  # fmt: skip
    """Outputs (steps + 1, 15) with the inputs held."""
    out = [plant.read()]
    for k in range(steps):
        plant.write(f_cmd, wind, d)
        plant.do_step(t0 + k * DT, DT)
        out.append(plant.read())
    return np.array(out)


@pytest.fixture(params=[2, 3])
def fmu(request, full_vehicle_fmu: Path, full_vehicle_fmu3: Path) -> Path:
    return full_vehicle_fmu if request.param == 2 else full_vehicle_fmu3


def test_outputs_are_the_documented_names() -> None:
    assert FullVehiclePlant.OUTPUTS == ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi",
                                        "omega_x", "omega_y", "omega_z", "tau_x", "tau_y",
                                        "tau_z")  # fmt: skip


def test_hover_holds(fmu: Path) -> None:
    with FullVehiclePlant(fmu) as plant:
        plant.require(wind=True, disturbance=True, dt=DT)
        plant.start({"x_0": 1.0, "y_0": -1.0, "z_0": 2.0, "psi_0": 0.5})
        out = fly(plant, 100, [HOVER] * 4)
    assert out.shape == (101, 15)
    start = np.array([1.0, -1.0, 2.0, 0, 0, 0, 0, 0, 0.5, 0, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(out, np.tile(start, (101, 1)), rtol=0, atol=1e-12)


def test_free_fall_and_wind(fmu: Path) -> None:
    rest = dict.fromkeys(("f_1_0", "f_2_0", "f_3_0", "f_4_0"), 0.0)
    with FullVehiclePlant(fmu) as plant:
        plant.start({"z_0": 10.0, **rest})
        out = fly(plant, 50, [0.0] * 4, wind=(0.5, 0.0, 0.0))
    t = np.arange(51) * DT
    np.testing.assert_allclose(out[:, 2], 10.0 - 9.81 * t**2 / 2, rtol=0, atol=1e-9)
    np.testing.assert_allclose(out[:, 0], 0.5 * t**2 / 2, rtol=0, atol=1e-9)  # M = 1 kg


def test_moments_follow_the_rotor_commands(full_vehicle_fmu: Path) -> None:
    f_cmd = np.array([2.0, 2.6, 2.3, 2.5])
    with FullVehiclePlant(full_vehicle_fmu, start_values={"n_substeps": 4}) as plant:
        plant.start()
        out = fly(plant, 60, f_cmd)  # 0.6 s = 30 T_a: the lag has settled
    expected = allocation_matrix(0.3, 0.02) @ f_cmd
    np.testing.assert_allclose(out[-1, 12:], expected[1:], rtol=0, atol=1e-12)


def test_fmu_state_restores_the_flight(full_vehicle_fmu: Path) -> None:
    with FullVehiclePlant(full_vehicle_fmu) as plant:
        plant.start({"vx_0": 1.0})
        fly(plant, 10, [2.5, 2.4, 2.5, 2.4])
        saved = plant.save_state()
        first = fly(plant, 10, [2.5, 2.4, 2.5, 2.4], t0=0.1)
        plant.restore_state(saved)
        plant.free_state(saved)
        np.testing.assert_array_equal(fly(plant, 10, [2.5, 2.4, 2.5, 2.4], t0=0.1), first)


def test_default_fmu_is_built_and_returned() -> None:
    path = default_full_vehicle_fmu()
    assert path.name == "QuadrotorFull.fmu" and path.is_file()
    assert default_full_vehicle_fmu() == path
    assert FullVehiclePlant(path).model_name == "QuadrotorFull"


# ------------------------------------------------------------- refusals


def test_a_missing_file_is_refused_naming_it(tmp_path: Path) -> None:
    missing = tmp_path / "nothing.fmu"
    with pytest.raises(PlantLoadError, match=rf"^{missing}: plant FMU file does not exist"):
        FullVehiclePlant(missing)


def test_the_attitude_fmu_is_refused_naming_the_variable(quadrotor_fmu: Path) -> None:
    with pytest.raises(PlantLoadError) as info:
        FullVehiclePlant(quadrotor_fmu)
    assert str(info.value).startswith(f"{quadrotor_fmu}: x: no variable 'x' in the FMU")
    with pytest.raises(TypeError, match="VehicleMap"):
        FullVehiclePlant(quadrotor_fmu, PlantMap.identity())  # type: ignore[arg-type]


def test_bad_start_values_are_refused_naming_them(full_vehicle_fmu: Path) -> None:
    with pytest.raises(PlantLoadError, match=rf"^{full_vehicle_fmu}: start value k_yawn: no "
                                             r"such variable in the FMU \(did you mean k_yaw"):
        FullVehiclePlant(full_vehicle_fmu, start_values={"k_yawn": 1.0})
    with pytest.raises(PlantLoadError, match=r"start value thrust: FMU variable 'thrust' is an "
                                             r"output"):  # fmt: skip
        FullVehiclePlant(full_vehicle_fmu, start_values={"thrust": 1.0})
    with pytest.raises(PlantLoadError, match=r"start value f_cmd_1: this variable is already set"):
        FullVehiclePlant(full_vehicle_fmu, start_values={"f_cmd_1": 1.0})
    plant = FullVehiclePlant(full_vehicle_fmu)
    with pytest.raises(ValueError, match=r"x0: unknown initial-state name 'z0' \(did you mean"):
        plant.start({"z0": 1.0})
    with pytest.raises(ValueError, match=r"x0\['z_0'\] must be finite"):
        plant.start({"z_0": math.nan})
    plant.close()


def test_an_fmu_refusal_at_initialisation_is_a_runtime_error(full_vehicle_fmu: Path) -> None:
    plant = FullVehiclePlant(full_vehicle_fmu, start_values={"f_max": 2.0})
    assert plant.start_value_origins() == {"f_max": ("start value", 2.0)}
    with pytest.raises(PlantRuntimeError, match=r"parameter f_1_0 = 2.4525 must be in "
                                                r"0..f_max = 2"):  # fmt: skip
        plant.start()
    plant.close()


def test_bad_inputs_are_refused(full_vehicle_fmu: Path) -> None:
    with FullVehiclePlant(full_vehicle_fmu) as plant:
        with pytest.raises(RuntimeError, match="call start"):
            plant.read()
        plant.start()
        with pytest.raises(ValueError, match=r"f_cmd must have shape \(4,\) \[N\]"):
            plant.write([1.0, 2.0, 3.0])
        with pytest.raises(ValueError, match=r"wind must be finite \[N\]"):
            plant.write([1.0] * 4, wind=(math.inf, 0.0, 0.0))
        plant.write([HOVER] * 4)
        plant.do_step(0.0, DT)
