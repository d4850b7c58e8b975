"""The plant: an FMI 2.0 Co-Simulation FMU loaded and stepped through fmpy.

:class:`FmuPlant` speaks the names of our own plant FMU (SPEC section 1)
whatever FMU it drives: a :class:`~cosim.plant_map.PlantMap` ties them to a
third-party FMU's variables and units (``None`` means our FMU, identity).

Load time (constructor, :meth:`FmuPlant.require`): the file is a zip with a
``modelDescription.xml``, FMI 2.0, a Co-Simulation interface and a binary
for this platform; every mapped name exists and its causality, variability
and type fit its use; the plant can serve the controller and condition
(actuator outputs, disturbance inputs, initial state, step size). Every
problem is a :class:`PlantLoadError` naming the file, the variable and what
is wrong.

Run time (:meth:`FmuPlant.do_step`): an fmi2Discard/Error/Fatal status or a
non-finite output is a :class:`PlantRuntimeError` with the time, the
variable and the FMU's own log messages.
"""

from __future__ import annotations

import contextlib
import ctypes
import difflib
import math
import shutil
import tempfile
import weakref
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any
from xml.etree import ElementTree

import numpy as np

if TYPE_CHECKING:
    from fmpy.model_description import ModelDescription, ModelVariable

    from cosim.plant_map import PlantMap

STATE_OUTPUTS = ("phi", "theta", "psi", "omega_x", "omega_y", "omega_z")
"""Measured rigid-body state: Euler angles ZYX [rad], body rates [rad/s]."""
ACTUATOR_OUTPUTS = ("tau_x", "tau_y", "tau_z")
"""Actual (lagged) moments [N m], read by 9-state controllers."""
COMMAND_INPUTS = ("tau_cmd_x", "tau_cmd_y", "tau_cmd_z")
"""Commanded moments [N m]."""
DISTURBANCE_INPUTS = ("d_x", "d_y", "d_z")
"""Disturbance moments [N m]."""
INITIAL_STATE = ("phi_0", "theta_0", "psi_0", "omega_x_0", "omega_y_0", "omega_z_0")
"""Parameters that set the initial rigid-body state [rad, rad/s]."""

MAX_LOG_LINES = 1000
"""The plant keeps at most this many of the FMU's latest log messages."""

_STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
_SETTABLE_CAUSALITIES = ("parameter", "input")


class PlantLoadError(ValueError):
    """A load-time problem: the message names the file, the variable and what is wrong."""


class PlantRuntimeError(RuntimeError):
    """The FMU failed while running (error status or non-finite output).

    Attributes: ``time`` [s] at which it failed, ``variable`` (our name of
    the offending variable, or ``None`` for a failed call), ``log`` (the
    FMU's log messages). The message contains all three.
    """

    def __init__(
        self,
        message: str,
        *,
        time: float,
        variable: str | None = None,
        log: list[str] | None = None,
    ) -> None:
        self.time = float(time)
        self.variable = variable
        self.log = list(log or [])
        self.reason = message
        text = f"{message} (t = {self.time:.6g} s"
        if variable is not None:
            text += f", variable {variable}"
        text += ")"
        if self.log:
            shown = self.log[-20:]
            text += "; FMU log" + (f" (last {len(shown)} lines)" if len(self.log) > 20 else "")
            text += ":\n  " + "\n  ".join(shown)
        else:
            text += "; the FMU logged nothing"
        super().__init__(text)


class _Channel:
    """One of our names bound to one FMU variable."""

    __slots__ = ("ours", "fmu_name", "vr", "scale", "table")

    def __init__(self, ours: str, fmu_name: str, vr: int, scale: float, table: str) -> None:
        self.ours = ours
        self.fmu_name = fmu_name
        self.vr = vr
        self.scale = scale
        self.table = table


