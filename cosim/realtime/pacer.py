"""An absolute wall-clock schedule of communication steps."""

from __future__ import annotations

import time

#: The last part of a wait [s] is spent polling the clock rather than sleeping: a
#: sleep ends up to some tens of microseconds late, a poll at once.
SPIN_S = 2e-4


class Pacer:
    """Communication step i starts at ``origin + i * period`` (a :func:`time.perf_counter`
    time, a monotonic clock): each start is placed on the schedule, not after the
    previous step, so a late step does not delay the ones after it.

    ``period``: the wall time of one communication step [s] (its simulated length
    divided by the real-time factor).
    """

    def __init__(self, period: float) -> None:
        if not period > 0:
            raise ValueError(f"the pacing period must be positive, got {period!r} s")
        self.period = float(period)
        self.origin = time.perf_counter()

    def start(self) -> float:
        """Make now the start of communication step 0; returns it."""
        self.origin = time.perf_counter()
        return self.origin

    def due(self, i: int) -> float:
        """When communication step ``i`` is due (a perf_counter time [s])."""
        return self.origin + i * self.period

    def wait(self, i: int) -> float:
        """Wait until communication step ``i`` is due; returns its lateness [s] (>= 0):
        how long after its due time this returns."""
        due = self.due(i)
        ahead = due - time.perf_counter()
        if ahead > SPIN_S:
            time.sleep(ahead - SPIN_S)
        now = time.perf_counter()
        while now < due:
            now = time.perf_counter()
        return now - due
