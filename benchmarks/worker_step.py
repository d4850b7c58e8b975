"""A control step in a plain process against the same step in a Dask worker.

Usage::

    python benchmarks/worker_step.py [--controller rmcmpc] [--rounds 3] [--steps 150]
                                     [--warmup 20] [--samples 500] [--horizon 100]

``cosim table`` and ``cosim campaign`` run each closed loop as a task in a Dask worker
(:func:`cosim.campaign.executor.local_cluster`: one process per core, one kernel thread), whose
event loop thread shares the process with the controller. This measures the median wall
time of a ``paper-fit``-sized step (I = 3, float64, the rigid6 model in the loop, 1 kernel
thread) in a plain process (spawned, no other threads) and in a worker of such a cluster,
``--rounds`` times alternating, and prints the medians, their ratio and the CPU model.
The kernel released the GIL only inside its parallel loop before it was compiled
``nogil``; then a step in a worker took 25 % longer than in a plain process.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")  # as in the cluster's workers

import rmcmpc.vector_width  # noqa: F401,E402  (before numba: 512-bit vectors on AVX-512)

# isort: split
import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from machine import cpu_model, loadavg, sampling_parser  # noqa: E402


def median_step_ms(controller: str, samples: int, horizon: int, steps: int,
                   warmup: int) -> float:
    """Median wall time [ms] of a step (I = 3, float64, 1 thread) in the calling process."""
    sys.path.insert(0, str(HERE))  # a Dask worker did not run this module's top level
    from roofline import step_times

    return 1e3 * float(np.median(step_times(controller, "float64", 3, samples, horizon, 1,
                                            steps, warmup)))


def main(argv: list[str] | None = None) -> int:
    ap = sampling_parser(__doc__.splitlines()[0], steps=150, warmup=20)
    ap.add_argument("--controller", choices=("rmcmpc", "mcmpc"), default="rmcmpc")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args(argv)
    from dask.distributed import Client

    from cosim.campaign.executor import local_cluster

    cpu = cpu_model()
    print(f"CPU: {cpu}; load average {loadavg()}")
    job = (args.controller, args.samples, args.horizon, args.steps, args.warmup)
    plain, worker = [], []
    cluster = local_cluster(1, 1)
    spawn = multiprocessing.get_context("spawn")
    try:
        with Client(cluster) as client, ProcessPoolExecutor(1, mp_context=spawn) as pool:
            for r in range(args.rounds):
                t = time.perf_counter()
                plain.append(pool.submit(median_step_ms, *job).result())
                worker.append(client.submit(median_step_ms, *job, pure=False).result())
                print(f"[{cpu}] round {r + 1}: {args.controller} step median {plain[-1]:.2f} "
                      f"ms in a plain process, {worker[-1]:.2f} ms in a Dask worker "
                      f"({time.perf_counter() - t:.0f} s)")
    finally:
        cluster.close()
    a, b = float(np.median(plain)), float(np.median(worker))
    print(f"[{cpu}] {args.controller} P={args.samples} H={args.horizon} I=3 float64, 1 thread, "
          f"median of {args.rounds} rounds: {a:.2f} ms in a plain process, {b:.2f} ms in a "
          f"Dask worker, ratio {b / a:.2f}; load average {loadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
