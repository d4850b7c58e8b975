"""Load-time and run-time checks of FmuPlant on FMUs our build script did not make.

The FMUs are built during the tests by pythonfmu from tests/third_party/;
broken variants are copies with an edited modelDescription.xml or members
left out.
"""

from __future__ import annotations

import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
from third_party.fmus import MAPS, broken_copy, build_plant, sub

from cosim.plant.fmu import FmuPlant, PlantLoadError, PlantRuntimeError
from cosim.plant.maps import PlantMap

RAD = math.pi / 180.0
OURS6 = ("phi", "theta", "psi", "omega_x", "omega_y", "omega_z")


@pytest.fixture(scope="session")
def third_party_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The pythonfmu test plants, built once per session."""
    out = tmp_path_factory.mktemp("third_party_fmus")
    return {name: build_plant(name, out) for name in ("deg", "mismatch", "faulty")}


@pytest.fixture(scope="session")
def deg_map() -> PlantMap:
    return PlantMap.from_toml(MAPS["deg"])


def deg_dict(**changes: dict) -> dict:
    """The deg plant's map as a dict, with whole tables replaced by ``changes``."""
    import tomllib

    data = tomllib.loads(MAPS["deg"].read_text())
    for table, entries in changes.items():
        data[table] = {**data.get(table, {}), **entries}
    return data


def faulty_map() -> PlantMap:
    return PlantMap.from_dict(
        {
            "outputs": {k: k for k in OURS6},
            "inputs": {f"tau_cmd_{a}": f"tau_cmd_{a}" for a in "xyz"},
        },
        source="faulty-map",
    )


def load_error(path: Path, plant_map: PlantMap | None = None, **kw: object) -> str:
    with pytest.raises(PlantLoadError) as info:
        FmuPlant(path, plant_map, **kw)  # type: ignore[arg-type]
    message = str(info.value)
    assert str(path) in message
    return message


# --------------------------------------------------------------- happy path
def test_deg_plant_runs_in_si(third_party_fmus: dict[str, Path], deg_map: PlantMap) -> None:
    x0 = np.array([40 * RAD, -30 * RAD, 20 * RAD, 0.1, 0.0, 0.0])
    with FmuPlant(third_party_fmus["deg"], deg_map) as plant:
        assert plant.model_name == "QuadrotorDeg" and plant.guid
        plant.require(n_measured=6, disturbance=False, initial_state=True, dt=0.002)
        plant.start(x0, 0.0, 0.002)
        y = plant.read()
        assert y.shape == (9,)
        np.testing.assert_allclose(y[:6], x0, rtol=1e-12, atol=1e-15)
        assert np.all(np.isnan(y[6:]))
        for k in range(5):
            plant.write(np.array([0.01, 0.0, 0.0]), np.zeros(3))
            plant.do_step(k * 0.002, 0.002)
        assert plant.read()[3] > 0.1  # the roll command accelerates roll
    plant.close()  # idempotent


def test_restart_gives_the_same_trajectory(
    third_party_fmus: dict[str, Path], deg_map: PlantMap
) -> None:
    runs = []
    with FmuPlant(third_party_fmus["deg"], deg_map) as plant:
        for _ in range(2):
            plant.start(np.array([0.2, 0.1, 0.0, 0.0, 0.0, 0.0]), 0.0, 0.002)
            for k in range(10):
                plant.write(np.array([0.02, -0.01, 0.005]), np.zeros(3))
                plant.do_step(k * 0.002, 0.002)
            runs.append(plant.read())
    np.testing.assert_array_equal(runs[0], runs[1])


def test_start_values_override_the_map(
    third_party_fmus: dict[str, Path], deg_map: PlantMap
) -> None:
    finals = []
    for sv in (None, {"Ixx": 0.020}):
        with FmuPlant(third_party_fmus["deg"], deg_map, start_values=sv) as plant:
            plant.start(np.zeros(6), 0.0, 0.002)
            for k in range(20):
                plant.write(np.array([0.01, 0.0, 0.0]), np.zeros(3))
                plant.do_step(k * 0.002, 0.002)
            finals.append(plant.read()[3])
    # twice the inertia, half the roll acceleration
    assert finals[1] == pytest.approx(finals[0] / 2, rel=1e-9)


