"""What the benchmarks share: the CPU model and the load they print beside
their figures, and the sizes every step-time benchmark takes.

The benchmarks are scripts run from anywhere (``python benchmarks/X.py``), so
Python puts this folder on the path and ``from machine import cpu_model`` works.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path


def _cpuinfo(field: str) -> str | None:
    """The first value of ``field`` in /proc/cpuinfo (None where there is none)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith(field):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def cpu_model() -> str:
    """The CPU model name from /proc/cpuinfo ("unknown CPU" where there is none)."""
    return _cpuinfo("model name") or "unknown CPU"


def fp_units() -> str:
    """``"shared"`` where adds issue to the FMA units (Intel), ``"split"`` where two
    further pipes take them (AMD Zen: FMA and multiply on FP0/FP1, add on FP2/FP3)."""
    return "split" if _cpuinfo("vendor_id") == "AuthenticAMD" else "shared"


def loadavg() -> str:
    """The 1, 5, 15 min load averages as text."""
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def sampling_parser(description: str, steps: int, warmup: int) -> argparse.ArgumentParser:
    """A parser with the options of a sampling controller's step-time benchmark:
    ``--threads`` (2), ``--samples`` P (500), ``--horizon`` H (100), and the control
    steps ``--steps`` timed after ``--warmup`` untimed ones (the defaults given)."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--samples", type=int, default=500)
    ap.add_argument("--horizon", type=int, default=100)
    ap.add_argument("--steps", type=int, default=steps)
    ap.add_argument("--warmup", type=int, default=warmup)
    return ap
