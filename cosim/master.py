"""The co-simulation master: a plant FMU stepped at dt with a controller in the loop.

:func:`run_closed_loop` runs one closed loop of N = round(duration / dt)
control steps. For k = 0..N-1, with t_k = t0 + k dt:

1. y_k = plant.read() (recorded in row k),
2. u_k = controller.step(t_k, y_k[:n_measured]) (timed with perf_counter),
3. plant.write(u_k, d(t_k)), with d the condition's disturbance,
4. plant.do_step(t_k, dt).

After the last step the outputs at t_N are read and recorded as a final
state row (no command). The indices of method.md section 6 are computed over the
N control rows only (15,000 for the paper's 30 s at 2 ms).

A run that fails (:class:`cosim.plant.PlantRuntimeError`,
:class:`rmcmpc.interface.ControllerError`) or is interrupted (Ctrl-C) keeps
every row recorded so far and returns with ``complete=False`` and ``error``
(what happened, at which time). A control row is kept once its command has
been written to the plant; when the outputs of a step were read but no
command followed, they become the final state row. A Ctrl-C that lands inside
the plant's step is an interrupt even when the plant reports it as its own
failure (a pythonfmu plant returns fmi2Fatal); a native in-process step
cannot be interrupted, the Ctrl-C takes effect when it returns (an isolated
plant, :mod:`cosim.plant_process`, is interrupted at once). Start values the
FMU refuses at initialisation are bad input (:func:`cosim.plant.start_refusal`).

One whole experiment run (build controller and plant, run, save, plot) is
:mod:`cosim.experiment`.
"""

from __future__ import annotations

import datetime as _dt
import math
import signal
import threading
import time
from collections.abc import Callable

import numpy as np

from cosim.plant import Plant, PlantRuntimeError, start_refusal
from cosim.preflight import check_run_memory
from cosim.results import RunResult
from cosim.scenario import Condition
from rmcmpc.interface import Controller, ControllerError

#: Steps between two calls of the progress callback.
PROGRESS_EVERY = 50


class _CtrlC:
    """Notes a Ctrl-C (SIGINT) during a run, then lets it raise KeyboardInterrupt as usual.

    A Ctrl-C that lands inside an in-process plant's step can surface as the
    plant's failure (a pythonfmu plant turns the KeyboardInterrupt into
    fmi2Fatal); :attr:`seen` tells the master it was an interrupt.
    """

    def __init__(self) -> None:
        self.seen = False
        self._old: object = None

    def _handler(self, signum: int, frame: object) -> None:
        self.seen = True
        self._old(signum, frame)  # type: ignore[operator]  # raises KeyboardInterrupt

    def __enter__(self) -> _CtrlC:
        if threading.current_thread() is threading.main_thread():
            old = signal.getsignal(signal.SIGINT)
            if old is signal.default_int_handler or getattr(old, "cosim_stop", False):
                # leave an ignored or custom SIGINT alone; the command line's is chained
                self._old = old
                signal.signal(signal.SIGINT, self._handler)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)  # type: ignore[arg-type]
            self._old = None


