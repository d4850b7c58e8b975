"""Wall time of one campaign on a LocalCluster of 1, 2, ... workers (and the same results).

    python benchmarks/campaign_workers.py [--conditions 1-8] [--seeds 2] [--duration 0.2]
                                          [--samples 500] [--horizon 100] [--workers 1,2]

Runs the campaign conditions x (rmcmpc, mcmpc) x seeds (preset paper-fit) once
per worker count, each into a fresh temporary folder, and prints the session
wall time [s], the sum of the run wall times [s] and the mean controller time
per step after the first (compiled-kernel load) [ms]; then checks that every
run's result.csv (compute-time column aside) is the same bit for bit whatever
the worker count. The wall time
includes the cluster's start-up (worker processes, loading the compiled
kernel from numba's on-disk cache).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
from machine import cpu_model, loadavg  # (this folder is on the path)

from cosim.campaign.grid import expand
from cosim.campaign.run import run_campaign
from cosim.campaign.spec import parse_campaign
from plant_fmu.build import ensure_fmu


def _table(run_dir: Path) -> np.ndarray:
    with open(run_dir / "result.csv") as fh:
        header = fh.readline().strip().split(",")
    data = np.loadtxt(run_dir / "result.csv", delimiter=",", skiprows=1, ndmin=2)
    return data[:, [i for i, n in enumerate(header) if n != "compute_time"]]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--conditions", default="1-8")
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--duration", type=float, default=0.2)
    ap.add_argument("--samples", type=int, default=500)
    ap.add_argument("--horizon", type=int, default=100)
    ap.add_argument("--noise", default="iid")
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    args = ap.parse_args(argv)
    doc = {"campaign": {"name": "bench", "conditions": args.conditions,
                        "controllers": ["rmcmpc", "mcmpc"], "seeds": args.seeds,
                        "duration": args.duration},
           "controller": {"preset": "paper-fit", "samples": args.samples,
                          "horizon": args.horizon, "noise": args.noise}}
    campaign = parse_campaign(doc, "benchmark")
    plant = ensure_fmu()
    runs = expand(campaign, plant)
    steps = int(round(args.duration / campaign.dt))
    cpu = cpu_model()
    print(f"[{cpu}] campaign: {len(runs)} runs of {steps} steps (P = {args.samples}, H = "
          f"{args.horizon}, paper-fit, noise {args.noise}); load average {loadavg()}")
    folders: dict[int, Path] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for w in (int(v) for v in args.workers.split(",")):
            out = Path(tmp) / f"w{w}"
            res = run_campaign(campaign, out, workers=w, plant=plant, progress=False)
            per_step = {}
            for ctrl in campaign.controllers:
                vals = [json.loads((out / "runs" / r.run_id / "run.json").read_text())
                        ["compute_time_s"].get("mean_after_first", np.nan)
                        for r in runs if r.spec.controller == ctrl]
                per_step[ctrl] = 1e3 * float(np.mean(vals))
            run_sum = sum(o.record.wall_time for o in res.outcomes if o.record is not None)
            print(f"[{cpu}] {w} worker(s) x {res.threads} kernel thread(s): "
                  f"wall {res.wall_time:.1f} s, sum of run wall times {run_sum:.1f} s, "
                  "controller per step "
                  + ", ".join(f"{k} {v:.1f} ms" for k, v in per_step.items())
                  + (f", {len(res.failures)} FAILED" if res.failures else ""))
            folders[w] = out
        first, *rest = folders
        for w in rest:
            same = all(np.array_equal(_table(folders[first] / "runs" / r.run_id),
                                      _table(folders[w] / "runs" / r.run_id), equal_nan=True)
                       for r in runs)
            print(f"results with {w} worker(s) == with {first}: {same}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
