"""Plant start values from the command line (``cosim run/table --start NAME=VALUE``) and
from a campaign's ``[start]`` table: set on the real plant FMU, checked as a plant map's
``[start]``, recorded in run.json."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from cli_run import cli, one_line

from cosim.campaign.grid import expand
from cosim.campaign.spec import CampaignError, parse_campaign


def _csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_run_start_saturates_the_plant_and_is_recorded(
        quadrotor_fmu: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # condition 2: constant disturbance 0.05 N m; lqr commands beyond 0.08 N m at first
    out = tmp_path / "run"
    code, err = cli(["run", "--controller", "lqr", "--condition", "3", "--duration", "0.4",
                     "--plant", str(quadrotor_fmu), "--start", "tau_max_x=0.08",
                     "--start", "n_substeps=2", "--out", str(out)], capsys)
    assert code == 0, err
    plant = json.loads((out / "run.json").read_text())["plant"]
    assert plant["start_values"] == {"tau_max_x": 0.08, "n_substeps": 2}
    stats = json.loads((out / "run.json").read_text())["constraints"]  # the plant's bound
    assert stats["at_bound_share"]["x"] > 0 and stats["at_bound_share"]["y"] == 0
    rows = _csv(out / "result.csv")
    commanded = max(abs(float(r["u_x"])) for r in rows)
    actual = max(abs(float(r["tau_x"])) for r in rows)
    assert commanded > 0.1  # the controller asks for more than the plant gives
    assert actual <= 0.08 + 1e-12


@pytest.mark.parametrize("flag, needles", [
    ("tau_max_x", ("--start", "expected NAME=VALUE")),
    ("tau_max_x=abc", ("--start", "tau_max_x", "not a number")),
    ("tau_max_x=nan", ("tau_max_x", "finite")),
    ("tau_maxx=0.2", ("--start tau_maxx", "no such variable", "tau_max_x")),
    ("phi_0=0.1", ("--start phi_0", "already set by [initial] phi_0")),
    ("n_substeps=1.5", ("--start n_substeps", "Integer")),
    ("tau_max_x=-0.2", ("tau_max_x = -0.2", "refused by the FMU", "must be > 0")),
])
def test_run_bad_start_is_one_line(flag: str, needles: tuple[str, ...], quadrotor_fmu: Path,
                                   tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, err = cli(["run", "--controller", "lqr", "--condition", "1", "--duration", "0.01",
                     "--plant", str(quadrotor_fmu), "--start", flag,
                     "--out", str(tmp_path / "r")], capsys)
    one_line(code, err, *needles)


def test_run_start_given_twice_is_refused(quadrotor_fmu: Path, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    code, err = cli(["run", "--controller", "lqr", "--condition", "1", "--duration", "0.01",
                     "--plant", str(quadrotor_fmu), "--start", "T_a=0.02", "--start",
                     "T_a=0.03", "--out", str(tmp_path / "r")], capsys)
    one_line(code, err, "--start T_a: given twice")


def test_table_start_reaches_every_run(quadrotor_fmu: Path, tmp_path: Path, scheduler: str,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "table"
    code, err = cli(["table", "--conditions", "1", "--controllers", "lqr,smc", "--duration",
                     "0.02", "--plant", str(quadrotor_fmu), "--start", "T_a=0.03",
                     "--scheduler", scheduler, "--out", str(out)], capsys)
    assert code == 0, err
    for ctrl in ("lqr", "smc"):
        run = json.loads((out / "runs" / f"c1-{ctrl}-s0" / "run.json").read_text())
        assert run["plant"]["start_values"] == {"T_a": 0.03}


def _campaign(**start: object) -> dict[str, object]:
    return {"campaign": {"conditions": [2], "controllers": ["lqr"], "seeds": 1,
                         "duration": 0.02}, "start": start}


def test_campaign_start_lists_are_grid_axes(quadrotor_fmu: Path) -> None:
    camp = parse_campaign(_campaign(tau_max_x=[0.2, 0.3], T_a=0.03), "c.toml")
    runs = expand(camp, quadrotor_fmu)
    assert [r.run_id for r in runs] == ["c2-lqr-tau_max_x_0.2-s0", "c2-lqr-tau_max_x_0.3-s0"]
    assert [dict(r.spec.start_values) for r in runs] == [
        {"tau_max_x": 0.2, "T_a": 0.03}, {"tau_max_x": 0.3, "T_a": 0.03}]


@pytest.mark.parametrize("data, needles", [
    ({**_campaign(J_xx=0.02), "variations": {"J_scale": [1.0, 1.3]}},
     ("c.toml: [start] J_xx", "also set by [variations] J_scale")),
    (_campaign(T_a=float("inf")), ("c.toml: [start] T_a", "finite")),
    (_campaign(T_a=[]), ("c.toml: [start] T_a", "empty list")),
    (_campaign(T_a=[0.02, 0.02]), ("c.toml: [start] T_a", "twice")),
    (_campaign(T_a="fast"), ("c.toml: [start] T_a", "number or a boolean")),
])
def test_campaign_bad_start_table(data: dict[str, object], needles: tuple[str, ...]) -> None:
    with pytest.raises(CampaignError) as info:
        parse_campaign(data, "c.toml")
    for needle in needles:
        assert needle in str(info.value)


@pytest.mark.parametrize("start, needles", [
    ({"tau_maxx": 0.2}, ("c.toml", "[start] tau_maxx", "no such variable")),
    ({"tau_max_x": [0.2, -0.2]}, ("c.toml", "[start] tau_max_x = -0.2", "refused by the FMU")),
])
def test_campaign_start_checked_against_the_fmu_before_any_run(
        start: dict[str, object], needles: tuple[str, ...], quadrotor_fmu: Path,
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    body = "\n".join(f"{k} = {json.dumps(v)}" for k, v in start.items())
    spec = tmp_path / "c.toml"
    spec.write_text(f'[campaign]\nconditions = [2]\ncontrollers = ["lqr"]\nseeds = 1\n'
                    f'duration = 0.02\nplant = "{quadrotor_fmu}"\n[start]\n{body}\n')
    out = tmp_path / "camp"
    code, err = cli(["campaign", str(spec), "--out", str(out)], capsys)
    one_line(code, err, *needles)
    assert not out.exists()


def test_a_saturation_below_the_disturbance_is_a_warning(
        quadrotor_fmu: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, err = cli(["run", "--controller", "lqr", "--condition", "2", "--duration", "0.02",
                     "--plant", str(quadrotor_fmu), "--start", "tau_max_y=0.02",
                     "--start", "tau_max_x=0.2", "--out", str(tmp_path / "r")], capsys)
    assert code == 0, err
    warnings = [ln for ln in err.splitlines() if ln.startswith("cosim: warning:")]
    assert len(warnings) == 1 and "tau_max_y = 0.02 N m is below the disturbance" in warnings[0]
