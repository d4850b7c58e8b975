"""FMI 3.0 Co-Simulation plants in the master (cosim.plant.fmu, cosim.plant.inspection, the CLI).

The FMI 3.0 build of our plant (``quadrotor_fmu3``) against the FMI 2.0 build
(``quadrotor_fmu``): the closed loop gives the same result to the last bit
(``cosim run``, ``cosim table``, a campaign, ``run_closed_loop`` with start
values); the load-time checks and run-time errors behave the same; ``cosim
inspect`` reports it. Baselines only (lqr, ismc), 0.1-0.5 s.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from third_party.fmus import broken_copy, sub

from cosim.cli import main
from cosim.controllers import make_controller
from cosim.master import run_closed_loop
from cosim.plant.fmu import FmuPlant, PlantLoadError, PlantRuntimeError
from cosim.plant.inspection import SUGGESTION_HEADER, inspect_fmu
from cosim.plant.maps import PlantMap
from cosim.results import RESULT_CSV
from cosim.scenario import condition


@pytest.fixture(scope="module")
def fmus(quadrotor_fmu: Path, quadrotor_fmu3: Path) -> dict[int, Path]:
    return {2: quadrotor_fmu, 3: quadrotor_fmu3}


def csv_without_compute_time(path: Path) -> tuple[list[str], list[str]]:
    """The header and the rows of result.csv as text, without the wall-clock column."""
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    keep = [i for i, name in enumerate(header) if name != "compute_time"]
    rows = [",".join(line.split(",")[i] for i in keep) for line in lines]
    return header, rows


def cli_per_build(fmus: dict[int, Path], tmp_path: Path, args: list[str],
                  read: Callable[[Path], object]) -> dict[int, object]:
    """``cosim ARGS --plant FMU --out DIR`` for each build: ``read(DIR)`` by FMI version."""
    got = {}
    for version, fmu in fmus.items():
        out = tmp_path / f"{args[0]}{version}"
        assert main([*args, "--plant", str(fmu), "--out", str(out)]) == 0
        got[version] = read(out)
    return got


def as_fmi3(text: str) -> str:
    """An FMI 2.0 message with the FMI 3.0 function names."""
    return text.replace("fmi2Instantiate:", "fmi3InstantiateCoSimulation:").replace("fmi2", "fmi3")


def load_error(path: Path, plant_map: PlantMap | None = None, **kw: object) -> str:
    with pytest.raises(PlantLoadError) as info:
        FmuPlant(path, plant_map, **kw).close()  # type: ignore[arg-type]
    text = str(info.value)
    assert "\n" not in text and str(path) in text
    return text


def identity_with(**changes: dict) -> PlantMap:
    """Our identity map (as a dict) with some tables' entries changed."""
    ident = PlantMap.identity()
    tables = {
        "outputs": {k: m.name for k, m in ident.outputs.items()},
        "inputs": {k: m.name for k, m in ident.inputs.items()},
        "initial": {k: m.name for k, m in ident.initial.items()},
    }
    for table, entries in changes.items():
        tables.setdefault(table, {}).update(entries)
    return PlantMap.from_dict(tables, source="map.toml")


# ------------------------------------------------------------------ identity


