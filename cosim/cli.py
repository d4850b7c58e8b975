"""The ``cosim`` command line: ``run``, ``table``, ``build-plant`` and ``inspect``.

Exit status: 0 success; 1 a run ended incomplete (plant or controller error,
files still written) or the plant could not be built; 2 bad arguments (one
line on stderr); 130 interrupted with Ctrl-C (what was recorded is written).
"""

from __future__ import annotations

import argparse
import math
import sys
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from cosim.controllers import controller_names
from cosim.scenario import CONDITION_NUMBERS, parse_condition_list

if TYPE_CHECKING:
    from cosim.results import RunRecord

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


class UsageError(Exception):
    """A bad argument found after parsing (exit status 2)."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(EXIT_USAGE)


# --------------------------------------------------------------------------- argument types


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return v


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return v


def _seed(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text!r}")
    return v


def _condition(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a condition number (1-8)") from None
    if v not in CONDITION_NUMBERS:
        raise argparse.ArgumentTypeError(f"condition must be 1-8, got {v}")
    return v


def parse_conditions(text: str) -> list[int]:
    """Parse a condition list such as ``1-8``, ``2`` or ``1,3,5-8`` (sorted, unique)."""
    try:
        return sorted(set(parse_condition_list(text)))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def parse_controllers(text: str) -> list[str]:
    """Parse a comma-separated controller list such as ``rmcmpc,mcmpc``."""
    names = [s.strip() for s in text.split(",") if s.strip()]
    known = controller_names()
    for n in names:
        if n not in known:
            raise argparse.ArgumentTypeError(
                f"unknown controller {n!r}; choose from {', '.join(known)}")
    if not names:
        raise argparse.ArgumentTypeError("no controller given")
    return list(dict.fromkeys(names))


def _fmu_file(text: str) -> Path:
    p = Path(text)
    if not p.exists():
        raise argparse.ArgumentTypeError(f"plant file {text} does not exist")
    if not p.is_file() or not zipfile.is_zipfile(p):
        raise argparse.ArgumentTypeError(f"plant file {text} is not an FMU (not a zip archive)")
    with zipfile.ZipFile(p) as z:
        if "modelDescription.xml" not in z.namelist():
            raise argparse.ArgumentTypeError(
                f"plant file {text} is not an FMU (no modelDescription.xml inside)")
    return p


# --------------------------------------------------------------------------- parser


def _add_controller_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("controller options (sampling controllers)")
    g.add_argument("--samples", type=_positive_int, default=None, metavar="P",
                   help="samples per sampling pass (default: Table 2, 500)")
    g.add_argument("--horizon", type=_positive_int, default=None, metavar="H",
                   help="prediction horizon in steps (default: Table 2, 100)")
    g.add_argument("--preset", default=None,
                   help="paper-fit (default: sigma 0.01, 3 iterations) or paper-literal "
                        "(sigma 0.1, 1 iteration)")
    g.add_argument("--sigma", type=_positive_float, default=None,
                   help="sampling standard deviation [N m] (overrides the preset)")
    g.add_argument("--iterations", type=_positive_int, default=None, metavar="I",
                   help="sampling iterations per control step (overrides the preset)")
    g.add_argument("--model", choices=("rigid6", "lagged9"), default="rigid6",
                   help="prediction model (default rigid6)")
    g.add_argument("--noise", choices=("iid", "held", "ar1"), default=None,
                   help="sampling noise structure: iid per sample, step and axis (default), "
                        "held over the horizon, or ar1 (first-order autoregressive)")
    g.add_argument("--ar-coeff", type=float, default=None, metavar="A",
                   help="AR(1) coefficient in (-1, 1) of --noise ar1 (default 0.9)")


def _add_cluster_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("Dask (each run is one task)")
    g.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="address of a running Dask scheduler, e.g. tcp://host:8786 (default: "
                        "a local cluster of worker processes)")
    g.add_argument("--workers", type=_positive_int, default=None, metavar="N",
                   help="worker processes of the local cluster (default: one per core; "
                        "kernel threads per worker = cores // N)")


def _add_plant_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--plant", type=_fmu_file, default=None, metavar="FILE.fmu",
                   help="plant FMU (default: the project's quadrotor FMU, built on first use)")
    p.add_argument("--plant-map", type=Path, default=None, metavar="MAP.toml",
                   help="plant map of a third-party FMU: which of its variables and units "
                        "stand for ours (see README; `cosim inspect` suggests one)")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``cosim`` command."""
    parser = _Parser(prog="cosim", description="RMCMPC quadrotor attitude control in FMI "
                     "co-simulation (Masuda and Uchiyama, Actuators 2024).")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser("run", help="one closed-loop run: indices, result.csv, run.json, "
                         "attitude.png")
    run.add_argument("--controller", required=True, choices=controller_names())
    run.add_argument("--condition", required=True, type=_condition, metavar="N",
                     help="condition 1-8 (SPEC section 5)")
    run.add_argument("--duration", type=_positive_float, default=30.0, metavar="S",
                     help="simulated time [s] (default 30)")
    run.add_argument("--seed", type=_seed, default=0, metavar="K", help="random seed (default 0)")
    _add_controller_options(run)
    _add_plant_option(run)
    run.add_argument("--out", type=Path, default=None, metavar="DIR",
                     help="output folder (default results/<controller>-condition<N>)")

    table = sub.add_parser("table", help="the paper's experiment: conditions x controllers "
                           "(x seeds), table.md, table.csv and figures")
    table.add_argument("--conditions", type=parse_conditions, default=list(CONDITION_NUMBERS),
                       metavar="LIST", help="e.g. 1-8 (default), 2 or 1,3,5-8")
    table.add_argument("--controllers", type=parse_controllers, default=["rmcmpc", "mcmpc"],
                       metavar="LIST", help="comma-separated (default rmcmpc,mcmpc)")
    table.add_argument("--duration", type=_positive_float, default=30.0, metavar="S",
                       help="simulated time per run [s] (default 30)")
    table.add_argument("--seeds", type=_positive_int, default=1, metavar="N",
                       help="number of seeds per cell: seed, seed+1, ... (default 1)")
    table.add_argument("--seed", type=_seed, default=0, metavar="K", help="base seed (default 0)")
    table.add_argument("--outlier-factor", type=_positive_float, default=10.0, metavar="F",
                       help="flag a run as diverged when an index exceeds F x the median of "
                            "the other seeds (default 10)")
    _add_controller_options(table)
    _add_plant_option(table)
    _add_cluster_options(table)
    table.add_argument("--out", type=Path, default=Path("results/table"), metavar="DIR",
                       help="output folder (default results/table)")
    table.add_argument("--resume", action="store_true",
                       help="reuse runs already saved under DIR/runs with the same controller "
                            "configuration, condition, seed, duration and plant GUID (runs "
                            "that were interrupted are run again)")

    campaign = sub.add_parser("campaign", help="a grid of seeds x conditions x controllers x "
                              "settings x plant variations on Dask (resumable); summary.md/csv")
    campaign.add_argument("spec", type=Path, metavar="SPEC.toml",
                          help="campaign file (see README, examples/campaign.toml)")
    _add_cluster_options(campaign)
    campaign.add_argument("--out", type=Path, default=None, metavar="DIR",
                          help="output folder (default results/<campaign name>)")

    inspect = sub.add_parser("inspect", help="an FMU's identity, variables and a suggested "
                             "plant map")
    inspect.add_argument("fmu", type=Path, metavar="FILE.fmu")

    _add_identify_parser(sub)

    build = sub.add_parser("build-plant", help="build the quadrotor plant FMU")
    build.add_argument("--out", type=Path, default=None, metavar="DIR",
                       help="output folder (default plant_fmu/build)")
    return parser


