"""The ``cosim`` command line run in this process, for tests: exit status and stderr,
and the check of a one-line refusal."""

from __future__ import annotations

import contextlib
import io
import signal
import subprocess
from pathlib import Path

import pytest

from cosim.cli import main


def cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """Exit status and stderr of ``cosim ARGS`` (argparse's exits included)."""
    try:
        code = main(args)
    except SystemExit as exc:
        code = int(exc.code or 0)
    return code, capsys.readouterr().err


def cli_out(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """Exit status, stdout and stderr of ``cosim ARGS`` (argparse's exits included)."""
    try:
        code = main(args)
    except SystemExit as exc:
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def one_line(code: int, err: str, *needles: str) -> str:
    """The one stderr line of a refusal (exit 2, no traceback) holding every needle."""
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def default_signals() -> None:
    """``preexec_fn`` of a child that is sent stop signals: SIGINT, SIGHUP and SIGTERM back
    to their defaults, as in a command started from a terminal, however the tests were
    started (``nohup`` or a background job leave SIGINT or SIGHUP ignored, and a child
    inherits that)."""
    for sig in (signal.SIGINT, signal.SIGHUP, signal.SIGTERM):
        signal.signal(sig, signal.SIG_DFL)


def run(args: list[str], cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """``cosim ARGS`` in this process (in ``cwd``, if given) with what ``subprocess.run``
    would return for it: exit status, stdout and stderr as text."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.ExitStack() as stack:
        if cwd is not None:
            stack.enter_context(contextlib.chdir(cwd))
        stack.enter_context(contextlib.redirect_stdout(out))
        stack.enter_context(contextlib.redirect_stderr(err))
        try:
            code = main(args)
        except SystemExit as exc:
            code = int(exc.code or 0) if not isinstance(exc.code, str) else 1
            if isinstance(exc.code, str):
                print(exc.code, file=err)
    return subprocess.CompletedProcess(args, code, out.getvalue(), err.getvalue())
