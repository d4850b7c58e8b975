"""Does float32 control as well as float64? The closed-loop check over seeds.

Usage::

    python benchmarks/float32_control.py [--conditions 1,2] [--seeds 5] [--duration 10]
                                         [--controllers rmcmpc,mcmpc] [--workers 2]
                                         [--nudge 1e-9,1e-7 | --no-reference]

For each controller, condition and seed it runs the paper-fit defaults (P = 500,
H = 100, I = 3) against the plant FMU in float64 and in float32 and compares the
mean over seeds of each index (ISE, ITAE, IAE per angle, per-step convention):
float32 passes when every mean lies within 5 % of float64's. Runs go to a process
pool (``--workers``, one numba thread each). Prints one line per cell, the verdict,
the wall time and the CPU model; one JSON line at the end.

The reference spread (on unless ``--no-reference``): the same float64 runs with the
initial roll angle off by each of ``--nudge`` (default :data:`NUDGES`: 1 nrad, far below
anything a controller should respond to, and 0.1 urad, about float32's rounding of that
angle), one reference per offset. The sampling controllers' closed loops are chaotic at
the rounding level (an elite set that changes by one sample changes the rest of the
run), so the float64 means differ from themselves too; the lines beside the verdict
say how much, so a float32 difference can be read against them.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import rmcmpc.vector_width  # noqa: F401  (before numba: 512-bit vectors on AVX-512)

# isort: split
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import cpu_model, loadavg  # noqa: E402

TOLERANCE = 0.05
"""Largest relative difference of a float32 index mean from float64's."""

NUDGES = (1e-9, 1e-7)
"""Offsets of the initial roll angle of the reference-spread runs [rad]."""


def _run(job: tuple[str, str, int, int, float, str]) -> tuple[tuple, dict[str, np.ndarray], str]:
    """One closed-loop run; variant float64, float32 or nudged:<offset [rad]>."""
    name, variant, cond, seed, duration, fmu = job
    import dataclasses

    import numba

    numba.set_num_threads(1)
    from cosim.master import run_closed_loop
    from cosim.plant.fmu import FmuPlant
    from cosim.scenario import InitialState, condition
    from rmcmpc.config import MCMPCConfig, RMCMPCConfig, apply_preset
    from rmcmpc.mcmpc import MCMPC
    from rmcmpc.rmcmpc import RMCMPC

    cls, cfg_cls = (MCMPC, MCMPCConfig) if name == "mcmpc" else (RMCMPC, RMCMPCConfig)
    nudged = variant.startswith("nudged:")
    dtype = "float64" if nudged else variant
    cfg = apply_preset(cfg_cls(seed=seed, dtype=dtype), "paper-fit")
    scen = condition(cond)
    if nudged:
        x0 = scen.initial_state
        phi, theta, psi = x0.angles
        offset = float(variant.split(":", 1)[1])
        scen = dataclasses.replace(
            scen, initial_state=InitialState((phi + offset, theta, psi), x0.rates))
    r = run_closed_loop(FmuPlant(fmu), cls(cfg), scen, duration=duration, seed=seed)
    ind = r.indices()
    status = "ok" if r.complete and r.error is None and r.divergence() is None else (
        r.error or r.divergence() or "incomplete")
    return (name, variant, cond, seed), {"ISE": ind.ise, "ITAE": ind.itae, "IAE": ind.iae}, status


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--conditions", default="1,2")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--controllers", default="rmcmpc,mcmpc")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--nudge", default=",".join(f"{v:g}" for v in NUDGES),
                    help="offsets of the reference runs' initial roll angle [rad], comma "
                         "separated")
    ap.add_argument("--no-reference", dest="reference", action="store_false",
                    help="skip the reference spread (float64 with the start nudged)")
    args = ap.parse_args(argv)
    try:
        nudges = [float(v) for v in args.nudge.split(",")] if args.reference else []
    except ValueError:
        ap.error(f"--nudge: expected comma-separated offsets in rad, got {args.nudge!r}")
    from plant_fmu.build import build_fmu

    conds = [int(c) for c in args.conditions.split(",")]
    names = args.controllers.split(",")
    cpu = cpu_model()
    print(f"CPU: {cpu}; load average {loadavg()}")
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        fmu = str(build_fmu(Path(tmp)))
        variants = ("float64", "float32") + tuple(f"nudged:{v!r}" for v in nudges)
        jobs = [(n, d, c, s, args.duration, fmu) for n in names for c in conds
                for s in range(args.seeds) for d in variants]
        with ProcessPoolExecutor(args.workers) as pool:
            results = list(pool.map(_run, jobs))
    wall = time.perf_counter() - t0
    by = {key: (ind, st) for key, ind, st in results}
    bad = [(k, st) for k, (_, st) in by.items() if st != "ok"]
    worst = 0.0
    worst_ref = dict.fromkeys(nudges, 0.0)
    cells = []
    for n in names:
        for c in conds:
            for idx in ("ISE", "ITAE", "IAE"):
                m64 = np.mean([by[(n, "float64", c, s)][0][idx] for s in range(args.seeds)], 0)
                m32 = np.mean([by[(n, "float32", c, s)][0][idx] for s in range(args.seeds)], 0)
                rel = np.abs(m32 / m64 - 1.0)
                worst = max(worst, float(rel.max()))
                cell = {"controller": n, "condition": c, "index": idx,
                        "float64": m64.tolist(), "float32": m32.tolist(),
                        "rel_diff": rel.tolist()}
                ref = ""
                for v in nudges:
                    mr = np.mean([by[(n, f"nudged:{v!r}", c, s)][0][idx]
                                  for s in range(args.seeds)], 0)
                    rr = np.abs(mr / m64 - 1.0)
                    worst_ref[v] = max(worst_ref[v], float(rr.max()))
                    cell[f"float64_nudged_{v:g}"] = mr.tolist()
                    cell[f"ref_rel_diff_{v:g}"] = rr.tolist()
                    ref += f"; float64 {v:g} rad off {100 * rr.max():.2f} %"
                cells.append(cell)
                print(f"[{cpu}] {n:6s} condition {c} {idx:4s} mean of {args.seeds} seeds "
                      f"(phi, theta, psi): float64 {np.array2string(m64, precision=4)}, "
                      f"float32 {np.array2string(m32, precision=4)}, largest difference "
                      f"{100 * rel.max():.2f} %{ref}")
    ok = worst <= TOLERANCE and not bad
    print(f"verdict: float32 {'controls as well as' if ok else 'does NOT control as well as'} "
          f"float64 (largest mean difference {100 * worst:.2f} %, tolerance "
          f"{100 * TOLERANCE:.0f} %; failed or diverged runs: {bad or 'none'})")
    for v in nudges:
        print(f"reference spread: float64 against itself with the initial roll angle "
              f"{v:g} rad off, largest mean difference {100 * worst_ref[v]:.2f} %")
    print(f"[{cpu}] {len(jobs)} runs of {args.duration} s on {args.workers} workers: wall "
          f"{wall:.0f} s; load average {loadavg()}")
    print(json.dumps({"cpu": cpu, "worst_rel_diff": worst, "pass": ok, "wall_s": wall,
                      "worst_ref_rel_diff": {f"{v:g}": w for v, w in worst_ref.items()},
                      "cells": cells, "bad": [str(b) for b in bad]}))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
