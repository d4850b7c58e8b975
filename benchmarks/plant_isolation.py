"""Per-step cost of plant isolation: the plant FMU in a worker process against in-process.

Runs the project's plant FMU for N steps with a cheap PD controller
(benchmarks/master_overhead.py), alternately in-process (cosim.plant.fmu.FmuPlant)
and isolated (cosim.plant.isolation.IsolatedPlant: one pipe round trip per
step), in one invocation, and prints the plant's per-step wall time (write,
doStep, read, and for the isolated plant the round trip) of each, the
difference and the CPU model. With ``--hang S``, it also times ``cosim run``
against the hostile test plant (tests/third_party/hostile_plant.py, built
with pythonfmu) sleeping in a step: wall time from the start of the bad step
to the exit of ``cosim`` with ``--step-timeout S`` (result and figure written).

    python benchmarks/plant_isolation.py [--steps 15000] [--repeats 3] [--hang 1]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from machine import cpu_model  # noqa: E402  (this folder is on the path)
from master_overhead import CheapPD

from cosim.master import run_closed_loop
from cosim.plant.fmu import FmuPlant
from cosim.plant.isolation import IsolatedPlant
from cosim.scenario import condition
from plant_fmu.build import ensure_fmu


def hang_to_exit(step_timeout: float) -> tuple[float, int]:
    """(seconds from the start of a hanging step to the exit of ``cosim run``, exit status)."""
    root = Path(__file__).resolve().parents[1]
    sys.path.insert(0, str(root / "tests"))
    from third_party.fmus import MAPS, build_plant

    with tempfile.TemporaryDirectory() as tmp:
        fmu = build_plant("hostile", Path(tmp))
        pm = Path(tmp) / "sleep.toml"
        pm.write_text(MAPS["hostile"].read_text() + "\n[start]\nmode = 2\nfail_at = 0.02\n")
        marker = Path(tmp) / "marker"
        proc = subprocess.Popen(
            [sys.executable, "-m", "cosim.cli", "run", "--controller", "lqr", "--condition", "5",
             "--duration", "0.1", "--plant", str(fmu), "--plant-map", str(pm),
             "--step-timeout", str(step_timeout), "--out", str(Path(tmp) / "run")],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            env=dict(os.environ, HOSTILE_PLANT_MARKER=str(marker)))
        code = proc.wait()
        ended = time.time()
        return ended - marker.stat().st_mtime, code


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=15000)
    ap.add_argument("--condition", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--hang", type=float, default=None, metavar="S",
                    help="also time hang -> exit of cosim run with --step-timeout S")
    args = ap.parse_args()
    fmu = ensure_fmu()
    best: dict[str, dict[str, float]] = {}
    for _ in range(args.repeats):  # alternate, so that both see the same machine load
        for kind, make in (("inprocess", FmuPlant), ("isolated", IsolatedPlant)):
            r = run_closed_loop(make(fmu), CheapPD(), condition(args.condition),
                                duration=args.steps * 0.002)
            assert r.complete, r.error
            if kind not in best or r.timing["plant"] < best[kind]["plant"]:
                best[kind] = r.timing
    n = args.steps
    print(f"CPU: {cpu_model()}")
    print(f"{n} steps of condition {args.condition}, best of {args.repeats} each, one run:")
    for kind in ("inprocess", "isolated"):
        t = best[kind]
        print(f"  {kind:10s} plant {t['plant'] * 1e6:8.2f} us/step, whole loop "
              f"{t['loop_total_s'] / n * 1e6:8.2f} us/step")
    extra = best["isolated"]["plant"] - best["inprocess"]["plant"]
    print(f"  isolation costs {extra * 1e6:.2f} us/step "
          f"({extra / 0.002 * 100:.2f} % of a 2 ms control period)")
    if args.hang is not None:
        wall, code = hang_to_exit(args.hang)
        print(f"hang -> exit of cosim run with --step-timeout {args.hang:g}: {wall:.2f} s "
              f"(exit status {code})")


if __name__ == "__main__":
    main()
