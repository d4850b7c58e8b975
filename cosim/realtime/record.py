"""What a run under a deadline records: per-step columns, ``run.json``'s ``realtime``
object and the one-line summary.

A run is *timed* when its controller has a deadline or the master is paced. Its
``result.csv`` then holds, besides ``compute_time`` [s], the columns of
:data:`REALTIME_COLUMNS`: the samples the controller evaluated in the step (all
passes and phases; empty for a controller that does not sample), the sampling
passes completed with all samples, whether a pass was cut short or skipped
(``truncated``, 0/1) and whether the previous plan was kept (``fallback``, 0/1),
the step's deadline [s], whether its compute time met it (0/1), and its lateness
[s]: how long after its due time on the paced schedule the step's latest
communication step started (0 when not paced).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

REALTIME_COLUMNS = ("samples", "iterations", "truncated", "fallback", "deadline_s",
                    "deadline_met", "lateness_s")
REALTIME_UNITS = {"samples": "1", "iterations": "1", "truncated": "1", "fallback": "1",
                  "deadline_s": "s", "deadline_met": "1", "lateness_s": "s"}
_SAMPLES, _ITERATIONS, _TRUNCATED, _FALLBACK, _DEADLINE, _MET, _LATE = range(7)


class StepRecord:
    """The :data:`REALTIME_COLUMNS` of ``n`` control rows (and a final state row), NaN
    until written."""

    def __init__(self, n: int) -> None:
        self.rows = np.full((n + 1, len(REALTIME_COLUMNS)), np.nan)

    def put(self, k: int, diag: Mapping[str, Any], deadline: float | None, compute: float,
            lateness: float) -> None:
        """Row k: the controller's diagnostics, the step's deadline [s] (None: none), its
        compute time [s] and its lateness [s]."""
        r = self.rows[k]
        r[_SAMPLES] = float(diag.get("samples", math.nan))
        r[_ITERATIONS] = float(diag.get("iterations", math.nan))
        r[_TRUNCATED] = float(diag.get("truncated", 0.0))
        r[_FALLBACK] = float(diag.get("fallback", 0.0))
        if deadline is not None:
            r[_DEADLINE] = deadline
            r[_MET] = float(compute <= deadline)
        r[_LATE] = lateness


def summarise(rows: np.ndarray, compute: np.ndarray, n_steps: int, *, paced: bool,
              rtf: float | None, adaptive: bool, loop_wall_s: float, schedule_s: float | None,
              machine: Mapping[str, object]) -> dict[str, object]:
    """The ``realtime`` object of ``run.json`` from the first ``n_steps`` rows.

    ``deadline_s`` is the deadline of every step, or with ``adaptive`` (the paced
    default: the period less the master's own recent share) the median of the
    steps' deadlines.
    """
    r = rows[:n_steps]
    ct = compute[:n_steps]
    dl = r[:, _DEADLINE]
    has_deadline = bool(np.isfinite(dl).any())

    def pct(a: np.ndarray, q: float) -> float:
        a = a[np.isfinite(a)]
        return float(np.percentile(a, q)) if a.size else math.nan

    def top(a: np.ndarray) -> float:
        a = a[np.isfinite(a)]
        return float(a.max()) if a.size else math.nan

    return {
        "deadline_s": (float(np.nanmedian(dl)) if has_deadline else None),
        "deadline_rule": ("the period less the master's measured share" if adaptive
                          else "fixed" if has_deadline else "none"),
        "steps": int(n_steps),
        "deadline_misses": int(np.sum(r[:, _MET] == 0.0)),
        "truncated_steps": int(np.sum(r[:, _TRUNCATED] == 1.0)),
        "fallback_steps": int(np.sum(r[:, _FALLBACK] == 1.0)),
        "samples_mean": _mean(r[:, _SAMPLES]),
        "compute_p50_s": pct(ct, 50),
        "compute_p99_s": pct(ct, 99),
        "compute_p999_s": pct(ct, 99.9),
        "compute_max_s": top(ct),
        "lateness_p99_s": pct(r[:, _LATE], 99) if paced else None,
        "lateness_max_s": top(r[:, _LATE]) if paced else None,
        "paced": paced,
        "rtf": rtf,
        "loop_wall_s": loop_wall_s,
        "schedule_s": schedule_s,
        "machine": dict(machine),
        "depends_on_machine": True,
        "note": "a deadline makes the samples taken, and so the trajectory, depend on the "
                "machine and its load; without one, results are bit-identical across runs",
    }


def _mean(a: np.ndarray) -> float | None:
    a = a[np.isfinite(a)]
    return float(a.mean()) if a.size else None


def summary_line(rt: Mapping[str, Any]) -> str:
    """One line for ``cosim run``: misses, truncation, compute percentiles, lateness."""
    steps = int(rt["steps"])
    misses = int(rt["deadline_misses"])
    share = 100.0 * misses / steps if steps else 0.0
    ms = 1e3
    dl = rt["deadline_s"]
    head = f"deadline {dl * ms:.3f} ms" if dl is not None else "no deadline"
    text = (f"real time: {steps} steps, {head}, {misses} missed ({share:.2f} %), "
            f"{rt['truncated_steps']} truncated, {rt['fallback_steps']} fallback; compute "
            f"p50 {rt['compute_p50_s'] * ms:.3f} p99 {rt['compute_p99_s'] * ms:.3f} "
            f"max {rt['compute_max_s'] * ms:.3f} ms")
    if rt["paced"]:
        text += (f"; lateness p99 {rt['lateness_p99_s'] * ms:.3f} ms; loop "
                 f"{rt['loop_wall_s']:.3f} s of wall time for a {rt['schedule_s']:.3f} s "
                 "schedule")
    return text
