"""One writer per output folder: a second cosim on the same --out is refused at once, a run
is published as a whole, a finished run is replaced, anything else is refused untouched."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from cli_run import cli

from cosim.safe_output import lock_path


def _run_args(fmu: Path, out: Path, duration: str = "0.02") -> list[str]:
    return ["run", "--controller", "lqr", "--condition", "1", "--duration", duration,
            "--plant", str(fmu), "--plant-process", "inprocess", "--out", str(out)]


def _rows_consistent(path: Path) -> None:
    with open(path) as fh:
        rows = list(csv.reader(fh))
    widths = {len(r) for r in rows}
    assert len(widths) == 1, f"rows of {sorted(widths)} fields in {path}"


def _cosim(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-c", "import sys, cosim; sys.exit(cosim.main())",
                             *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_lock(out: Path, proc: subprocess.Popen[str], timeout: float = 60.0) -> None:
    t0 = time.monotonic()
    path = lock_path(out)
    while (path.read_text().strip() if path.exists() else "") != str(proc.pid):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout
        time.sleep(0.02)


def test_second_writer_is_refused_at_once(quadrotor_fmu: Path, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    """The first run is stopped (SIGSTOP) while it holds the folder, so that it is still
    under way when the second asks, however short it is; then it goes on and finishes.
    A second that waited for the folder instead of refusing would see the first go on
    after 30 s (``go_on``) and finish, which fails the test."""
    out = tmp_path / "o" / "c"
    first = _cosim(*_run_args(quadrotor_fmu, out, "0.2"))
    go_on = threading.Timer(30, first.send_signal, (signal.SIGCONT,))
    try:
        _wait_for_lock(out, first)
        first.send_signal(signal.SIGSTOP)
        go_on.start()
        try:
            t0 = time.monotonic()
            code, err = cli(_run_args(quadrotor_fmu, out), capsys)
            assert time.monotonic() - t0 < 30
            assert first.poll() is None, "the first run ended before the second was refused"
        finally:
            go_on.cancel()
            first.send_signal(signal.SIGCONT)
        assert code == 2 and "Traceback" not in err
        assert len(err.strip().splitlines()) == 1, err
        assert str(out) in err and f"pid {first.pid}" in err
    finally:
        stdout, stderr = first.communicate(timeout=300)
    assert first.returncode == 0, stderr
    _rows_consistent(out / "result.csv")
    assert sorted(p.name for p in out.iterdir()) == ["attitude.png", "result.csv", "run.json"]
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".tmp-")]


def test_two_writers_started_together(quadrotor_fmu: Path, tmp_path: Path) -> None:
    """Of two runs started together, one writes the folder and the other exits 2 at once;
    where the first is done before the second starts its run, the second replaces it
    whole. Either way the folder holds one whole run."""
    out = tmp_path / "c"
    procs = [_cosim(*_run_args(quadrotor_fmu, out, "10")) for _ in range(2)]
    done = [p.communicate(timeout=300) for p in procs]
    codes = sorted(p.returncode for p in procs)
    assert codes in ([0, 2], [0, 0]), done
    if codes == [0, 2]:
        err = next(e for p, (_, e) in zip(procs, done, strict=True) if p.returncode == 2)
        assert "another cosim process" in err and "Traceback" not in err
    _rows_consistent(out / "result.csv")
    assert sorted(p.name for p in out.iterdir()) == ["attitude.png", "result.csv", "run.json"]


def test_rerun_replaces_a_finished_run_as_a_whole(quadrotor_fmu: Path, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "c"
    assert cli(_run_args(quadrotor_fmu, out, "0.02"), capsys)[0] == 0
    (out / "attitude.png").unlink()  # an older run without its figure is still a run
    assert cli(_run_args(quadrotor_fmu, out, "0.04") + ["--seed", "1"], capsys)[0] == 0
    assert sorted(p.name for p in out.iterdir()) == ["attitude.png", "result.csv", "run.json"]
    with open(out / "result.csv") as fh:
        assert len(fh.readlines()) == 1 + 20 + 1  # header, 20 steps, final state


def test_folder_with_other_files_is_refused_untouched(
    quadrotor_fmu: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    (out / "run.json").write_text("{}")
    code, err = cli(_run_args(quadrotor_fmu, out), capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "notes.txt" in err, err
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "run.json"]
    assert (out / "notes.txt").read_text() == "keep me"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".tmp-")]


def test_lock_file_names_the_holder(tmp_path: Path) -> None:
    from cosim.safe_output import OutputError, exclusive

    out = tmp_path / "x"
    with exclusive(out):
        assert lock_path(out).read_text().strip() == str(os.getpid())
        proc = subprocess.run(
            [sys.executable, "-c", "import sys; from cosim.safe_output import exclusive\n"
             f"with exclusive(__import__('pathlib').Path({str(out)!r})): pass"],
            capture_output=True, text=True)
        assert proc.returncode != 0 and f"pid {os.getpid()}" in proc.stderr
    with exclusive(out):  # released: taken again
        pass
    assert issubclass(OutputError, Exception)