# ------------------------------------------------------ FMU-level load checks
def test_missing_file(tmp_path: Path) -> None:
    assert "does not exist" in load_error(tmp_path / "none.fmu")


def test_not_a_zip(tmp_path: Path) -> None:
    path = tmp_path / "plain.fmu"
    path.write_text("not an archive")
    assert "not an FMU (not a zip archive)" in load_error(path)


def test_no_model_description(tmp_path: Path) -> None:
    path = tmp_path / "empty.fmu"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("resources/readme.txt", "nothing")
    assert "no modelDescription.xml" in load_error(path)


@pytest.mark.parametrize("version", ["1.0", "3.0-beta.2", "4.0"])
def test_not_fmi2_or_fmi3(third_party_fmus: dict[str, Path], tmp_path: Path, version: str) -> None:
    path = broken_copy(
        third_party_fmus["deg"], tmp_path / "v.fmu",
        edit_xml=sub(r'fmiVersion="2\.0"', f'fmiVersion="{version}"'),
    )
    msg = load_error(path)
    assert f"fmiVersion is '{version}'" in msg and "only FMI 2.0 and 3.0" in msg


def test_no_cosimulation_interface(third_party_fmus: dict[str, Path], tmp_path: Path) -> None:
    path = broken_copy(
        third_party_fmus["deg"], tmp_path / "me.fmu",
        edit_xml=sub(r"<CoSimulation [^>]*/>", '<ModelExchange modelIdentifier="QuadrotorDeg"/>'),
    )
    msg = load_error(path)
    assert "no Co-Simulation interface (Model Exchange only)" in msg


def test_no_binary_for_this_platform(third_party_fmus: dict[str, Path], tmp_path: Path) -> None:
    path = broken_copy(
        third_party_fmus["deg"], tmp_path / "win.fmu", drop=lambda n: n.startswith("binaries/linux")
    )
    msg = load_error(path)
    assert "no binary for this platform (linux64)" in msg
    assert "binaries/linux64/QuadrotorDeg.so is missing" in msg and "win64" in msg


def test_third_party_fmu_without_a_map(third_party_fmus: dict[str, Path]) -> None:
    msg = load_error(third_party_fmus["deg"])
    assert "no variable 'phi' in the FMU" in msg and "--plant-map" in msg


# ------------------------------------------------------ map-level load checks
def test_unknown_name_suggests_the_closest(third_party_fmus: dict[str, Path]) -> None:
    pm = PlantMap.from_dict(deg_dict(outputs={"phi": "att.rol"}), source="m.toml")
    msg = load_error(third_party_fmus["deg"], pm)
    assert "plant map m.toml: [outputs] phi: no variable 'att.rol' in the FMU" in msg
    assert "did you mean att.roll" in msg


@pytest.mark.parametrize(
    ("table", "ours", "fmu_name", "expected"),
    [
        ("inputs", "tau_cmd_x", "rate.p", ("[inputs] tau_cmd_x: FMU variable 'rate.p' is an output",
                                           "cannot be mapped as an input")),
        ("inputs", "tau_cmd_y", "arm_length",
         ("[inputs] tau_cmd_y: FMU variable 'arm_length' is a constant",)),
        ("inputs", "tau_cmd_z", "Izz",
         ("[inputs] tau_cmd_z: FMU variable 'Izz' has causality 'parameter', not 'input'",)),
        ("outputs", "omega_z", "moment_cmd.N",
         ("[outputs] omega_z: FMU variable 'moment_cmd.N' has causality 'input'",)),
        ("initial", "omega_x_0", "I_sum",
         ("[initial] omega_x_0: FMU variable 'I_sum' is a calculatedParameter", "cannot be set")),
        ("initial", "phi_0", "att.roll",
         ("[initial] phi_0: FMU variable 'att.roll' is an output and cannot be set",)),
    ],
)
def test_variable_of_the_wrong_kind(third_party_fmus: dict[str, Path], table: str, ours: str,
                                    fmu_name: str, expected: tuple[str, ...]) -> None:
    data = deg_dict(**{table: {ours: fmu_name}})
    data.get("start", {}).pop(fmu_name, None)  # mapped here, so not also given a start value
    msg = load_error(third_party_fmus["deg"], PlantMap.from_dict(data, source="m.toml"))
    for part in expected:
        assert part in msg


