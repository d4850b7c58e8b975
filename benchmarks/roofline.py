"""Roofline of the compiled kernel on this machine, the breakdown of a control step, and
the step times against their targets (docs/performance.md), all measured in one run.

Usage::

    python benchmarks/roofline.py [--threads 2] [--samples 500] [--horizon 100]
                                  [--steps 200] [--warmup 20] [--no-peer]

1. Peak: ``benchmarks/fma_peak.c`` (built here with ``gcc -O2 -march=native``) measures
   one core's float64 and float32 FMA throughput over independent vector chains (16 with
   AVX-512, 12 with AVX2, all in registers), the latency of one dependent FMA chain and
   the clock (a dependent imul chain), in thread CPU time, best of 3 runs.
2. Operations per sample-step, counted in the generated assembly: the rigid6 fast path
   of one horizon step (:func:`rmcmpc.kernel._rigid_step`: stage cost, four RK4 stages,
   rotated sin/cos, reciprocals) compiled alone, its vector floating-point instructions
   (add, sub, mul, FMA, min/max, round) weighted by how often they run, times the lanes
   of a vector, divided by the samples of a block. Which units they take depends on the
   core (:func:`machine.fp_units`): on Intel cores adds, multiplies and FMAs issue to the same
   two FMA ports, so every lane operation takes one lane-slot of the FMA peak; AMD Zen
   cores have two FMA/multiply pipes and two more pipes for adds, so there the busier of
   the two pairs (FMAs and multiplies, or the rest) is what the peak bounds. The
   operations of the bound against the peak are the share of the machine's arithmetic
   issue rate; the share in flops (FMA = 2) is printed beside it. The noise
   structure's update (3 FMAs) and the draws are not counted.
3. One sampling pass on one thread (CPU time, best of 40 x 10: on a shared host the
   neighbours' load comes and goes over tens of milliseconds): the whole pass, the draws
   alone; rollouts = pass - draws; achieved rate and share of the peak.
4. A control step on one thread, CPU time (the fastest of the timed steps, against the
   fastest passes): draws, rollouts, elite update and weights
   (per pass), and the rest of the step (Python, launch, copies) = step - passes.
5. The arithmetic floor of RMCMPC at paper-fit: its rollouts at 100 % of the bound
   above on ``--threads`` cores, plus the draws and the rest of the step as measured.
6. Targets (P = 500, H = 100, rigid6, ``--threads``, median step after warm-up) for
   MCMPC and RMCMPC at I = 3 (paper-fit) and I = 1 in each dtype, with pytorch-mppi
   (same model, P, H, one pass) measured in the same run; beside each wall median the
   median CPU time of a step on one thread (the work, steadier on a shared machine).

Every figure line carries the CPU model; load average and clock are printed at the start
and the end (the machine may be shared). JSON lines follow the table.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import rmcmpc.vector_width  # noqa: F401  (before numba: 512-bit vectors on AVX-512)

# isort: split
import numpy as np
from machine import cpu_model, fp_units, loadavg, sampling_parser  # noqa: E402  (this folder is on the path)

HERE = Path(__file__).resolve().parent
TARGETS = {("rmcmpc", 3): 2.0, ("mcmpc", 3): 1.0, ("rmcmpc", 1): 1.2, ("mcmpc", 1): 0.6}
"""The step-time targets [ms per step] by (controller, iterations): 2 ms, RMCMPC at
``paper-fit``, is real time at dt = 2 ms."""


def fma_peak(runs: int = 3) -> dict[str, float]:
    """Run benchmarks/fma_peak.c (built with gcc into a temporary folder) ``runs`` times
    and keep the best of each figure (highest throughput, lowest latency): on a shared
    host one run can come out a third low."""
    best: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        exe = Path(tmp) / "fma_peak"
        subprocess.run(["gcc", "-O2", "-march=native", "-ffp-contract=fast",
                        str(HERE / "fma_peak.c"), "-o", str(exe)], check=True)
        for _ in range(runs):
            out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
            for k, v in (line.split() for line in out.splitlines()):
                pick = min if "latency" in k else max
                best[k] = pick(best.get(k, float(v)), float(v))
    return best


_FP = re.compile(r"^\s*v(fn?m(add|sub)\d+|mul|add|sub|min|max|rndscale|round|div|sqrt)p[sd]\s")
_FMA = re.compile(r"^\s*vfn?m(add|sub)\d+p[sd]\s")
_MUL = re.compile(r"^\s*vmulp[sd]\s")


def bound_ops(ops: dict[str, float], units: str) -> float:
    """Lane operations per sample-step that the FMA peak bounds (see the module docstring)."""
    if units == "split":
        fm = ops["fmas"] + ops["muls"]
        return max(fm, ops["ops"] - fm)
    return ops["ops"]


def count_ops(dtype: str) -> dict[str, float]:
    """FP operations (vector instructions x lanes) and flops per sample-step of the rigid6
    fast path, counted in the assembly of :func:`rmcmpc.kernel._rigid_step` compiled
    alone (see the module docstring). A backward branch marks a loop over the lanes
    (trip count LANES / vector lanes); instructions outside loops run once per block
    step."""
    import numba

    from rmcmpc import kernel

    @numba.njit(fastmath=kernel._FM)
    def probe(b, m, q, sg, fr, wr, wt, rt, lim, sb, pen, dt, a, ij):
        kernel._rigid_step(b, m[0], m[1], m[2], q[0], q[1], q[2], sg, fr, wr, wt, rt, True,
                           lim, sb, pen, dt, a[0], a[1], a[2], ij[0], ij[1], ij[2])

    f = np.dtype(dtype).type
    b = kernel.aligned_empty((kernel.NROWS * kernel.row_stride(dtype),), dtype)
    b[:] = 0
    v3 = np.ones(3, dtype=dtype)
    probe(b, v3, v3, f(0.1), tuple(f(0) for _ in range(6)), f(1), tuple(f(1) for _ in range(21)),
          tuple(f(1) for _ in range(6)), (f(-np.inf),) * 3 + (f(np.inf),) * 3, (f(np.inf),) * 5,
          f(0), f(0.002), v3, v3)  # no bounds: the box and state limits at +-inf
    asm = "\n".join(probe.inspect_asm().values()).splitlines()
    width = 512 if any("zmm" in line for line in asm) else 256
    lanes = width // (8 * np.dtype(dtype).itemsize)
    trips = kernel.LANES // lanes
    labels = {m.group(1): i for i, line in enumerate(asm)
              if (m := re.match(r"^(\.LBB\S+):", line))}
    weight = np.ones(len(asm))
    for i, line in enumerate(asm):
        m = re.match(r"^\s*j\w+\s+(\.LBB\S+)", line)
        if m and labels.get(m.group(1), i) < i:
            weight[labels[m.group(1)]:i + 1] = trips
    reg = "zmm" if width == 512 else "ymm"
    ops = fmas = muls = 0.0
    for w, line in zip(weight, asm, strict=True):
        if reg in line and _FP.match(line):
            ops += w
            fmas += w if _FMA.match(line) else 0.0
            muls += w if _MUL.match(line) else 0.0
    n = kernel.LANES / lanes  # vector instructions -> operations per sample
    return {"vector_bits": width, "ops": ops / n, "fmas": fmas / n, "muls": muls / n,
            "flops": (ops + fmas) / n}


def pass_times(dtype: str, samples: int, horizon: int) -> dict[str, float]:
    """CPU time [s] of one sampling pass and of its draws alone, one thread."""
    import numba

    from rmcmpc import kernel
    from rmcmpc.config import RMCMPCConfig
    from rmcmpc.sampling import derive_key, fill_normals, pair_count

    numba.set_num_threads(1)
    cfg = RMCMPCConfig(samples=samples, horizon=horizon)
    rng = np.random.default_rng(0)
    x9 = np.zeros(kernel.NX)
    x9[:6] = [*np.radians([40.0, -30.0, 20.0]), 0.3, -0.2, 0.1]
    p = cfg.params
    buf, nbuf, costs = kernel.buffers(samples, horizon, dtype)
    npair = np.int64(pair_count(0, horizon))
    key = derive_key(1, 0, 0, 0)
    args = (np.int64(0), x9, 0.01 * rng.standard_normal((horizon, 3)),
            np.zeros((horizon, 3)), np.zeros((horizon, 6)), 1.0, cfg.array("Q_n"),
            cfg.array("R_n"), cfg.sigma, np.int64(0), 0.0, key, npair,
            np.array([p.J_xx, p.J_yy, p.J_zz, p.T_a]), cfg.dt, buf, nbuf, costs)

    @numba.njit
    def draws(key, nbuf, H, npair):
        for blk in range(nbuf.shape[0]):
            fill_normals(key, blk * nbuf.shape[2], nbuf.shape[2], H, npair, nbuf[blk])

    def best(fn) -> float:
        fn()
        out = np.inf
        for _ in range(40):
            t = time.process_time()
            for _ in range(10):
                fn()
            out = min(out, (time.process_time() - t) / 10)
        return out

    t_pass = best(lambda: kernel.rollout_costs(*args))
    t_draw = best(lambda: draws(key, nbuf, np.int64(horizon), npair))
    return {"pass": t_pass, "draws": t_draw, "rollouts": t_pass - t_draw}


def step_times(cls_name: str, dtype: str, iterations: int, samples: int, horizon: int,
               threads: int, steps: int, warmup: int, clock=time.perf_counter) -> np.ndarray:
    """Times [s] of control steps in a closed loop with the numpy rigid-body model, by
    ``clock`` (wall time by default; process CPU time with time.process_time)."""
    import numba

    from rmcmpc.config import MCMPCConfig, RMCMPCConfig
    from rmcmpc.mcmpc import MCMPC
    from rmcmpc.models import rk4_step
    from rmcmpc.rmcmpc import RMCMPC

    numba.set_num_threads(threads)
    cls, cfg_cls = (MCMPC, MCMPCConfig) if cls_name == "mcmpc" else (RMCMPC, RMCMPCConfig)
    cfg = cfg_cls(samples=samples, horizon=horizon, iterations=iterations, dtype=dtype, seed=1,
                  sigma=0.01)
    c = cls(cfg)
    x = np.zeros(6)
    x[:3] = np.radians([40.0, -30.0, 20.0])
    c.reset(x)
    u = c.step(0.0, x)
    times = []
    for k in range(1, warmup + steps):
        x = rk4_step("rigid6", x, u, cfg.dt, cfg.params)
        t = clock()
        u = c.step(k * cfg.dt, x)
        if k >= warmup:
            times.append(clock() - t)
    return np.asarray(times)


def elite_time(samples: int, horizon: int) -> float:
    """CPU time [s] of one elite update and weighted mean (P samples, H steps)."""
    from rmcmpc import kernel

    rng = np.random.default_rng(1)
    _, nbuf, _ = kernel.buffers(samples, horizon)
    nbuf[:] = rng.standard_normal(nbuf.shape)
    costs = rng.random(samples)
    m = np.zeros((horizon, 3))
    out = np.empty((horizon, 3))
    idx = np.empty(10, dtype=np.int64)
    ec = np.empty(10)
    sc = np.empty((horizon, 3))
    args = (costs, np.int64(samples), np.int64(10), nbuf, np.int64(0), 0.0, 0.01, m, out, idx,
            ec, sc)
    kernel.elite_update(*args)
    t = time.process_time()
    for _ in range(2000):
        kernel.elite_update(*args)
    return (time.process_time() - t) / 2000


def main(argv: list[str] | None = None) -> int:
    ap = sampling_parser(__doc__.splitlines()[0], steps=200, warmup=20)
    ap.add_argument("--no-peer", action="store_true", help="skip pytorch-mppi")
    args = ap.parse_args(argv)
    P, H = args.samples, args.horizon
    cpu = cpu_model()
    from rmcmpc.config import DTYPES

    print(f"CPU: {cpu}; {os.cpu_count()} logical CPUs; load average {loadavg()}")
    peak = fma_peak()
    print(f"[{cpu}] clock {peak['clock_ghz_start']:.2f} GHz (dependent imul chain)")
    units = fp_units()
    print(f"[{cpu}] FMA peak, one core, {int(peak['vector_bits'])}-bit vectors, "
          f"{int(peak['chains'])} independent chains: float64 {peak['fma64_per_s'] / 1e9:.1f} G/s "
          f"({peak['fma64_per_s'] / peak['clock_ghz_start'] / 1e9:.1f} per cycle), "
          f"float32 {peak['fma32_per_s'] / 1e9:.1f} G/s")
    print(f"[{cpu}] FMA latency: float64 {peak['fma64_latency_ns']:.2f} ns "
          f"({peak['fma64_latency_ns'] * peak['clock_ghz_start']:.1f} cycles), float32 "
          f"{peak['fma32_latency_ns']:.2f} ns")
    print(f"[{cpu}] " + ("adds, multiplies and FMAs share the FMA units" if units == "shared"
                         else "FMAs and multiplies take the two FMA pipes, adds two more pipes "
                              "(AMD Zen): the busier pair is what the peak bounds"))
    record: dict[str, object] = {"cpu": cpu, "peak": peak, "fp_units": units}
    for dtype in DTYPES:
        peak_fma = peak["fma64_per_s" if dtype == "float64" else "fma32_per_s"]
        ops = count_ops(dtype)
        t = pass_times(dtype, P, H)
        n = P * H
        n_ops = bound_ops(ops, units)
        rate = ops["ops"] * n / t["rollouts"]
        share = n_ops * n / t["rollouts"] / peak_fma
        flop_share = ops["flops"] * n / t["rollouts"] / (2 * peak_fma)
        print(f"[{cpu}] {dtype} rigid6 fast path, from the assembly ({ops['vector_bits']}-bit): "
              f"{ops['ops']:.0f} FP operations per sample-step (vector instructions x lanes), of "
              f"which {ops['fmas']:.0f} FMA and {ops['muls']:.0f} multiply ({ops['flops']:.0f} "
              f"flops); {n_ops:.0f} bound by the FMA peak")
        print(f"[{cpu}] {dtype} one pass P={P} H={H}, 1 thread: {t['pass'] * 1e3:.3f} ms CPU "
              f"({t['pass'] * 1e9 / n:.2f} ns per sample-step); draws {t['draws'] * 1e3:.3f} "
              f"ms, rollouts {t['rollouts'] * 1e3:.3f} ms ({t['rollouts'] * 1e9 / n:.2f} ns)")
        print(f"[{cpu}] {dtype} rollouts: {rate / 1e9:.1f} G FP operations/s, "
              f"{100 * share:.0f} % of the arithmetic issue rate ({100 * flop_share:.0f} % of "
              f"the FMA peak in flops)")
        record[dtype] = {"ops": ops, "bound_ops": n_ops, "pass": t, "share_of_peak": share,
                         "flop_share": flop_share, "peak_fma": peak_fma}
    # breakdown of one control step on one thread
    el = elite_time(P, H)
    t64 = record["float64"]["pass"]  # type: ignore[index]
    rests: dict[str, float] = {}
    for name, passes in (("mcmpc", 1), ("rmcmpc", 2)):
        # fastest step against the fastest passes (a median against a best went negative)
        st = float(np.min(step_times(name, "float64", 1, P, H, 1, args.steps, args.warmup,
                                     time.process_time)))
        rest = st - passes * (t64["pass"] + el)
        print(f"[{cpu}] breakdown of a {name} step, float64, I=1, 1 thread, CPU time: "
              f"{st * 1e3:.3f} ms "
              f"= {passes} x (draws {t64['draws'] * 1e3:.3f} + rollouts "
              f"{t64['rollouts'] * 1e3:.3f} + elite and weights {el * 1e3:.3f}) + rest "
              f"(Python, launch, copies{', prediction' if passes == 2 else ''}) "
              f"{rest * 1e3:.3f} ms")
        rests[name] = rest
    # the arithmetic floor of the first target: RMCMPC at paper-fit is 2 phases x 3 passes
    for dtype in DTYPES:
        rec = record[dtype]
        n_ops = rec["bound_ops"]  # type: ignore[index]
        roll = 6 * P * H * n_ops / (args.threads * rec["peak_fma"])  # type: ignore[index]
        draws = 6 * rec["pass"]["draws"] / args.threads  # type: ignore[index]
        floor = roll + draws + rests["rmcmpc"]
        rec["floor_rmcmpc_paper_fit_s"] = floor  # type: ignore[index]
        print(f"[{cpu}] {dtype} RMCMPC paper-fit floor on {args.threads} cores: rollouts 6 "
              f"passes x {P * H} sample-steps x {n_ops:.0f} operations at 100 % = "
              f"{roll * 1e3:.2f} ms, + draws as measured {draws * 1e3:.2f} ms + rest "
              f"{rests['rmcmpc'] * 1e3:.2f} ms = {floor * 1e3:.2f} ms a step (target 2.0)")
    # targets
    rows = []
    for name in ("rmcmpc", "mcmpc"):
        for it in (3, 1):
            for dtype in DTYPES:
                ts = step_times(name, dtype, it, P, H, args.threads, args.steps, args.warmup)
                cpu1 = step_times(name, dtype, it, P, H, 1, args.steps // 2, args.warmup,
                                  time.process_time)
                rows.append({"controller": name, "iterations": it, "dtype": dtype,
                             "median_ms": float(np.median(ts)) * 1e3,
                             "p90_ms": float(np.percentile(ts, 90)) * 1e3,
                             "cpu_1thread_ms": float(np.median(cpu1)) * 1e3,
                             "target_ms": TARGETS[(name, it)]})
    peer = None
    if not args.no_peer:
        sys.path.insert(0, str(HERE))
        from peer_pytorch_mppi import measure

        peer = measure(args.threads, P, H, 50, 5)
    print(f"\nTargets [{cpu}], P={P} H={H} rigid6, ms per step: median wall on "
          f"{args.threads} threads (p90) / median CPU time on 1 thread; load average "
          f"{loadavg()}:")
    print("| controller | I | " + " | ".join(DTYPES) + " | target |")
    print("|---|---|" + "---|" * len(DTYPES) + "---|")
    for name in ("rmcmpc", "mcmpc"):
        for it in (3, 1):
            cells = [f"{r['median_ms']:.2f} ({r['p90_ms']:.2f}) / {r['cpu_1thread_ms']:.2f}"
                     for r in rows if r["controller"] == name and r["iterations"] == it]
            print(f"| {name} | {it} | " + " | ".join(cells) + f" | {TARGETS[(name, it)]} |")
    if peer:
        print(f"pytorch-mppi (same model, P, H, float64, one pass): "
              f"{peer['pytorch-mppi'] * 1e3:.1f} ms per step, our MCMPC I=1 float64 in the "
              f"same run {peer['rmcmpc.MCMPC'] * 1e3:.2f} ms: "
              f"{peer['pytorch-mppi'] / peer['rmcmpc.MCMPC']:.0f}x")
    end = fma_peak()
    print(f"clock at the end {end['clock_ghz_start']:.2f} GHz, load average {loadavg()}")
    record["targets"] = rows
    record["peer_s"] = peer
    print(json.dumps(record, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
