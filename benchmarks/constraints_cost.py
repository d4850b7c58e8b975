"""Cost of the constraints in the compiled kernel: one sampling pass with bounds on and off.

Usage::

    python benchmarks/constraints_cost.py [--samples 500] [--horizon 100] [--passes 40]
                                          [--threads 1]

For each prediction model (float64) it times passes of
:func:`rmcmpc.kernel.rollout_costs` of P samples and H steps, alternating a pass
without constraints (:data:`rmcmpc.kernel.NO_BOUNDS`) and a pass with an input box
of +-0.005 N m (half the samples' sigma of 0.01 N m, so most inputs are clipped),
angle_max = 0.5 rad (the start's 40 deg is beyond it: the penalty is active),
rate_max = 5 rad/s and the default penalty, from the same state and noise. Both
use the same compiled code (the bounds are arrays, not compiled constants), so the
difference is what clipping and the penalty cost per pass. It prints the median
wall time per pass of each, their ratio, the CPU model and the load. Run under a
kernel without bounds (an older checkout on PYTHONPATH) it times the pass without
constraints only, for a comparison with the kernel before them.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from machine import cpu_model, loadavg  # (this folder is on the path)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=500)
    ap.add_argument("--horizon", type=int, default=100)
    ap.add_argument("--passes", type=int, default=40, help="timed passes of each kind")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args(argv)

    import rmcmpc.vector_width  # noqa: F401  (before numba: 512-bit vectors on AVX-512)

    # isort: split
    import numba

    from rmcmpc import kernel
    from rmcmpc.config import RMCMPCConfig
    from rmcmpc.sampling import derive_key, pair_count

    numba.set_num_threads(args.threads)
    has_bounds = hasattr(kernel, "Bounds")
    P, H = args.samples, args.horizon
    print(f"CPU: {cpu_model()}; load {loadavg()}; numba threads {args.threads}; P = {P}, "
          f"H = {H}; {args.passes} passes of each kind, alternating")
    for model in ("rigid6", "lagged9"):
        cfg = RMCMPCConfig(samples=P, horizon=H, model=model, sigma=0.01)
        rng = np.random.default_rng(0)
        x9 = np.zeros(kernel.NX)
        x9[:6] = [*np.radians([40.0, -30.0, 20.0]), 0.3, -0.2, 0.1]
        mean = 0.01 * rng.standard_normal((H, 3))
        p = cfg.params
        params = np.array([p.J_xx, p.J_yy, p.J_zz, p.T_a])
        buf, nbuf, costs = kernel.buffers(P, H)
        args_ = (np.int64(kernel.MODEL_CODES[model]), x9, mean, np.zeros((H, 3)),
                 np.zeros((H, 6)), 1.0, cfg.array("Q_n"), cfg.array("R_n"), cfg.sigma,
                 np.int64(0), 0.0, derive_key(1, 0, 0, 0), np.int64(pair_count(0, H)), params,
                 cfg.dt, buf, nbuf, costs)
        kinds: dict[str, dict] = {"off": {}}
        if has_bounds:
            from rmcmpc.config import DEFAULT_PENALTY

            on = kernel.Bounds(np.full(3, -0.005), np.full(3, 0.005),
                               np.array([0.5, 0.5, np.inf, 5.0, 5.0, 5.0]), DEFAULT_PENALTY)
            kinds = {"off": {"bounds": kernel.NO_BOUNDS}, "on": {"bounds": on}}
        times: dict[str, list[float]] = {k: [] for k in kinds}
        for kw in kinds.values():  # compile or load, and warm up
            for _ in range(3):
                kernel.rollout_costs(*args_, **kw)
        for _ in range(args.passes):
            for name, kw in kinds.items():
                t = time.perf_counter()
                kernel.rollout_costs(*args_, **kw)
                times[name].append(time.perf_counter() - t)
        med = {k: float(np.median(v)) * 1e3 for k, v in times.items()}
        line = f"{model}: median pass off {med['off']:.3f} ms"
        if "on" in med:
            line += (f", on {med['on']:.3f} ms, on / off = {med['on'] / med['off']:.3f} "
                     f"({100 * (med['on'] / med['off'] - 1):+.1f} %)")
        else:
            line += " (kernel without bounds)"
        print(line, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
