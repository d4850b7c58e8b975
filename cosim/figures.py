"""Figures like the paper's: attitude against target and commanded moments over time.

Figures are :class:`matplotlib.figure.Figure` objects, not registered with pyplot (which
is never imported): PNGs are written with the Agg renderer. :func:`run_figure` returns one
run's figure; :func:`plot_run` and :func:`plot_comparison` write one PNG and
return its path. Angles are plotted in degrees, moments in N m.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from cosim.results import RunResult

_ANGLE_LABELS = (r"$\phi$", r"$\theta$", r"$\psi$")
_AXIS_LABELS = (r"$\tau_x$", r"$\tau_y$", r"$\tau_z$")
_COLORS = ("tab:blue", "tab:orange", "tab:green")


def fixed_layout(fig: Figure, *, left: float = 0.85, right: float = 0.15, top: float = 0.5,
                 bottom: float = 0.5, hspace: float = 0.12, wspace: float = 0.85) -> None:
    """Margins of ``fig`` in inches, set once: the tick labels and titles these figures
    carry fit them, and no text has to be measured (matplotlib's tight layout draws the
    figure once more to measure it, which costs as much as writing the PNG of a short run).
    ``hspace`` and ``wspace`` are the gaps between axes [inch]."""
    w, h = fig.get_size_inches()
    rows, cols = fig.axes[0].get_subplotspec().get_gridspec().get_geometry()
    ax_h = (h - top - bottom - (rows - 1) * hspace) / rows
    ax_w = (w - left - right - (cols - 1) * wspace) / cols
    fig.subplots_adjust(left=left / w, right=1 - right / w, top=1 - top / h, bottom=bottom / h,
                        hspace=hspace / ax_h, wspace=wspace / ax_w)


def _title(result: RunResult) -> str:
    cond = result.condition.get("name") or f"condition {result.condition.get('number')}"
    status = "" if result.complete else "  [INCOMPLETE]"
    return f"{result.controller.upper()}, {cond}, seed {result.seed}{status}"


def run_figure(result: RunResult) -> Figure:
    """Attitude against target (top), commanded moments (middle) and, when the
    controller reports them, RMCMPC's u_n and u_s (bottom).

    The figure is not registered with pyplot: it is freed with its last reference.
    """
    k = result.n_steps
    has_parts = result.u_n is not None and result.u_s is not None
    n_ax = 3 if has_parts else 2
    fig = Figure(figsize=(9, 2.6 * n_ax + 0.6))
    axes = fig.subplots(n_ax, 1, sharex=True)
    ax = axes[0]
    att = np.degrees(result.attitude)
    tgt = np.degrees(result.target[:, :3])
    for i in range(3):
        ax.plot(result.t, att[:, i], color=_COLORS[i], label=_ANGLE_LABELS[i])
        ax.plot(result.t, tgt[:, i], color=_COLORS[i], ls="--", lw=0.9,
                label=_ANGLE_LABELS[i] + " target")
    ax.set_ylabel("attitude [deg]")
    ax.legend(ncol=6, fontsize=8, loc="upper right")
    ax.grid(True, alpha=0.3)
    ax = axes[1]
    for i in range(3):
        ax.plot(result.t[:k], result.command[:k, i], color=_COLORS[i], lw=0.8,
                label=_AXIS_LABELS[i] + " cmd")
    ax.set_ylabel("command [N m]")
    ax.legend(ncol=3, fontsize=8, loc="upper right")
    ax.grid(True, alpha=0.3)
    if has_parts:
        ax = axes[2]
        for i in range(3):
            ax.plot(result.t[:k], result.u_n[:k, i], color=_COLORS[i], lw=0.8,  # type: ignore[index]
                    label=f"$u_{{n,{'xyz'[i]}}}$")
            ax.plot(result.t[:k], result.u_s[:k, i], color=_COLORS[i], lw=0.8, ls=":",  # type: ignore[index]
                    label=f"$u_{{s,{'xyz'[i]}}}$")
        ax.set_ylabel("u_n, u_s [N m]")
        ax.legend(ncol=6, fontsize=8, loc="upper right")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(_title(result), fontsize=10)
    fixed_layout(fig)
    return fig


def plot_run(result: RunResult, path: Path | str) -> Path:
    """The figure of :func:`run_figure` as one PNG at ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    run_figure(result).savefig(path, dpi=110)
    return path


