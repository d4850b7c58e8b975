"""Bad input to the command line: one line on stderr, exit status 2, no traceback,
and nothing run (--out, run length and memory, seeds, start values of a plant map,
unsafe zip entries)."""

from __future__ import annotations

import json
import re
import zipfile
from pathlib import Path

import pytest
from cli_run import one_line
from third_party.fmus import broken_copy

from cosim.cli import main

OWN_MAP = """
[outputs]
phi = "phi"
theta = "theta"
psi = "psi"
omega_x = "omega_x"
omega_y = "omega_y"
omega_z = "omega_z"
tau_x = "tau_x"
tau_y = "tau_y"
tau_z = "tau_z"

[inputs]
tau_cmd_x = "tau_cmd_x"
tau_cmd_y = "tau_cmd_y"
tau_cmd_z = "tau_cmd_z"
d_x = "d_x"
d_y = "d_y"
d_z = "d_z"

[initial]
phi_0 = "phi_0"
theta_0 = "theta_0"
psi_0 = "psi_0"
"""


def _cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """Exit status and stderr of ``cosim ARGS`` (argparse errors included); stdout
    is kept in ``_cli.out``."""
    try:
        code = main(args)
    except SystemExit as exc:
        code = int(exc.code or 0)
    captured = capsys.readouterr()
    _cli.out = captured.out  # type: ignore[attr-defined]
    return code, captured.err


@pytest.fixture
def a_file(tmp_path: Path) -> Path:
    f = tmp_path / "a_file"
    f.write_text("not a folder\n")
    return f


def _outs(a_file: Path) -> list[tuple[str, str]]:
    return [("/proc/x", "cannot write there"), (str(a_file), "exists and is not a folder"),
            (str(a_file / "sub"), "is a file, not a folder")]


def test_unusable_out_is_refused_before_the_run(
    quadrotor_fmu: Path, a_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for out, needle in _outs(a_file):
        for cmd in (["run", "--controller", "lqr", "--condition", "1"],
                    ["table", "--controllers", "lqr", "--conditions", "1"]):
            code, err = _cli([*cmd, "--duration", "0.01", "--plant", str(quadrotor_fmu),
                              "--out", out], capsys)
            one_line(code, err, f"--out {out}", needle)


def test_unusable_campaign_out_is_refused(
    quadrotor_fmu: Path, a_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "c.toml"
    spec.write_text(f'[campaign]\nname = "x"\nconditions = "1"\ncontrollers = ["lqr"]\n'
                    f'seeds = 1\nduration = 0.01\nplant = "{quadrotor_fmu}"\n')
    for out, needle in _outs(a_file):
        code, err = _cli(["campaign", str(spec), "--out", out], capsys)
        one_line(code, err, needle)
    spec.write_text(spec.read_text().replace("duration = 0.01", "duration = 1e9"))
    code, err = _cli(["campaign", str(spec), "--out", str(tmp_path / "c")], capsys)
    one_line(code, err, "[campaign] duration 1e+09", "GiB of memory")


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["run", "--controller", "lqr", "--duration", "1e9"], "GiB of memory"),
        (["run", "--controller", "lqr", "--duration", "1e-4"],
         "--duration 0.0001: shorter than one control step of 0.002 s"),
        (["table", "--controllers", "lqr", "--conditions", "1", "--duration", "1e-4"],
         "--duration 0.0001: shorter than one control step of 0.002 s"),
        (["run", "--controller", "rmcmpc", "--samples", "1000000000", "--horizon", "1"],
         "memory"),
        (["run", "--controller", "lqr", "--seed", str(2**70)], "must be below 2**63"),
        (["run", "--controller", "rmcmpc", "--seed", str(2**70)], "must be below 2**63"),
        (["table", "--controllers", "lqr", "--conditions", "1", "--seed", str(2**63 - 1),
          "--seeds", "2"], "is not below 2**63"),
        (["run", "--controller", "lqr", "--step-timeout", "0"], "positive number"),
        (["run", "--controller", "lqr", "--plant-process", "thread"], "invalid choice"),
    ],
)
def test_run_length_memory_and_seed_are_checked_first(
    quadrotor_fmu: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    args: list[str], needle: str,
) -> None:
    out = tmp_path / "out"
    cmd = [*args, "--plant", str(quadrotor_fmu), "--out", str(out)]
    if cmd[0] == "run":
        cmd += ["--condition", "1"]
    code, err = _cli(cmd, capsys)
    one_line(code, err, needle)
    assert not out.exists()  # refused before any work


