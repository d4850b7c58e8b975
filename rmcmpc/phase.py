"""One sampling phase of the paper's Table 1 (method.md sections 3-4), on the compiled kernel.

MCMPC is one phase (the nominal phase, Steps 0-5); RMCMPC is two, the nominal
phase and the sliding-mode phase (Steps 6-11), plus its nominal state. Per
control step a phase:

1. samples P input sequences around its mean, U^p = M + sigma e^p (Eqs. 18-19),
2. rolls each out and costs it (Eq. 23 and Eq. 24; Eqs. 27-29 for the
   sliding-mode phase), both in :func:`rmcmpc.kernel.rollout_costs`,
3. selects the P* elite, weights them and averages (Eqs. 25-26, 32), in
   :func:`rmcmpc.kernel.elite_update`,
4. iterates 1-3 I times, each pass around the previous pass's U*, and
5. shifts U* by one as the next step's mean (warm start, Eqs. 20-21; the mean
   is zero at k = 0, Eq. 22).

With input bounds (``u_min``, ``u_max``) every sample's applied input base + U^p
is clipped onto the box in the kernel before its rollout, and each pass's U* is
projected so that base + U* lies in the box (the sliding-mode phase's U_s* is
kept within the box shifted by U_n*); without bounds neither changes a bit.
State bounds enter the cost as the kernel's penalty (docs/constraints.md).

:mod:`rmcmpc.reference` computes the same in plain numpy, step by step.
"""

from __future__ import annotations

import math
import time

import numba
import numpy as np

from rmcmpc import kernel
from rmcmpc.anytime import MIN_PASS_BLOCKS, LaunchPlanner
from rmcmpc.config import MCMPCConfig
from rmcmpc.interface import ControllerError
from rmcmpc.sampling import derive_keys, noise_code, pair_count

#: The phase index in the noise keys (method.md section 8): 0 nominal, 1 sliding-mode.
PHASE_NOMINAL = 0
PHASE_SLIDING = 1


