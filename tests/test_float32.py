"""float32 rollouts (``dtype = "float32"``) control like float64: a reduced closed-loop check.

The full check (conditions 1 and 2, 10 s, 5 seeds, P = 500, H = 100) is
``benchmarks/float32_control.py``; its result is on the performance page (docs/performance.md).
"""

from __future__ import annotations

import numpy as np
import pytest

from cosim.master import run_closed_loop
from cosim.plant.fmu import FmuPlant
from cosim.scenario import condition
from rmcmpc.config import ConfigError, MCMPCConfig, RMCMPCConfig
from rmcmpc.mcmpc import MCMPC
from rmcmpc.rmcmpc import RMCMPC


def test_dtype_is_validated() -> None:
    assert MCMPCConfig(dtype="float32").dtype == "float32"
    with pytest.raises(ConfigError, match="dtype"):
        MCMPCConfig(dtype="float16")


@pytest.mark.parametrize(("cls", "cfg_cls"), [(MCMPC, MCMPCConfig), (RMCMPC, RMCMPCConfig)])
def test_float32_closed_loop_indices_agree_with_float64(quadrotor_fmu, cls, cfg_cls) -> None:
    """Condition 2 (constant disturbance) from (40, -30, 20) deg, 0.3 s: the ISE and IAE of
    each angle within 5 % of float64's, and the commands differ (float32 did run)."""
    runs = {}
    for dtype in ("float64", "float32"):
        cfg = cfg_cls(samples=64, horizon=25, elite=8, sigma=0.01, iterations=2, seed=4,
                      dtype=dtype)
        r = run_closed_loop(FmuPlant(quadrotor_fmu), cls(cfg), condition(2), duration=0.3)
        assert r.complete and r.error is None
        runs[dtype] = r
    a, b = runs["float64"].indices(), runs["float32"].indices()
    np.testing.assert_allclose(b.ise, a.ise, rtol=0.05)
    np.testing.assert_allclose(b.iae, a.iae, rtol=0.05)
    assert not np.array_equal(runs["float64"].command, runs["float32"].command)
