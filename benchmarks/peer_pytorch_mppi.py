"""Step time of pytorch-mppi (the library a user would otherwise pick) against ours.

Usage (optional extra ``bench``: ``pip install torch==2.13.0 pytorch-mppi``;
the pinned torch is the CPU build)::

    python benchmarks/peer_pytorch_mppi.py [--threads 2] [--samples 500] [--horizon 100]

Both controllers run the same 6-state rigid-body model with RK4 (dt = 2 ms),
the same P and H, the same cost weights (Q_n, R_n of Table 2) and the same
sampling standard deviation, float64, on the same number of threads, in
the same process. Timed: pytorch-mppi's ``command()`` and our
``MCMPC.step()`` (one sampling pass each), medians after warm-up. Prints one
JSON line per controller and the ratio of their step times.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time

import numpy as np
from machine import cpu_model, sampling_parser  # (this folder is on the path)


def torch_rk4_dynamics(params, dt: float):
    """RK4 step of the rigid-body model (method.md section 2) on (K, 6) torch tensors."""
    import torch

    jx, jy, jz = params.J_xx, params.J_yy, params.J_zz

    def f(x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        phi, th = x[:, 0], x[:, 1]
        wx, wy, wz = x[:, 3], x[:, 4], x[:, 5]
        sp, cp = torch.sin(phi), torch.cos(phi)
        ct, tt = torch.cos(th), torch.tan(th)
        return torch.stack([
            wx + wy * sp * tt + wz * cp * tt,
            wy * cp - wz * sp,
            (wy * sp + wz * cp) / ct,
            ((jy - jz) * wy * wz + u[:, 0]) / jx,
            ((jz - jx) * wx * wz + u[:, 1]) / jy,
            ((jx - jy) * wx * wy + u[:, 2]) / jz,
        ], dim=1)

    def step(x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        k1 = f(x, u)
        k2 = f(x + 0.5 * dt * k1, u)
        k3 = f(x + 0.5 * dt * k2, u)
        k4 = f(x + dt * k3, u)
        return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    return step


def measure(threads: int, samples: int, horizon: int, steps: int, warmup: int,
            ) -> dict[str, float] | None:
    """Median step time [s] of pytorch-mppi and of our MCMPC (float64, one pass), same
    model, P, H, weights, sigma and threads, in this process; None without the extra."""
    import rmcmpc.vector_width  # noqa: F401  (before numba: 512-bit vectors on AVX-512)

    try:
        import torch
        from pytorch_mppi import MPPI
    except ImportError as exc:
        print(f"this benchmark needs the 'bench' extra (torch==2.13.0, pytorch-mppi): {exc}",
              file=sys.stderr)
        return None
    import numba

    from rmcmpc.config import MCMPCConfig
    from rmcmpc.mcmpc import MCMPC
    from rmcmpc.models import rk4_step, wrap_angle

    torch.set_num_threads(threads)
    numba.set_num_threads(threads)
    cfg = MCMPCConfig(samples=samples, horizon=horizon, seed=1)
    Q = torch.tensor(cfg.array("Q_n"), dtype=torch.float64)
    R = torch.tensor(cfg.array("R_n"), dtype=torch.float64)
    dyn = torch_rk4_dynamics(cfg.params, cfg.dt)

    def running_cost(x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        e = x.clone()
        e[:, :3] = torch.remainder(e[:, :3] + math.pi, 2 * math.pi) - math.pi
        return torch.einsum("ka,ab,kb->k", e, Q, e) + torch.einsum("ka,ab,kb->k", u, R, u)

    mppi = MPPI(dyn, running_cost, 6, cfg.sigma**2 * torch.eye(3, dtype=torch.float64),
                num_samples=samples, horizon=horizon, lambda_=1.0,
                device="cpu", u_init=torch.zeros(3, dtype=torch.float64))
    ours = MCMPC(cfg)
    x0 = np.zeros(6)
    x0[:3] = np.radians([40.0, -30.0, 20.0])
    results = {}
    for name in ("pytorch-mppi", "rmcmpc.MCMPC"):
        x = x0.copy()
        if name == "rmcmpc.MCMPC":
            ours.reset(x)
        times = []
        for k in range(warmup + steps):
            t = time.perf_counter()
            if name == "pytorch-mppi":
                u = mppi.command(torch.tensor(x, dtype=torch.float64)).numpy()
            else:
                u = ours.step(k * cfg.dt, x)
            dt_step = time.perf_counter() - t
            if k >= warmup:
                times.append(dt_step)
            x = rk4_step("rigid6", x, np.asarray(u, dtype=float), cfg.dt, cfg.params)
            x[:3] = wrap_angle(x[:3])
        results[name] = float(np.median(times))
    return results


def main(argv: list[str] | None = None) -> int:
    ap = sampling_parser(__doc__.splitlines()[0], steps=100, warmup=10)
    args = ap.parse_args(argv)
    print(f"CPU: {cpu_model()}; load average {os.getloadavg()}")
    results = measure(args.threads, args.samples, args.horizon, args.steps, args.warmup)
    if results is None:
        return 2
    for name, med in results.items():
        print(json.dumps({"controller": name, "model": "rigid6", "dtype": "float64",
                          "samples": args.samples, "horizon": args.horizon,
                          "threads": args.threads, "ms_per_step": round(med * 1e3, 4),
                          "rt_factor": round(0.002 / med, 3)}))
    ratio = results["pytorch-mppi"] / results["rmcmpc.MCMPC"]
    print(f"pytorch-mppi step time / ours: {ratio:.1f}x  (load average {os.getloadavg()})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
