"""Damaged FMU archives, an FMU that does not match its binary, output paths that cannot be
written, a scheduler that is not an address, more workers than runs: one line, exit 2, no
traceback (or, for the workers, a quiet run on as many workers as runs)."""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

import pytest
from cli_run import cli, one_line

LONG = "a" * 300




def _damaged(fmu: Path, tmp_path: Path, how: str) -> Path:
    data = bytearray(fmu.read_bytes())
    if how == "central-directory":
        i = data.find(b"PK\x01\x02")
        data[i:i + 4] = b"XXXX"
    else:  # a central directory entry with nonsense fields (compression method, sizes)
        i = data.rfind(b"PK\x01\x02")
        data[i + 10:i + 30] = b"\xff" * 20
    out = tmp_path / f"{how}.fmu"
    out.write_bytes(bytes(data))
    return out


@pytest.mark.parametrize("how", ["central-directory", "entry-fields"])
def test_a_damaged_fmu_archive_is_refused(quadrotor_fmu: Path, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str], how: str) -> None:
    bad = _damaged(quadrotor_fmu, tmp_path, how)
    for args in (["run", "--controller", "lqr", "--condition", "1", "--duration", "0.01",
                  "--plant", str(bad), "--out", str(tmp_path / "o")],
                 ["identify", str(bad)],
                 ["campaign", str(_campaign(bad, tmp_path)), "--out", str(tmp_path / "c")]):
        code, err = cli(args, capsys)
        one_line(code, err, str(bad), "not a readable FMU")
    assert not (tmp_path / "c").exists()


@pytest.mark.parametrize("process", ["isolated", "inprocess"])
def test_an_fmu_whose_guid_does_not_match_its_binary(
    quadrotor_fmu: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], process: str
) -> None:
    other = tmp_path / "guid.fmu"
    with zipfile.ZipFile(quadrotor_fmu) as zi, zipfile.ZipFile(other, "w") as zo:
        for info in zi.infolist():
            data = zi.read(info)
            if info.filename == "modelDescription.xml":
                data = re.sub(rb'guid="[^"]*"', b'guid="{00000000-0000-0000-0000-000000000000}"',
                              data)
            zo.writestr(info, data)
    code, err = cli(["run", "--controller", "lqr", "--condition", "1", "--duration", "0.01",
                      "--plant", str(other), "--plant-process", process,
                      "--out", str(tmp_path / "o")], capsys)
    one_line(code, err, "guid.fmu", "does not match its binary", "GUID")
    assert not (tmp_path / "o" / "run.json").exists()
    if process == "inprocess":
        code, err = cli(["identify", str(other)], capsys)
        one_line(code, err, "guid.fmu", "does not match its binary")


def _campaign(fmu: Path, tmp_path: Path) -> Path:
    spec = tmp_path / "k.toml"
    spec.write_text(f'[campaign]\nconditions = "1"\ncontrollers = ["lqr"]\nseeds = 1\n'
                    f'duration = 0.01\nplant = "{fmu}"\n')
    return spec


@pytest.mark.parametrize("cmd", ["run", "table", "campaign", "export-controller", "identify",
                                 "build-plant"])
def test_a_name_longer_than_the_file_system_allows(
    quadrotor_fmu: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], cmd: str
) -> None:
    out = str(tmp_path / LONG)
    args = {"run": ["run", "--controller", "lqr", "--condition", "1", "--duration", "0.01",
                    "--plant", str(quadrotor_fmu)],
            "table": ["table", "--controllers", "lqr", "--conditions", "1", "--duration", "0.01",
                      "--plant", str(quadrotor_fmu)],
            "campaign": ["campaign", str(_campaign(quadrotor_fmu, tmp_path))],
            "export-controller": ["export-controller", "--controller", "lqr"],
            "identify": ["identify", str(quadrotor_fmu)],
            "build-plant": ["build-plant"]}[cmd]
    code, err = cli([*args, "--out", out], capsys)
    one_line(code, err, "--out", "longer than the file system allows")


@pytest.mark.parametrize("cmd", ["run", "table", "campaign"])
def test_an_empty_out_is_refused(quadrotor_fmu: Path, tmp_path: Path,
                                 capsys: pytest.CaptureFixture[str],
                                 monkeypatch: pytest.MonkeyPatch, cmd: str) -> None:
    monkeypatch.chdir(tmp_path)
    args = {"run": ["run", "--controller", "lqr", "--condition", "1", "--duration", "0.01",
                    "--plant", str(quadrotor_fmu)],
            "table": ["table", "--controllers", "lqr", "--conditions", "1", "--duration", "0.01",
                      "--plant", str(quadrotor_fmu)],
            "campaign": ["campaign", str(_campaign(quadrotor_fmu, tmp_path))]}[cmd]
    code, err = cli([*args, "--out", ""], capsys)
    one_line(code, err, "--out is empty")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["k.toml"]  # nothing written


def test_export_out_where_a_file_is(quadrotor_fmu: Path, tmp_path: Path,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "a_file"
    f.write_text("x")
    code, err = cli(["export-controller", "--controller", "lqr", "--out", str(f)], capsys)
    one_line(code, err, str(f), "not a folder")
    code, err = cli(["export-system", "--controller-fmu", str(quadrotor_fmu), "--condition",
                      "1", "--out", str(f / "x.ssp")], capsys)
    one_line(code, err, str(f), "is a file")
    assert f.read_text() == "x"


@pytest.mark.parametrize("cmd", ["table", "campaign"])
def test_a_scheduler_that_is_not_an_address(quadrotor_fmu: Path, tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str], cmd: str) -> None:
    args = (["table", "--controllers", "lqr", "--conditions", "1", "--duration", "0.01",
             "--plant", str(quadrotor_fmu)] if cmd == "table"
            else ["campaign", str(_campaign(quadrotor_fmu, tmp_path))])
    code, err = cli([*args, "--scheduler", "not an address", "--out", str(tmp_path / "o")],
                     capsys)
    one_line(code, err, "--scheduler", "not a Dask scheduler address")


def test_workers_are_capped_at_the_runs_to_do(quadrotor_fmu: Path, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    code, err = cli(["table", "--controllers", "lqr", "--conditions", "1", "--duration",
                      "0.01", "--workers", "16", "--plant", str(quadrotor_fmu),
                      "--plant-process", "inprocess", "--out", str(tmp_path / "o")], capsys)
    assert code == 0, err
    assert "1 run(s) on LocalCluster of 1 worker process(es)" in err
    for noise in ("Traceback", "CommClosedError", "Warning"):
        assert noise not in err, err
