"""What one flight records: :class:`FlightResult`, its indices, files and figures.

``result.csv`` (one row per control step of 2 ms, then the final state row):

* ``t`` [s]; the state ``x y z`` [m], ``vx vy vz`` [m/s] (world frame), ``phi theta psi``
  [rad], ``omega_x omega_y omega_z`` [rad/s], the actual moments ``tau_x tau_y tau_z``
  [N m] (empty when the FMU has none);
* the targets: the position reference ``x_r y_r z_r`` [m], ``vx_r vy_r vz_r`` [m/s], the
  attitude targets the outer loop holds ``phi_c theta_c psi_c`` [rad] and its desired
  acceleration ``a_x a_y a_z`` [m/s^2];
* the commands: collective thrust ``F`` [N], the attitude controller's moments
  ``tau_cmd_x tau_cmd_y tau_cmd_z`` [N m] and the rotor commands ``f_cmd_1 .. f_cmd_4`` [N]
  after the clipping to [0, f_max];
* the inputs of the plant besides: ``wind_x wind_y wind_z`` [N], ``d_x d_y d_z`` [N m];
* ``compute_time`` [s] (the cascade's whole step) and ``outer_time`` [s] (its outer loop,
  0 where it did not run), and under a deadline the columns of
  :mod:`cosim.realtime.record`.

``run.json`` (format ``cosim-flight/1``): the controllers and their configuration, the
scenario, the position indices (ISE, ITAE, IAE per axis x, y, z of e = reference -
position [m], per-step and integral conventions as method.md section 6), the attitude
indices (of the attitude targets, :func:`cosim.indices.compute_indices`), the final,
largest and RMS position error, the cost per step, any divergence and the real-time
summary.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim.indices import compute_indices
from cosim.realtime.record import REALTIME_COLUMNS
from cosim.results import RESULT_CSV, RUN_JSON, environment_versions, write_json

FORMAT = "cosim-flight/1"
POSITION = ("x", "y", "z")
STATE_COLUMNS = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "omega_x", "omega_y",
                 "omega_z", "tau_x", "tau_y", "tau_z")
REFERENCE_COLUMNS = ("x_r", "y_r", "z_r", "vx_r", "vy_r", "vz_r")
TARGET_COLUMNS = ("phi_c", "theta_c", "psi_c")
ACCEL_COLUMNS = ("a_x", "a_y", "a_z")
COMMAND_COLUMNS = ("F", "tau_cmd_x", "tau_cmd_y", "tau_cmd_z",
                   "f_cmd_1", "f_cmd_2", "f_cmd_3", "f_cmd_4")
INPUT_COLUMNS = ("wind_x", "wind_y", "wind_z", "d_x", "d_y", "d_z")
TIME_COLUMNS = ("compute_time", "outer_time")
FIGURES = ("path.png", "position.png")

DIVERGED_DISTANCE = 5.0
"""A flight whose position error exceeds this [m] counts as diverged (lost vehicle)."""
DIVERGED_ANGLE_DEG = 90.0
"""... as does one whose |phi| or |theta| exceeds this [deg]."""


def position_indices(t: np.ndarray, error: np.ndarray, dt: float) -> dict[str, Any]:
    """ISE, ITAE, IAE per axis of ``error`` (N, 3) [m] at times ``t`` (N,) [s]:
    ``{"per-step": {"ISE": [x, y, z], ...}, "integral": {...}}`` (integral = per-step x dt)."""
    e = np.asarray(error, dtype=float).reshape(-1, 3)
    a = np.abs(e)
    step = {"ISE": np.sum(e * e, axis=0), "ITAE": np.sum(np.asarray(t)[:, None] * a, axis=0),
            "IAE": np.sum(a, axis=0)}
    return {"per-step": {k: v.tolist() for k, v in step.items()},
            "integral": {k: (v * dt).tolist() for k, v in step.items()},
            "units": "m^2, m s, m per step (per-step); times dt (integral)"}


@dataclass
class FlightResult:
    """One flight: the per-step arrays (rows 0..n_steps-1 control steps, then the final
    state row) and what happened."""

    controller: str
    attitude_controller: str
    scenario: dict[str, Any]
    dt: float
    duration: float
    t: np.ndarray
    outputs: np.ndarray
    reference: np.ndarray
    att_target: np.ndarray
    accel: np.ndarray
    commands: np.ndarray
    inputs: np.ndarray
    times: np.ndarray
    n_steps: int
    complete: bool
    interrupted: bool = False
    error: str | None = None
    error_time: float | None = None
    seed: int | None = None
    configuration: dict[str, Any] = field(default_factory=dict)
    plant: dict[str, Any] = field(default_factory=dict)
    wall_time: float = math.nan
    realtime_rows: np.ndarray | None = None
    realtime: dict[str, Any] | None = None

    def columns(self) -> list[str]:
        """The header of result.csv."""
        cols = ["t", *STATE_COLUMNS, *REFERENCE_COLUMNS, *TARGET_COLUMNS, *ACCEL_COLUMNS,
                *COMMAND_COLUMNS, *INPUT_COLUMNS, *TIME_COLUMNS]
        return cols + (list(REALTIME_COLUMNS) if self.realtime_rows is not None else [])

    def table(self) -> np.ndarray:
        """The rows of result.csv."""
        parts = [self.t[:, None], self.outputs, self.reference, self.att_target, self.accel,
                 self.commands, self.inputs, self.times]
        if self.realtime_rows is not None:
            parts.append(self.realtime_rows)
        return np.hstack(parts)

    @property
    def position_error(self) -> np.ndarray:
        """e = reference - position [m] of the control rows, (n_steps, 3)."""
        n = self.n_steps
        return self.reference[:n, :3] - self.outputs[:n, :3]

    def indices(self) -> dict[str, Any]:
        """Position indices and the attitude indices (see the module doc)."""
        n = self.n_steps
        att = compute_indices(self.t[:n], self.outputs[:n, 6:9], self.att_target[:n],
                              self.commands[:n, 1:4], self.dt)
        return {"position": position_indices(self.t[:n], self.position_error, self.dt),
                "attitude": att.to_dict()}

    def errors(self) -> dict[str, float]:
        """Final (the last control step), largest and RMS position error [m] over the
        control steps (the final state row is left out: a reference that switches at the
        end, as the waypoints do at multiples of 5 s, would count there)."""
        norm = np.linalg.norm(self.position_error, axis=1)
        ok = norm[np.isfinite(norm)]
        return {"final_m": float(ok[-1]) if ok.size else math.nan,
                "max_m": float(ok.max()) if ok.size else math.nan,
                "rms_m": float(np.sqrt(np.mean(ok ** 2))) if ok.size else math.nan}

    def divergence(self) -> str | None:
        """Why this flight counts as diverged, or None: incomplete, the position error
        beyond :data:`DIVERGED_DISTANCE`, or a tilt beyond :data:`DIVERGED_ANGLE_DEG`."""
        if not self.complete:
            return f"incomplete: {self.error}"
        err = self.errors()
        if not err["max_m"] <= DIVERGED_DISTANCE:
            return f"position error {err['max_m']:.3g} m > {DIVERGED_DISTANCE:g} m"
        tilt = float(np.degrees(np.nanmax(np.abs(self.outputs[:, 6:8]))))
        if not tilt <= DIVERGED_ANGLE_DEG:
            return f"tilt {tilt:.1f} deg > {DIVERGED_ANGLE_DEG:g} deg"
        return None

    def cost(self) -> dict[str, float]:
        """Per-step cost of the cascade [s]: mean and p99 of a step, mean of an outer step."""
        n = self.n_steps
        ct, ot = self.times[:n, 0], self.times[:n, 1]
        outer = ot[ot > 0]
        return {"step_mean_s": float(np.mean(ct)) if n else math.nan,
                "step_p99_s": float(np.percentile(ct, 99)) if n else math.nan,
                "step_max_s": float(np.max(ct)) if n else math.nan,
                "outer_step_mean_s": float(np.mean(outer)) if outer.size else math.nan,
                "attitude_step_mean_s": float(np.mean(ct - ot)) if n else math.nan}

    def summary(self) -> dict[str, Any]:
        """The run.json document."""
        return {
            "format": FORMAT,
            "controller": self.controller,
            "attitude_controller": self.attitude_controller,
            "scenario": self.scenario,
            "seed": self.seed,
            "dt": self.dt,
            "duration": self.duration,
            "complete": self.complete,
            "interrupted": self.interrupted,
            "error": self.error,
            "error_time": self.error_time,
            "divergence": self.divergence(),
            "rows": {"n_steps": self.n_steps, "n_rows": int(self.t.size)},
            "indices": self.indices() if self.n_steps else None,
            "position_error": self.errors(),
            "cost": self.cost(),
            "wall_time_s": self.wall_time,
            "configuration": self.configuration,
            "plant": self.plant,
            "realtime": self.realtime,
            "versions": environment_versions(),
            "files": {"csv": RESULT_CSV, "figures": list(FIGURES)},
        }


def save_flight(result: FlightResult, out_dir: Path | str, figures: bool = True) -> Path:
    """Write result.csv, the figures and run.json (last) into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    np.savetxt(out / RESULT_CSV, result.table(), delimiter=",", fmt="%.12g",
               header=",".join(result.columns()), comments="")
    if figures:
        plot_flight(result, out)
    write_json(out / RUN_JSON, result.summary())
    return out / RUN_JSON


