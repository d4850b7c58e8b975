"""The plant map file: parsing and validation (cosim.plant.maps)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from third_party.fmus import MAPS

from cosim.plant import names
from cosim.plant.fmu import PlantLoadError
from cosim.plant.maps import Mapped, PlantMap, PlantMapError

RAD = math.pi / 180.0

MINIMAL = """
[outputs]
phi = "a"
theta = "b"
psi = "c"
omega_x = "p"
omega_y = "q"
omega_z = "r"
[inputs]
tau_cmd_x = "L"
tau_cmd_y = "M"
tau_cmd_z = "N"
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "map.toml"
    path.write_text(text)
    return path


def load_error(tmp_path: Path, text: str) -> str:
    path = write(tmp_path, text)
    with pytest.raises(PlantMapError) as info:
        PlantMap.from_toml(path)
    message = str(info.value)
    assert str(path) in message
    return message


def test_deg_map_reads_names_scales_and_start() -> None:
    pm = PlantMap.from_toml(MAPS["deg"])
    assert pm.outputs["phi"] == Mapped("att.roll", RAD)
    assert pm.outputs["omega_x"] == Mapped("rate.p", 1.0)
    assert pm.inputs["tau_cmd_z"] == Mapped("moment_cmd.N")
    assert pm.initial["theta_0"] == Mapped("pitch0", RAD)
    assert dict(pm.start) == {"Ixx": 0.010, "Iyy": 0.011, "Izz": 0.015, "tau_motor": 0.02}
    assert not pm.has_disturbance and not pm.has_actuator_outputs
    assert pm.source == str(MAPS["deg"])


def test_mismatch_map_has_disturbance_and_actuators() -> None:
    pm = PlantMap.from_toml(MAPS["mismatch"])
    assert pm.has_disturbance and pm.has_actuator_outputs
    assert pm.inputs["d_y"].name == "dist[2]"
    assert dict(pm.start) == {}


def test_identity_maps_every_name_to_itself() -> None:
    pm = PlantMap.identity()
    for name in names.STATE_OUTPUTS + names.ACTUATOR_OUTPUTS:
        assert pm.outputs[name] == Mapped(name)
    for name in names.COMMAND_INPUTS + names.DISTURBANCE_INPUTS:
        assert pm.inputs[name] == Mapped(name)
    assert set(pm.initial) == set(names.INITIAL_STATE)
    assert pm.has_disturbance and pm.has_actuator_outputs


def test_minimal_map_without_optional_tables(tmp_path: Path) -> None:
    pm = PlantMap.from_toml(write(tmp_path, MINIMAL))
    assert dict(pm.initial) == {} and dict(pm.start) == {}
    assert not pm.has_disturbance


def test_map_is_frozen(tmp_path: Path) -> None:
    pm = PlantMap.from_toml(write(tmp_path, MINIMAL))
    with pytest.raises(AttributeError):
        pm.outputs = {}  # type: ignore[misc]
    with pytest.raises(TypeError):
        pm.outputs["phi"] = Mapped("x")  # type: ignore[index]


def test_map_errors_are_plant_load_errors() -> None:
    assert issubclass(PlantMapError, PlantLoadError)


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.toml"
    with pytest.raises(PlantMapError, match="does not exist") as info:
        PlantMap.from_toml(path)
    assert str(path) in str(info.value)


def test_bad_toml(tmp_path: Path) -> None:
    assert "not valid TOML" in load_error(tmp_path, "[outputs\nphi = 'a'")


def test_unknown_table(tmp_path: Path) -> None:
    msg = load_error(tmp_path, MINIMAL + "\n[output]\nphi = 'x'\n")
    assert "unknown table [output]" in msg and "outputs" in msg


def test_unknown_key_suggests_the_closest(tmp_path: Path) -> None:
    msg = load_error(tmp_path, MINIMAL.replace('phi = "a"', 'phii = "a"'))
    assert "[outputs] phii: unknown name" in msg and "did you mean phi" in msg


