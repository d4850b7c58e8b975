"""Run results on disk, divergence rules and the Table 4 layout (synthetic data, no FMU)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from cosim.figures import plot_comparison, plot_run
from cosim.indices import Indices
from cosim.results import (
    RunRecord,
    RunResult,
    build_table,
    divergence_reasons,
    format_table_md,
    load_result,
    save_result,
    write_table,
)

DT = 0.002


def _result(n: int = 50, *, parts: bool = True, complete: bool = True, amp: float = 0.3,
            controller: str = "rmcmpc") -> RunResult:
    rows = n + 1 if complete else n
    t = np.arange(rows) * DT
    outputs = np.zeros((rows, 9))
    outputs[:, 0] = amp * np.exp(-t)
    command = np.full((rows, 3), np.nan)
    command[:n] = 0.01 * np.arange(n)[:, None] * np.array([1, -1, 0.5])
    comp = np.full(rows, np.nan)
    comp[:n] = 1e-3
    dist = np.full((rows, 3), np.nan)
    dist[:n] = 0.05
    return RunResult(
        controller=controller, controller_config={"name": controller, "preset": "paper-fit",
                                                  "sigma": 0.01, "iterations": 3},
        condition={"number": 2, "name": "condition 2"}, dt=DT, duration=n * DT, t=t,
        outputs=outputs, target=np.zeros((rows, 6)), command=command, disturbance=dist,
        compute_time=comp, n_steps=n, u_n=command * 0.5 if parts else None,
        u_s=command * 0.5 if parts else None, complete=complete,
        error=None if complete else "plant error at t = 0.1 s: boom", seed=4,
        plant={"path": "/x/Quadrotor.fmu", "guid": "{abc}", "model_name": "Quadrotor"},
        wall_time=0.5, started_utc="2026-01-01T00:00:00+00:00",
    )


def test_save_load_round_trip(tmp_path: Path) -> None:
    r = _result()
    csv_path, json_path = save_result(r, tmp_path / "run")
    back = load_result(tmp_path / "run")
    np.testing.assert_allclose(back.outputs, r.outputs, rtol=1e-11)
    np.testing.assert_allclose(back.command, r.command, rtol=1e-11)  # NaN final row too
    np.testing.assert_allclose(back.u_s, r.u_s, rtol=1e-11)
    assert back.n_steps == r.n_steps and back.n_rows == r.n_rows == 51
    np.testing.assert_allclose(back.indices().ise, r.indices().ise, rtol=1e-10)
    meta = json.loads(json_path.read_text())  # strict JSON (no NaN)
    assert meta["complete"] is True and meta["seed"] == 4
    assert meta["plant"]["guid"] == "{abc}"
    assert meta["preset"] == "paper-fit" and meta["sigma"] == 0.01 and meta["iterations"] == 3
    assert set(meta["indices"]) >= {"per-step", "integral", "peak_abs_u_Nm"}
    assert meta["indices"]["peak_abs_u_Nm"]["x"] == pytest.approx(0.49)
    assert "numpy" in meta["versions"] and "fmpy" in meta["versions"]
    header = csv_path.read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "phi", "theta", "psi"] and "u_n_x" in header
    assert "NaN" not in json_path.read_text()


def test_no_parts_columns(tmp_path: Path) -> None:
    r = _result(parts=False)
    save_result(r, tmp_path)
    assert "u_n_x" not in (tmp_path / "result.csv").read_text().splitlines()[0]
    assert load_result(tmp_path).u_n is None


def test_incomplete_result_is_marked(tmp_path: Path) -> None:
    r = _result(complete=False)
    save_result(r, tmp_path)
    meta = json.loads((tmp_path / "run.json").read_text())
    assert meta["complete"] is False and "boom" in meta["error"]
    assert meta["divergence"].startswith("incomplete")
    assert meta["rows"]["final_state_row"] is False


def test_divergence_by_angle() -> None:
    r = _result(amp=1.7)  # phi 97 deg at t = 0
    assert r.divergence() is not None and "phi" in r.divergence()
    assert _result(amp=0.3).divergence() is None


def _record(seed: int, scale: float, *, controller: str = "rmcmpc", cond: int = 1,
            own: str | None = None) -> RunRecord:
    ind = Indices(ise=scale * np.array([1.0, 2.0, 3.0]), itae=scale * np.ones(3),
                  iae=scale * np.ones(3), peak_u=np.array([0.1, 0.1, 0.1]), dt=DT, n_steps=100)
    return RunRecord(controller=controller, condition=cond, seed=seed, complete=own is None,
                     interrupted=False, error=own, indices=ind,
                     max_abs_angle_deg=(40.0, 30.0, 20.0), own_divergence=own, wall_time=1.0)


def test_outlier_rule() -> None:
    recs = [_record(0, 1.0), _record(1, 1.2), _record(2, 15.0), _record(3, 0.9)]
    reasons = divergence_reasons(recs, outlier_factor=10.0)
    assert reasons[:2] == [None, None] and reasons[3] is None
    assert reasons[2] is not None and reasons[2].startswith("outlier")
    # 9x the median is not an outlier
    assert divergence_reasons([_record(0, 1.0), _record(1, 9.0)])[1] is None
    # one seed: no outlier test
    assert divergence_reasons([_record(0, 1e6)]) == [None]


def test_table_mean_std_and_diverged_count(tmp_path: Path) -> None:
    recs = [_record(0, 1.0), _record(1, 3.0), _record(2, 2.0, own="incomplete: boom"),
            _record(0, 5.0, controller="mcmpc")]
    table = build_table(recs, [1], ["rmcmpc", "mcmpc"])
    cell = table.cells[(1, "rmcmpc")]
    assert cell.n_runs == 3 and cell.n_diverged == 1
    np.testing.assert_allclose(cell.mean["ISE"], [2.0, 4.0, 6.0])  # mean of 1x and 3x only
    np.testing.assert_allclose(cell.std["ISE"], np.std([[1, 2, 3], [3, 6, 9]], axis=0, ddof=1))
    md = format_table_md(table)
    assert "| 1 | phi |" in md and "RMCMPC ISE" in md and "MCMPC IAE" in md
    assert "1/3 diverged" in md and "seed 2: incomplete: boom" in md
    paths = write_table(table, tmp_path)
    rows = list(csv.DictReader(paths["csv"].read_text().splitlines()))
    assert [r["angle"] for r in rows] == ["phi", "theta", "psi"]
    assert float(rows[1]["rmcmpc_ISE_mean"]) == pytest.approx(4.0)
    assert rows[0]["rmcmpc_diverged"] == "1" and rows[0]["mcmpc_ISE_std"] == ""
    runs = list(csv.DictReader(paths["runs"].read_text().splitlines()))
    assert len(runs) == 4 and runs[2]["diverged"] == "True"
    assert float(runs[0]["ISE_theta_integral"]) == pytest.approx(2.0 * DT)


def test_all_diverged_cell_text() -> None:
    table = build_table([_record(0, 1.0, own="angle: |theta| reached 95 deg")], [1], ["rmcmpc"])
    assert "diverged (1/1)" in format_table_md(table)


def test_figures(tmp_path: Path) -> None:
    a, b = _result(), _result(parts=False, controller="mcmpc")
    p = plot_run(a, tmp_path / "a.png")
    q = plot_comparison([a, b], tmp_path / "cmp.png")
    for f in (p, q):
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError):
        plot_comparison([], tmp_path / "x.png")