def test_constant_start_value(third_party_fmus: dict[str, Path], deg_map: PlantMap) -> None:
    msg = load_error(third_party_fmus["deg"], deg_map, start_values={"arm_length": 0.25})
    assert "start value arm_length: FMU variable 'arm_length' is a constant" in msg


def test_calculated_parameter_start_value_in_the_map(third_party_fmus: dict[str, Path]) -> None:
    pm = PlantMap.from_dict(deg_dict(start={"I_sum": 0.05}), source="m.toml")
    msg = load_error(third_party_fmus["deg"], pm)
    assert "m.toml: [start] I_sum: FMU variable 'I_sum' is a calculatedParameter" in msg


def test_unknown_start_value(third_party_fmus: dict[str, Path], deg_map: PlantMap) -> None:
    msg = load_error(third_party_fmus["deg"], deg_map, start_values={"J_xx": 0.01})
    assert "start value J_xx: no such variable in the FMU" in msg


def test_start_value_of_wrong_type(third_party_fmus: dict[str, Path], deg_map: PlantMap) -> None:
    msg = load_error(third_party_fmus["deg"], deg_map, start_values={"n_sub": 1.5})
    assert "start value n_sub: value 1.5 does not fit the FMU variable's type Integer" in msg


# ------------------------------------------------- what a condition requires
def require_error(plant: FmuPlant, **kw: object) -> str:
    args: dict = {"n_measured": 6, "disturbance": False, "initial_state": False, "dt": 0.002}
    args.update(kw)
    with pytest.raises(PlantLoadError) as info:
        plant.require(**args)
    message = str(info.value)
    assert str(plant.path) in message
    return message


def test_disturbance_the_map_cannot_provide(
    third_party_fmus: dict[str, Path], deg_map: PlantMap
) -> None:
    plant = FmuPlant(third_party_fmus["deg"], deg_map)
    msg = require_error(plant, disturbance=True)
    assert "applies a disturbance d_x, d_y, d_z" in msg and "maps no disturbance inputs" in msg


def test_nine_states_without_actuator_outputs(
    third_party_fmus: dict[str, Path], deg_map: PlantMap
) -> None:
    plant = FmuPlant(third_party_fmus["deg"], deg_map)
    msg = require_error(plant, n_measured=9)
    assert "9-state controller reads the actual moments tau_x, tau_y, tau_z" in msg


def test_initial_state_the_map_cannot_provide(third_party_fmus: dict[str, Path]) -> None:
    data = deg_dict()
    del data["initial"]
    plant = FmuPlant(third_party_fmus["deg"], PlantMap.from_dict(data, source="m.toml"))
    msg = require_error(plant, initial_state=True)
    assert "starts from a non-zero attitude" in msg and "phi_0, theta_0, psi_0" in msg
    with pytest.raises(PlantLoadError, match=r"needs phi_0 = 0\.5.*no \[initial\] phi_0"):
        plant.start(np.array([0.5, 0, 0, 0, 0, 0]), 0.0, 0.002)


def test_initial_rate_the_map_cannot_provide(third_party_fmus: dict[str, Path]) -> None:
    data = deg_dict()
    data["initial"] = {k: v for k, v in data["initial"].items() if not k.startswith("omega")}
    plant = FmuPlant(third_party_fmus["deg"], PlantMap.from_dict(data, source="m.toml"))
    plant.require(n_measured=6, disturbance=False, initial_state=True, dt=0.002)
    with pytest.raises(PlantLoadError, match=r"needs omega_y_0 = -0\.2.*m\.toml"):
        plant.start(np.array([0.5, 0, 0, 0, -0.2, 0]), 0.0, 0.002)