class SamplingPhase:
    """One phase's mean, cost weights and work arrays; ``optimise`` then ``shift`` per step.

    W (6, 6), R (3, 3): the state and input weights of the phase's cost (the
    nominal phase: Q_n, R_n; the sliding-mode phase: S_n^T Q_s S_n, R_s);
    wrap: wrap the angle errors to (-pi, pi] (nominal phase only); owner:
    the controller's name, for error messages.
    """

    def __init__(self, cfg: MCMPCConfig, phase: int, W: np.ndarray, R: np.ndarray, wrap: bool,
                 owner: str) -> None:
        H, P = cfg.horizon, cfg.samples
        self.cfg = cfg
        self.phase = phase
        self.label = "nominal" if phase == PHASE_NOMINAL else "sliding-mode"
        self.owner = owner
        self.model, self.params = kernel.model_constants(cfg.model, cfg.params)
        self.kind = np.int64(noise_code(cfg.noise))
        self.npair = np.int64(pair_count(self.kind, H))
        self.W = np.ascontiguousarray(W, dtype=np.float64)
        self.R = np.ascontiguousarray(R, dtype=np.float64)
        self.wrap = 1.0 if wrap else 0.0
        self.buf, self.nbuf, self.costs = kernel.buffers(P, H, cfg.dtype)
        self.U = np.empty((H, 3))  # U* of the last pass
        self.scratch = np.empty((H, 3))
        self.elite_idx = np.zeros(cfg.elite, dtype=np.int64)
        self.elite_cost = np.zeros(cfg.elite)
        self._elite = np.int64(cfg.elite)  # converted once, not per pass
        self._blocks = kernel.n_blocks(P)
        self._least = min(MIN_PASS_BLOCKS, self._blocks)  # the fewest blocks a pass takes
        self.planner = LaunchPlanner()  # the machine's launch times: kept across runs
        lo, hi = cfg.input_bounds()
        smax, pen = cfg.state_bounds()
        self.bounds = kernel.Bounds(lo, hi, smax, pen)
        self._clip = cfg.has_input_bounds
        self.reset()

    def reset(self) -> None:
        """Zero mean before the first step, M = 0 at k = 0 (Eq. 22)."""
        self.mean = np.zeros((self.cfg.horizon, 3))
        self.lam = np.nan
        self.n_used = 0
        self._clear_counts()

    def _clear_counts(self) -> None:
        #: Of the last step: samples evaluated over all passes, passes completed with
        #: all P samples, whether a pass was cut short or skipped, whether the
        #: previous plan was kept (fewer than P* samples in the first pass).
        self.samples_done = 0
        self.passes_done = 0
        self.passes_weighed = 0  # passes that moved the mean (at least P* samples)
        self.truncated = False
        self.fallback = False
        self.sampled_at = time.perf_counter()  # when the phase's sampling ended

    def optimise(self, x0: np.ndarray, base: np.ndarray, ref: np.ndarray, step: int,
                 until: float | None = None) -> np.ndarray:
        """U* (H, 3) [N m] of control step ``step``: I sampling passes from state x0 (9,).

        base (H, 3): the input added to every sample (zero for the nominal
        phase, U_n* for the sliding-mode phase, Eq. 29); ref (H, 6): what the
        predicted states are compared with (x_c, Eq. 24; the nominal
        prediction x_n, Eq. 28).

        until: a :func:`time.perf_counter` time [s] by which sampling stops, or
        None (every pass takes all P samples). Under it each pass is one launch of
        the blocks that :meth:`_pass_blocks` gives it (an equal share of what fits
        before ``until`` among the passes left, so all I iterations move the mean,
        as without a deadline, each on fewer samples: with one iteration the mean
        follows a disturbance too slowly, method.md section 9); its elite and
        weights come from the samples evaluated, and a pass with fewer than P*
        samples ends the sampling (the passes not yet begun are skipped) and changes
        nothing, so a first pass that short keeps the previous plan shifted one step
        (the mean).

        The loop is in Python, not in a cached compiled caller of the parallel
        kernel: numba's cache of such a caller, written by several processes
        compiling at once (a campaign's workers), can be inconsistent and crash
        (https://github.com/numba/numba/issues/4807).
        """
        probe = self.fallback  # the last step kept its plan: this one measures again
        self._clear_counts()
        with kernel.LAUNCH_LOCK:  # the workqueue layer is not re-entrant
            mean = self.mean.copy()
            self.U[:, :] = mean
            keys = derive_keys(self.cfg.seed, step, self.cfg.iterations, self.phase)
            for it, key in enumerate(keys):  # I sampling passes (method.md section 3)
                n = self._sample_roll_out_and_cost(x0, mean, base, ref, key, until,
                                                   len(keys) - it, probe and it == 0)
                if n < self.cfg.elite:  # too few to weigh: U* stays the mean
                    self.fallback = self.fallback or it == 0
                    break
                self._select_weight_and_average(mean, base, step, it, n)
                self.samples_done += n
                self.passes_done += n == self.cfg.samples
                self.passes_weighed += 1
                mean[:, :] = self.U  # the next pass samples around this pass's U*
            self.truncated = self.passes_done < self.cfg.iterations  # cut short or skipped
            self.sampled_at = time.perf_counter()
        return self.U.copy()

    def _pass_blocks(self, until: float, passes_left: int, done: int) -> int:
        """The blocks this pass should reach, ``done`` of them computed: what fits before
        ``until`` (whole rounds, :class:`rmcmpc.anytime.LaunchPlanner`) with ``done``,
        shared equally among the passes left, or among fewer where a share would be under
        :data:`~rmcmpc.anytime.MIN_PASS_BLOCKS`; at most all P; 0 when not even that
        minimum fits."""
        threads = numba.get_num_threads()
        least = self._least
        fit = done + self.planner.blocks(until, passes_left * self._blocks - done, threads,
                                         unknown=-(-least // threads))
        if fit < least:
            return 0
        share = fit // min(passes_left, fit // least)
        if share >= self._blocks:
            return self._blocks
        return max(share // threads * threads, least)  # whole rounds

    def _sample_roll_out_and_cost(self, x0: np.ndarray, mean: np.ndarray, base: np.ndarray,
                                  ref: np.ndarray, key: np.uint64, until: float | None,
                                  passes_left: int, probe: bool = False) -> int:
        """U^p = M + sigma e^p (Eqs. 18-19), rollouts (Eq. 23/29), costs J^p (Eq. 24/27);
        returns the number of samples evaluated: all P when ``until`` is None, else the
        blocks :meth:`_pass_blocks` gives this pass, in one launch (two while this
        machine's launch time is not known yet: a first of the fewest blocks, whose time
        sizes the second). ``probe``: take the fewest blocks even where the estimate says
        they do not fit, so that a fallback, which measures nothing, is never followed by
        another one for an estimate that one stall raised."""
        cfg = self.cfg
        if until is None:
            self._launch(x0, mean, base, ref, key, None)
            return cfg.samples
        known = not math.isnan(self.planner.round.estimate())
        done = 0
        for _ in range(1 if known else 2):
            end = self._pass_blocks(until, passes_left, done)
            if probe and done == 0 and time.perf_counter() < until:
                end = max(end, self._least)
            if end <= done:
                break
            self._launch(x0, mean, base, ref, key, (done, end))
            done = end
        return min(done * kernel.LANES, cfg.samples)

    def _launch(self, x0: np.ndarray, mean: np.ndarray, base: np.ndarray, ref: np.ndarray,
                key: np.uint64, blocks: tuple[int, int] | None) -> None:
        """One launch of the kernel over the sample blocks [first, end) (all when None);
        its time goes to the planner."""
        cfg = self.cfg
        t0 = time.perf_counter()
        kernel.rollout_costs(self.model, x0, mean, base, ref, self.wrap, self.W, self.R,
                             cfg.sigma, self.kind, cfg.ar_coeff, key, self.npair, self.params,
                             cfg.dt, self.buf, self.nbuf, self.costs, blocks=blocks,
                             bounds=self.bounds)
        if blocks is not None:
            self.planner.record(time.perf_counter() - t0, blocks[1] - blocks[0],
                                numba.get_num_threads())

    def _select_weight_and_average(self, mean: np.ndarray, base: np.ndarray, step: int,
                                   it: int, n: int) -> None:
        """Elite P*, lambda (Eq. 26), weights exp(-J/lambda), U* (Eq. 25; Eq. 32), from
        the first n samples; with input bounds, base + U* projected onto the box."""
        cfg = self.cfg
        lam, n_used = kernel.elite_update(
            self.costs, np.int64(n), self._elite, self.nbuf, self.kind, cfg.ar_coeff,
            cfg.sigma, mean, self.U, self.elite_idx, self.elite_cost, self.scratch)
        if n_used == 0:
            raise ControllerError(
                f"{self.owner}: all {n} {self.label} rollouts have non-finite costs at "
                f"step {step} (sampling iteration {it}); the predicted state left the "
                f"model's domain (|theta| -> 90 deg?)"
            )
        self.lam, self.n_used = float(lam), int(n_used)
        if self._clip:  # base + U* onto the box, as every sample's input was
            self.U[:, :] = project(base, self.U, self.bounds.lo, self.bounds.hi)

    def shift(self) -> None:
        """Warm start (Eqs. 20-21): the next mean is U* without its first row, last repeated."""
        self.mean = shift(self.U)

    def elite_costs(self) -> np.ndarray:
        """The last pass's elite costs, lowest first (a copy)."""
        return self.elite_cost[: self.n_used].copy()


def project(base: np.ndarray, U: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """U (H, 3) moved so that base + U lies in the box [lo, hi] (3,) [N m]:
    clip(base + U, lo, hi) - base (unchanged where base + U is inside)."""
    return np.minimum(np.maximum(base + U, lo), hi) - base


def shift(U: np.ndarray) -> np.ndarray:
    """Drop the first row of U (H, 3), repeat the last (Eqs. 20-21)."""
    out = np.empty_like(U)
    out[:-1] = U[1:]
    out[-1] = U[-1]
    return out
