"""Time from a fresh process to its first RMCMPC step: numba's cache empty, then warm.

    python benchmarks/cold_start.py [--dtypes float64,float32] [--models rigid6]

In a temporary, empty ``NUMBA_CACHE_DIR`` it starts one child process per (model,
dtype), in the order given; each child imports the controllers, builds RMCMPC at the
defaults (``paper-fit``, P = 500, H = 100) with that model and dtype, resets it and takes
one step, and reports its wall time from start to the end of that step [s]. Each child
compiles what the ones before it left uncompiled, so the first child's time is a cold
compile of the default controller and the others' the extra cost of their dtype or model
on first use; their sum is a cold compile of all of them. One more child repeats the first
with the cache warm. Prints these with the CPU model, its clock (``fma_peak.c``'s
dependent multiply chain) and the load average: a compile's time moves with both.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

from machine import cpu_model, loadavg  # (this folder is on the path)
from roofline import fma_peak


def child(model: str, dtype: str) -> None:
    """One fresh process's start: imports, RMCMPC at the defaults, reset, one step."""
    t0 = time.perf_counter()
    import numpy as np

    from rmcmpc.config import RMCMPCConfig
    from rmcmpc.models import model_state_size
    from rmcmpc.rmcmpc import RMCMPC

    c = RMCMPC(RMCMPCConfig(model=model, dtype=dtype))
    x = np.zeros(model_state_size(model))
    x[:3] = np.radians([40.0, -30.0, 20.0])
    c.reset(x)
    c.step(0.0, x)
    print(f"{time.perf_counter() - t0:.2f}")


def timed_child(model: str, dtype: str, cache: str) -> float:
    """Wall time [s] a child reports for (model, dtype) with NUMBA_CACHE_DIR = cache."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    out = subprocess.run([sys.executable, __file__, "--child", model, dtype], env=env,
                         capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"cold_start: the child for {model} {dtype} failed:\n{out.stderr}")
    return float(out.stdout.split()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dtypes", default="float64,float32")
    ap.add_argument("--models", default="rigid6")
    ap.add_argument("--child", nargs=2, metavar=("MODEL", "DTYPE"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        child(*args.child)
        return 0
    cpu = cpu_model()
    clock = fma_peak(runs=1)["clock_ghz_start"]
    print(f"[{cpu}] clock {clock:.2f} GHz, load average {loadavg()}")
    combos = [(m, d) for m in args.models.split(",") for d in args.dtypes.split(",")]
    total = 0.0
    with tempfile.TemporaryDirectory() as cache:
        for model, dtype in combos:
            t = timed_child(model, dtype, cache)
            total += t
            what = "cold" if (model, dtype) == combos[0] else "on first use"
            print(f"[{cpu}] {model} {dtype}, {what}: {t:.1f} s to the first RMCMPC step")
        warm = timed_child(*combos[0], cache)
    print(f"[{cpu}] all {len(combos)} cold: {total:.1f} s; {' '.join(combos[0])} with the "
          f"cache warm: {warm:.1f} s; load average {loadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
