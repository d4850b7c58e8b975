"""One closed-loop run from Python with :func:`cosim.simulate`.

RMCMPC against MCMPC on condition 2 (constant disturbance), 2 s each, with a
smaller sample count and horizon than Table 2 so that it runs in seconds:

    python examples/simulate.py [--duration S] [--out DIR]

Prints both runs' indices, the final roll error and writes each run's figure.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import cosim


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=2.0, help="simulated time [s]")
    parser.add_argument("--out", type=Path, default=Path("results/simulate"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for controller in ("rmcmpc", "mcmpc"):
        result = cosim.simulate(controller, condition=2, duration=args.duration, seed=0,
                                samples=200, horizon=40)
        data = result.data
        roll_error = np.degrees(data["phi_c"][-1] - data["phi"][-1])
        print(f"{controller}: {len(data)} rows, final roll error {roll_error:+.3f} deg")
        print(result.format_indices())
        fig = result.plot()
        fig.savefig(args.out / f"{controller}.png", dpi=110)
        print(f"wrote {args.out / (controller + '.png')}")


if __name__ == "__main__":
    main()
