"""The flight scenarios of ``cosim fly`` (docs/flying.md).

Every scenario starts at rest (rates zero, rotors at the hover thrust) and names a
position reference (position [m] and velocity [m/s], world frame, z up), a wind force
[N] (world frame) and its start position. The yaw reference is 0 throughout.

* ``hover-wind``: hold (0, 0, 1) m in a constant wind of (0.5, -0.3, 0) N (0.58 m/s^2 for
  the 1 kg vehicle, a tilt of 3.4 deg to hold), from a start at (0.5, -0.5, 0.7) m.
* ``waypoints``: position steps every 5 s through (1, 0, 1), (1, 1, 1.5), (0, 1, 1) and
  back to (0, 0, 1), repeated; the start at (0, 0, 1); still air.
* ``circle``: a circle of radius 1 m at 1 m height about the z axis, once per 10 s
  (0.63 m/s), counter-clockwise from (1, 0, 1), where the vehicle starts at rest.
* ``gust``: hold (0, 0, 1) m, the start there, in gusts of (0.8, -0.5, 0.3) N that blow
  for 2 s and stop for 2 s (a square wave of period 4 s, the first gust at t = 0).
* ``hover``: hold (0, 0, 1) m in still air, the start there (the check that a cascade
  holds a hover it starts in).

``moment``: the attitude experiment's disturbance moment (method.md section 5:
``none``, ``constant``, ``periodic`` or ``square``, 0.05 N m per axis) added to any
scenario as the FMU's body-frame d_x, d_y, d_z.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from cosim.scenario import (
    ConstantDisturbance,
    Disturbance,
    NoDisturbance,
    PeriodicDisturbance,
    SquareDisturbance,
)

HOVER_POINT = (0.0, 0.0, 1.0)
"""The hover point of ``hover-wind`` and ``gust`` [m]."""
HOVER_WIND = (0.5, -0.3, 0.0)
"""The constant wind of ``hover-wind`` [N]."""
HOVER_START = (0.5, -0.5, 0.7)
"""The start of ``hover-wind`` [m]."""
WAYPOINTS = ((1.0, 0.0, 1.0), (1.0, 1.0, 1.5), (0.0, 1.0, 1.0), (0.0, 0.0, 1.0))
"""The waypoints of ``waypoints`` [m], each held for :data:`WAYPOINT_HOLD` s."""
WAYPOINT_HOLD = 5.0
CIRCLE_RADIUS, CIRCLE_HEIGHT, CIRCLE_PERIOD = 1.0, 1.0, 10.0
"""The circle [m, m, s]."""
GUST = (0.8, -0.5, 0.3)
"""The gust force of ``gust`` [N]."""
GUST_PERIOD = 4.0
"""Period of the gusts [s]: on for half of it, off for the other half."""

MOMENT_DISTURBANCES: Mapping[str, type[Disturbance]] = MappingProxyType({
    "none": NoDisturbance, "constant": ConstantDisturbance, "periodic": PeriodicDisturbance,
    "square": SquareDisturbance})
"""``--moment-disturbance`` choices: the attitude experiment's disturbances (0.05 N m)."""


@dataclass(frozen=True)
class Scenario:
    """A flight scenario by name (one of :data:`SCENARIOS`) and its moment disturbance."""

    name: str
    moment: str = "none"

    def __post_init__(self) -> None:
        if self.name not in SCENARIOS:
            raise ValueError(f"unknown scenario {self.name!r}; choose one of "
                             f"{', '.join(SCENARIOS)}")
        if self.moment not in MOMENT_DISTURBANCES:
            raise ValueError(f"unknown moment disturbance {self.moment!r}; choose one of "
                             f"{', '.join(MOMENT_DISTURBANCES)}")

    @property
    def start(self) -> tuple[float, float, float]:
        """The start position [m]."""
        return {"hover-wind": HOVER_START, "waypoints": HOVER_POINT,
                "circle": (CIRCLE_RADIUS, 0.0, CIRCLE_HEIGHT), "gust": HOVER_POINT,
                "hover": HOVER_POINT}[self.name]

    def reference(self, t: np.ndarray) -> np.ndarray:
        """Position [m] and velocity [m/s] references at times ``t`` (n,) [s]: (n, 6)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros((t.size, 6))
        if self.name in ("hover-wind", "gust", "hover"):
            out[:, :3] = HOVER_POINT
        elif self.name == "waypoints":
            idx = np.floor(np.maximum(t, 0.0) / WAYPOINT_HOLD).astype(int) % len(WAYPOINTS)
            out[:, :3] = np.asarray(WAYPOINTS)[idx]
        else:
            w = 2.0 * math.pi / CIRCLE_PERIOD
            out[:, 0] = CIRCLE_RADIUS * np.cos(w * t)
            out[:, 1] = CIRCLE_RADIUS * np.sin(w * t)
            out[:, 2] = CIRCLE_HEIGHT
            out[:, 3] = -CIRCLE_RADIUS * w * np.sin(w * t)
            out[:, 4] = CIRCLE_RADIUS * w * np.cos(w * t)
        return out

    def wind(self, t: np.ndarray) -> np.ndarray:
        """The wind force [N] (world frame) at times ``t`` (n,) [s]: (n, 3)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self.name == "hover-wind":
            return np.tile(HOVER_WIND, (t.size, 1))
        if self.name == "gust":
            on = (np.mod(t, GUST_PERIOD) < GUST_PERIOD / 2).astype(float)
            return on[:, None] * np.asarray(GUST)[None, :]
        return np.zeros((t.size, 3))

    @property
    def disturbance(self) -> Disturbance:
        """The disturbance moment [N m] (body frame)."""
        return MOMENT_DISTURBANCES[self.moment]()

    @property
    def label(self) -> str:
        """``circle`` or ``circle+constant`` (with a moment disturbance)."""
        return self.name if self.moment == "none" else f"{self.name}+{self.moment}"

    def describe(self) -> dict[str, object]:
        """JSON-serialisable description."""
        return {"name": self.name, "moment_disturbance": self.disturbance.describe(),
                "start_position_m": list(self.start), "summary": SCENARIOS[self.name]}


SCENARIOS: Mapping[str, str] = MappingProxyType({
    "hover-wind": "hold (0, 0, 1) m in a constant wind of (0.5, -0.3, 0) N from (0.5, -0.5, 0.7) m",
    "waypoints": "position steps every 5 s: (1,0,1), (1,1,1.5), (0,1,1), (0,0,1) m, repeated",
    "circle": "a circle of 1 m radius at 1 m height, one turn per 10 s",
    "gust": "hold (0, 0, 1) m in gusts of (0.8, -0.5, 0.3) N, 2 s on and 2 s off",
    "hover": "hold (0, 0, 1) m in still air, from rest there",
})
"""Scenario name -> one-line summary."""
TABLE_SCENARIOS = ("hover-wind", "waypoints", "circle", "gust")
"""The scenarios ``cosim fly-table`` flies by default."""