# --------------------------------------------------------------------------- commands


def _resolve_plant(args: argparse.Namespace) -> Path:
    if args.plant is not None:
        return Path(args.plant)
    from plant_fmu.build import ensure_fmu

    return ensure_fmu()


def _controller_kwargs(args: argparse.Namespace) -> dict[str, object]:
    return {"preset": args.preset, "sigma": args.sigma, "iterations": args.iterations,
            "samples": args.samples, "horizon": args.horizon, "model": args.model,
            "noise": args.noise, "ar_coeff": args.ar_coeff}


def _check_controller(name: str, args: argparse.Namespace, seed: int) -> None:
    from cosim.controllers import make_controller

    try:
        make_controller(name, seed=seed, **_controller_kwargs(args))  # type: ignore[arg-type]
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _check_plant(plant: Path, plant_map: Path | None = None,
                 conditions: Sequence[int] = (), controllers: Sequence[str] = (),
                 args: argparse.Namespace | None = None) -> None:
    """Load the plant (and its map) and check it serves every controller x condition."""
    from cosim.controllers import make_controller
    from cosim.plant import FmuPlant, PlantLoadError
    from cosim.plant_map import PlantMap
    from cosim.scenario import condition

    try:
        pm = None if plant_map is None else PlantMap.from_toml(plant_map)
        fmu = FmuPlant(plant, pm)
        for name in controllers:
            kwargs = {} if args is None else _controller_kwargs(args)
            ctrl = make_controller(name, **kwargs)  # type: ignore[arg-type]
            for c in conditions:
                cond = condition(c)
                fmu.require(n_measured=ctrl.n_measured, disturbance=not cond.disturbance.is_zero,
                            initial_state=not cond.initial_state.is_zero, dt=ctrl.dt)
        fmu.close()
    except PlantLoadError as exc:
        raise UsageError(str(exc).splitlines()[0]) from None


