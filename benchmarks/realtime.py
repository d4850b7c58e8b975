"""Real time on this machine: RMCMPC and MCMPC paced on the wall clock, quiet and next to
a competing CPU-bound process, against the same runs without a deadline.

Usage::

    python benchmarks/realtime.py [--duration 30] [--condition 2] [--survey 10]
                                  [--survey-only] [--out DIR]

1. The CPU model, its clock (a dependent imul chain) and one core's float64 FMA peak
   (``benchmarks/fma_peak.c``), measured at the start.
2. For RMCMPC and MCMPC at ``paper-fit``: ``cosim run --realtime`` (the deadline its
   default, the period less the master's share; the kernel's threads the timed default),
   once on a quiet machine and once beside ``python -c 'while True: pass'``. Each row:
   compute p50, p99, p99.9 and max, deadline misses, truncated and fallback steps,
   lateness p99 and max, the paced loop's wall time, and the IAE (per-step convention)
   per angle; then the same run without a deadline (``cosim run``, deterministic).
3. ``--survey S``: RMCMPC paced for S simulated seconds under each thread setting
   (1 thread, 2 threads on OpenMP, 2 on the workqueue layer), quiet and loaded: misses,
   compute p99 and the mean samples a step took.
4. The machine's own stalls: an idle loop reads the clock for ``--duration`` seconds
   and counts the gaps longer than 0.2, 0.5, 1 and 1.8 ms (preemption, the hypervisor).
   A stall longer than a step's slack makes that step late whatever the controller does,
   so these counts per 15,000 periods are the floor under the misses.
5. What the anytime machinery costs: one sampling pass (P = 500, H = 100, rigid6,
   float64) as one launch and split into 2, 4, 8 and 16 launches over consecutive block
   ranges (the passes alternate; medians of 300 each, on 1 and 2 threads), and one
   reading of the monotonic clock (:func:`time.perf_counter`).

Prints Markdown tables (the performance page's) and one JSON line per run.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from machine import cpu_model, loadavg  # (this folder is on the path)
from roofline import fma_peak

ROOT = Path(__file__).resolve().parents[1]
THREAD_SETTINGS = {
    "1 thread": ({}, ["--threads", "1"]),
    "2 threads, OpenMP": ({"NUMBA_THREADING_LAYER": "omp"}, ["--threads", "2"]),
    "2 threads, workqueue": ({"NUMBA_THREADING_LAYER": "workqueue"}, ["--threads", "2"]),
}


class Competitor:
    """One CPU-bound process (``while True: pass``) for the duration of a ``with``."""

    def __enter__(self) -> Competitor:
        self.proc = subprocess.Popen([sys.executable, "-c", "while True: pass"])
        time.sleep(0.5)
        return self

    def __exit__(self, *exc: object) -> None:
        self.proc.kill()
        self.proc.wait()


def cosim_run(out: Path, controller: str, condition: int, duration: float, extra: list[str],
              env: dict[str, str] | None = None) -> dict:
    """One ``cosim run``; its run.json."""
    cmd = [sys.executable, "-m", "cosim.cli", "run", "--controller", controller, "--condition",
           str(condition), "--duration", str(duration), "--out", str(out), *extra]
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT,
                       env={**os.environ, **(env or {})})
    if p.returncode not in (0, 1) or not (out / "run.json").is_file():
        raise SystemExit(f"{' '.join(cmd)} failed ({p.returncode}): {p.stderr.strip()}")
    meta = json.loads((out / "run.json").read_text())  # exit 1: a run that ended early
    if not meta["complete"]:
        print(f"({controller}: {meta['error']})")
    return meta


def _iae(meta: dict) -> list[float]:
    return [meta["indices"]["per-step"]["IAE"][a] for a in ("phi", "theta", "psi")]


def _ms(v: float | None) -> str:
    return "-" if v is None else f"{v * 1e3:.3f}"


def split_cost(passes: int = 300) -> list[dict]:
    """Median time of one pass as 1, 2, 4, 8 and 16 launches, on 1 and 2 threads."""
    import numba
    import numpy as np

    from rmcmpc import kernel
    from rmcmpc.models import QuadrotorParams
    from rmcmpc.sampling import pair_count

    P, H = 500, 100
    model, params = kernel.model_constants("rigid6", QuadrotorParams())
    buf, nbuf, costs = kernel.buffers(P, H)
    nb = buf.shape[0]
    x0 = np.zeros(kernel.NX)
    x0[:3] = np.radians([40.0, -30.0, 20.0])
    mean, base, ref = np.zeros((H, 3)), np.zeros((H, 3)), np.zeros((H, 6))
    W, R = np.diag([1e3, 1e3, 1e3, 1.0, 1.0, 1.0]), np.eye(3) * 1e3
    npair = np.int64(pair_count(0, H))

    def run(splits: int) -> float:
        edges = np.linspace(0, nb, splits + 1).round().astype(int)
        t = time.perf_counter()
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            kernel.rollout_costs(model, x0, mean, base, ref, 1.0, W, R, 0.01, np.int64(0), 0.9,
                                 np.uint64(7), npair, params, 0.002, buf, nbuf, costs,
                                 blocks=(int(a), int(b)))
        return time.perf_counter() - t

    out = []
    for threads in (1, 2):
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        splits = (1, 2, 4, 8, 16)
        for s_ in splits:
            run(s_)
        times: dict[int, list[float]] = {s_: [] for s_ in splits}
        for _ in range(passes):
            for s_ in splits:
                times[s_].append(run(s_))
        one = float(np.median(times[1]))
        for s_ in splits:
            med = float(np.median(times[s_]))
            out.append({"threads": threads, "launches": s_, "pass_ms": med * 1e3,
                        "ratio": med / one, "per_extra_launch_us":
                        (med - one) / max(s_ - 1, 1) * 1e6})
    return out


def stalls(seconds: float) -> dict[str, int | float]:
    """Gaps in a tight clock-reading loop of ``seconds``: counts above 0.2, 0.5, 1 and
    1.8 ms, and the longest [ms]."""
    pc = time.perf_counter
    gaps: list[float] = []
    end = pc() + seconds
    last = pc()
    while last < end:
        now = pc()
        if now - last > 1e-4:
            gaps.append(now - last)
        last = now
    out: dict[str, int | float] = {f"over_{t}_ms": sum(g > t * 1e-3 for g in gaps)
                                   for t in (0.2, 0.5, 1.0, 1.8)}
    out["longest_ms"] = max(gaps, default=0.0) * 1e3
    return out


def clock_cost(n: int = 1_000_000) -> float:
    """Seconds per :func:`time.perf_counter` call (the loop's own time included)."""
    pc = time.perf_counter
    t = pc()
    for _ in range(n):
        pc()
    return (pc() - t) / n


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--condition", type=int, default=2)
    ap.add_argument("--survey", type=float, default=10.0,
                    help="simulated seconds of each thread-setting run (0: none)")
    ap.add_argument("--survey-only", action="store_true")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    out = args.out or Path(tempfile.mkdtemp(prefix="cosim_realtime_"))
    cpu = cpu_model()
    peak = fma_peak()
    print(f"[{cpu}] {time.strftime('%Y-%m-%d')}, clock {peak['clock_ghz_start']:.2f} GHz "
          f"(dependent imul chain), one core's float64 FMA peak "
          f"{peak['fma64_per_s'] / 1e9:.1f} G/s, {os.cpu_count()} cores, load average "
          f"{loadavg()}")
    # compile and cache the kernels before anything is timed
    cosim_run(out / "warm", "rmcmpc", args.condition, 0.02, [])
    cosim_run(out / "warm", "rmcmpc", args.condition, 0.02, ["--realtime"])

    rows = []
    if not args.survey_only:
        print(f"\n{args.duration:g} s of condition {args.condition}, paper-fit, --realtime\n")
        print("| controller | machine | compute p50 / p99 / p99.9 / max [ms] | deadline [ms] | "
              "misses | truncated | fallback | lateness p99 / max [ms] | loop [s] | "
              "IAE phi, theta, psi | IAE without deadline |")
        print("|---|---|---|---|---|---|---|---|---|---|---|")
        free = {}
        for ctrl in ("rmcmpc", "mcmpc"):
            free[ctrl] = cosim_run(out / f"{ctrl}-free", ctrl, args.condition, args.duration, [])
            for load in ("quiet", "loaded"):
                where = out / f"{ctrl}-{load}"
                if load == "loaded":
                    with Competitor():
                        meta = cosim_run(where, ctrl, args.condition, args.duration,
                                         ["--realtime"])
                else:
                    meta = cosim_run(where, ctrl, args.condition, args.duration, ["--realtime"])
                rt = meta["realtime"]
                iae, iae0 = _iae(meta), _iae(free[ctrl])
                steps = rt["steps"]
                print(f"| {ctrl} | {load} | {_ms(rt['compute_p50_s'])} / "
                      f"{_ms(rt['compute_p99_s'])} / {_ms(rt['compute_p999_s'])} / "
                      f"{_ms(rt['compute_max_s'])} | {_ms(rt['deadline_s'])} | "
                      f"{rt['deadline_misses']} ({100 * rt['deadline_misses'] / steps:.2f} %) | "
                      f"{rt['truncated_steps']} | {rt['fallback_steps']} | "
                      f"{_ms(rt['lateness_p99_s'])} / {_ms(rt['lateness_max_s'])} | "
                      f"{rt['loop_wall_s']:.3f} | {', '.join(f'{v:.4g}' for v in iae)} | "
                      f"{', '.join(f'{v:.4g}' for v in iae0)} |")
                rows.append({"controller": ctrl, "load": load, "cpu": cpu,
                             "clock_ghz": peak["clock_ghz_start"], "iae": iae,
                             "iae_no_deadline": iae0, **rt})
        by = {(r["controller"], r["load"]): r for r in rows}
        for load in ("quiet", "loaded"):
            ratio = sum(by["rmcmpc", load]["iae"]) / sum(by["mcmpc", load]["iae"])
            print(f"\n{load}: RMCMPC's IAE (sum of the three angles) is {ratio:.3f} x MCMPC's "
                  "under the same deadline rule")
        ratio0 = sum(_iae(free["rmcmpc"])) / sum(_iae(free["mcmpc"]))
        print(f"without a deadline: {ratio0:.3f} x")

    if args.survey > 0:
        print(f"\nthread settings: RMCMPC paper-fit, {args.survey:g} s paced\n")
        print("| threads | machine | misses | compute p50 / p99 / max [ms] | samples per step |")
        print("|---|---|---|---|---|")
        for name, (env, flags) in THREAD_SETTINGS.items():
            for load in ("quiet", "loaded"):
                where = out / f"survey-{name.replace(' ', '').replace(',', '-')}-{load}"
                extra = ["--realtime", *flags]
                if load == "loaded":
                    with Competitor():
                        meta = cosim_run(where, "rmcmpc", args.condition, args.survey, extra, env)
                else:
                    meta = cosim_run(where, "rmcmpc", args.condition, args.survey, extra, env)
                rt = meta["realtime"]
                print(f"| {name} ({rt['machine']['thread_layer']}) | {load} | "
                      f"{rt['deadline_misses']} ({100 * rt['deadline_misses'] / rt['steps']:.2f} %)"
                      f" | {_ms(rt['compute_p50_s'])} / {_ms(rt['compute_p99_s'])} / "
                      f"{_ms(rt['compute_max_s'])} | {rt['samples_mean']:.0f} of 3000 |")
                rows.append({"survey": name, "load": load, "cpu": cpu, **rt})
    st = stalls(args.duration)
    print(f"\nstalls of an idle loop over {args.duration:g} s (the floor under the misses): "
          + ", ".join(f"{v} over {k[5:-3]} ms" for k, v in st.items() if k != "longest_ms")
          + f", the longest {st['longest_ms']:.2f} ms")
    rows.append({"stalls": True, "cpu": cpu, "seconds": args.duration, **st})
    print("\nsplit launches: one sampling pass (P = 500, H = 100) as N launches\n")
    print("| threads | launches | pass [ms] | x one launch | per extra launch [us] |")
    print("|---|---|---|---|---|")
    for r in split_cost():
        print(f"| {r['threads']} | {r['launches']} | {r['pass_ms']:.3f} | {r['ratio']:.3f} | "
              f"{r['per_extra_launch_us']:.1f} |")
        rows.append({"split": True, "cpu": cpu, **r})
    print(f"\none clock reading (time.perf_counter): {clock_cost() * 1e9:.0f} ns")
    print(f"\nload average at the end {loadavg()}")
    for r in rows:
        print(json.dumps(r))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
