"""What a result made under a deadline depends on: the CPU and the kernel's threads."""

from __future__ import annotations

import platform
from pathlib import Path


def cpu_model() -> str:
    """The CPU model name (from /proc/cpuinfo where there is one)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def machine_record() -> dict[str, object]:
    """The CPU model and the compiled kernel's threading layer and thread count."""
    from rmcmpc.runtime import threading_info

    return {"cpu": cpu_model(), **threading_info()}