def test_step_size_the_fmu_will_not_take(
    third_party_fmus: dict[str, Path], deg_map: PlantMap, tmp_path: Path
) -> None:
    fixed = sub(
        r'canHandleVariableCommunicationStepSize="true"',
        'canHandleVariableCommunicationStepSize="false"',
    )
    experiment = sub(
        r"<ModelVariables>", '<DefaultExperiment stepSize="0.01"/>\n\t<ModelVariables>'
    )
    path = broken_copy(
        third_party_fmus["deg"], tmp_path / "fixed.fmu", edit_xml=lambda x: experiment(fixed(x))
    )
    plant = FmuPlant(path, deg_map)
    msg = require_error(plant, dt=0.002)
    assert "step size 0.002 s" in msg and "cannot handle variable communication step" in msg
    assert "stepSize is 0.01 s" in msg
    plant.require(n_measured=6, disturbance=False, initial_state=True, dt=0.01)
    # the same FMU that handles variable steps takes any step
    FmuPlant(third_party_fmus["deg"], deg_map).require(
        n_measured=6, disturbance=False, initial_state=True, dt=0.002
    )


# ---------------------------------------------------------- run-time checks
def step_until_error(p: FmuPlant) -> PlantRuntimeError:
    """Start ``p`` at rest and step it at 2 ms until it raises (100 steps at most)."""
    p.start(np.zeros(6), 0.0, 0.002)
    with pytest.raises(PlantRuntimeError) as info:
        for k in range(100):
            p.write(np.zeros(3), np.zeros(3))
            p.do_step(k * 0.002, 0.002)
    return info.value


def test_error_status_ends_with_time_and_log(third_party_fmus: dict[str, Path]) -> None:
    with FmuPlant(third_party_fmus["faulty"], faulty_map(), start_values={"fail_at": 0.01}) as p:
        exc = step_until_error(p)
    assert exc.time == pytest.approx(0.008)
    assert exc.variable is None
    assert any("solver failure at t = 0.008 s" in line for line in exc.log)
    assert "fmi2DoStep" in str(exc) and "fmi2Discard" in str(exc)
    assert "solver failure" in str(exc) and "t = 0.008 s" in str(exc)


def test_non_finite_output_ends_with_time_and_variable(third_party_fmus: dict[str, Path]) -> None:
    with FmuPlant(third_party_fmus["faulty"], faulty_map(), start_values={"nan_at": 0.01}) as p:
        exc = step_until_error(p)
        with pytest.raises(RuntimeError, match="call start"):
            p.read()
    assert exc.time == pytest.approx(0.01)
    assert exc.variable == "theta"
    assert "output theta (FMU variable 'theta') is nan" in str(exc)


def test_non_zero_disturbance_on_a_plant_without_inputs(
    third_party_fmus: dict[str, Path], deg_map: PlantMap
) -> None:
    with FmuPlant(third_party_fmus["deg"], deg_map) as plant:
        plant.start(np.zeros(6), 0.0, 0.002)
        plant.write(np.zeros(3), np.zeros(3))  # zero disturbance is fine
        with pytest.raises(PlantRuntimeError, match="no disturbance inputs"):
            plant.write(np.zeros(3), np.array([0.05, 0.0, 0.0]))


def test_our_name_of_a_mapped_variable_as_start_value(third_party_fmus: dict[str, Path],
                                                       deg_map: PlantMap) -> None:
    msg = load_error(third_party_fmus["deg"], deg_map, start_values={"phi_0": 0.1},
                     start_origin="--start")
    assert "--start phi_0: no such variable in the FMU (phi_0 is our name for its variable " \
           "'roll0'" in msg
