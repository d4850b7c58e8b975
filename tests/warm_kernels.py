"""Compile (or load from numba's disk cache) the kernel specialisations that only a few
test modules use, in a process of its own, while the first test modules run: started by
``conftest.py`` for a large session, which waits for it before those modules
(:data:`NEEDS`). It does no checking; it only fills the on-disk cache, so the tests'
own calls load what it compiled instead of compiling it (20-50 s each on a cold cache).

Each line printed is the name of one specialisation now in the cache."""

from __future__ import annotations

import rmcmpc.vector_width  # noqa: F401  (first: it must run before numba is imported)

# isort: split

import sys

import numpy as np

SPECS = ("lagged9-float64", "lagged9-float32", "rigid6-float64", "rigid6-float32")
"""In this order: each model's float64 before its float32, so that this process never
adds a second entry to a cache index that another process may be writing at the same
time. rigid6-float64, which the first test modules compile themselves, comes after
lagged9's, when those modules have it in the cache (a load, here)."""

NEEDS = {"test_float32": SPECS[2:], "test_identify": SPECS, "test_kernel": SPECS,
         "test_mcmpc": SPECS}
"""Test module -> the specialisations it waits for (no other module uses lagged9 or
float32 rollouts)."""


def warm(spec: str) -> None:
    """One closed-loop step of each sampling controller on that model and precision: the
    rollout kernel (and, for lagged9, the prediction) with the argument types the
    controllers and tests/test_kernel.py use."""
    from rmcmpc.config import MCMPCConfig, RMCMPCConfig
    from rmcmpc.mcmpc import MCMPC
    from rmcmpc.rmcmpc import RMCMPC

    model, dtype = spec.split("-")
    x = np.array([0.3, -0.2, 0.1, 0.0, 0.0, 0.0] + [0.0] * 3 * (model == "lagged9"))
    for cls, cfg_cls in ((MCMPC, MCMPCConfig), (RMCMPC, RMCMPCConfig)):
        c = cls(cfg_cls(samples=16, horizon=4, elite=2, model=model, dtype=dtype))
        c.reset(x)
        c.step(0.0, x)


if __name__ == "__main__":
    for name in sys.argv[1:] or SPECS:
        warm(name)
        print(name, flush=True)