def test_missing_required_outputs(tmp_path: Path) -> None:
    msg = load_error(tmp_path, MINIMAL.replace('omega_y = "q"\n', "").replace('psi = "c"\n', ""))
    assert "[outputs] is missing psi, omega_y" in msg


def test_missing_inputs_table(tmp_path: Path) -> None:
    text = MINIMAL.split("[inputs]")[0]
    assert "the table [inputs] is missing" in load_error(tmp_path, text)


def test_missing_command(tmp_path: Path) -> None:
    msg = load_error(tmp_path, MINIMAL.replace('tau_cmd_y = "M"\n', ""))
    assert "[inputs] is missing tau_cmd_y" in msg


@pytest.mark.parametrize("scale", ["0", "0.0", "inf", "nan", '"deg"', "true"])
def test_bad_scale(tmp_path: Path, scale: str) -> None:
    entry = f'phi = {{ name = "a", scale = {scale} }}'
    msg = load_error(tmp_path, MINIMAL.replace('phi = "a"', entry))
    assert "[outputs] phi: scale must be a finite non-zero number" in msg


def _entry(entry: str) -> str:
    return MINIMAL.replace('phi = "a"', entry)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (_entry('phi = { name = "a", gain = 2 }'), ("[outputs] phi: unknown key 'gain'",)),
        (_entry("phi = { scale = 2.0 }"), ("[outputs] phi: 'name' must be a non-empty string",)),
        (_entry("phi = 3"), ("[outputs] phi: expected an FMU variable name",)),
        (_entry('phi = ""'), ("[outputs] phi: the FMU variable name is empty",)),
        (MINIMAL + 'd_x = "dx"\nd_z = "dz"\n', ("[inputs] maps d_x, d_z but not d_y",)),
        (MINIMAL.replace('omega_z = "r"', 'omega_z = "r"\ntau_x = "tx"'),
         ("[outputs] maps tau_x but not tau_y, tau_z",)),
        (MINIMAL + '[initial]\nphi0 = "roll0"\n', ("[initial] phi0: unknown name", "phi_0")),
        (MINIMAL + '[start]\nIxx = "heavy"\n',
         ("[start] Ixx: start value must be a number or a boolean",)),
        (MINIMAL.replace('tau_cmd_y = "M"', 'tau_cmd_y = "L"'),
         ("[inputs] tau_cmd_y: FMU variable 'L' is already used by [inputs] tau_cmd_x",)),
        (MINIMAL + '[initial]\nphi_0 = "roll0"\n[start]\nroll0 = 1.0\n',
         ("[start] roll0: this FMU variable is already set by [initial] phi_0",)),
    ],
    ids=["unknown-key", "no-name", "wrong-type", "empty-name", "partial-disturbance",
         "partial-moments", "unknown-initial", "bad-start-value", "input-twice",
         "start-and-initial"],
)
def test_bad_map_is_refused(tmp_path: Path, text: str, expected: tuple[str, ...]) -> None:
    msg = load_error(tmp_path, text)
    for part in expected:
        assert part in msg


def test_mapped_rejects_bad_scale_directly() -> None:
    with pytest.raises(ValueError, match="finite non-zero"):
        Mapped("x", 0.0)
    with pytest.raises(ValueError, match="non-empty"):
        Mapped("")


def test_documented_example_is_the_deg_map() -> None:
    page = (Path(__file__).resolve().parents[1] / "docs" / "plants.md").read_text()
    section = page[page.index("# Third-party plants and maps"):]
    block = section[section.index("```toml") + len("```toml"):]
    block = block[: block.index("```")]
    import tomllib

    example = PlantMap.from_dict(tomllib.loads(block), source="docs/plants.md")
    shipped = PlantMap.from_toml(MAPS["deg"])
    for table in ("outputs", "inputs", "initial", "start"):
        assert dict(getattr(example, table)) == dict(getattr(shipped, table)), table