def test_cosim_run_equals_the_fmi2_run_bit_for_bit(
    fmus: dict[int, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rows = cli_per_build(fmus, tmp_path, ["run", "--controller", "lqr", "--condition", "2",
                                          "--duration", "0.5"],
                         lambda out: csv_without_compute_time(out / RESULT_CSV))
    capsys.readouterr()
    assert rows[3] == rows[2]
    header, lines = rows[3]
    assert len(lines) == 1 + 251 and "d_x" in header  # 250 steps + the final state


@pytest.mark.parametrize(("name", "cond"), [("lqr", 2), ("ismc", 1)])
def test_closed_loop_equals_fmi2_with_start_values(
    fmus: dict[int, Path], name: str, cond: int
) -> None:
    results = {}
    for version, fmu in fmus.items():
        plant = FmuPlant(fmu, start_values={"J_xx": 0.013, "T_a": 0.03, "n_substeps": 3})
        results[version] = run_closed_loop(
            plant, make_controller(name), condition(cond), duration=0.3
        )
    r2, r3 = results[2], results[3]
    assert r3.complete and r2.complete, (r2.error, r3.error)
    for field in ("outputs", "command", "target", "disturbance"):
        np.testing.assert_array_equal(getattr(r3, field), getattr(r2, field))
    assert np.isfinite(r3.outputs).all()  # 9 outputs, the actual moments included
    assert r3.plant["guid"] != r2.plant["guid"]


def test_table_and_campaign_take_an_fmi3_plant(
    fmus: dict[int, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str], scheduler: str
) -> None:
    from cosim.campaign.grid import expand
    from cosim.campaign.run import run_campaign
    from cosim.campaign.spec import parse_campaign
    from cosim.experiment import run_spec

    tables = cli_per_build(fmus, tmp_path, ["table", "--conditions", "1", "--controllers", "lqr",
                                            "--duration", "0.1", "--scheduler", scheduler],
                           lambda out: (out / "table.csv").read_text())
    capsys.readouterr()
    assert tables[3] == tables[2]

    doc = {"campaign": {"conditions": [2], "controllers": ["lqr"], "seeds": 1, "duration": 0.1,
                        "plant": str(fmus[3])}, "variations": {"J_scale": [2.0]}}  # fmt: skip
    campaign = parse_campaign(doc, "grid.toml")
    result = run_campaign(campaign, tmp_path / "camp", scheduler=scheduler, progress=False)
    assert len(result.records) == 1 and not result.failures
    (run,) = expand(campaign)
    alone = tmp_path / "alone"
    run_spec(dataclasses.replace(run.spec, plant=str(fmus[2]), out_dir=str(alone), figure=False))
    there = tmp_path / "camp" / "runs" / run.run_id / RESULT_CSV
    assert csv_without_compute_time(there) == csv_without_compute_time(alone / RESULT_CSV)


# ------------------------------------------------------------------ load time


def test_model_exchange_or_scheduled_execution_only_is_refused(
    fmus: dict[int, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cs3 = r"<CoSimulation[^>]*/>"
    me3 = broken_copy(fmus[3], tmp_path / "me3.fmu",
                      edit_xml=sub(cs3, '<ModelExchange modelIdentifier="Quadrotor"/>'))
    se3 = broken_copy(fmus[3], tmp_path / "se3.fmu",
                      edit_xml=sub(cs3, '<ScheduledExecution modelIdentifier="Quadrotor"/>'))
    me2 = broken_copy(fmus[2], tmp_path / "me2.fmu",
                      edit_xml=sub(r"(?s)<CoSimulation.*</CoSimulation>",
                                   '<ModelExchange modelIdentifier="Quadrotor"/>'))  # fmt: skip
    for path, version, kinds in ((me3, "3.0", "Model Exchange only"),
                                 (se3, "3.0", "Scheduled Execution only"),
                                 (me2, "2.0", "Model Exchange only")):  # fmt: skip
        msg = load_error(path)
        assert f"(FMI {version}) has no Co-Simulation interface ({kinds})" in msg, msg
        assert "the master needs a Co-Simulation FMU (FMI 2.0 or 3.0)" in msg
        args = ["run", "--controller", "lqr", "--condition", "1", "--plant", str(path)]
        assert main(args) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "no Co-Simulation interface" in err
        assert "PROBLEM          " in inspect_fmu(path)  # still inspected


def test_no_binary_for_this_platform(fmus: dict[int, Path], tmp_path: Path) -> None:
    path = broken_copy(fmus[3], tmp_path / "nobin.fmu", drop=lambda n: n.startswith("binaries/"))
    msg = load_error(path)
    assert "no binary for this platform (x86_64-linux)" in msg
    assert "binaries/x86_64-linux/Quadrotor.so is missing" in msg and "fmpy can compile" in msg


FMI2_NAMES = (("type Int32", "type Integer (32-bit signed)"), ("Int32", "Integer"),
              ("Float64", "Real"))


@pytest.mark.parametrize(
    ("changes", "needle"),
    [
        ({"outputs": {"phi": "ph1"}}, "[outputs] phi: no variable 'ph1' in the FMU (did you "
                                      "mean phi"),
        ({"outputs": {"phi": "n_substeps"}}, "FMU variable 'n_substeps' is Int32, expected "
                                             "Float64"),
        ({"outputs": {"phi": "phi_0"}}, "has causality 'parameter'; a measured output must"),
        ({"inputs": {"tau_cmd_x": "phi"}}, "'phi' is an output; it cannot be mapped as an input"),
        ({"inputs": {"tau_cmd_x": "J_xx"}}, "'J_xx' has causality 'parameter', not 'input'"),
        ({"initial": {"phi_0": "phi"}}, "'phi' is an output and cannot be set; an initial state"),
        ({"start": {"n_substeps": 2.5}}, "value 2.5 does not fit the FMU variable's type Int32"),
        ({"start": {"n_substeps": 2**40}}, "does not fit the FMU variable's type Int32"),
        ({"start": {"n_substeps": True}}, "value True does not fit the FMU variable's type Int32"),
        ({"start": {"J_x": 0.01}}, "[start] J_x: no such variable in the FMU (did you mean"),
    ],
)
def test_plant_map_errors_as_for_the_fmi2_build(
    fmus: dict[int, Path], changes: dict, needle: str
) -> None:
    msg = load_error(fmus[3], identity_with(**changes))
    assert needle in msg, msg
    expected = msg.replace(str(fmus[3]), str(fmus[2]))
    for fmi3_name, fmi2_name in FMI2_NAMES:
        expected = expected.replace(fmi3_name, fmi2_name)
    assert load_error(fmus[2], identity_with(**changes)) == expected


@pytest.mark.parametrize(
    ("changes", "needle"),
    [
        ({"inputs": {"tau_cmd_x": "time"}}, "'time' has causality 'independent', not 'input'"),
        ({"start": {"time": 1.0}}, "'time' has causality 'independent' and cannot be set"),
    ],
)
def test_the_independent_variable_cannot_be_mapped(
    fmus: dict[int, Path], changes: dict, needle: str
) -> None:
    assert needle in load_error(fmus[3], identity_with(**changes))


def test_start_values_of_the_fmi3_types_reach_the_fmu(fmus: dict[int, Path]) -> None:
    with FmuPlant(fmus[3], start_values={"n_substeps": 2.0, "J_xx": 1}) as plant:
        plant.start(np.zeros(6))
        assert plant._fmu.getInt32([25]) == [2] and plant._fmu.getFloat64([15]) == [1.0]


# ------------------------------------------------------------------ run time


def test_bad_parameter_fails_at_start_the_same_way(fmus: dict[int, Path]) -> None:
    errors = {}
    for version, fmu in fmus.items():
        with (
            FmuPlant(fmu, start_values={"J_yy": -0.01}) as plant,
            pytest.raises(PlantRuntimeError) as info,
        ):
            plant.start(np.zeros(6))
        errors[version] = info.value
    e3 = errors[3]
    assert e3.reason.endswith("fmi3ExitInitializationMode returned fmi3Error")
    assert e3.log[-1] == ("[error] logStatusError: fmi3ExitInitializationMode: parameter J_yy = "
                          "-0.01 must be > 0")  # fmt: skip
    assert e3.log == [as_fmi3(line) for line in errors[2].log]
    assert e3.time == errors[2].time == 0.0


def test_singularity_ends_the_run_the_same_way(fmus: dict[int, Path]) -> None:
    """A plant far lighter than the controller's model diverges to the Euler
    singularity; the run stops there, keeps what it recorded, and says why."""
    results = {}
    for version, fmu in fmus.items():
        plant = FmuPlant(fmu, start_values={"J_xx": 1e-5, "J_yy": 1e-5, "J_zz": 1e-5})
        results[version] = run_closed_loop(
            plant, make_controller("lqr"), condition(2), duration=0.5
        )
    r2, r3 = results[2], results[3]
    assert not r3.complete and r3.error_time is not None and r3.error_time < 0.5
    assert "fmi3DoStep from t = " in r3.error and "returned fmi3Error" in r3.error
    assert "reaches the Euler-angle singularity" in r3.error
    assert r3.error == as_fmi3(r2.error).replace(str(fmus[2]), str(fmus[3]))
    assert r3.error_time == r2.error_time and r3.n_steps == r2.n_steps > 0
    np.testing.assert_array_equal(r3.outputs, r2.outputs)  # the partial result is kept


def test_do_step_errors_name_the_fmi3_call(fmus: dict[int, Path]) -> None:
    with FmuPlant(fmus[3]) as plant:
        plant.start(np.zeros(6))
        plant.write(np.zeros(3), np.zeros(3))
        with pytest.raises(PlantRuntimeError) as info:
            plant.do_step(0.5, 0.002)  # not the FMU's time
        with pytest.raises(RuntimeError, match="plant is failed"):
            plant.read()
    exc = info.value
    assert "fmi3DoStep from t = 0.5 s by 0.002 s returned fmi3Error" in str(exc)
    assert any("currentCommunicationPoint = 0.5 does not match the FMU time 0" in line
               for line in exc.log)  # fmt: skip
    with FmuPlant(fmus[3]) as plant:
        plant.start(np.zeros(6))
        with pytest.raises(ValueError, match="non-finite plant input"):
            plant.write(np.array([math.nan, 0, 0]), np.zeros(3))


# ------------------------------------------------------------------ inspect


def test_inspect_an_fmi3_fmu(fmus: dict[int, Path], capsys: pytest.CaptureFixture[str]) -> None:
    report = inspect_fmu(fmus[3])
    assert "FMI version      3.0" in report and "model identifier Quadrotor" in report
    assert "hasEventMode=no" in report and "canGetAndSetFMUstate=yes" in report
    line = next(ln for ln in report.splitlines() if ln.startswith("  omega_x "))
    assert line.split()[1:5] == ["output", "continuous", "Float64", "rad/s"]
    line = next(ln for ln in report.splitlines() if ln.startswith("  n_substeps "))
    assert line.split()[1:5] == ["parameter", "fixed", "Int32", "1"]
    line = next(ln for ln in report.splitlines() if ln.startswith("  time "))
    assert line.split()[1:4] == ["independent", "continuous", "Float64"]
    assert "needs no plant map" in report
    import tomllib

    pm = PlantMap.from_dict(tomllib.loads(report[report.index(SUGGESTION_HEADER):]))
    ident = PlantMap.identity()
    assert dict(pm.outputs) == dict(ident.outputs) and dict(pm.inputs) == dict(ident.inputs)
    assert dict(pm.initial) == dict(ident.initial)
    assert "# n_substeps = 1" in report  # the Int32 parameter is offered for [start]
    # the variables and the suggestion are those of the FMI 2.0 build
    fmi2 = inspect_fmu(fmus[2])
    names = {"Real": "Float64", "Integer": "Int32"}

    def rows(text: str) -> list[list[str]]:
        table = text[text.index("Variables") : text.index(SUGGESTION_HEADER)]
        return [[names.get(w, w) for w in ln.split()] for ln in table.splitlines()[2:]]

    assert [r for r in rows(report) if r[:1] != ["time"]] == rows(fmi2)
    assert report[report.index(SUGGESTION_HEADER):] == fmi2[fmi2.index(SUGGESTION_HEADER):]
    assert main(["inspect", str(fmus[3])]) == 0
    assert capsys.readouterr().out == report
