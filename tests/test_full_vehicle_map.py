"""A third-party whole-vehicle FMU through a vehicle map (cosim.plant.maps.VehicleMap).

The test plant (tests/third_party/quadrotor_ned.py, built with pythonfmu) is
in north-east-down with attitude in degrees and takes thrust and moments;
its map (quadrotor_ned.toml) turns signs and units. Since the rotor lag is
linear, it flies our ``QuadrotorFull``'s trajectories for the same rotor
commands, which :class:`FullVehiclePlant` mixes into thrust and moments.
``cosim inspect`` suggests that map.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
from third_party.fmus import MAPS, build_plant

from cosim.plant.fmu import PlantRuntimeError
from cosim.plant.inspection import SUGGESTION_HEADER, inspect_fmu
from cosim.plant.maps import PlantMapError, VehicleMap
from cosim.plant.names import PlantLoadError
from cosim.plant.vehicle import FullVehiclePlant

HOVER = 1.0 * 9.81 / 4.0  # M g / 4 [N]
DT = 0.01


@pytest.fixture(scope="module")
def ned(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_plant("ned", tmp_path_factory.mktemp("vehicle_fmus"))


def ned_map(**edit: object) -> VehicleMap:
    data = tomllib.loads(MAPS["ned"].read_text())
    for key, value in edit.items():
        table, name = key.split("__")
        if value is None:
            del data[table][name]
        else:
            data[table][name] = value
    return VehicleMap.from_dict(data, source=str(MAPS["ned"]))


def fly(plant: FullVehiclePlant, x0: dict[str, float], inputs, steps: int) -> np.ndarray:
    plant.start(x0, dt=DT)
    out = [plant.read()]
    for k in range(steps):
        plant.write(*inputs(k))
        plant.do_step(k * DT, DT)
        out.append(plant.read())
    plant.close()
    return np.array(out)


def test_the_map_flies_our_vehicle_s_trajectory(ned: Path, full_vehicle_fmu: Path) -> None:
    rng = np.random.default_rng(7)
    f_cmd = HOVER + rng.uniform(-0.1, 0.1, (60, 4))
    wind = rng.uniform(-0.5, 0.5, (60, 3))
    inputs = lambda k: (f_cmd[k], wind[k], (0.0, 0.0, 0.0))  # noqa: E731
    x0 = {"x_0": 0.5, "y_0": -0.4, "z_0": 3.0, "vx_0": 0.2, "vy_0": 0.3, "vz_0": -0.1,
          "phi_0": 0.1, "theta_0": -0.15, "psi_0": 0.4, "omega_x_0": 0.2, "omega_y_0": -0.3,
          "omega_z_0": 0.25}  # fmt: skip
    ours = fly(FullVehiclePlant(full_vehicle_fmu, start_values={"n_substeps": 4}), x0,
               inputs, 60)  # fmt: skip
    plant = FullVehiclePlant(ned, ned_map())
    assert plant.has_wrench_inputs and plant.has_wind and not plant.has_disturbance
    theirs = fly(plant, x0, inputs, 60)
    assert np.abs(ours[:, 1] - ours[0, 1]).max() > 0.1  # it moves sideways and turns
    assert np.abs(ours[:, 8] - ours[0, 8]).max() > 0.1
    np.testing.assert_allclose(theirs, ours, rtol=0, atol=1e-10)


def test_hover_and_free_fall(ned: Path) -> None:
    hover = fly(FullVehiclePlant(ned, ned_map()), {"z_0": 2.0},
                lambda _k: ([HOVER] * 4, (0, 0, 0), (0, 0, 0)), 50)  # fmt: skip
    np.testing.assert_allclose(hover[:, 2], 2.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(hover[:, [0, 1, 3, 4, 5, 6, 7, 8]], 0.0, rtol=0, atol=1e-12)
    fall = fly(FullVehiclePlant(ned, ned_map(), start_values={"thrust0": 0.0}), {"z_0": 10.0},
               lambda _k: ([0.0] * 4, (0, 0, 0), (0, 0, 0)), 50)  # fmt: skip
    t = np.arange(51) * DT
    np.testing.assert_allclose(fall[:, 2], 10.0 - 9.81 * t**2 / 2, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fall[:, 5], -9.81 * t, rtol=0, atol=1e-9)


def test_the_allocation_of_the_map_is_used(ned: Path) -> None:
    f_cmd = np.array([2.0, 2.6, 2.3, 2.5])
    plant = FullVehiclePlant(ned, ned_map(allocation__L=0.25, allocation__k_yaw=0.01))
    out = fly(plant, {}, lambda _k: (f_cmd, (0, 0, 0), (0, 0, 0)), 60)  # 30 T_a: settled
    np.testing.assert_allclose(out[-1, 12:], [0.25 * (2.6 - 2.5), 0.25 * (2.3 - 2.0),
                                              0.01 * (2.0 - 2.6 + 2.3 - 2.5)],
                               rtol=0, atol=1e-12)  # fmt: skip


def test_what_the_fmu_lacks_is_refused(ned: Path) -> None:
    plant = FullVehiclePlant(ned, ned_map())
    plant.require(wind=True, dt=DT)
    with pytest.raises(PlantLoadError, match=rf"^{ned}: the run applies d_x, d_y, d_z, but the "
                                             rf"plant map {MAPS['ned']} maps no such inputs"):
        plant.require(disturbance=True)
    with pytest.raises(PlantLoadError, match=r"needs f_1_0 = 2, but plant map .* has no "
                                             r"\[initial\] f_1_0"):  # fmt: skip
        plant.start({"f_1_0": 2.0})
    plant.start({"x_0": 1.0})
    with pytest.raises(PlantRuntimeError, match=r"d = \[0.0, 0.1, 0.0\] but the plant has no "
                                                r"d inputs .*variable d_x"):  # fmt: skip
        plant.write([HOVER] * 4, (0, 0, 0), (0.0, 0.1, 0.0))
    plant.close()
    no_wind = FullVehiclePlant(ned, ned_map(inputs__wind_x=None, inputs__wind_y=None,
                                            inputs__wind_z=None))  # fmt: skip
    with pytest.raises(PlantLoadError, match="maps no such inputs"):
        no_wind.require(wind=True)


def test_bad_maps_are_refused_naming_the_file_and_the_key(ned: Path) -> None:
    where = str(MAPS["ned"])
    with pytest.raises(PlantMapError, match=rf"^{where}: \[inputs\] maps both: map one of "
                                            r"f_cmd_1, .* or thrust_cmd, "):  # fmt: skip
        ned_map(inputs__f_cmd_1="a", inputs__f_cmd_2="b", inputs__f_cmd_3="c",
                inputs__f_cmd_4="d")  # fmt: skip
    with pytest.raises(PlantMapError, match=rf"^{where}: \[inputs\] maps thrust_cmd, tau_cmd_x, "
                                            r"tau_cmd_y but not tau_cmd_z"):  # fmt: skip
        ned_map(inputs__tau_cmd_z=None)
    with pytest.raises(PlantMapError, match=rf"^{where}: \[outputs\] is missing vz"):
        ned_map(outputs__vz=None)
    with pytest.raises(PlantMapError, match=rf"^{where}: \[allocation\] k_yaw: must be a "
                                            r"positive finite number \[m\], got -0.1"):
        ned_map(allocation__k_yaw=-0.1)
    with pytest.raises(PlantMapError, match=rf"^{where}: \[allocation\] arm: unknown name"):
        ned_map(allocation__arm=0.3)
    with pytest.raises(PlantLoadError, match=rf"^{ned}: plant map {where}: \[outputs\] z: no "
                                             r"variable 'pos.down' in the FMU \(did you mean"):
        FullVehiclePlant(ned, ned_map(outputs__z="pos.down"))
    with pytest.raises(PlantLoadError, match=r"\[inputs\] thrust_cmd: FMU variable 'vel.d' is "
                                             r"an output"):  # fmt: skip
        FullVehiclePlant(ned, ned_map(inputs__thrust_cmd="vel.d"))



# ------------------------------------------------------------- cosim inspect


def suggested(report: str) -> VehicleMap:
    text = report[report.index(SUGGESTION_HEADER):]
    return VehicleMap.from_dict(tomllib.loads(text), source="suggestion")


def test_inspect_suggests_the_vehicle_map_of_a_ned_fmu(ned: Path) -> None:
    report = inspect_fmu(ned)
    assert "a vehicle map for cosim.plant.vehicle.FullVehiclePlant" in report
    assert "needs no" not in report
    pm = suggested(report)
    shipped = ned_map()
    assert dict(pm.outputs) == dict(shipped.outputs)
    assert dict(pm.inputs) == dict(shipped.inputs)
    assert dict(pm.initial) == dict(shipped.initial)
    assert pm.has_wrench_inputs and "# L = 0.3  # arm [m]" in report
    assert "# thrust0 = 9.81" in report  # a parameter left to [start]
    FullVehiclePlant(ned, pm).close()  # the suggestion loads


def test_inspect_of_our_vehicle_needs_no_map(full_vehicle_fmu: Path, capsys) -> None:
    from cosim.cli import main

    assert main(["inspect", str(full_vehicle_fmu)]) == 0
    report = capsys.readouterr().out
    assert "model name       QuadrotorFull" in report
    assert "it needs no vehicle map" in report
    pm = suggested(report)
    ident = VehicleMap.identity()
    assert dict(pm.outputs) == dict(ident.outputs)
    assert dict(pm.inputs) == dict(ident.inputs)
    assert dict(pm.initial) == dict(ident.initial)
    assert '# thrust_cmd = "..."' in report and "[allocation]" not in report


def test_an_attitude_fmu_still_gets_a_plant_map(quadrotor_fmu: Path) -> None:
    report = inspect_fmu(quadrotor_fmu)
    assert "needs no plant map" in report and "vehicle map" not in report
