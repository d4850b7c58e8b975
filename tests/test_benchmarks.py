"""The benchmarks' own parts that read the kernel: they keep up with its signatures (the
timings themselves are the benchmarks' job, never a test's)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def test_roofline_counts_the_fast_path_operations_in_its_assembly() -> None:
    """roofline.py compiles one horizon step of the rigid6 fast path alone and counts its
    vector operations per sample-step: RK4 of the rigid model is hundreds of them, most
    FMAs and multiplies."""
    sys.path.insert(0, str(BENCHMARKS))
    try:
        import roofline
    finally:
        sys.path.remove(str(BENCHMARKS))
    ops = roofline.count_ops("float64")
    assert ops["vector_bits"] in (256, 512)
    assert 200 < ops["ops"] < 1000, ops
    assert ops["fmas"] > 50 and ops["muls"] > 50, ops
    assert ops["flops"] == pytest.approx(ops["ops"] + ops["fmas"])
    assert roofline.bound_ops(ops, "split") <= ops["ops"]
