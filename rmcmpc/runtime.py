"""The compiled kernel's threads in this process: how many, and on which layer.

numba fixes its threading layer at the first parallel launch of the process, and
the most threads at its start (``NUMBA_NUM_THREADS``); :func:`set_threads` chooses
how many of those the next launches use.
"""

from __future__ import annotations

import numba


def set_threads(n: int) -> int:
    """Use ``n`` kernel threads from now on (1 up to numba's maximum, ``NUMBA_NUM_THREADS``);
    returns the previous count. ValueError for a count outside that range."""
    most = numba.config.NUMBA_NUM_THREADS
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= most:
        raise ValueError(f"threads must be an integer from 1 to {most} (NUMBA_NUM_THREADS), "
                         f"got {n!r}")
    previous = numba.get_num_threads()
    numba.set_num_threads(n)
    return previous


def threading_info() -> dict[str, object]:
    """``{"thread_layer": ..., "threads": ...}``: numba's layer (``"not started"`` before
    the first parallel launch) and the thread count of the next launch."""
    try:
        layer = numba.threading_layer()
    except ValueError:
        layer = "not started"
    return {"thread_layer": layer, "threads": numba.get_num_threads()}
