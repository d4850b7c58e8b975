"""The sampling noise structures have the statistics they claim, within sampling error.

Claims (rmcmpc.sampling, docs/controller-file.md "Sampling variants"), per sample p, horizon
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
from rmcmpc.mcmpc import MCMPC
from rmcmpc.phase import PHASE_NOMINAL, PHASE_SLIDING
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


_LAG1 = {"iid": 0.0, "held": 1.0, "ar1": 0.7}


@pytest.mark.parametrize("kind", ["iid", "held", "ar1"])
@pytest.mark.parametrize("cls", [MCMPC, RMCMPC])
def test_controllers_draw_the_configured_structure_fresh_per_step_iteration_phase(
    cls: type[MCMPC], kind: str,
) -> None:
    n, h = 4000, 6
    cfg_cls = MCMPCConfig if cls is MCMPC else RMCMPCConfig
    c = cls(cfg_cls(samples=n, horizon=h, elite=4, iterations=2, noise=kind, ar_coeff=0.7,
                    seed=9))
    phases = [PHASE_NOMINAL] if cls is MCMPC else [PHASE_NOMINAL, PHASE_SLIDING]
    for phase in phases:
        e = c.noise(3, 1, phase)
        assert e.shape == (n, h, 3)
        assert np.max(np.abs(e.var(axis=0) - 1.0)) < 5 * np.sqrt(2.0 / n)  # unit variance
        if kind == "held":  # one draw per sample and axis, constant over the horizon
            np.testing.assert_array_equal(e, np.repeat(e[:, :1], h, axis=1))
        else:  # lag-1 correlation 0 (iid) or the configured coefficient (ar1)
            r = np.corrcoef(e[:, :-1].ravel(), e[:, 1:].ravel())[0, 1]
            assert abs(r - _LAG1[kind]) < 5 * (1.0 - _LAG1[kind] ** 2) / np.sqrt(n * (h - 1) * 3)
        others = [c.noise(3, 0, phase), c.noise(4, 1, phase), c.noise(3, 1, 1 - phase)]
        for o in others:  # another iteration, control step or phase: an independent draw
            assert abs(np.corrcoef(e.ravel(), o.ravel())[0, 1]) < 5.0 / np.sqrt(e.size / h)