def plot_flight(result: FlightResult, out: Path) -> tuple[Path, Path]:
    """``path.png`` (the 3-D path and the reference) and ``position.png`` (position,
    attitude and rotor commands over time) into ``out``."""
    from matplotlib.figure import Figure

    from cosim.figures import fixed_layout

    n = max(result.t.size, 1)
    p, r = result.outputs[:n, :3], result.reference[:n, :3]
    title = (f"{result.controller} over {result.attitude_controller}, "
             f"{result.scenario.get('label', result.scenario.get('name'))}, seed {result.seed}")
    fig = Figure(figsize=(6.5, 5.5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(r[:, 0], r[:, 1], r[:, 2], "k--", lw=0.8, label="reference")
    ax.plot(p[:, 0], p[:, 1], p[:, 2], color="tab:blue", lw=1.0, label="vehicle")
    ax.scatter(*p[0], color="tab:green", s=12, label="start")
    both = np.vstack([p, r])
    both = both[np.isfinite(both).all(axis=1)]
    if both.size:  # the same scale on every axis (a 1 cm height error looks like one)
        lo, hi = both.min(axis=0), both.max(axis=0)
        half = max(float((hi - lo).max()) / 2, 0.25)
        for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), (lo + hi) / 2,
                             strict=True):
            setter(c - half, c + half)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=9)
    path = out / FIGURES[0]
    fig.savefig(path, dpi=110)

    fig = Figure(figsize=(8, 7.5))
    axes = fig.subplots(3, 1, sharex=True)
    colors = ("tab:blue", "tab:orange", "tab:green")
    for i, name in enumerate(POSITION):
        axes[0].plot(result.t, p[:, i], color=colors[i], lw=1.0, label=name)
        axes[0].plot(result.t, r[:, i], color=colors[i], lw=0.8, ls="--")
    axes[0].set_ylabel("position [m] (-- reference)")
    for i, name in enumerate((r"$\phi$", r"$\theta$", r"$\psi$")):
        axes[1].plot(result.t, np.degrees(result.outputs[:n, 6 + i]), color=colors[i], lw=1.0,
                     label=name)
        axes[1].plot(result.t, np.degrees(result.att_target[:n, i]), color=colors[i], lw=0.8,
                     ls="--")
    axes[1].set_ylabel("attitude [deg] (-- target)")
    for i in range(4):
        axes[2].plot(result.t, result.commands[:n, 4 + i], lw=0.8, label=f"$f_{i + 1}$")
    axes[2].set_ylabel("rotor commands [N]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(ncol=4, fontsize=8, loc="upper right")
    fig.suptitle(title, fontsize=10)
    fixed_layout(fig)
    path2 = out / FIGURES[1]
    fig.savefig(path2, dpi=110)
    return path, path2