def run_closed_loop(
    plant: Plant,
    controller: Controller,
    condition: Condition,
    *,
    duration: float,
    dt: float = 0.002,
    t0: float = 0.0,
    seed: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> RunResult:
    """Run ``controller`` against ``plant`` under ``condition`` for ``duration`` [s].

    ``dt`` [s] is both the control period (must equal ``controller.dt``) and
    the communication step of the FMU. ``progress``, when given, is called
    with the number of steps done since its previous call (``tqdm.update``
    fits). ``seed`` is only recorded. The plant instance is started here and
    closed before returning. Raises ValueError for bad arguments and
    :class:`cosim.plant.PlantLoadError` when the plant cannot serve this
    controller and condition; run-time failures are returned, not raised.
    """
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
    if abs(controller.dt - dt) > 1e-12 * dt:
        raise ValueError(f"controller {controller.name!r} runs at dt = {controller.dt} s, "
                         f"the master at dt = {dt} s")
    n = check_run_memory(duration, dt, "duration")
    nm = int(controller.n_measured)
    x0 = condition.initial_state.x0
    plant.require(n_measured=nm, disturbance=not condition.disturbance.is_zero,
                  initial_state=not condition.initial_state.is_zero, dt=dt)

    t_grid = t0 + np.arange(n + 1) * dt
    target = np.asarray(condition.target(t_grid), dtype=np.float64)
    if target.shape != (n + 1, 6):
        raise ValueError(f"target of {condition.name!r} returned shape {target.shape}, "
                         f"expected {(n + 1, 6)}")
    dist = np.asarray(condition.disturbance.values(t_grid[:n]), dtype=np.float64)
    outputs = np.full((n + 1, 9), np.nan)
    command = np.full((n + 1, 3), np.nan)
    u_n = np.full((n + 1, 3), np.nan)
    u_s = np.full((n + 1, 3), np.nan)
    compute = np.full(n + 1, np.nan)
    has_parts = type(controller).diagnostics is not Controller.diagnostics

    started = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    rows = 0  # control rows kept (command written)
    n_out = 0  # rows with outputs
    t_now = t0
    complete = interrupted = False
    error: str | None = None
    error_time: float | None = None
    plant_time = 0.0
    reported = 0
    perf = time.perf_counter
    wall0 = perf()
    loop0 = loop1 = wall0
    ctrl_c = _CtrlC().__enter__()
    try:
        try:
            plant.start(x0, t0, dt)
        except PlantRuntimeError as exc:  # start values the FMU refused are bad input
            refusal = start_refusal(plant.start_value_origins(), exc)
            if refusal is not None:
                raise refusal from None
            raise
        y = plant.read()
        controller.reset(np.array(y[:nm]), t0, condition.target)
        loop0 = perf()
        for k in range(n):
            t_now = float(t_grid[k])
            outputs[k] = y
            n_out = k + 1
            c0 = perf()
            u = controller.step(t_now, y[:nm])
            c1 = perf()
            compute[k] = c1 - c0
            command[k] = u
            if not (np.isfinite(command[k, 0]) and np.isfinite(command[k, 1])
                    and np.isfinite(command[k, 2])):
                raise ControllerError(f"controller returned a non-finite command {command[k]}")
            if has_parts:
                diag = controller.diagnostics()
                if "u_n" in diag and "u_s" in diag:
                    u_n[k] = diag["u_n"]
                    u_s[k] = diag["u_s"]
                else:
                    has_parts = False
            p0 = perf()
            plant.write(command[k], dist[k])
            rows = k + 1
            plant.do_step(t_now, dt)
            y = plant.read()
            plant_time += perf() - p0
            if progress is not None and rows - reported >= PROGRESS_EVERY:
                progress(rows - reported)
                reported = rows
        loop1 = perf()
        t_now = float(t_grid[n])
        outputs[n] = y
        n_out = n + 1
        complete = True
    except PlantRuntimeError as exc:
        loop1 = perf()
        error_time = float(exc.time) if getattr(exc, "time", None) is not None else t_now
        if ctrl_c.seen:  # Ctrl-C inside the plant's step: an interrupt, not a plant failure
            interrupted = True
            error = f"interrupted (KeyboardInterrupt) at t = {error_time:.6g} s"
        else:
            error = f"plant error at t = {error_time:.6g} s: {exc}"
    except ControllerError as exc:
        loop1 = perf()
        error_time = t_now
        error = f"controller error at t = {t_now:.6g} s: {exc}"
    except KeyboardInterrupt:
        loop1 = perf()
        error_time = t_now
        interrupted = True
        error = f"interrupted (KeyboardInterrupt) at t = {t_now:.6g} s"
    finally:
        try:
            plant.close()
        finally:
            ctrl_c.__exit__()
    wall = perf() - wall0
    if progress is not None and rows > reported:
        progress(rows - reported)

    n_rows = max(n_out, rows)
    for arr in (command, u_n, u_s, compute):
        arr[rows:] = np.nan
    d_rec = np.full((n_rows, 3), np.nan)
    d_rec[:rows] = dist[:rows]
    steps = max(rows, 1)
    ctrl_time = float(np.nansum(compute[:rows]))
    loop = loop1 - loop0
    timing = {
        "controller": ctrl_time / steps,
        "plant": plant_time / steps,
        "master": max(loop - ctrl_time - plant_time, 0.0) / steps,
        "loop_total_s": loop,
    }
    return RunResult(
        controller=controller.name,
        controller_config=dict(controller.describe()),
        condition=condition.describe(),
        dt=float(dt),
        duration=float(duration),
        t=t_grid[:n_rows].copy(),
        outputs=outputs[:n_rows].copy(),
        target=target[:n_rows].copy(),
        command=command[:n_rows].copy(),
        disturbance=d_rec,
        compute_time=compute[:n_rows].copy(),
        n_steps=rows,
        u_n=u_n[:n_rows].copy() if has_parts else None,
        u_s=u_s[:n_rows].copy() if has_parts else None,
        complete=complete,
        interrupted=interrupted,
        error=error,
        error_time=error_time,
        seed=seed,
        plant={"path": str(plant.path), "guid": plant.guid, "model_name": plant.model_name,
               "process": plant.process,
               "log": list(plant.log)},
        wall_time=wall,
        started_utc=started,
        timing=timing,
    )
