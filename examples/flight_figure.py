"""The flight table's comparison figure (docs/flying.md): the position error |p_r - p| [m]
over time of every outer loop, one panel per scenario, from the run folders of a
``cosim fly-table`` made with seed 0::

    cosim fly-table --out results/flight-table
    python examples/flight_figure.py results/flight-table docs/figures/flight-table.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

SCENARIOS = ("hover-wind", "waypoints", "circle", "gust")
COLOURS = {"rmcmpc": "tab:red", "mcmpc": "tab:blue", "lqr": "tab:green"}


def position_error(run_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """Times [s] and |reference - position| [m] of one flight's result.csv."""
    data = np.genfromtxt(run_dir / "result.csv", delimiter=",", names=True)
    err = np.sqrt(sum((data[f"{a}_r"] - data[a]) ** 2 for a in "xyz"))
    return data["t"], err


def main() -> None:
    """Write the figure."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("table", type=Path, help="a cosim fly-table output folder")
    p.add_argument("figure", type=Path, help="the PNG to write")
    args = p.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(SCENARIOS), 1, figsize=(9, 2.3 * len(SCENARIOS)), sharex=True)
    for ax, scenario in zip(axes, SCENARIOS, strict=True):
        for ctrl, colour in COLOURS.items():
            run = args.table / "runs" / f"{scenario}-{ctrl}-s0"
            if (run / "result.csv").is_file():
                t, err = position_error(run)
                ax.plot(t, err, color=colour, lw=0.9, label=ctrl.upper())
        ax.set_ylabel(f"{scenario}\n|e| [m]")
        ax.set_yscale("log")
    axes[0].legend(fontsize=8, ncol=3)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("Position error over the attitude loop of RMCMPC, seed 0")
    fig.tight_layout()
    args.figure.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.figure, dpi=110)
    print(f"wrote {args.figure}")


if __name__ == "__main__":
    main()