def read_description(path: str | Path) -> ModelDescription:
    """Read and check an FMU's model description (no extraction, no instance).

    Raises :class:`PlantLoadError` when the file is missing, not a zip, has
    no ``modelDescription.xml``, is not FMI 2.0, has no Co-Simulation
    interface or no binary for this platform.
    """
    import fmpy
    from fmpy.model_description import ValidationError, read_model_description

    p = Path(path)
    if not p.exists():
        raise PlantLoadError(f"{p}: plant FMU file does not exist")
    if not p.is_file():
        raise PlantLoadError(f"{p}: plant FMU is not a file")
    if not zipfile.is_zipfile(p):
        raise PlantLoadError(f"{p}: not an FMU (not a zip archive)")
    try:
        with zipfile.ZipFile(p) as zf:
            names = zf.namelist()
            if "modelDescription.xml" not in names:
                raise PlantLoadError(f"{p}: not an FMU (no modelDescription.xml in the archive)")
            xml = zf.read("modelDescription.xml")
    except zipfile.BadZipFile as exc:
        raise PlantLoadError(f"{p}: not an FMU (broken zip archive: {exc})") from None
    try:
        root = ElementTree.fromstring(xml)
    except ElementTree.ParseError as exc:
        raise PlantLoadError(f"{p}: modelDescription.xml is not valid XML: {exc}") from None
    version = root.get("fmiVersion")
    if version != "2.0":
        raise PlantLoadError(
            f"{p}: fmiVersion is {version!r} in modelDescription.xml; only FMI 2.0 is supported"
        )
    try:
        md = read_model_description(str(p), validate=True)
    except ValidationError as exc:
        problems = "; ".join(str(x) for x in exc.problems[:5])
        raise PlantLoadError(f"{p}: modelDescription.xml is invalid: {problems}") from None
    except Exception as exc:  # fmpy raises bare Exception on unsupported content
        raise PlantLoadError(f"{p}: cannot read modelDescription.xml: {exc}") from None
    if md.coSimulation is None:
        kinds = "Model Exchange only" if md.modelExchange is not None else "no interface at all"
        raise PlantLoadError(
            f"{p}: FMU {md.modelName!r} has no Co-Simulation interface ({kinds}); "
            "the master needs an FMI 2.0 Co-Simulation FMU"
        )
    ident = md.coSimulation.modelIdentifier
    binary = f"binaries/{fmpy.platform}/{ident}{fmpy.sharedLibraryExtension}"
    if binary not in names:
        present = sorted(
            {n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2}
        )
        sources = any(n.startswith("sources/") and n.endswith(".c") for n in names)
        raise PlantLoadError(
            f"{p}: no binary for this platform ({fmpy.platform}): {binary} is missing "
            f"(binaries present for: {', '.join(present) or 'none'}"
            + ("; the FMU has C sources, which fmpy can compile for this platform)" if sources
               else ")")
        )
    return md


def _closest(name: str, md: ModelDescription) -> str:
    names = [v.name for v in md.modelVariables]
    close = difflib.get_close_matches(name, names, n=3, cutoff=0.4)
    if not close:
        low = name.lower()
        close = [n for n in names if low in n.lower() or n.lower() in low][:3]
    return f"; closest names: {', '.join(close)}" if close else ""


def settable_problem(var: ModelVariable) -> str | None:
    """Why ``var`` cannot be set before initialisation, or ``None`` when it can.

    Settable: causality ``parameter`` (variability fixed or tunable) or
    ``input``. Not settable: constants, calculated parameters, outputs,
    locals and the independent variable.
    """
    if var.variability == "constant":
        return "is a constant and cannot be set"
    if var.causality == "calculatedParameter":
        return "is a calculatedParameter (computed by the FMU) and cannot be set"
    if var.causality == "output":
        return "is an output and cannot be set"
    if var.causality not in _SETTABLE_CAUSALITIES:
        return f"has causality {var.causality!r} and cannot be set"
    if var.causality == "parameter" and var.variability not in ("fixed", "tunable"):
        return f"is a parameter with variability {var.variability!r} and cannot be set"
    return None


def coerce_start(var: ModelVariable, value: Any) -> float | int | bool | None:
    """``value`` converted to the type of ``var``, or ``None`` when it does not fit."""
    if var.type == "Real":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return None
        return float(value) if math.isfinite(value) else None
    if var.type in ("Integer", "Enumeration"):
        if isinstance(value, bool):
            return None
        if isinstance(value, int):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
        return None
    if var.type == "Boolean":
        return value if isinstance(value, bool) else None
    return None