@pytest.mark.parametrize(
    ("start", "needle"),
    [
        ("J_xx = -1", "[start] J_xx = -1: refused by the FMU at initialisation: "
                      "fmi2ExitInitializationMode: parameter J_xx = -1 must be > 0"),
        ("T_a = 0", "[start] T_a = 0: refused by the FMU at initialisation"),
        ("n_substeps = 2147483647",
         "[start] n_substeps: value 2147483647 is above the FMU's declared max 10000"),
        ("n_substeps = 2147483648",
         "[start] n_substeps: value 2147483648 does not fit the FMU variable's type Integer"),
        ("n_substeps = 0", "[start] n_substeps: value 0 is below the FMU's declared min 1"),
        ("tau_max_x = -0.05", "[start] tau_max_x = -0.05: refused by the FMU at initialisation: "
                              "fmi2SetReal: parameter tau_max_x = -0.05 must be > 0 and finite "
                              "(or 0 for no bound)"),
    ],
)
@pytest.mark.parametrize("process", ["isolated", "inprocess"])
def test_invalid_start_values_of_a_map_name_the_map_and_key(
    quadrotor_fmu: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    start: str, needle: str, process: str,
) -> None:
    pm = tmp_path / "M.toml"
    pm.write_text(OWN_MAP + f"\n[start]\n{start}\n")
    out = tmp_path / "out"
    code, err = _cli(["run", "--controller", "lqr", "--condition", "2", "--duration", "0.004",
                      "--plant", str(quadrotor_fmu), "--plant-map", str(pm),
                      "--plant-process", process, "--out", str(out)], capsys)
    line = one_line(code, err, str(pm), needle)
    assert "indices" not in line.lower()
    assert _cli.out == ""  # type: ignore[attr-defined]  # no indices of a 0-step run


def _with_entry(src: Path, dst: Path, name: str) -> Path:
    broken_copy(src, dst)
    with zipfile.ZipFile(dst, "a") as z:
        z.writestr(zipfile.ZipInfo(name), b"x")
    return dst


@pytest.mark.parametrize("entry", ["/etc/cosim-test", "C:/cosim-test", "\\\\server\\x"])
def test_fmu_with_an_absolute_zip_entry_is_refused_at_load(
    quadrotor_fmu: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], entry: str
) -> None:
    fmu = _with_entry(quadrotor_fmu, tmp_path / "abs.fmu", entry)
    assert entry in zipfile.ZipFile(fmu).namelist()
    code, err = _cli(["run", "--controller", "lqr", "--condition", "1", "--duration", "0.01",
                      "--plant", str(fmu), "--out", str(tmp_path / "o")], capsys)
    one_line(code, err, f"zip entry {entry!r} has an absolute path or a drive letter")
    code, _ = _cli(["inspect", str(fmu)], capsys)
    assert code == 0
    assert re.search(r"PROBLEM .*zip entry .* has an absolute path", _cli.out)  # type: ignore[attr-defined]


def test_fmu_with_dotdot_entries_says_they_are_dropped(
    quadrotor_fmu: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fmu = _with_entry(quadrotor_fmu, tmp_path / "dots.fmu", "resources/../../evil.txt")
    out = tmp_path / "o"
    code, err = _cli(["run", "--controller", "lqr", "--condition", "1", "--duration", "0.01",
                      "--plant", str(fmu), "--out", str(out)], capsys)
    assert code == 0, err
    assert "'resources/../../evil.txt'" in err and "not extracted" in err
    assert json.loads((out / "run.json").read_text())["complete"] is True
    assert not (tmp_path / "evil.txt").exists()
    _cli(["inspect", str(fmu)], capsys)
    assert "NOTE" in _cli.out  # type: ignore[attr-defined]
