"""Real time: the paced master's schedule and what a run under a deadline records.

* :class:`~cosim.realtime.pacer.Pacer`: an absolute wall-clock schedule of
  communication steps (``cosim run --realtime [--rtf F]``), so no drift accumulates;
* :mod:`~cosim.realtime.record`: the per-step columns of a run under a deadline
  (compute time, samples, iterations, deadline met, lateness), the ``realtime``
  object of ``run.json`` and the one-line summary ``cosim run`` prints;
* :mod:`~cosim.realtime.machine`: the CPU model and the kernel's thread layer and
  count, recorded beside results that depend on the machine.
"""

#: Kernel threads of a timed ``cosim run`` unless ``--threads`` says otherwise: one
#: thread keeps its pace next to another CPU-bound process, where a two-thread launch
#: waits for a partner thread the scheduler has put aside (docs/realtime.md).
REALTIME_THREADS = 1


def set_kernel_threads(threads: int | None, timed: bool) -> None:
    """Set this process's compiled-kernel threads: ``threads``, or by default
    :data:`REALTIME_THREADS` for a timed run (a deadline or pacing); numba's own count
    stays when neither is given. ValueError for a count the kernel cannot take."""
    if threads is None and not timed:
        return
    from rmcmpc.runtime import set_threads

    set_threads(REALTIME_THREADS if threads is None else threads)
