"""Full vector width for the compiled kernels on AVX-512 CPUs (imported before numba).

LLVM's tuning for many Intel cores with AVX-512 (Ice Lake, Rocket Lake, Sapphire
Rapids, ...) prefers 256-bit vectors, which halves the width of the kernel's loops
there (slower sampling passes: see docs/performance.md, "Vector width"). numba reads
its CPU features once, when it is imported, from ``NUMBA_CPU_FEATURES``; so this
module, imported by :mod:`rmcmpc.sampling` and :mod:`rmcmpc.kernel` before they
import numba, sets that variable to the host's features plus
:data:`FEATURE` when the host has AVX-512 and neither the variable is set nor numba
imported yet. Child processes inherit it. The results do not depend on the width
(every operation is per sample); only the speed does. A program that imported numba
before rmcmpc keeps LLVM's choice.
"""

from __future__ import annotations

import os
import sys

FEATURE = "-prefer-256-bit"
"""LLVM subtarget feature appended to the host's features."""


def select() -> bool:
    """Set ``NUMBA_CPU_FEATURES`` as described above; True if this call set it."""
    if "NUMBA_CPU_FEATURES" in os.environ or "numba" in sys.modules:
        return False
    import llvmlite.binding as ll

    try:
        features = ll.get_host_cpu_features()
    except RuntimeError:  # LLVM cannot tell on this host
        return False
    if not features.get("avx512f"):
        return False
    os.environ["NUMBA_CPU_FEATURES"] = f"{features.flatten()},{FEATURE}"
    return True


select()
