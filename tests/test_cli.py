"""The ``cosim`` command line on the real plant FMU: a run and Ctrl-C through subprocess
(the real entry point), refusals and tables in this process (tests/cli_run.py), the tables
on the session's shared Dask cluster."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from cli_run import cli, cli_out, default_signals

ROOT = Path(__file__).resolve().parents[1]


def _cosim(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "cosim.cli", *args], capture_output=True,
                          text=True, cwd=cwd or ROOT, timeout=600)


def test_run_writes_results(quadrotor_fmu: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    p = _cosim("run", "--controller", "rmcmpc", "--condition", "2", "--duration", "0.1",
               "--samples", "32", "--horizon", "8", "--seed", "5", "--plant", str(quadrotor_fmu),
               "--out", str(out))
    assert p.returncode == 0, p.stderr
    assert "per-step" in p.stdout and "integral" in p.stdout and "ITAE" in p.stdout
    for name in ("result.csv", "run.json", "attitude.png"):
        assert (out / name).is_file()
    meta = json.loads((out / "run.json").read_text())
    assert meta["complete"] is True and meta["seed"] == 5 and meta["controller"] == "rmcmpc"
    assert meta["indices"]["n_steps"] == 50
    assert meta["preset"] == "paper-fit" and meta["sigma"] is not None
    assert meta["plant"]["path"] == str(quadrotor_fmu) and meta["plant"]["guid"]
    ise = meta["indices"]["per-step"]["ISE"]["phi"]
    assert f"{ise:.5g}" in p.stdout  # the printed table shows the saved indices


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["run", "--controller", "pid", "--condition", "1"], "unknown controller 'pid'"),
        (["run", "--controller", "rmcmpc", "--condition", "9"], "condition must be 1-8"),
        (["run", "--controller", "rmcmpc", "--condition", "1", "--duration", "-1"],
         "positive number"),
        (["run", "--controller", "rmcmpc", "--condition", "1", "--duration", "0"],
         "positive number"),
        (["run", "--controller", "rmcmpc", "--condition", "1", "--plant", "/no/such.fmu"],
         "does not exist"),
        (["table", "--conditions", "0-3"], "condition must be 1-8"),
        (["table", "--controllers", "rmcmpc,foo"], "unknown controller 'foo'"),
        ([], "required"),
    ],
)
def test_bad_arguments_one_line_exit_2(args: list[str], needle: str,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    code, err = cli(args, capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert needle in lines[0]
    assert "Traceback" not in err


def test_not_an_fmu(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = tmp_path / "plant.fmu"
    text.write_text("not a zip")
    empty_zip = tmp_path / "empty.fmu"
    with zipfile.ZipFile(empty_zip, "w") as z:
        z.writestr("readme.txt", "hi")
    for f, needle in ((text, "not a zip"), (empty_zip, "no modelDescription.xml")):
        code, err = cli(["run", "--controller", "mcmpc", "--condition", "1", "--plant", str(f)],
                        capsys)
        assert code == 2 and needle in err and len(err.splitlines()) == 1


def test_bad_controller_option_exit_2(quadrotor_fmu: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    code, err = cli(["run", "--controller", "mcmpc", "--condition", "1", "--preset", "nonsense",
                     "--plant", str(quadrotor_fmu)], capsys)
    assert code == 2 and "nonsense" in err and len(err.splitlines()) == 1


def test_table_with_seeds(quadrotor_fmu: Path, tmp_path: Path, scheduler: str,
                          capsys: pytest.CaptureFixture[str]) -> None:
    # deterministic baselines keep this fast; the layout is the same for every controller
    out = tmp_path / "table"
    code, stdout, err = cli_out(["table", "--conditions", "2,5", "--controllers", "lqr,ismc",
                                 "--duration", "0.1", "--seeds", "2", "--plant",
                                 str(quadrotor_fmu), "--scheduler", scheduler, "--out", str(out)],
                                capsys)
    assert code == 0, err
    md = (out / "table.md").read_text()
    assert "| 2 | phi |" in md and "| 5 | phi |" in md and "LQR ISE" in md and "ISMC IAE" in md
    assert "± 0 " in md or "± 0 |" in md  # identical runs of a deterministic controller
    header = (out / "table.csv").read_text().splitlines()[0]
    assert header.startswith("condition,angle,lqr_ISE_mean,lqr_ISE_std")
    assert len((out / "runs.csv").read_text().splitlines()) == 1 + 2 * 2 * 2
    for c in (2, 5):
        assert (out / f"condition{c}.png").is_file()
    assert (out / "runs" / "c5-ismc-s1" / "run.json").is_file()
    assert "Performance indices" in stdout


def test_ctrl_c_writes_partial_result(quadrotor_fmu: Path, tmp_path: Path) -> None:
    out = tmp_path / "interrupted"
    p = subprocess.Popen(
        [sys.executable, "-m", "cosim.cli", "run", "--controller", "lqr", "--condition", "1",
         "--duration", "600", "--plant", str(quadrotor_fmu), "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT,
        preexec_fn=default_signals,
    )
    seen = b""
    while not re.search(rb"[1-9][0-9]*/300000", seen):  # steps are being recorded
        chunk = os.read(p.stderr.fileno(), 4096)  # type: ignore[union-attr]
        assert chunk, "cosim run ended before it showed progress"
        seen += chunk
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err.decode()
    meta = json.loads((out / "run.json").read_text())
    assert meta["complete"] is False and meta["interrupted"] is True
    assert 0 < meta["rows"]["n_steps"] < 300000 and "interrupted" in meta["error"]
    assert (out / "result.csv").is_file()


def test_table_resume_reuses_matching_runs(quadrotor_fmu: Path, tmp_path: Path, scheduler: str,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "t"
    base = ["table", "--conditions", "1", "--controllers", "lqr", "--plant", str(quadrotor_fmu),
            "--scheduler", scheduler, "--out", str(out), "--resume"]
    code, first, err = cli_out([*base, "--duration", "0.1"], capsys)
    assert code == 0 and "(0 reused)" in first, err
    saved = (out / "runs" / "c1-lqr-s0" / "run.json").read_text()
    code, again, err = cli_out([*base, "--duration", "0.1"], capsys)
    assert code == 0 and "(1 reused)" in again, err
    assert (out / "runs" / "c1-lqr-s0" / "run.json").read_text() == saved
    assert again.split("wrote")[0] == first.split("wrote")[0]  # same table
    code, longer, err = cli_out([*base, "--duration", "0.2"], capsys)  # another configuration
    assert code == 0 and "(0 reused)" in longer, err
