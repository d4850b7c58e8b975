"""Step time of MCMPC over the number of samples P and the horizon H.

Usage::

    python benchmarks/scaling.py [--threads 2] [--dtype float64] [--budget 2e7]
                                 [--out docs]

P in {125, 250, 500, 1000, 2000, 4000} x H in {25, 50, 100, 200, 400}: median
wall time of an MCMPC step (one sampling pass, rigid6) in a closed loop with the
numpy rigid-body model, after 5 warm-up steps; each cell runs about
``--budget`` / (P H) steps (15 to 300), so large cells run fewer steps. Wall time
only: the process's CPU time is no measure of the work with 2 OpenMP threads (it
counts the idle thread's spinning, and for steps shorter than the scheduler tick the
other thread's time is booked late, so per-step medians undercount: the earlier CPU
series bent upwards at P H = 2e5 on both development machines while the wall time
stayed linear). Writes ``scaling.csv`` and ``scaling.png`` (log-log step time against
P H, with the linear reference through the median wall ns per sample-step of the cells
with P H >= 1e5, where the fixed cost of a step is small) into ``--out``. The grid runs
after ``--warm`` seconds of steps at P = 1000, H = 100: without that, the first cells
(H = 25 and 50) came out 1.3-1.6x slower per sample-step than the same P H measured
later, on both development machines.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import rmcmpc.vector_width  # noqa: F401  (before numba: 512-bit vectors on AVX-512)

# isort: split
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import cpu_model, loadavg  # noqa: E402
from roofline import step_times  # noqa: E402

PS = (125, 250, 500, 1000, 2000, 4000)
HS = (25, 50, 100, 200, 400)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--dtype", default="float64")
    ap.add_argument("--budget", type=float, default=2e7, help="sample-steps per cell")
    ap.add_argument("--warm", type=float, default=5.0, help="warm-up before the grid [s]")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent.parent / "docs")
    args = ap.parse_args(argv)
    cpu = cpu_model()
    print(f"CPU: {cpu}; {args.threads} threads, {args.dtype}; load average {loadavg()}")
    t_warm = time.perf_counter()
    while time.perf_counter() - t_warm < args.warm:
        step_times("mcmpc", args.dtype, 1, 1000, 100, args.threads, 100, 0)
    rows = []
    for H in HS:
        for P in PS:
            steps = int(np.clip(args.budget / (P * H), 15, 300))
            ts = step_times("mcmpc", args.dtype, 1, P, H, args.threads, steps, 5)
            med = float(np.median(ts))
            rows.append({"P": P, "H": H, "PH": P * H, "steps": steps,
                         "median_ms": round(med * 1e3, 4),
                         "p10_ms": round(float(np.percentile(ts, 10)) * 1e3, 4),
                         "p90_ms": round(float(np.percentile(ts, 90)) * 1e3, 4),
                         "ns_per_sample_step": round(med * 1e9 / (P * H), 3)})
            print(f"[{cpu}] P={P:5d} H={H:4d}: wall median {med * 1e3:8.3f} ms "
                  f"({rows[-1]['ns_per_sample_step']:.2f} ns per sample-step, {steps} steps)")
    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / "scaling.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for H in HS:
        r = [x for x in rows if x["H"] == H]
        ax.loglog([x["PH"] for x in r], [x["median_ms"] for x in r], "o-", ms=4,
                  label=f"H = {H}")
    ph = np.array([min(x["PH"] for x in rows), max(x["PH"] for x in rows)], dtype=float)
    ns = float(np.median([x["ns_per_sample_step"] for x in rows if x["PH"] >= 1e5]))
    ax.loglog(ph, ph * ns * 1e-6, "k--", lw=1, label=f"linear: {ns:.1f} ns x P H")
    ax.set_xlabel("P H (sample-steps per pass)")
    ax.set_ylabel("MCMPC step, median wall time [ms]")
    ax.set_title(f"{cpu}, {args.threads} threads, {args.dtype}", fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out / "scaling.png", dpi=120)
    print(f"wrote {args.out / 'scaling.csv'} and {args.out / 'scaling.png'}; "
          f"load average {loadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
