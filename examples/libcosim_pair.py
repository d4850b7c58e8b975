"""Our plant FMU and an exported controller FMU under an independent master (libcosim).

    python examples/libcosim_pair.py --controller lqr --condition 2 --duration 2
    python examples/libcosim_pair.py --controller-fmu fmus/RMCMPC.fmu --condition 2 --seed 3

Exports the controller (or takes ``--controller-fmu``), connects it to the
plant FMU in libcosim with ``connect_real_variables`` (the condition's
initial state and disturbance are start values of the plant's parameters and
inputs), runs it, writes and runs the same pair as an SSP package, and
compares both with our master (``cosim run``) for the same controller, seed
and condition. libcosim exchanges values after every step (Jacobi), so the
controller's command reaches the plant one step later than in ``cosim run``;
the comparison runs our master with that one step of delay
(:class:`cosim.fmi.system.OneStepDelay`) and also shows the plain difference.
Needs the test extra (libcosimpy, pythonfmu): pip install -e ".[test]".
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from cosim.controllers import make_controller
from cosim.fmi.export import MODEL_NAMES, export_controller
from cosim.fmi.system import OneStepDelay, export_system, run_libcosim, run_ssp, system_pair
from cosim.master import run_closed_loop
from cosim.plant.fmu import FmuPlant
from cosim.scenario import condition
from plant_fmu.build import ensure_fmu


def main() -> None:
    """Run the pair in libcosim and print how it compares with our master."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", choices=tuple(MODEL_NAMES), default="lqr")
    ap.add_argument("--controller-fmu", type=Path, default=None,
                    help="an FMU from cosim export-controller (default: export --controller)")
    ap.add_argument("--condition", type=int, choices=(1, 2), default=2)
    ap.add_argument("--duration", type=float, default=2.0, help="simulated time [s]")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--samples", type=int, default=None, help="samples P (sampling controllers)")
    ap.add_argument("--horizon", type=int, default=None, help="horizon H (sampling controllers)")
    args = ap.parse_args()
    sampling = args.controller in ("rmcmpc", "mcmpc")
    options = {"samples": args.samples, "horizon": args.horizon} if sampling else {}
    work = Path(tempfile.mkdtemp(prefix="libcosim_pair_"))
    fmu = args.controller_fmu or export_controller(args.controller, work, seed=args.seed,
                                                   options=options)
    name = next((k for k, v in MODEL_NAMES.items() if v == fmu.stem), args.controller)
    plant = ensure_fmu()
    cond = condition(args.condition)

    pair = system_pair(plant, fmu, cond, seed=args.seed if sampling else None)
    lib = run_libcosim(pair, args.duration)
    ssp = run_ssp(export_system(pair, work / "pair.ssp"), args.duration)
    native = make_controller(name, seed=args.seed, **{k: v for k, v in options.items() if v})
    delayed = run_closed_loop(FmuPlant(plant), OneStepDelay(native), cond, duration=args.duration)
    native = make_controller(name, seed=args.seed, **{k: v for k, v in options.items() if v})
    plain = run_closed_loop(FmuPlant(plant), native, cond, duration=args.duration)

    def gap(a: np.ndarray, b: np.ndarray) -> float:
        return float(np.max(np.abs(a[:, :3] - b[:, :3])))

    print(f"{fmu.name} and {plant.name} on {cond.name}, {args.duration:g} s, "
          f"{len(lib.t) - 1} steps of {pair.dt} s")
    print(f"final angles in libcosim [rad]: {lib.outputs[-1, :3]}")
    print(f"max |angle difference| [rad], libcosim vs cosim with one step of delay: "
          f"{gap(lib.outputs, delayed.outputs):.3g}")
    print(f"                              SSP package vs cosim with one step of delay: "
          f"{gap(ssp.outputs, delayed.outputs):.3g}")
    print(f"                              libcosim vs cosim run (no delay):            "
          f"{gap(lib.outputs, plain.outputs):.3g}")
    print(f"SSP package: {work / 'pair.ssp'}")


if __name__ == "__main__":
    main()
