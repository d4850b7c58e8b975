"""The names our plant interface speaks, its load error, and name suggestions.

A leaf module (it imports nothing of the project): :mod:`cosim.plant.fmu`,
:mod:`cosim.plant.maps` and :mod:`cosim.plant.inspection` all take these from here, so
none of them needs another to know the names.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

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

# The whole vehicle (plant_fmu/README.md, QuadrotorFull).
POSITION_OUTPUTS = ("x", "y", "z", "vx", "vy", "vz")
"""Position [m] and velocity [m/s] in the world frame (z up)."""
VEHICLE_STATE_OUTPUTS = POSITION_OUTPUTS + STATE_OUTPUTS
"""Measured state of the whole vehicle: position, velocity, Euler angles, body rates."""
VEHICLE_OUTPUTS = VEHICLE_STATE_OUTPUTS + ACTUATOR_OUTPUTS
"""What the whole-vehicle plant reads, in order: the state, then the actual moments [N m]."""
ROTOR_INPUTS = ("f_cmd_1", "f_cmd_2", "f_cmd_3", "f_cmd_4")
"""Commanded rotor thrusts [N] (rotors 1 front, 2 left, 3 back, 4 right)."""
WRENCH_INPUTS = ("thrust_cmd", "tau_cmd_x", "tau_cmd_y", "tau_cmd_z")
"""Commanded collective thrust [N] and body moments [N m]: the inputs of a vehicle FMU
without rotors, which the plant computes from the rotor commands."""
WIND_INPUTS = ("wind_x", "wind_y", "wind_z")
"""Wind force in the world frame [N]."""
VEHICLE_INITIAL = tuple(f"{n}_0" for n in VEHICLE_STATE_OUTPUTS)
"""Parameters that set the initial state of the whole vehicle [m, m/s, rad, rad/s]."""
ROTOR_INITIAL = ("f_1_0", "f_2_0", "f_3_0", "f_4_0")
"""Parameters that set the initial rotor thrusts [N]."""


class PlantLoadError(ValueError):
    """A load-time problem: the message names the file, the variable and what is wrong."""


def did_you_mean(name: str, choices: Iterable[str], *, list_all: bool = False) -> str:
    """A message suffix naming up to three of ``choices`` closest to ``name``.

    Close means a difflib similarity ratio of at least 0.4, or else (case
    ignored) containing ``name`` or contained in it: `` (did you mean a, b?)``.
    With none close: `` (expected one of ...)`` listing every choice when
    ``list_all``, else the empty string.
    """
    names = list(choices)
    close = difflib.get_close_matches(name, names, n=3, cutoff=0.4)
    if not close:
        low = name.lower()
        close = [n for n in names if low in n.lower() or n.lower() in low][:3]
    if close:
        return f" (did you mean {', '.join(close)}?)"
    return f" (expected one of {', '.join(names)})" if list_all else ""
