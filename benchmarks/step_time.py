"""Wall time per control step of MCMPC and RMCMPC (compiled kernel).

Usage::

    python benchmarks/step_time.py [--threads 2] [--samples 500] [--horizon 100]
                                   [--iterations 1] [--steps 300] [--warmup 30]
                                   [--layer workqueue] [--kernel-cpu 200] [--no-fresh]

For each controller and prediction model it runs a closed loop against the
numpy rigid-body model (the plant is not timed), and prints the median wall
time per control step after warm-up, the real-time factor dt / step time,
the first-call time (compile or on-disk cache load, in this process), and one
JSON line per case. It then measures, in a fresh Python process, the time
from interpreter start to the first completed control step (the cache is
warm by then). Load average is printed: the machine may be shared.

``--kernel-cpu N`` first measures the CPU time of one sampling pass (P
rollouts of H RK4 steps with noise and cost, :func:`rmcmpc.kernel.rollout_costs`)
on one numba thread, best of three runs of N passes, per model: on a loaded
machine this is steadier than wall time. ``--layer`` chooses numba's
threading layer (default: the one rmcmpc.kernel selects).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np
from machine import cpu_model, loadavg, sampling_parser  # (this folder is on the path)

_FRESH = r"""
import time, sys
t0 = time.perf_counter()
import numpy as np
from rmcmpc.config import RMCMPCConfig
from rmcmpc.rmcmpc import RMCMPC
c = RMCMPC(RMCMPCConfig(samples=int(sys.argv[1]), horizon=int(sys.argv[2])))
c.reset(np.zeros(6))
c.step(0.0, np.array([0.3, -0.2, 0.1, 0.0, 0.0, 0.0]))
print(time.perf_counter() - t0)
"""


def _case(cls, cfg, steps: int, warmup: int) -> tuple[float, float, np.ndarray]:
    from rmcmpc.models import rk4_step

    c = cls(cfg)
    x = np.zeros(c.n_measured)
    x[:3] = np.radians([40.0, -30.0, 20.0])
    c.reset(x)
    t = time.perf_counter()
    u = c.step(0.0, x)
    first = time.perf_counter() - t
    times = []
    for k in range(1, warmup + steps):
        x = rk4_step(cfg.model, x, u, cfg.dt, cfg.params)
        t = time.perf_counter()
        u = c.step(k * cfg.dt, x)
        if k >= warmup:
            times.append(time.perf_counter() - t)
    return first, float(np.median(times)), np.asarray(times)


def _kernel_cpu(model: str, samples: int, horizon: int, n: int) -> float:
    """Best-of-3 CPU time [ms] of one sampling pass on the calling thread (numba threads = 1)."""
    from rmcmpc import kernel
    from rmcmpc.config import RMCMPCConfig
    from rmcmpc.sampling import derive_key, pair_count

    cfg = RMCMPCConfig(samples=samples, horizon=horizon, model=model)
    rng = np.random.default_rng(0)
    x9 = np.zeros(kernel.NX)
    x9[:6] = [*np.radians([40.0, -30.0, 20.0]), 0.3, -0.2, 0.1]
    mean = 0.01 * rng.standard_normal((horizon, 3))
    ref = np.zeros((horizon, 6))
    p = cfg.params
    params = np.array([p.J_xx, p.J_yy, p.J_zz, p.T_a])
    buf, nbuf, costs = kernel.buffers(samples, horizon)
    args = (np.int64(kernel.MODEL_CODES[model]), x9, mean, np.zeros((horizon, 3)), ref, 1.0,
            cfg.array("Q_n"), cfg.array("R_n"), cfg.sigma, np.int64(0), 0.0,
            derive_key(1, 0, 0, 0), np.int64(pair_count(0, horizon)), params, cfg.dt, buf, nbuf,
            costs)
    kernel.rollout_costs(*args)
    best = np.inf
    for _ in range(3):
        t = time.process_time()
        for _ in range(n):
            kernel.rollout_costs(*args)
        best = min(best, (time.process_time() - t) / n)
    return best * 1e3


def main(argv: list[str] | None = None) -> int:
    ap = sampling_parser(__doc__.splitlines()[0], steps=300, warmup=30)
    ap.add_argument("--iterations", type=int, default=1)
    ap.add_argument("--no-fresh", action="store_true", help="skip the fresh-process measurement")
    ap.add_argument("--layer", choices=("default", "omp", "workqueue", "tbb"),
                    help="numba threading layer (set before the first parallel call)")
    ap.add_argument("--kernel-cpu", type=int, default=0, metavar="N",
                    help="also time N sampling passes per model on one thread (CPU time)")
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    import rmcmpc.vector_width  # noqa: F401  (before numba: 512-bit vectors on AVX-512)

    # isort: split
    import numba

    if args.layer:
        numba.config.THREADING_LAYER = args.layer

    from rmcmpc.config import MCMPCConfig, RMCMPCConfig
    from rmcmpc.mcmpc import MCMPC
    from rmcmpc.rmcmpc import RMCMPC

    print(f"CPU: {cpu_model()}; load average {loadavg()}")
    print(f"import: {time.perf_counter() - t0:.2f} s")
    if args.kernel_cpu:
        numba.set_num_threads(1)
        for model in ("rigid6", "lagged9"):
            ms = _kernel_cpu(model, args.samples, args.horizon, args.kernel_cpu)
            print(f"sampling pass {model:8s} float64 P={args.samples} H={args.horizon}: "
                  f"{ms:.3f} ms CPU on 1 thread ({ms * 1e6 / (args.samples * args.horizon):.1f}"
                  f" ns per sample-step)")
            print(json.dumps({"case": "sampling_pass_cpu", "model": model, "dtype": "float64",
                              "samples": args.samples, "horizon": args.horizon,
                              "cpu_ms": round(ms, 4)}))
    numba.set_num_threads(args.threads)
    print(f"numba {numba.__version__}, threads {numba.get_num_threads()}, "
          f"load average {os.getloadavg()}")
    lines = []
    for cls, cfg_cls in ((MCMPC, MCMPCConfig), (RMCMPC, RMCMPCConfig)):
        for model in ("rigid6", "lagged9"):
            cfg = cfg_cls(samples=args.samples, horizon=args.horizon, elite=10,
                          iterations=args.iterations, model=model, seed=1)
            first, med, times = _case(cls, cfg, args.steps, args.warmup)
            ms = med * 1e3
            print(f"{cls.name:7s} {model:8s} float64  P={args.samples} H={args.horizon} "
                  f"I={args.iterations}: median {ms:.3f} ms/step "
                  f"(p10 {np.percentile(times, 10) * 1e3:.3f}, p90 "
                  f"{np.percentile(times, 90) * 1e3:.3f}), real-time factor "
                  f"{cfg.dt / med:.2f}, first call {first:.2f} s")
            lines.append({
                "controller": cls.name, "model": model, "dtype": cfg.dtype,
                "samples": args.samples, "horizon": args.horizon,
                "threads": numba.get_num_threads(), "ms_per_step": round(ms, 4),
                "rt_factor": round(cfg.dt / med, 3), "iterations": args.iterations,
                "first_call_s": round(first, 3), "threading_layer": numba.threading_layer(),
                "loadavg_1min": round(os.getloadavg()[0], 2),
            })
    for line in lines:
        print(json.dumps(line))
    if not args.no_fresh:
        env = dict(os.environ, NUMBA_NUM_THREADS=str(args.threads))
        if args.layer:
            env["NUMBA_THREADING_LAYER"] = args.layer
        out = subprocess.run([sys.executable, "-c", _FRESH, str(args.samples), str(args.horizon)],
                             capture_output=True, text=True, env=env, check=True)
        print(f"fresh process, interpreter start to first RMCMPC step (warm cache): "
              f"{float(out.stdout.strip().splitlines()[-1]):.2f} s")
    print(f"load average at end {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
