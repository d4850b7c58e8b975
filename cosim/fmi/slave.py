"""The pythonfmu slave of an exported controller FMU (runs inside the FMU, not in cosim).

:func:`cosim.fmi.export.export_controller` copies this file into the
FMU's ``resources/`` with ``controller.json`` (controller name, seed, options,
variable table) beside it. At load time the FMU's Python imports this module
with pythonfmu only; the project's packages (``cosim``, ``rmcmpc``) are
imported when the instance is created, and where they cannot be imported
the FMU logs why and refuses to initialise (fmi2Error).

Step semantics (sample and hold): one ``fmi2DoStep(t, h)`` with ``h`` equal
to the control period ``dt`` reads the inputs present at its start (the
measured state at ``t`` and the target ``phi_c .. omega_z_c``), computes the
command with the controller and holds it on the outputs until the next step.
The first step resets the controller from the inputs present then. A step of
another size is refused: fmi2Discard with the reason logged as an error (a
pythonfmu slave has no fmi2Error; failures to initialise are fmi2Fatal). The target is held over the
prediction horizon (the FMU sees only its present value).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Initial, Fmi2Status
from pythonfmu.variables import Integer, Real

SPEC_FILE = "controller.json"
"""The controller's description in the FMU's resources (written by the exporter)."""

#: FMI 2.0 unit definitions: name -> SI base-unit exponents.
UNITS = {"s": {"s": 1}, "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1},
         "N.m": {"kg": 1, "m": 2, "s": -2}}


class _UnitReal(Real):
    """A pythonfmu Real with a ``unit`` attribute in the model description."""

    def __init__(self, name: str, unit: str | None, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.unit = unit

    def to_xml(self) -> Element:
        node = super().to_xml()
        if self.unit:
            node.find("Real").set("unit", self.unit)  # type: ignore[union-attr]
        return node


class CosimController(Fmi2Slave):
    """One of the project's controllers behind FMI 2.0 Co-Simulation (see the module doc)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        spec = json.loads((Path(self.resources) / SPEC_FILE).read_text(encoding="utf-8"))
        self._spec = spec
        self.modelName = spec["model_name"]
        self.description = spec["description"]
        self.author = spec.get("author")
        self.version = spec.get("version")
        self.default_experiment = DefaultExperiment(start_time=0.0, step_size=spec["dt"])
        self._ctrl: Any = None
        self._started = False
        self._hold: Any = None
        self._asarray: Any = None
        self._failed: str | None = None
        for v in spec["variables"]:
            setattr(self, v["name"], v["start"])
            kind = v["kind"]
            common = {"description": v["description"]}
            if kind == "parameter":
                common.update(causality=Fmi2Causality.parameter,
                              variability=Fmi2Variability.fixed, initial=Fmi2Initial.exact)
            elif kind == "input":
                common.update(causality=Fmi2Causality.input,
                              variability=Fmi2Variability.continuous)
            else:
                common.update(causality=Fmi2Causality.output,
                              variability=Fmi2Variability.discrete, initial=Fmi2Initial.exact)
            if v["type"] == "Integer":
                self.register_variable(Integer(v["name"], **common))
            else:
                self.register_variable(_UnitReal(v["name"], v.get("unit"), **common))

    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        """The model description, with the unit definitions the variables use."""
        root = super().to_xml(model_options or {})
        units = SubElement(root, "UnitDefinitions")
        for name, base in UNITS.items():
            SubElement(SubElement(units, "Unit", name=name), "BaseUnit",
                       {k: str(e) for k, e in base.items()})
        root.remove(units)
        root.insert(list(root).index(root.find("CoSimulation")) + 1, units)  # schema order
        return root

    def _refuse(self, message: str) -> None:
        self._failed = message
        self.log(message, Fmi2Status.error)
        raise RuntimeError(message)

    def _decline(self, message: str) -> bool:
        self.log(message, Fmi2Status.error)
        return False

    def exit_initialization_mode(self) -> None:
        """Build the controller from the parameters (refused when the package is missing)."""
        spec = self._spec
        try:
            from cosim.fmi.export import controller_from_spec
        except Exception as exc:  # ImportError, or a broken installation
            self._refuse(
                f"{self.modelName}: this FMU runs the controller {spec['controller']!r} of the "
                f"Python package {spec['package']!r}, which cannot be imported in the Python "
                f"that hosts the FMU ({type(exc).__name__}: {exc}); install it there "
                f"(pip install {spec['package']}) and load the FMU again"
            )
        values = {v["name"]: getattr(self, v["name"]) for v in spec["variables"]
                  if v["kind"] == "parameter"}
        import numpy

        self._asarray = numpy.asarray
        try:
            self._ctrl, self._hold = controller_from_spec(spec, values, self.resources)
        except Exception as exc:
            self._refuse(f"{self.modelName}: cannot build the controller: {exc}")
        self._started = False

    def do_step(self, current_time: float, step_size: float) -> bool:
        """One control period: command from the inputs at ``current_time`` (sample and hold)."""
        if self._ctrl is None:
            return self._decline(
                f"{self.modelName}: not initialised ({self._failed or 'no controller'})")
        dt = self._ctrl.dt
        if not math.isclose(step_size, dt, rel_tol=1e-9, abs_tol=0.0):
            return self._decline(
                f"{self.modelName}: communication step {step_size!r} s refused: this controller "
                f"samples and holds at its control period dt = {dt!r} s; step by exactly dt"
            )
        spec = self._spec
        x = self._asarray([float(getattr(self, n)) for n in spec["state_inputs"]])
        self._hold.set([float(getattr(self, n)) for n in spec["target_inputs"]])
        try:
            if not self._started:
                self._ctrl.reset(x, current_time, self._hold)
                self._started = True
            u = self._ctrl.step(current_time, x)
            diag = self._ctrl.diagnostics() if spec["parts"] else {}
        except Exception as exc:  # ControllerError: bad measurement, no valid command
            return self._decline(
                f"{self.modelName}: controller error at t = {current_time:.6g} s: {exc}")
        for axis, name in enumerate(spec["command_outputs"]):
            setattr(self, name, float(u[axis]))
        for part in spec["parts"]:
            for axis, name in enumerate(spec["part_outputs"][part]):
                setattr(self, name, float(diag[part][axis]))
        return True