def cmd_run(args: argparse.Namespace) -> int:
    """``cosim run``: one run, indices printed, files written."""
    from tqdm import tqdm

    from cosim.indices import format_indices
    from cosim.master import RunSpec, run_spec

    _check_controller(args.controller, args, args.seed)
    plant = _resolve_plant(args)
    _check_plant(plant, args.plant_map, [args.condition], [args.controller], args)
    out = args.out or Path("results") / f"{args.controller}-condition{args.condition}"
    spec = RunSpec(controller=args.controller, condition=args.condition, plant=str(plant),
                   duration=args.duration, seed=args.seed, out_dir=str(out),
                   plant_map=None if args.plant_map is None else str(args.plant_map),
                   **_controller_kwargs(args))  # type: ignore[arg-type]
    n = int(round(args.duration / spec.dt))
    with tqdm(total=n, unit="step", desc=f"{args.controller} c{args.condition}",
              mininterval=1.0, file=sys.stderr) as bar:
        result = run_spec(spec, progress=bar.update)
    print(f"{args.controller} on {result.condition['name']}, seed {args.seed}, "
          f"{result.n_steps} steps of {spec.dt} s; plant {plant}")
    print(format_indices(result.indices(), "per-step"))
    print(format_indices(result.indices(), "integral"))
    why = result.divergence()
    if why:
        print(f"DIVERGED: {why}")
    print(f"wrote {out / 'result.csv'}, {out / 'run.json'}, {out / 'attitude.png'}")
    if result.interrupted:
        print(f"cosim: {result.error}; partial result written", file=sys.stderr)
        return EXIT_INTERRUPTED
    if not result.complete:
        print(f"cosim: run incomplete: {result.error}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def _record_line(rec: RunRecord, reused: bool) -> str:
    """One line per finished run of ``cosim table``."""
    head = f"condition {rec.condition} {rec.controller} seed {rec.seed}: "
    head += "reused" if reused else f"{rec.wall_time:.1f} s"
    if rec.indices is not None:
        head += "; ISE per-step " + " ".join(f"{v:.4g}" for v in rec.indices.ise)
    if rec.own_divergence:
        head += f"; DIVERGED ({rec.own_divergence.splitlines()[0][:200]})"
    return head


def cmd_table(args: argparse.Namespace) -> int:
    """``cosim table``: conditions x controllers x seeds, then table and figures."""
    from tqdm import tqdm

    from cosim.figures import plot_comparison
    from cosim.master import RunSpec
    from cosim.results import build_table, format_table_md, load_result, write_table

    for name in args.controllers:
        _check_controller(name, args, args.seed)
    plant = _resolve_plant(args)
    _check_plant(plant, args.plant_map, args.conditions, args.controllers, args)
    out: Path = args.out
    seeds = [args.seed + i for i in range(args.seeds)]
    specs = [
        RunSpec(controller=ctrl, condition=c, plant=str(plant), duration=args.duration,
                seed=s, out_dir=str(out / "runs" / f"c{c}-{ctrl}-s{s}"),
                plant_map=None if args.plant_map is None else str(args.plant_map),
                **_controller_kwargs(args))  # type: ignore[arg-type]
        for c in args.conditions for ctrl in args.controllers for s in seeds
    ]
    from cosim.campaign import CampaignError, CampaignRun, RunOutcome, execute_runs

    def show(o: RunOutcome) -> None:
        line = (_record_line(o.record, o.resumed) if o.record is not None
                else f"{o.run_id}: FAILED: {o.error}")
        tqdm.write(line, file=sys.stderr)

    try:  # the campaign machinery: each run a Dask task, resumable, failures recorded
        made = execute_runs([CampaignRun(Path(s.out_dir or "").name, s) for s in specs],
                            out / "runs", scheduler=args.scheduler, workers=args.workers,
                            desc="cosim table", resume=args.resume, redo_changed=True,
                            on_outcome=show)
    except CampaignError as exc:
        raise UsageError(str(exc)) from None
    records, interrupted, reused = made.records, made.interrupted, made.resumed
    table = build_table(records, args.conditions, args.controllers, args.outlier_factor)
    title = (f"Performance indices, {args.duration:g} s per run, "
             f"controllers {', '.join(args.controllers)}")
    paths = write_table(table, out, title)
    figures = []
    for c in args.conditions:
        done = [r for r in records if r.condition == c and r.seed == seeds[0] and r.out_dir]
        if done:
            results = [load_result(r.out_dir) for r in done]  # type: ignore[arg-type]
            figures.append(plot_comparison(results, out / f"condition{c}.png"))
    print(format_table_md(table, title))
    print(f"wrote {paths['md']}, {paths['csv']}, {paths['runs']}, {len(figures)} comparison "
          f"figure(s) and {len(records)} run folder(s) under {out / 'runs'}"
          + (f" ({reused} reused)" if args.resume else ""))
    if interrupted:
        print("cosim: interrupted (KeyboardInterrupt); partial table written", file=sys.stderr)
        return EXIT_INTERRUPTED
    if made.failures:
        print(f"cosim: {len(made.failures)} run(s) failed (see their failed.json; retried with "
              "--resume)", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def cmd_build_plant(args: argparse.Namespace) -> int:
    """``cosim build-plant``: build the FMU and print its path."""
    from plant_fmu.build import build_fmu

    path = build_fmu(args.out)
    print(path)
    return EXIT_OK


def cmd_inspect(args: argparse.Namespace) -> int:
    """``cosim inspect FILE.fmu``: identity, variables and a suggested plant map."""
    from cosim.inspect import inspect_fmu
    from cosim.plant import PlantLoadError

    try:
        print(inspect_fmu(args.fmu), end="")
    except PlantLoadError as exc:
        raise UsageError(str(exc).splitlines()[0]) from None
    return EXIT_OK


def _add_identify_parser(sub: argparse._SubParsersAction) -> None:
    from cosim.identify import MODEL_CHOICES

    p = sub.add_parser("identify", help="fit the prediction model (inertias, actuator lag) to a "
                       "plant FMU; write a controller-file [model] table")
    p.add_argument("fmu", type=_fmu_file, metavar="PLANT.fmu")
    p.add_argument("--plant-map", type=Path, default=None, metavar="MAP.toml",
                   help="plant map of a third-party FMU (see `cosim inspect`)")
    p.add_argument("--out", type=Path, default=None, metavar="model.toml",
                   help="write the [model] and [identification] tables here (default: print)")
    p.add_argument("--amplitude", type=_positive_float, default=0.02, metavar="A",
                   help="excitation moment [N m] (default 0.02)")
    p.add_argument("--max-residual", type=_positive_float, default=0.02, metavar="R",
                   help="largest accepted relative RMS output error (default 0.02)")
    p.add_argument("--model", choices=MODEL_CHOICES, default="auto",
                   help="prediction model to write (default auto: lagged9 when the lag is "
                        "identified and the plant reports its actual moments, else rigid6)")


def cmd_identify(args: argparse.Namespace) -> int:
    """``cosim identify PLANT.fmu``: see :mod:`cosim.identify`.

    Exit 0: identified, the TOML written to ``--out`` or printed; 1: refused
    (the plant is not this kind of vehicle, or it failed in an experiment);
    2: bad arguments or files.
    """
    from cosim.identify import IdentificationError, identify, write_model
    from cosim.plant import FmuPlant, PlantRuntimeError
    from cosim.plant_map import PlantMap

    out = args.out
    if out is not None and (out.is_dir() or not out.parent.is_dir()):
        raise UsageError(f"--out {out}: " + ("is a folder" if out.is_dir()
                                             else f"folder {out.parent} does not exist"))
    pm = None if args.plant_map is None else PlantMap.from_toml(args.plant_map)
    plant = FmuPlant(args.fmu, pm)
    try:
        result = identify(plant, amplitude=args.amplitude, max_residual=args.max_residual,
                          plant_map_path=None if pm is None else str(args.plant_map),
                          model=args.model)
    except (IdentificationError, PlantRuntimeError) as exc:
        print(f"cosim identify: refused: {str(exc).splitlines()[0]}", file=sys.stderr)
        return EXIT_FAILED
    if out is None:
        print(result.to_toml(), end="")
        print(result.summary(), file=sys.stderr)
        return EXIT_OK
    try:
        write_model(result, out)
    except OSError as exc:
        raise UsageError(f"--out {out}: cannot write: {exc.strerror or exc}") from None
    print(result.summary())
    print(f"wrote {out}")
    return EXIT_OK


def cmd_campaign(args: argparse.Namespace) -> int:
    """``cosim campaign SPEC.toml``: see :func:`cosim.campaign.campaign_command`."""
    from cosim.campaign import CampaignError, campaign_command

    try:
        return campaign_command(args.spec, scheduler=args.scheduler, workers=args.workers,
                                out=args.out)
    except CampaignError as exc:
        raise UsageError(str(exc)) from None


COMMANDS = {"run": cmd_run, "table": cmd_table, "build-plant": cmd_build_plant,
            "inspect": cmd_inspect, "campaign": cmd_campaign, "identify": cmd_identify}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``cosim`` console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except UsageError as exc:
        print(f"cosim {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("cosim: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:
        from cosim.plant import PlantLoadError
        from plant_fmu.build import BuildError

        if isinstance(exc, PlantLoadError):
            print(f"cosim {args.command}: error: {str(exc).splitlines()[0]}", file=sys.stderr)
            return EXIT_USAGE
        if isinstance(exc, BuildError):
            print(f"cosim: cannot build the plant FMU: {exc}", file=sys.stderr)
            return EXIT_FAILED
        raise


if __name__ == "__main__":
    sys.exit(main())
