"""Per-step cost of the co-simulation master, next to the plant's and a controller's.

Runs the real plant FMU for N steps with a cheap PD controller (a few us per
step, measured separately), and prints per-step wall times:
the master's bookkeeping (recording, disturbance, progress, timing), the
plant's FMI calls (write, doStep, read) and the whole loop.

    python benchmarks/master_overhead.py [--steps 15000] [--condition 4] [--fmi {2,3}]

``--fmi 3`` runs the FMI 3.0 build of the same plant (``Quadrotor-fmi3.fmu``).
"""

from __future__ import annotations

import argparse

import numpy as np

from cosim.master import run_closed_loop
from cosim.plant.fmu import FmuPlant
from cosim.scenario import condition
from plant_fmu.build import ensure_fmu
from rmcmpc.interface import Controller, Target, zero_target


class CheapPD(Controller):
    """u = 0.5 (0 - angle) - 0.1 omega: keeps the vehicle level at almost no cost."""

    name = "pd"

    @property
    def n_measured(self) -> int:
        return 6

    @property
    def dt(self) -> float:
        return 0.002

    def reset(self, x0: np.ndarray, t0: float = 0.0, target: Target = zero_target) -> None:
        pass

    def step(self, t: float, x: np.ndarray) -> np.ndarray:
        return -0.5 * x[:3] - 0.1 * x[3:6]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=15000)
    ap.add_argument("--condition", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version of the plant")
    args = ap.parse_args()
    fmu = ensure_fmu(fmi_version=args.fmi)
    rows = []
    for _ in range(args.repeats):
        r = run_closed_loop(FmuPlant(fmu), CheapPD(), condition(args.condition),
                            duration=args.steps * 0.002)
        assert r.complete, r.error
        rows.append(r.timing)
    best = min(rows, key=lambda t: t["loop_total_s"])
    n = args.steps
    print(f"{n} steps of condition {args.condition}, FMI {args.fmi}.0 plant, "
          f"best of {args.repeats}:")
    print(f"  master bookkeeping  {best['master'] * 1e6:8.2f} us/step")
    print(f"  plant fmi{args.fmi} calls    {best['plant'] * 1e6:8.2f} us/step")
    print(f"  controller (PD)    {best['controller'] * 1e6:8.2f} us/step")
    print(f"  whole loop          {best['loop_total_s'] / n * 1e6:8.2f} us/step")


if __name__ == "__main__":
    main()