class FmuPlant:
    """A plant FMU stepped by the master, in SI and in our names.

    ``path``: the ``.fmu`` file; ``plant_map``: how its variables stand for
    ours (``None``: our own FMU, identity); ``start_values``: raw FMU start
    values set before initialisation (e.g. ``{"J_xx": 0.013}``), merged over
    the map's ``[start]``. The constructor reads and checks the model
    description; no instance exists until :meth:`start`.
    """

    def __init__(
        self,
        path: str | Path,
        plant_map: PlantMap | None = None,
        *,
        start_values: Mapping[str, float | int | bool] | None = None,
    ) -> None:
        from cosim.plant_map import PlantMap

        self.path = Path(path)
        self.plant_map = PlantMap.identity() if plant_map is None else plant_map
        self._own = plant_map is None
        md = read_description(self.path)
        self.model_description = md
        self.guid: str = md.guid
        self.model_name: str = md.modelName
        self.log: list[str] = []
        self._vars = {v.name: v for v in md.modelVariables}

        pm = self.plant_map
        self._outputs = [self._bind("outputs", k, pm.outputs[k]) for k in STATE_OUTPUTS]
        self._actuators = (
            [self._bind("outputs", k, pm.outputs[k]) for k in ACTUATOR_OUTPUTS]
            if pm.has_actuator_outputs
            else []
        )
        self._commands = [self._bind("inputs", k, pm.inputs[k]) for k in COMMAND_INPUTS]
        self._disturbances = (
            [self._bind("inputs", k, pm.inputs[k]) for k in DISTURBANCE_INPUTS]
            if pm.has_disturbance
            else []
        )
        self._initial = {k: self._bind("initial", k, pm.initial[k]) for k in pm.initial}

        merged: dict[str, float | int | bool] = dict(pm.start)
        merged.update(start_values or {})
        used = {c.fmu_name: f"[{c.table}] {c.ours}" for c in self._commands + self._disturbances}
        used.update({c.fmu_name: f"[initial] {c.ours}" for c in self._initial.values()})
        self._start: dict[str, tuple[ModelVariable, float | int | bool]] = {}
        for name, value in merged.items():
            origin = "start value" if name in (start_values or {}) else f"{pm.source}: [start]"
            var = self._vars.get(name)
            if var is None:
                raise PlantLoadError(
                    f"{self.path}: {origin} {name}: no such variable in the FMU{_closest(name, md)}"
                )
            if name in used:
                raise PlantLoadError(
                    f"{self.path}: {origin} {name}: this variable is already set by {used[name]}"
                )
            problem = settable_problem(var)
            if problem:
                raise PlantLoadError(
                    f"{self.path}: {origin} {name}: FMU variable {name!r} {problem}"
                )
            coerced = coerce_start(var, value)
            if coerced is None:
                raise PlantLoadError(
                    f"{self.path}: {origin} {name}: value {value!r} does not fit the FMU "
                    f"variable's type {var.type}"
                )
            self._start[name] = (var, coerced)

        self._out_channels = self._outputs + self._actuators
        self._in_channels = self._commands + self._disturbances
        n_out, n_in = len(self._out_channels), len(self._in_channels)
        self._out_vr = (ctypes.c_uint * n_out)(*[c.vr for c in self._out_channels])
        self._out_buf = (ctypes.c_double * n_out)()
        self._out_view = np.ctypeslib.as_array(self._out_buf)
        self._out_scale = np.array([c.scale for c in self._out_channels])
        self._in_vr = (ctypes.c_uint * n_in)(*[c.vr for c in self._in_channels])
        self._in_buf = (ctypes.c_double * n_in)()
        self._in_view = np.ctypeslib.as_array(self._in_buf)
        self._in_scale = np.array([c.scale for c in self._in_channels])
        self._si_in = np.zeros(n_in)
        self._n_out, self._n_in = n_out, n_in
        # the typed C functions, called directly in the stepping loop
        self._component: Any = None
        self._set_real: Any = None
        self._get_real: Any = None
        self._do_step: Any = None
        self._y = np.full(9, np.nan)
        self._fmu: Any = None
        self._unzipdir: str | None = None
        self._state = "loaded"  # loaded | instantiated | running | failed | closed
        self._time = 0.0
        self._callbacks: Any = None
        self._logger: Any = None

    # ------------------------------------------------------------------ load
    def _where(self, table: str, ours: str) -> str:
        if self._own:
            return f"{self.path}: {ours}"
        return f"{self.path}: plant map {self.plant_map.source}: [{table}] {ours}"

    def _bind(self, table: str, ours: str, mapped: Any) -> _Channel:
        var = self._vars.get(mapped.name)
        where = self._where(table, ours)
        if var is None:
            hint = (
                " (a third-party FMU needs a plant map: --plant-map; see `cosim inspect`)"
                if self._own
                else ""
            )
            raise PlantLoadError(
                f"{where}: no variable {mapped.name!r} in the FMU"
                f"{_closest(mapped.name, self.model_description)}{hint}"
            )
        name = var.name
        if var.type != "Real":
            raise PlantLoadError(f"{where}: FMU variable {name!r} is {var.type}, expected Real")
        if table == "outputs":
            if var.causality != "output":
                raise PlantLoadError(
                    f"{where}: FMU variable {name!r} has causality {var.causality!r}; "
                    "a measured output must have causality 'output'"
                )
        elif table == "inputs":
            if var.variability == "constant":
                raise PlantLoadError(
                    f"{where}: FMU variable {name!r} is a constant; it cannot be an input"
                )
            if var.causality == "output":
                raise PlantLoadError(
                    f"{where}: FMU variable {name!r} is an output; it cannot be mapped as an input"
                )
            if var.causality != "input":
                raise PlantLoadError(
                    f"{where}: FMU variable {name!r} has causality {var.causality!r}, "
                    "not 'input'; commands and disturbances must be FMU inputs"
                )
        else:  # initial
            problem = settable_problem(var)
            if problem:
                raise PlantLoadError(
                    f"{where}: FMU variable {name!r} {problem}; an initial state must be a "
                    "settable parameter"
                )
        return _Channel(ours, name, var.valueReference, mapped.scale, table)

    @property
    def has_disturbance(self) -> bool:
        """True when the plant has (mapped) disturbance inputs ``d_x/y/z``."""
        return bool(self._disturbances)

    @property
    def has_actuator_outputs(self) -> bool:
        """True when the plant has (mapped) actual-moment outputs ``tau_x/y/z``."""
        return bool(self._actuators)

    def require(
        self, *, n_measured: int, disturbance: bool, initial_state: bool, dt: float
    ) -> None:
        """Check that this plant can serve a controller and a condition.

        ``n_measured``: 6 or 9 (9 needs actuator outputs); ``disturbance``:
        the condition applies a non-zero disturbance (needs ``d_x/y/z``);
        ``initial_state``: the condition starts from non-zero angles (needs
        ``phi_0, theta_0, psi_0``; :meth:`start` checks every non-zero
        component); ``dt``: the communication step [s], which an FMU that
        cannot handle variable steps must accept as its default step.
        Raises :class:`PlantLoadError`.
        """
        src = "our plant interface" if self._own else f"the plant map {self.plant_map.source}"
        if n_measured not in (6, 9):
            raise ValueError(f"n_measured must be 6 or 9, got {n_measured!r}")
        if n_measured == 9 and not self._actuators:
            raise PlantLoadError(
                f"{self.path}: a 9-state controller reads the actual moments "
                f"{', '.join(ACTUATOR_OUTPUTS)}, but {src} maps no actuator outputs"
            )
        if disturbance and not self._disturbances:
            raise PlantLoadError(
                f"{self.path}: the condition applies a disturbance "
                f"{', '.join(DISTURBANCE_INPUTS)}, but {src} maps no disturbance inputs"
            )
        if initial_state:
            missing = [k for k in INITIAL_STATE[:3] if k not in self._initial]
            if missing:
                raise PlantLoadError(
                    f"{self.path}: the condition starts from a non-zero attitude, but {src} "
                    f"does not map {', '.join(missing)} in [initial]"
                )
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive finite step size [s], got {dt!r}")
        cs = self.model_description.coSimulation
        de = self.model_description.defaultExperiment
        step = None if de is None or de.stepSize is None else float(de.stepSize)
        if (
            not cs.canHandleVariableCommunicationStepSize
            and step is not None
            and not math.isclose(step, dt, rel_tol=1e-9, abs_tol=1e-15)
        ):
            raise PlantLoadError(
                f"{self.path}: step size {dt:g} s: the FMU cannot handle variable communication "
                f"step sizes and its default experiment stepSize is {step:g} s"
            )

    # ------------------------------------------------------------------- run
    def _log_message(
        self, env: Any, instance: bytes, status: int, category: bytes, msg: bytes
    ) -> None:
        label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
        cat = category.decode("utf-8", "replace") if category else ""
        text = msg.decode("utf-8", "replace") if msg else ""
        self.log.append(f"[{label}] {cat}: {text}" if cat else f"[{label}] {text}")
        if len(self.log) > MAX_LOG_LINES:
            del self.log[: len(self.log) - MAX_LOG_LINES]

    def _fail(self, message: str, time: float, variable: str | None = None) -> PlantRuntimeError:
        return PlantRuntimeError(
            f"{self.path}: {message}", time=time, variable=variable, log=self.log
        )

    def _call(self, what: str, time: float, fn: Any, *args: Any) -> Any:
        from fmpy.fmi1 import FMICallException

        try:
            return fn(*args)
        except FMICallException as exc:
            self._state = "failed"
            raise self._fail(
                f"{what} returned fmi2{_STATUS[exc.status].capitalize()}"
                if 0 <= exc.status < len(_STATUS)
                else f"{what} returned status {exc.status}",
                time,
            ) from None

    def start(self, x0: np.ndarray, t0: float = 0.0, dt: float = 0.002) -> None:
        """Instantiate and initialise the FMU at ``t0`` [s] in state ``x0`` (6,) [rad, rad/s].

        Sets the start values, the mapped initial-state parameters (a
        non-zero component without a mapping is a :class:`PlantLoadError`)
        and zero inputs, then sets up the experiment and initialises.
        Calling it again starts a fresh instance. ``dt`` [s] is the
        communication step the master will use (checked by :meth:`require`).
        """
        from fmpy import calloc, extract, free
        from fmpy.fmi2 import (
            FMU2Slave,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        x0 = np.asarray(x0, dtype=float)
        if x0.shape != (6,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"x0 must be 6 finite numbers [rad, rad/s], got {x0!r}")
        for k, value in zip(INITIAL_STATE, x0, strict=True):
            if value != 0.0 and k not in self._initial:
                src = "our plant interface" if self._own else f"plant map {self.plant_map.source}"
                raise PlantLoadError(
                    f"{self.path}: the initial state needs {k} = {value:g}, but {src} has no "
                    f"[initial] {k}"
                )
        self._release()
        self.log.clear()
        if self._unzipdir is None:
            self._unzipdir = tempfile.mkdtemp(prefix="cosim_plant_")
            # removed by close(), or at garbage collection when close() was forgotten
            self._cleanup = weakref.finalize(self, shutil.rmtree, self._unzipdir, True)
            extract(str(self.path), self._unzipdir)
        md = self.model_description
        try:
            fmu = FMU2Slave(
                guid=md.guid,
                unzipDirectory=self._unzipdir,
                modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName="plant",
            )
        except Exception as exc:  # fmpy raises bare Exception when the library will not load
            raise PlantLoadError(f"{self.path}: cannot load the FMU's binary: {exc}") from None
        self._fmu = fmu
        callbacks = fmi2CallbackFunctions()
        self._logger = fmi2CallbackLoggerTYPE(self._log_message)
        callbacks.logger = self._logger
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        with contextlib.suppress(Exception):  # the proxy formats printf-style messages
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(ctypes.byref(callbacks))
        self._callbacks = callbacks
        try:
            fmu.instantiate(callbacks=callbacks, loggingOn=True)
        except Exception:
            self._state = "failed"
            fmu.component = None
            raise self._fail("fmi2Instantiate failed", t0) from None
        self._state = "instantiated"
        c = fmu.component
        self._component = c
        self._set_real = fmu.dll.fmi2SetReal
        self._get_real = fmu.dll.fmi2GetReal
        self._do_step = fmu.dll.fmi2DoStep
        # Keep the FMU's problems, not its call traces: when it declares
        # status categories (logStatusError ...), enable only those.
        wanted = [
            cat.name
            for cat in md.logCategories
            if any(w in cat.name.lower() for w in ("error", "warning", "discard", "fatal"))
        ]
        if wanted:
            self._call("fmi2SetDebugLogging", t0, fmu.setDebugLogging, True, wanted)
        self._time = float(t0)

        by_type: dict[str, tuple[list[int], list[Any]]] = {}
        for var, value in self._start.values():
            vrs, vals = by_type.setdefault(var.type, ([], []))
            vrs.append(var.valueReference)
            vals.append(value)
        for ch in self._initial.values():
            vrs, vals = by_type.setdefault("Real", ([], []))
            vrs.append(ch.vr)
            vals.append(float(x0[INITIAL_STATE.index(ch.ours)]) / ch.scale)
        setters = {
            "Real": fmu.setReal,
            "Integer": fmu.setInteger,
            "Enumeration": fmu.setInteger,
            "Boolean": fmu.setBoolean,
        }
        for typ, (vrs, vals) in by_type.items():
            self._call(f"fmi2Set{typ} of start values", t0, setters[typ], vrs, vals)
        self._write_raw(np.zeros(len(self._in_channels)), t0)
        self._call("fmi2SetupExperiment", t0, fmu.fmi2SetupExperiment, c, 0, 0.0, t0, 0, 0.0)
        self._call("fmi2EnterInitializationMode", t0, fmu.fmi2EnterInitializationMode, c)
        self._call("fmi2ExitInitializationMode", t0, fmu.fmi2ExitInitializationMode, c)
        self._state = "running"
        self._read_outputs(t0)

    def _status(self, what: str, time: float, status: int) -> None:
        """Fail on a status worse than fmi2Warning (warnings reach the log only)."""
        if status > 1:
            self._state = "failed"
            label = _STATUS[status].capitalize() if 0 <= status < len(_STATUS) else str(status)
            raise self._fail(f"{what} returned fmi2{label}", time)

    def _write_raw(self, values: np.ndarray, time: float) -> None:
        self._in_view[:] = values
        status = self._set_real(self._component, self._in_vr, self._n_in, self._in_buf)
        if status:
            self._status("fmi2SetReal of the inputs", time, status)

    def _read_outputs(self, time: float) -> None:
        status = self._get_real(self._component, self._out_vr, self._n_out, self._out_buf)
        if status:
            self._status("fmi2GetReal of the outputs", time, status)
        y = self._out_view * self._out_scale
        if not np.isfinite(y).all():
            i = int(np.argmin(np.isfinite(y)))
            ch = self._out_channels[i]
            self._state = "failed"
            raise self._fail(
                f"output {ch.ours} (FMU variable {ch.fmu_name!r}) is {float(self._out_view[i])}",
                time, ch.ours,
            )
        self._y[: self._n_out] = y

    def _check_running(self) -> None:
        if self._state != "running":
            raise RuntimeError(f"{self.path}: plant is {self._state}; call start() first")

    def read(self) -> np.ndarray:
        """The current outputs in SI, shape (9,): ``phi .. omega_z`` [rad, rad/s]
        then ``tau_x .. tau_z`` [N m] (NaN when the plant has no actuator outputs)."""
        self._check_running()
        return self._y.copy()

    def write(self, u: np.ndarray, d: np.ndarray) -> None:
        """Set the commanded moments ``u`` and the disturbance ``d`` [N m], each (3,).

        ``d`` is ignored by a plant without disturbance inputs when it is all
        zero; a non-zero ``d`` there is a :class:`PlantRuntimeError`
        (:meth:`require` with ``disturbance=True`` reports it at load time).
        """
        self._check_running()
        u = np.asarray(u, dtype=float)
        d = np.asarray(d, dtype=float)
        if u.shape != (3,) or d.shape != (3,):
            raise ValueError(f"u and d must have shape (3,), got {u.shape} and {d.shape}")
        if not (np.isfinite(u).all() and np.isfinite(d).all()):
            raise ValueError(f"non-finite plant input: u = {u!r}, d = {d!r}")
        si = self._si_in
        si[:3] = u
        if self._disturbances:
            si[3:] = d
        elif d.any():
            raise self._fail(
                f"disturbance d = {d.tolist()} but the plant has no disturbance inputs",
                self._time, "d_x",
            )
        self._write_raw(si / self._in_scale, self._time)

    def do_step(self, t: float, dt: float) -> None:
        """Advance the FMU from ``t`` by ``dt`` [s] with the inputs held.

        Raises :class:`PlantRuntimeError` on an fmi2Discard/Error/Fatal
        status (at time ``t``) or a non-finite output (at ``t + dt``); the
        plant is then failed and only :meth:`close` remains.
        """
        self._check_running()
        status = self._do_step(self._component, t, dt, 1)
        if status:
            self._status(f"fmi2DoStep from t = {t:.6g} s by {dt:g} s", t, status)
        self._time = float(t) + float(dt)
        self._read_outputs(self._time)

    @property
    def can_save_state(self) -> bool:
        """True when the FMU declares ``canGetAndSetFMUstate`` (see :meth:`save_state`)."""
        return bool(self.model_description.coSimulation.canGetAndSetFMUstate)

    def _fmu_state_call(self, op: str, *args: Any) -> Any:
        """fmpy's ``getFMUstate``, ``setFMUstate``, ``freeFMUstate`` (FMI 3.0: ``FMUState``)."""
        self._check_running()
        fn = getattr(self._fmu, f"{op}FMUstate", None) or getattr(self._fmu, f"{op}FMUState")
        return self._call(f"{op}FMUstate", self._time, fn, *args)

    def save_state(self) -> tuple[Any, float]:
        """The running FMU's state (fmi2GetFMUstate) and time [s], for :meth:`restore_state`.

        Only when :attr:`can_save_state`; the state lives until :meth:`free_state`
        or until the instance is freed.
        """
        if not self.can_save_state:
            raise RuntimeError(f"{self.path}: the FMU does not declare canGetAndSetFMUstate")
        return self._fmu_state_call("get"), self._time

    def restore_state(self, saved: tuple[Any, float]) -> None:
        """Return the FMU to a state from :meth:`save_state` (fmi2SetFMUstate) and re-read it."""
        self._fmu_state_call("set", saved[0])
        self._time = saved[1]
        self._read_outputs(self._time)

    def free_state(self, saved: tuple[Any, float]) -> None:
        """Free a state from :meth:`save_state` (fmi2FreeFMUstate)."""
        self._fmu_state_call("free", saved[0])

    def _release(self) -> None:
        fmu = self._fmu
        if fmu is None:
            return
        self._fmu = None
        if fmu.component is not None:
            if self._state == "running":
                try:
                    fmu.terminate()
                except Exception as exc:  # keep closing; the failure goes to the log
                    self.log.append(f"[close] fmi2Terminate failed: {exc}")
            try:
                fmu.freeInstance()
            except Exception as exc:
                self.log.append(f"[close] fmi2FreeInstance failed: {exc}")
        else:
            with contextlib.suppress(Exception):
                fmu.freeLibrary()
        self._state = "loaded"

    def close(self) -> None:
        """Terminate and free the instance and remove the extracted files (idempotent)."""
        self._release()
        if self._unzipdir is not None:
            self._cleanup()
            self._unzipdir = None
        self._state = "closed"

    def __enter__(self) -> FmuPlant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"FmuPlant({str(self.path)!r}, model={self.model_name!r}, state={self._state})"
