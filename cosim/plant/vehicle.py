"""The whole-vehicle plant: a quadrotor FMU with position, attitude and rotors, via fmpy.

:class:`FullVehiclePlant` drives our ``QuadrotorFull`` FMU (plant_fmu/README.md,
built by :func:`default_full_vehicle_fmu`) or a third-party whole-vehicle FMU
through a :class:`~cosim.plant.maps.VehicleMap`, in SI and in our names:

* :meth:`~FullVehiclePlant.read` returns :data:`FullVehiclePlant.OUTPUTS`:
  position ``x, y, z`` [m] and velocity ``vx, vy, vz`` [m/s] in the world
  frame (z up), ZYX Euler angles ``phi, theta, psi`` [rad], body rates
  ``omega_x/y/z`` [rad/s], actual moments ``tau_x/y/z`` [N m] (NaN when the
  FMU has none mapped);
* :meth:`~FullVehiclePlant.write` takes the four rotor commands ``f_cmd``
  [N] (rotors 1 front, 2 left, 3 back, 4 right), the wind force [N] (world
  frame) and the disturbance moment [N m] (body frame). An FMU with
  thrust-and-moment inputs gets ``F = f_1 + f_2 + f_3 + f_4``,
  ``tau_x = L (f_2 - f_4)``, ``tau_y = L (f_3 - f_1)``,
  ``tau_z = k_yaw (f_1 - f_2 + f_3 - f_4)`` with the map's ``[allocation]``.

It is an :class:`~cosim.plant.fmu.FmuPlant` with the vehicle's names: the
load-time checks (:class:`~cosim.plant.names.PlantLoadError` naming the file
and the variable), the run-time errors
(:class:`~cosim.plant.fmu.PlantRuntimeError`), FMI 2.0 and 3.0, start values
and FMU states are FmuPlant's.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from cosim.plant.fmu import FmuPlant
from cosim.plant.maps import VehicleMap
from cosim.plant.names import (
    ACTUATOR_OUTPUTS,
    DISTURBANCE_INPUTS,
    ROTOR_INITIAL,
    ROTOR_INPUTS,
    VEHICLE_INITIAL,
    VEHICLE_OUTPUTS,
    VEHICLE_STATE_OUTPUTS,
    WIND_INPUTS,
    WRENCH_INPUTS,
    PlantLoadError,
    did_you_mean,
)

__all__ = ["FullVehiclePlant", "allocation_matrix", "default_full_vehicle_fmu"]

INITIAL_NAMES = VEHICLE_INITIAL + ROTOR_INITIAL
"""The initial-state names :meth:`FullVehiclePlant.start` takes: ``x_0 .. omega_z_0``
[m, m/s, rad, rad/s] and ``f_1_0 .. f_4_0`` [N]."""


def default_full_vehicle_fmu(fmi_version: int = 2) -> Path:
    """Our whole-vehicle FMU, ``plant_fmu/build/QuadrotorFull.fmu`` (FMI 3.0:
    ``QuadrotorFull-fmi3.fmu``), built first when missing or older than its sources.

    Raises :class:`plant_fmu.build.BuildError` (one line) when it cannot be built.
    """
    from plant_fmu.build import FULL_VEHICLE, ensure_fmu

    return ensure_fmu(fmi_version=fmi_version, model=FULL_VEHICLE)


def allocation_matrix(arm: float, k_yaw: float) -> np.ndarray:
    """The (4, 4) matrix ``A`` with ``(F, tau_x, tau_y, tau_z) = A @ (f_1, f_2, f_3, f_4)``
    for the "+" layout: arm ``arm`` [m], yaw moment per newton ``k_yaw`` [m]."""
    return np.array([
        [1.0, 1.0, 1.0, 1.0],
        [0.0, arm, 0.0, -arm],
        [-arm, 0.0, arm, 0.0],
        [k_yaw, -k_yaw, k_yaw, -k_yaw],
    ])  # fmt: skip


def _vector(name: str, value: Any, n: int, unit: str) -> np.ndarray:
    v = np.asarray(value, dtype=float)
    if v.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},) [{unit}], got shape {v.shape}")
    if not np.isfinite(v).all():
        raise ValueError(f"{name} must be finite [{unit}], got {v.tolist()}")
    return v


class FullVehiclePlant(FmuPlant):
    """A whole-vehicle FMU stepped in SI and in our names (see the module doc).

    ``path``: the ``.fmu`` file; ``plant_map``: a :class:`VehicleMap` of a
    third-party FMU (``None``: our ``QuadrotorFull``, identity);
    ``start_values``: raw FMU start values set before initialisation (e.g.
    ``{"drag": 0.1}``), merged over the map's ``[start]``. The constructor
    reads and checks the model description (:class:`PlantLoadError` naming
    the file and the variable); no instance exists until :meth:`start`.
    """

    OUTPUTS: tuple[str, ...] = VEHICLE_OUTPUTS
    """The order of :meth:`read`: ``x, y, z`` [m], ``vx, vy, vz`` [m/s], ``phi, theta,
    psi`` [rad], ``omega_x, omega_y, omega_z`` [rad/s], ``tau_x, tau_y, tau_z`` [N m]."""

    def __init__(
        self,
        path: str | Path,
        plant_map: VehicleMap | None = None,
        start_values: Mapping[str, float | int | bool] | None = None,
    ) -> None:
        if plant_map is not None and not isinstance(plant_map, VehicleMap):
            raise TypeError(
                f"plant_map must be a VehicleMap (cosim.plant.maps), got "
                f"{type(plant_map).__name__}"
            )
        self._read_fmu(path, plant_map, VehicleMap.identity)
        pm: VehicleMap = self.plant_map  # type: ignore[assignment]
        self._outputs = [self._bind("outputs", k, pm.outputs[k]) for k in VEHICLE_STATE_OUTPUTS]
        self._actuators = (
            [self._bind("outputs", k, pm.outputs[k]) for k in ACTUATOR_OUTPUTS]
            if pm.has_actuator_outputs
            else []
        )
        self._wrench = pm.has_wrench_inputs
        commands = WRENCH_INPUTS if self._wrench else ROTOR_INPUTS
        self._commands = [self._bind("inputs", k, pm.inputs[k]) for k in commands]
        self._winds = (
            [self._bind("inputs", k, pm.inputs[k]) for k in WIND_INPUTS] if pm.has_wind else []
        )
        self._disturbances = (
            [self._bind("inputs", k, pm.inputs[k]) for k in DISTURBANCE_INPUTS]
            if pm.has_disturbance
            else []
        )
        self._initial = {k: self._bind("initial", k, pm.initial[k]) for k in pm.initial}
        inputs = self._commands + self._winds + self._disturbances
        self._take_start_values(start_values, inputs)
        self._setup_channels(self._outputs + self._actuators, inputs, n_read=len(self.OUTPUTS))
        self._mix = allocation_matrix(pm.allocation["L"], pm.allocation["k_yaw"])
        self._wind_at = len(self._commands)
        self._d_at = self._wind_at + len(self._winds)

    @property
    def has_wind(self) -> bool:
        """True when the plant has (mapped) wind inputs ``wind_x/y/z``."""
        return bool(self._winds)

    @property
    def has_wrench_inputs(self) -> bool:
        """True when the FMU takes thrust and moments, which :meth:`write` computes
        from the rotor commands; False when it takes the rotor commands themselves."""
        return self._wrench

    def require(  # type: ignore[override]
        self, *, wind: bool = False, disturbance: bool = False, dt: float = 0.002
    ) -> None:
        """Check that this plant can serve a run: ``wind``/``disturbance``: the run
        applies a non-zero wind force / disturbance moment (needs the mapped inputs);
        ``dt``: the communication step [s]. Raises :class:`PlantLoadError`."""
        src = "our plant interface" if self._own else f"the plant map {self.plant_map.source}"
        for needed, present, group in ((wind, self._winds, WIND_INPUTS),
                                       (disturbance, self._disturbances, DISTURBANCE_INPUTS)):
            if needed and not present:
                raise PlantLoadError(f"{self.path}: the run applies {', '.join(group)}, but "
                                     f"{src} maps no such inputs")
        self._check_step(dt)

    def start(  # type: ignore[override]
        self, x0: Mapping[str, float] | None = None, t0: float = 0.0, dt: float = 0.002
    ) -> None:
        """Instantiate and initialise the FMU at ``t0`` [s] from the initial state ``x0``.

        ``x0``: our initial-state names (:data:`INITIAL_NAMES`: ``x_0`` [m],
        ``vx_0`` [m/s], ``phi_0`` [rad], ``omega_x_0`` [rad/s], ``f_1_0`` [N],
        ...) -> value in SI; names left out keep the FMU's start values (our FMU:
        at rest at the origin, rotors at the hover thrust M g / 4). A name the
        map does not map is a :class:`PlantLoadError`, unless it is a rigid-body
        state given as 0. ``dt`` [s]: the communication step the master will use.
        Inputs start at zero. Calling it again starts a fresh instance.
        """
        initial: dict[str, float] = {}
        for key, value in (x0 or {}).items():
            if key not in INITIAL_NAMES:
                raise ValueError(f"x0: unknown initial-state name {key!r}"
                                 f"{did_you_mean(key, INITIAL_NAMES, list_all=True)}")
            number = float(_vector(f"x0[{key!r}]", [value], 1, "SI")[0])
            if key not in self._initial:
                if number == 0.0 and key in VEHICLE_INITIAL:
                    continue
                src = "our plant interface" if self._own else f"plant map {self.plant_map.source}"
                raise PlantLoadError(f"{self.path}: the initial state needs {key} = {number:g}, "
                                     f"but {src} has no [initial] {key}")
            initial[key] = number
        self._check_step(dt)
        self._launch(initial, t0)

    def read(self) -> np.ndarray:
        """The current outputs in SI, shape (15,), in the order of :data:`OUTPUTS`:
        position [m], velocity [m/s], angles [rad], rates [rad/s], actual moments [N m]
        (NaN when the FMU has no actual-moment outputs mapped)."""
        return super().read()

    def write(  # type: ignore[override]
        self,
        f_cmd: Any,
        wind: Any = (0.0, 0.0, 0.0),
        d: Any = (0.0, 0.0, 0.0),
    ) -> None:
        """Set the rotor commands ``f_cmd`` (4,) [N], the wind force ``wind`` (3,) [N]
        (world frame) and the disturbance moment ``d`` (3,) [N m] (body frame).

        An FMU with thrust-and-moment inputs gets the thrust and moments of
        ``f_cmd`` (the allocation of the module doc), mixed as given: the rotor
        range ``0..f_max`` is our FMU's own clipping, and such an FMU applies its own
        limits, if any. A non-zero ``wind`` or ``d``
        for a plant without those inputs is a :class:`PlantRuntimeError`
        (:meth:`require` reports it at load time); a ValueError for a wrong shape
        or a non-finite value.
        """
        self._check_running()
        f_cmd = _vector("f_cmd", f_cmd, 4, "N")
        wind = _vector("wind", wind, 3, "N")
        d = _vector("d", d, 3, "N m")
        si = self._si_in
        si[: self._wind_at] = self._mix @ f_cmd if self._wrench else f_cmd
        for values, present, at, name in ((wind, self._winds, self._wind_at, "wind"),
                                          (d, self._disturbances, self._d_at, "d")):
            if present:
                si[at:at + 3] = values
            elif values.any():
                first = WIND_INPUTS[0] if name == "wind" else DISTURBANCE_INPUTS[0]
                raise self._fail(
                    f"{name} = {values.tolist()} but the plant has no {name} inputs",
                    self._time, first,
                )
        self._write_raw(si / self._in_scale, self._time)

    def __enter__(self) -> FullVehiclePlant:
        return self

    def __repr__(self) -> str:
        return (f"FullVehiclePlant({str(self.path)!r}, model={self.model_name!r}, "
                f"state={self._state})")
