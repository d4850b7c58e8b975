"""What every benchmark prints beside its figures: the CPU model and the load.

The benchmarks are scripts run from anywhere (``python benchmarks/X.py``), so
Python puts this folder on the path and ``from machine import cpu_model`` works.
"""

from __future__ import annotations

import os
from pathlib import Path


def cpu_model() -> str:
    """The CPU model name from /proc/cpuinfo ("unknown CPU" where there is none)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"


def loadavg() -> str:
    """The 1, 5, 15 min load averages as text."""
    return " ".join(f"{v:.2f}" for v in os.getloadavg())
