"""``cosim inspect``: the FMU report and the suggested plant map (cosim.plant.inspection)."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest
from third_party.fmus import MAPS, broken_copy, build_all, sub

from cosim.plant.fmu import FmuPlant, PlantLoadError
from cosim.plant.inspection import SUGGESTION_HEADER, inspect_fmu
from cosim.plant.maps import PlantMap


@pytest.fixture(scope="module")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return build_all(tmp_path_factory.mktemp("inspect_fmus"))


def suggested(report: str) -> PlantMap:
    text = report[report.index(SUGGESTION_HEADER):]
    return PlantMap.from_dict(tomllib.loads(text), source="suggestion")


def test_our_fmu_report(quadrotor_fmu: Path) -> None:
    report = inspect_fmu(quadrotor_fmu)
    assert "FMI version      2.0" in report
    assert "model name       Quadrotor" in report
    assert "GUID             {" in report
    assert "canHandleVariableCommunicationStepSize=yes" in report
    assert "generation tool" in report
    for name in ("tau_cmd_x", "d_z", "phi", "omega_z", "tau_y", "J_xx", "T_a", "psi_0",
                 "n_substeps"):
        assert f"\n  {name} " in report
    line = next(ln for ln in report.splitlines() if ln.startswith("  omega_x "))
    assert line.split()[1:5] == ["output", "continuous", "Real", "rad/s"]
    line = next(ln for ln in report.splitlines() if ln.startswith("  J_yy "))
    assert line.split()[1:6] == ["parameter", "fixed", "Real", "kg.m2", "0.011"]
    assert "needs no plant map" in report
    pm = suggested(report)
    ident = PlantMap.identity()
    assert dict(pm.outputs) == dict(ident.outputs)
    assert dict(pm.inputs) == dict(ident.inputs)
    assert dict(pm.initial) == dict(ident.initial)


@pytest.mark.parametrize("name", ["deg", "mismatch"])
def test_suggested_map_of_a_third_party_plant(fmus: dict[str, Path], name: str) -> None:
    report = inspect_fmu(fmus[name])
    assert "needs no plant map" not in report
    assert "PythonFMU" in report
    pm = suggested(report)
    shipped = PlantMap.from_toml(MAPS[name])
    assert dict(pm.outputs) == dict(shipped.outputs)
    assert dict(pm.inputs) == dict(shipped.inputs)
    assert dict(pm.initial) == dict(shipped.initial)
    FmuPlant(fmus[name], pm).close()  # the suggestion loads


def test_suggestion_lists_parameters_as_start_comments(fmus: dict[str, Path]) -> None:
    report = inspect_fmu(fmus["mismatch"])
    assert '# "J[1]" = 0.013' in report
    assert "# Ta = 0.03" in report
    uncommented = report[report.index(SUGGESTION_HEADER):].replace('# "J[1]"', '"J[1]"')
    pm = PlantMap.from_dict(tomllib.loads(uncommented), source="s")
    assert dict(pm.start) == {"J[1]": 0.013}


def test_unmatched_names_are_commented_out(fmus: dict[str, Path]) -> None:
    report = inspect_fmu(fmus["deg"])
    assert '# d_x = "..."  # no likely match' in report
    assert '# tau_z = "..."  # no likely match' in report


def test_unit_attribute_gives_the_scale(fmus: dict[str, Path], tmp_path: Path) -> None:
    edit = sub(r'description="roll angle \[deg\]" causality="output">\s*<Real/>',
               'description="bank" causality="output"><Real unit="deg"/>')
    units = sub(r"<LogCategories>",
                '<UnitDefinitions><Unit name="deg"/></UnitDefinitions><LogCategories>')
    path = broken_copy(fmus["deg"], tmp_path / "unit.fmu", edit_xml=lambda x: units(edit(x)))
    report = inspect_fmu(path)
    line = next(ln for ln in report.splitlines() if ln.startswith("  att.roll "))
    assert " deg " in line
    assert suggested(report).outputs["phi"].scale == pytest.approx(0.017453292519943295)


def test_fmu_the_master_cannot_run_is_still_reported(fmus: dict[str, Path], tmp_path: Path) -> None:
    path = broken_copy(fmus["deg"], tmp_path / "w.fmu", drop=lambda n: "linux" in n)
    report = inspect_fmu(path)
    assert "PROBLEM" in report and "no binary for this platform" in report
    assert "att.roll" in report


def test_not_an_fmu(tmp_path: Path) -> None:
    path = tmp_path / "x.fmu"
    path.write_text("hello")
    with pytest.raises(PlantLoadError, match="not a zip archive"):
        inspect_fmu(path)


def test_cli_inspect(fmus: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    from cosim.cli import main

    assert main(["inspect", str(fmus["mismatch"])]) == 0
    out = capsys.readouterr().out
    assert "model name       QuadrotorMismatch" in out
    assert 'd_y = "dist[2]"' in out


def test_cli_inspect_bad_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from cosim.cli import main

    path = tmp_path / "x.fmu"
    path.write_bytes(b"PK")
    assert main(["inspect", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert str(path) in err and "not a zip archive" in err
