"""fmpy's low-level calls around our plant FMU, shared by the FMU tests.

The FMU tests drive the built FMU through fmpy directly (not through
``cosim``), so that statuses and log messages can be checked call by call.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import zipfile
from collections.abc import Callable
from ctypes import byref
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    calloc,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    free,
)
from fmpy.logging import addLoggerProxy

FMI_ERROR = 3
"""fmi2Error and fmi3Error."""

Unzipped = tuple[str, object, dict[str, int]]
"""An extracted FMU: (folder, model description, name -> value reference)."""


def unzip(fmu: Path, folder: Path) -> Unzipped:
    """Extract ``fmu`` into ``folder``; (folder, model description, name -> value reference)."""
    md = read_model_description(str(fmu))
    return extract(str(fmu), str(folder)), md, {v.name: v.valueReference for v in md.modelVariables}


def fmi2_callbacks(logger: Callable[..., None]) -> fmi2CallbackFunctions:
    """FMI 2.0 callbacks: ``logger(env, instance, status, category, message)``
    (printf-style messages formatted by fmpy's proxy) and fmpy's calloc/free."""
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(callbacks))
    return callbacks


def expect_error(p: object, call: Callable[[], object], pattern: str) -> str:
    """Run ``call``; it must return Error and add a message matching ``pattern``
    to ``p.log``; returns that message."""
    log: list[str] = p.log  # type: ignore[attr-defined]
    n = len(log)
    with pytest.raises(FMICallException) as info:
        call()
    assert info.value.status == FMI_ERROR
    new = log[n:]
    matching = [m for m in new if re.search(pattern, m)]
    assert matching, f"no log message matches {pattern!r}; got {new}"
    return matching[0]


def assert_fmpy_validates(fmu: Path) -> None:
    """``fmpy.validation`` and ``fmpy validate`` find no problems in ``fmu``."""
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmu)) == []
    proc = subprocess.run([sys.executable, "-m", "fmpy.cli", "validate", str(fmu)],
                          capture_output=True, text=True, check=False)  # fmt: skip
    assert proc.returncode == 0 and "No problems found" in proc.stdout


def assert_fmpy_compile_rebuilds(
    fmu: Path, unzipped: Unzipped, driver: Callable[[Unzipped], object], platform: str,
    start: dict[str, float | int], tmp_path: Path,
) -> None:
    """fmpy's ``build_platform_binary`` rebuilds ``binaries/<platform>`` from the
    sources in ``fmu``; ``driver`` runs the rebuilt copy and the shipped one
    from ``start`` for 0.5 s and they agree to 1e-12."""
    if shutil.which("cmake") is None:
        pytest.skip("cmake is not installed (fmpy compile needs it)")
    from fmpy.build import build_platform_binary

    folder = tmp_path / "unzipped"
    zipfile.ZipFile(fmu).extractall(folder)
    shutil.rmtree(folder / "binaries")
    (tmp_path / "cmake").mkdir()
    build_platform_binary(folder.resolve(), build_dir=tmp_path / "cmake")
    assert (folder / "binaries" / platform / "Quadrotor.so").is_file()
    times = np.arange(0, 51) * 0.01
    results = []
    for where in (unzipped, (str(folder), *unzipped[1:])):
        p = driver(where)  # type: ignore[arg-type]
        p.start(start)  # type: ignore[attr-defined]
        results.append(p.run(times))  # type: ignore[attr-defined]
        p.close()  # type: ignore[attr-defined]
    np.testing.assert_allclose(results[1], results[0], rtol=0, atol=1e-12)
