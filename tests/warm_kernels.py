"""Compile (or load from numba's disk cache) the kernel specialisations the tests use, in a
process of its own, while the tests that need none run: started once per session by
``conftest.py`` with the specialisations that session's tests use (:func:`needs`), which
wait for them. It does no checking; it only fills the on-disk cache, so the tests'
own calls, in every xdist worker and child process, load what it compiled instead of
compiling it (20-50 s each on a cold cache).

Each line printed is the name of one specialisation now in the cache; the last, "end"."""

from __future__ import annotations

import rmcmpc.vector_width  # noqa: F401  (first: it must run before numba is imported)

# isort: split

import sys

import numpy as np

SPECS = ("rigid6-float64", "rigid6-float32", "lagged9-float64", "lagged9-float32")
"""In this order: rigid6-float64 first, which most modules use, then by the tests that
need each; each model's float64 before its float32."""

USERS = frozenset({"test_api", "test_campaign", "test_cli", "test_fly", "test_fmi_both_ways",
                   "test_master", "test_plant_map_master", "test_realtime", "test_rmcmpc"})
"""The test modules that run a sampling controller on rigid6-float64 only (in the test
process or in a child): they wait for it. A test that runs one and is in neither
:data:`USERS` nor :data:`NEEDS` still passes: it compiles what it uses itself."""

FLOAT32 = (SPECS[0], SPECS[1])
"""rigid6 in both precisions: float32 tests, and timed runs ([sampling] dtype auto)."""

NEEDS = {
    "test_mcmpc": (SPECS[0], SPECS[2]),
    "test_float32": FLOAT32,
    "test_fly::test_a_flight_under_a_deadline_reports_its_misses": FLOAT32,
    "test_realtime::test_a_timed_run_records_every_step": FLOAT32,
    "test_kernel": SPECS[:1],
    "test_benchmarks": SPECS[:1],  # roofline's probe reuses the fast path's compiled helpers
    "test_kernel::test_float32_pass_leaves_ieee_denormals_to_every_thread": FLOAT32,
    "test_kernel::test_kernel_costs_equal_numpy_rollouts_fast_and_fallback": SPECS,
    "test_kernel::test_kernel_costs_with_bounds_equal_numpy_rollouts_of_clipped_inputs": SPECS,
}
"""The other modules and tests (``module::function``) that use the kernel -> the
specialisations they wait for (a test's own entry before its module's)."""


def needs(nodeid: str) -> set[str]:
    """The specialisations that this test (a pytest node id) waits for."""
    module = nodeid.split("::")[0].rsplit("/", 1)[-1].removesuffix(".py")
    function = nodeid.split("::")[-1].split("[")[0]
    found = NEEDS.get(f"{module}::{function}", NEEDS.get(module))
    if found is None:
        found = SPECS[:1] if module in USERS else ()
    return set(found)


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
    try:
        for name in sys.argv[1:] or SPECS:
            warm(name)
            print(name, flush=True)
    finally:
        print("end", flush=True)