def plot_comparison(results: Sequence[RunResult], path: Path | str) -> Path:
    """Side-by-side comparison of controllers on one condition: for each angle
    the attitude of every controller against the target (left column) and the
    commanded moment of that axis (right column); one PNG at ``path``."""
    if not results:
        raise ValueError("plot_comparison needs at least one result")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(12, 8))
    axes = fig.subplots(3, 2, sharex=True)
    ref = results[0]
    cmap = matplotlib.colormaps["tab10"]
    for i in range(3):
        ax_a, ax_u = axes[i, 0], axes[i, 1]
        ax_a.plot(ref.t, np.degrees(ref.target[:, i]), color="k", ls="--", lw=0.9, label="target")
        for j, r in enumerate(results):
            label = r.controller.upper() + ("" if r.complete else " (incomplete)")
            ax_a.plot(r.t, np.degrees(r.attitude[:, i]), color=cmap(j), lw=1.0, label=label)
            ax_u.plot(r.t[: r.n_steps], r.command[: r.n_steps, i], color=cmap(j), lw=0.7,
                      label=label)
        ax_a.set_ylabel(_ANGLE_LABELS[i] + " [deg]")
        ax_u.set_ylabel(_AXIS_LABELS[i] + " cmd [N m]")
        for ax in (ax_a, ax_u):
            ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8, loc="upper right")
    axes[0, 1].legend(fontsize=8, loc="upper right")
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    cond = ref.condition.get("name") or f"condition {ref.condition.get('number')}"
    fig.suptitle(f"{cond}: " + " vs ".join(r.controller.upper() for r in results)
                 + f" (seed {ref.seed})", fontsize=10)
    fixed_layout(fig)
    fig.savefig(path, dpi=110)
    return path


def plot_compute(result: RunResult, path: Path | str) -> Path:
    """Compute time per control step against its deadline (top) and the samples
    evaluated per step (bottom, for a sampling controller), of a timed run
    (``result.realtime_rows``); one PNG at ``path``."""
    from cosim.realtime.record import REALTIME_COLUMNS

    rows = result.realtime_rows
    if rows is None:
        raise ValueError("plot_compute needs a run with a deadline or pacing")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    k = result.n_steps
    col = {c: i for i, c in enumerate(REALTIME_COLUMNS)}
    samples = rows[:k, col["samples"]]
    has_samples = bool(np.isfinite(samples).any())
    fig = Figure(figsize=(9, 5.2 if has_samples else 3))
    axes = fig.subplots(2 if has_samples else 1, 1, sharex=True, squeeze=False)
    ax = axes[0, 0]
    t = result.t[:k]
    ms = 1e3
    ax.plot(t, result.compute_time[:k] * ms, lw=0.5, color="tab:blue", label="compute")
    ax.plot(t, rows[:k, col["deadline_s"]] * ms, lw=1.0, color="tab:red", label="deadline")
    missed = rows[:k, col["deadline_met"]] == 0.0
    if missed.any():
        ax.plot(t[missed], result.compute_time[:k][missed] * ms, "x", ms=4, color="tab:red",
                label=f"missed ({int(missed.sum())})")
    ax.set_ylabel("compute per step [ms]")
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(True, alpha=0.3)
    if has_samples:
        ax = axes[1, 0]
        ax.plot(t, samples, lw=0.5, color="tab:green")
        ax.set_ylabel("samples evaluated")
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(_title(result) + " - compute time against the deadline", fontsize=10)
    fixed_layout(fig)
    fig.savefig(path, dpi=110)
    return path
