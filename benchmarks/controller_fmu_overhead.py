"""Per-step cost of a controller as an FMU (cosim export-controller) against the native one.

Runs the same closed loop (our plant FMU, condition 2) with the native
controller and with its exported FMU driven through
:class:`cosim.fmi.controller.FmuController`, and prints the controller's
median compute time per step (the master times ``controller.step``) and the
difference: the FMI round trip (fmi2SetReal, fmi2DoStep, fmi2GetReal through
pythonfmu's embedded Python) per step. Both are stepped in turn on the same
measurements in one run (after a short warm-up), and their commands must be
equal bit for bit.

    python benchmarks/controller_fmu_overhead.py [--steps 2000] [--controllers lqr,rmcmpc]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from machine import cpu_model  # noqa: E402  (this folder is on the path)

from cosim.controllers import make_controller
from cosim.fmi.controller import FmuController
from cosim.fmi.export import export_controller
from cosim.master import run_closed_loop
from cosim.plant.fmu import FmuPlant
from cosim.scenario import condition
from plant_fmu.build import ensure_fmu
from rmcmpc.interface import Controller, Target, zero_target


class SideBySide(Controller):
    """The native controller and its FMU stepped in turn on the same measurement, each timed.

    Returns the native command and checks the FMU's equals it, so the two
    see identical inputs every step and share the machine's load alike.
    """

    def __init__(self, native: Controller, fmu: FmuController) -> None:
        self.native, self.fmu, self.name = native, fmu, native.name
        self.times: list[tuple[float, float]] = []

    @property  # forwarding properties (the Controller interface), as OneStepDelay's
    def n_measured(self) -> int:
        return self.native.n_measured

    @property
    def dt(self) -> float:
        return self.native.dt

    def reset(self, x0: np.ndarray, t0: float = 0.0, target: Target = zero_target) -> None:
        self.native.reset(x0, t0, target)
        self.fmu.reset(x0, t0, target)
        self.times.clear()

    def step(self, t: float, x: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        u = self.native.step(t, x)
        t1 = time.perf_counter()
        v = self.fmu.step(t, x)
        t2 = time.perf_counter()
        if not np.array_equal(u, v):
            raise AssertionError(f"FMU command {v} differs from the native {u} at t = {t}")
        self.times.append((t1 - t0, t2 - t1))
        return u


def main() -> None:
    """Print native and FMU per-step times for each controller."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--controllers", default="lqr,ismc,rmcmpc")
    args = ap.parse_args()
    plant = ensure_fmu()
    out = Path(tempfile.mkdtemp(prefix="fmu_overhead_"))
    print(f"CPU: {cpu_model()}; {args.steps} steps of 2 ms, condition 2, median per step")
    print(f"{'controller':<10} {'native [us]':>12} {'FMU [us]':>12} {'overhead [us]':>14}")
    for name in args.controllers.split(","):
        both = SideBySide(make_controller(name), FmuController(export_controller(name, out)))
        for steps in (20, args.steps):  # a warm-up run (compilation, caches), then the one
            r = run_closed_loop(FmuPlant(plant), both, condition(2), duration=steps * 0.002)
            assert r.complete, r.error
        native, as_fmu = np.median(np.array(both.times), axis=0)
        both.fmu.close()
        print(f"{name:<10} {native * 1e6:12.1f} {as_fmu * 1e6:12.1f} "
              f"{(as_fmu - native) * 1e6:14.1f}")


if __name__ == "__main__":
    main()
