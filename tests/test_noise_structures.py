"""The sampling noise structures have the statistics they claim, within sampling error.

Claims (rmcmpc.sampling, README "Sampling variants"), per sample p, horizon
step i and axis a, unit variance (the controller multiplies by sigma):

* iid:  E e = 0, Var e = 1, corr(e_i, e_j) = 0 for i != j;
* held: E e = 0, Var e = 1, corr(e_i, e_j) = 1 (one draw held over the horizon);
* ar1:  E e = 0, Var e = 1 at every step (the same stationary variance),
        corr(e_i, e_j) = a^|i - j|;
and for all three: axes and samples independent, and a fresh draw for every
control step, sampling iteration and phase. Tolerances are about 5 standard
errors of each estimate (seeded, so the outcome is reproducible).
"""

from __future__ import annotations

import numpy as np
import pytest

from rmcmpc.config import MCMPCConfig, RMCMPCConfig
from rmcmpc.mcmpc import MCMPC, PHASE_NOMINAL, PHASE_SLIDING
from rmcmpc.rmcmpc import RMCMPC
from rmcmpc.sampling import derive_key, noise

P, H = 20_000, 8
CASES = [("iid", 0.0), ("held", 0.0), ("ar1", 0.8), ("ar1", -0.6)]


def _claimed_correlation(kind: str, a: float) -> np.ndarray:
    lag = np.abs(np.subtract.outer(np.arange(H), np.arange(H)))
    if kind == "iid":
        return np.eye(H)
    if kind == "held":
        return np.ones((H, H))
    return a ** lag.astype(float)


@pytest.mark.parametrize(("kind", "a"), CASES)
def test_mean_variance_and_correlation_over_the_horizon(kind: str, a: float) -> None:
    e = noise(derive_key(21, 4, 0, 0), P, H, kind, a)
    assert e.shape == (P, H, 3)
    se_mean, se_var = 1.0 / np.sqrt(P), np.sqrt(2.0 / P)
    assert np.max(np.abs(e.mean(axis=0))) < 5 * se_mean  # every step and axis
    assert np.max(np.abs(e.var(axis=0) - 1.0)) < 5 * se_var  # same variance at every step
    pooled = e.transpose(0, 2, 1).reshape(3 * P, H)  # rows: (sample, axis), columns: step i
    corr = np.corrcoef(pooled, rowvar=False)
    claimed = _claimed_correlation(kind, a)
    se_corr = (1.0 - claimed**2) / np.sqrt(3 * P)
    np.testing.assert_array_less(np.abs(corr - claimed), 5 * se_corr + 1e-12)


@pytest.mark.parametrize(("kind", "a"), CASES)
def test_axes_and_samples_are_independent(kind: str, a: float) -> None:
    e = noise(derive_key(22, 0, 0, 0), P, H, kind, a)
    tol = 5.0 / np.sqrt(P)
    for x, y in [(0, 1), (0, 2), (1, 2)]:
        for i, j in [(0, 0), (H - 1, H - 1), (0, 3)]:
            assert abs(np.corrcoef(e[:, i, x], e[:, j, y])[0, 1]) < tol
    for i in (0, H - 1):
        assert abs(np.corrcoef(e[1:, i, 0], e[:-1, i, 0])[0, 1]) < tol  # neighbouring samples


@pytest.mark.parametrize("kind", ["iid", "held", "ar1"])
def test_controllers_draw_the_configured_structure_fresh_per_step_iteration_phase(
    kind: str,
) -> None:
    cfg = RMCMPCConfig(samples=4000, horizon=6, elite=4, iterations=2, noise=kind, ar_coeff=0.7,
                       seed=9)
    c = RMCMPC(cfg)
    e = c.noise(3, 1, PHASE_SLIDING)
    np.testing.assert_array_equal(e, noise(derive_key(9, 3, 1, 1), 4000, 6, kind, 0.7))
    if kind == "held":
        np.testing.assert_array_equal(e, np.repeat(e[:, :1], 6, axis=1))
    others = [c.noise(3, 0, PHASE_SLIDING), c.noise(4, 1, PHASE_SLIDING),
              c.noise(3, 1, PHASE_NOMINAL)]
    for o in others:  # another iteration, control step or phase: an independent draw
        assert abs(np.corrcoef(e.ravel(), o.ravel())[0, 1]) < 5.0 / np.sqrt(e.size / 6)
    m = MCMPC(MCMPCConfig(samples=50, horizon=6, elite=4, noise=kind, ar_coeff=0.7, seed=9))
    np.testing.assert_array_equal(m.noise(3, 1), noise(derive_key(9, 3, 1, 0), 50, 6, kind, 0.7))
