"""The ``cosim`` command line: ``run``, ``table``, ``campaign``, ``config``, ``build-plant``
and ``inspect``.

Exit status: 0 success; 1 a run ended incomplete (plant or controller error,
files still written) or the plant could not be built; 2 bad arguments (one
line on stderr); 130 interrupted with Ctrl-C (what was recorded is written).
"""

from __future__ import annotations

import argparse
import math
import sys
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cosim.controller_config import AUTO, ConfigError, Option, options
from cosim.controller_fmu import controller_label, is_fmu_controller
from cosim.controllers import controller_names
from cosim.scenario import CONDITION_NUMBERS, parse_condition_list

if TYPE_CHECKING:
    from cosim.controller_config import ControllerConfig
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


def _arg_type(kind: Callable[[str], Any], what: str,
              *checks: tuple[Callable[[Any], bool], str]) -> Callable[[str], Any]:
    """An argparse type: ``kind(text)``, else "'x' is not {what}"; then each
    (test, message) of ``checks`` in turn, the message formatted with ``text`` and ``v``."""

    def parse(text: str) -> Any:
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
        for ok, message in checks:
            if not ok(v):
                raise argparse.ArgumentTypeError(message.format(text=text, v=v))
        return v

    return parse


SEED_LIMIT = 2**63
"""Seeds are integers in [0, 2**63) for every controller (the samplers' hash is 64-bit)."""

_positive_float = _arg_type(float, "a number", (lambda v: math.isfinite(v) and v > 0,
                                                "must be a positive number, got {text!r}"))
_positive_int = _arg_type(int, "an integer", (lambda v: v > 0,
                                              "must be a positive integer, got {text!r}"))
_seed = _arg_type(int, "an integer", (lambda v: v >= 0, "must be a non-negative integer, got "
                                      "{text!r}"),
                  (lambda v: v < SEED_LIMIT, "must be below 2**63, got {text!r}"))
_condition = _arg_type(int, "a condition number (1-8)",
                       (lambda v: v in CONDITION_NUMBERS, "condition must be 1-8, got {v}"))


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
        if n not in known and not is_fmu_controller(n):
            raise argparse.ArgumentTypeError(
                f"unknown controller {n!r}; choose from {', '.join(known)} or fmu:PATH.fmu")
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


def _option_type(opt: Option) -> Callable[[str], object]:
    """The argparse type of a controller option: parse the text, then the option's own check."""

    def parse(text: str) -> object:
        value: object = text
        try:
            if opt.kind == "int":
                value = int(text)
            elif opt.kind in ("float", "nonneg", "interval"):
                value = float(text)
            elif opt.kind == "gain" and text != AUTO:
                parts = [float(x) for x in text.split(",")]
                value = parts[0] if len(parts) == 1 else parts
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        try:
            return opt.check(value, "value")
        except ConfigError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return parse


def _add_controller_options(p: argparse.ArgumentParser) -> None:
    """The controller flags, derived from :mod:`cosim.controller_config` (matrices: file only)."""
    p.add_argument("--controller-config", type=Path, default=None, metavar="FILE.toml",
                   help="controller file (see README, examples/controller.toml); the flags "
                        "below override its values, which override Table 2")
    p.add_argument("--step", type=_positive_float, default=None, metavar="S",
                   help="communication step of the FMU [s] (default: the control period dt, "
                        "which must be a multiple of it)")
    groups: dict[str, argparse._ArgumentGroup] = {}
    for opt in options():
        if opt.cli_flag is None:
            continue
        title = f"controller options [{opt.table}]" if opt.table else "controller options"
        g = groups.setdefault(title, p.add_argument_group(title))
        unit = f" [{opt.unit}]" if opt.unit else ""
        shown = opt.default if not isinstance(opt.default, tuple) else list(opt.default)
        kwargs: dict[str, object] = {"default": None, "dest": opt.flag,
                                     "help": f"{opt.help}{unit} (default {shown}; "
                                             f"{', '.join(sorted(opt.used_by))})"}
        if opt.kind == "choice":
            kwargs["choices"] = opt.choices
        else:
            kwargs["type"] = _option_type(opt)
            kwargs["metavar"] = opt.flag.upper() if opt.kind != "gain" else "auto|K|Kx,Ky,Kz"
        g.add_argument(opt.cli_flag, **kwargs)  # type: ignore[arg-type]


def _add_isolation_options(p: argparse.ArgumentParser) -> None:
    from cosim.plant_process import DEFAULT_STEP_TIMEOUT, PLANT_PROCESS_MODES

    g = p.add_argument_group("plant isolation")
    g.add_argument("--plant-process", choices=PLANT_PROCESS_MODES, default=None,
                   help="run the plant FMU in its own worker process (isolated: a hang or "
                        "crash ends the run, not the master) or in this one (inprocess); "
                        "default: isolated for an FMU given with --plant, inprocess for the "
                        "project's own FMU")
    g.add_argument("--step-timeout", type=_positive_float, default=DEFAULT_STEP_TIMEOUT,
                   metavar="S", help="longest one plant step may take [s] before the isolated "
                   f"worker is killed and the run ends (default {DEFAULT_STEP_TIMEOUT:g})")


def isolation_kwargs(args: argparse.Namespace) -> dict[str, object]:
    """The RunSpec fields ``plant_process`` and ``step_timeout`` [s] of the parsed flags
    ``--plant-process`` and ``--step-timeout``: an FMU given with ``--plant`` runs isolated
    unless ``--plant-process`` says otherwise."""
    mode = args.plant_process
    if mode is None and args.plant is not None:
        mode = "isolated"
    return {"plant_process": mode, "step_timeout": args.step_timeout}


def _preflight(args: argparse.Namespace, config: ControllerConfig) -> None:
    """Check the run length and the memory it and the sampling options imply."""
    from cosim.preflight import PreflightError, check_run_memory, check_sampling_memory

    try:
        check_run_memory(args.duration, config.dt)
        check_sampling_memory(config.sampling.samples, config.sampling.horizon)
    except PreflightError as exc:
        raise UsageError(str(exc)) from None
    last = args.seed + getattr(args, "seeds", 1) - 1
    if last >= SEED_LIMIT:
        raise UsageError(f"--seed {args.seed} --seeds {args.seeds}: the last seed {last} is "
                         "not below 2**63")


def _prepare_out(out: Path) -> None:
    """Create the output folder and prove it takes a file, before the run."""
    from cosim.preflight import PreflightError, check_out_dir

    try:
        check_out_dir(out)
    except PreflightError as exc:
        raise UsageError(str(exc)) from None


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
    p.add_argument("--controller-map", type=Path, default=None, metavar="MAP.toml",
                   help="controller map of a controller FMU (--controller fmu:PATH.fmu)")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``cosim`` command."""
    parser = _Parser(prog="cosim", description="RMCMPC quadrotor attitude control in FMI "
                     "co-simulation (Masuda and Uchiyama, Actuators 2024).")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    # Each subcommand declares its options in full (alike in shape on purpose: defaults and
    # help differ per command); the groups they share are the _add_*_options helpers.

    run = sub.add_parser("run", help="one closed-loop run: indices, result.csv, run.json, "
                         "attitude.png")
    run.add_argument("--controller", required=True, type=_controller_name,
                     metavar="{" + ",".join(controller_names()) + ",fmu:PATH.fmu}")
    run.add_argument("--condition", required=True, type=_condition, metavar="N",
                     help="condition 1-8 (method.md section 5)")
    run.add_argument("--duration", type=_positive_float, default=30.0, metavar="S",
                     help="simulated time [s] (default 30)")
    run.add_argument("--seed", type=_seed, default=0, metavar="K", help="random seed (default 0)")
    _add_controller_options(run)
    _add_plant_option(run)
    _add_isolation_options(run)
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
    _add_isolation_options(table)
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

    config = sub.add_parser("config", help="check a controller file; with --print, the "
                            "effective configuration (defaults filled in) as TOML")
    config.add_argument("file", type=Path, nargs="?", default=None, metavar="FILE.toml",
                        help="controller file (default: none, i.e. Table 2)")
    config.add_argument("--print", action="store_true", dest="print_toml",
                        help="print the effective configuration as a controller file")

    _add_export_parsers(sub)
    _add_identify_parser(sub)

    build = sub.add_parser("build-plant", help="build the quadrotor plant FMU")
    build.add_argument("--out", type=Path, default=None, metavar="DIR",
                       help="output folder (default plant_fmu/build)")
    build.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                       help="FMI version: 2 (Quadrotor.fmu, default) or 3 (Quadrotor-fmi3.fmu)")
    return parser


# --------------------------------------------------------------------------- commands


def _resolve_plant(args: argparse.Namespace) -> Path:
    if args.plant is not None:
        return Path(args.plant)
    from plant_fmu.build import ensure_fmu

    return ensure_fmu()


def _flag_values(args: argparse.Namespace) -> dict[str, object]:
    """The controller options given as flags, by flat name."""
    return {o.flag: getattr(args, o.flag) for o in options()
            if o.cli_flag is not None and getattr(args, o.flag, None) is not None}


def _controller_config(args: argparse.Namespace, names: Sequence[str]) -> ControllerConfig:
    """The effective configuration of the flags over the controller file over Table 2.

    A flag that none of ``names`` uses is refused.
    """
    from cosim.controller_config import build_config, load_controller_config, nest
    from cosim.controllers import unused_options

    flat = _flag_values(args)
    # a controller FMU takes only the control period; its parameters are [start] in its map
    unused = set.intersection(*(
        {k for k in flat if k != "dt"} if is_fmu_controller(n) else set(unused_options(n, flat))
        for n in names))
    if unused:
        shown = ", ".join("--" + k.replace("_", "-") for k in flat if k in unused)
        if len(names) == 1:
            raise UsageError(f"controller {names[0]!r} does not take option(s) {shown}")
        raise UsageError(f"no controller of {', '.join(names)} takes option(s) {shown}")
    try:
        if args.controller_config is not None:
            return load_controller_config(args.controller_config, flat)
        return build_config(nest(flat))
    except ConfigError as exc:
        raise UsageError(str(exc)) from None


def _controller_name(text: str) -> str:
    """One ``--controller``: a registered name or ``fmu:PATH.fmu``."""
    names = parse_controllers(text)
    if len(names) != 1:
        raise argparse.ArgumentTypeError(f"give one controller, got {text!r}")
    return names[0]


def _check_controller(name: str, config: ControllerConfig, seed: int,
                      step: float | None, controller_map: Path | None = None) -> None:
    from cosim.controller_config import check_period
    from cosim.controller_fmu import load_fmu_controller
    from cosim.controllers import make_controller
    from cosim.plant import PlantLoadError

    if is_fmu_controller(name):  # a controller FMU takes no options but dt (see [start])
        try:
            load_fmu_controller(name, controller_map, dt=config.dt, seed=seed).close()
        except PlantLoadError as exc:
            raise UsageError(str(exc).splitlines()[0]) from None
        return
    try:
        make_controller(name, config, seed)
        if step is not None:
            check_period(config.dt, step)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _check_plant(plant: Path, plant_map: Path | None = None,
                 conditions: Sequence[int] = (), controllers: Sequence[str] = (),
                 config: ControllerConfig | None = None, step: float | None = None,
                 controller_map: Path | None = None) -> None:
    """Load the plant (and its map) and check it serves every controller x condition."""
    from cosim.controller_fmu import load_fmu_controller
    from cosim.controllers import make_controller
    from cosim.plant import FmuPlant, PlantLoadError, unsafe_zip_entries
    from cosim.plant_map import PlantMap
    from cosim.scenario import condition

    try:
        pm = None if plant_map is None else PlantMap.from_toml(plant_map)
        fmu = FmuPlant(plant, pm)
        for name in controllers:
            ctrl = (load_fmu_controller(name, controller_map, dt=config.dt)
                    if is_fmu_controller(name) else make_controller(name, config))
            for c in conditions:
                cond = condition(c)
                fmu.require(n_measured=ctrl.n_measured, disturbance=not cond.disturbance.is_zero,
                            initial_state=not cond.initial_state.is_zero,
                            dt=ctrl.dt if step is None else step)
        fmu.close()
    except PlantLoadError as exc:
        raise UsageError(str(exc).splitlines()[0]) from None
    with zipfile.ZipFile(plant) as zf:
        parent = unsafe_zip_entries(zf.namelist())[1]
    if parent:
        print(f"cosim: note: {plant}: {len(parent)} zip entries with '..' "
              f"({', '.join(repr(n) for n in parent[:3])}) point outside the FMU and are not "
              "extracted", file=sys.stderr)


def cmd_run(args: argparse.Namespace) -> int:
    """``cosim run``: one run, indices printed, files written."""
    from tqdm import tqdm

    from cosim.experiment import RunSpec, run_spec
    from cosim.indices import format_indices

    config = _controller_config(args, [args.controller])
    _preflight(args, config)
    _check_controller(args.controller, config, args.seed, args.step, args.controller_map)
    _check_controller_map_use([args.controller], args.controller_map)
    plant = _resolve_plant(args)
    _check_plant(plant, args.plant_map, [args.condition], [args.controller], config, args.step,
                 args.controller_map)
    label = controller_label(args.controller, args.controller_map)
    out = args.out or Path("results") / f"{label}-condition{args.condition}"
    _prepare_out(out)
    spec = RunSpec(controller=args.controller, condition=args.condition, plant=str(plant),
                   duration=args.duration, seed=args.seed, out_dir=str(out),
                   plant_map=None if args.plant_map is None else str(args.plant_map),
                   controller_map=None if args.controller_map is None else str(args.controller_map),
                   options=config, step=args.step,
                   **isolation_kwargs(args))  # type: ignore[arg-type]
    n = int(round(args.duration / spec.dt))
    bars: list[tqdm] = []  # shown from the first steps on: a refused start prints one line

    def progress(k: int) -> None:
        if not bars:
            bars.append(tqdm(total=n, unit="step", desc=f"{label} c{args.condition}",
                             mininterval=1.0, file=sys.stderr))
        bars[0].update(k)

    try:
        result = run_spec(spec, progress=progress)
    finally:
        for bar in bars:
            bar.close()
    print(f"{label} on {result.condition['name']}, seed {args.seed}, "
          f"{result.n_steps} steps of {spec.dt} s; plant {plant}")
    if result.n_steps:
        print(format_indices(result.indices(), "per-step"))
        print(format_indices(result.indices(), "integral"))
    if result.complete:  # the plant's warnings (a failure's message carries its log)
        for line in result.plant.get("log", []):
            if not line.startswith("[ok]"):
                print(f"cosim: plant log: {line}", file=sys.stderr)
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

    from cosim.experiment import RunSpec
    from cosim.figures import plot_comparison
    from cosim.results import build_table, format_table_md, load_result, write_table

    config = _controller_config(args, args.controllers)
    out: Path = args.out
    _preflight(args, config)
    for name in args.controllers:
        _check_controller(name, config, args.seed, args.step, args.controller_map)
    _check_controller_map_use(args.controllers, args.controller_map)
    plant = _resolve_plant(args)
    _check_plant(plant, args.plant_map, args.conditions, args.controllers, config, args.step,
                 args.controller_map)
    _prepare_out(out)
    seeds = [args.seed + i for i in range(args.seeds)]
    labels = {ctrl: controller_label(ctrl, args.controller_map) for ctrl in args.controllers}
    specs = [
        RunSpec(controller=ctrl, condition=c, plant=str(plant), duration=args.duration,
                seed=s, out_dir=str(out / "runs" / f"c{c}-{labels[ctrl]}-s{s}"),
                plant_map=None if args.plant_map is None else str(args.plant_map),
                controller_map=None if args.controller_map is None else str(args.controller_map),
                options=config, step=args.step,
                **isolation_kwargs(args))  # type: ignore[arg-type]
        for c in args.conditions for ctrl in args.controllers for s in seeds
    ]
    from cosim.campaign_file import CampaignError
    from cosim.campaign_grid import CampaignRun
    from cosim.executor import execute_runs
    from cosim.run_store import RunOutcome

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
    table = build_table(records, args.conditions, list(labels.values()), args.outlier_factor)
    title = (f"Performance indices, {args.duration:g} s per run, "
             f"controllers {', '.join(labels.values())}")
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
    """``cosim build-plant``: build the FMU (FMI 2.0 or 3.0) and print its path."""
    from plant_fmu.build import build_fmu

    path = build_fmu(args.out, args.fmi)
    print(path)
    return EXIT_OK


def cmd_inspect(args: argparse.Namespace) -> int:
    """``cosim inspect FILE.fmu``: identity, variables and a suggested plant map."""
    from cosim.fmu_inspect import inspect_fmu
    from cosim.plant import PlantLoadError

    try:
        print(inspect_fmu(args.fmu), end="")
    except PlantLoadError as exc:
        raise UsageError(str(exc).splitlines()[0]) from None
    return EXIT_OK


def cmd_config(args: argparse.Namespace) -> int:
    """``cosim config [--print] [FILE.toml]``: validate; with --print, write the effective TOML."""
    from cosim.controller_config import ControllerConfig, load_controller_config

    try:
        config = (ControllerConfig() if args.file is None
                  else load_controller_config(args.file))
    except ConfigError as exc:
        raise UsageError(str(exc)) from None
    if args.print_toml:
        print(config.to_toml(), end="")
    else:
        print(f"{args.file or 'Table 2 defaults'}: valid controller configuration "
              f"(cosim config --print shows it with every default filled in)")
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
    from cosim.campaign import campaign_command
    from cosim.campaign_file import CampaignError

    try:
        return campaign_command(args.spec, scheduler=args.scheduler, workers=args.workers,
                                out=args.out)
    except CampaignError as exc:
        raise UsageError(str(exc)) from None


def _add_export_parsers(sub: argparse._SubParsersAction) -> None:
    """``cosim export-controller`` and ``cosim export-system``."""
    from cosim.controller_export import MODEL_NAMES

    # Declared in full like build_parser's subcommands (alike in shape on purpose: own help).
    p = sub.add_parser("export-controller", help="a controller as an FMI 2.0 Co-Simulation "
                       "FMU (pythonfmu; needs Python with this package where it runs)")
    p.add_argument("--controller", required=True, choices=tuple(MODEL_NAMES))
    p.add_argument("--seed", type=_seed, default=0, metavar="K",
                   help="random seed, the FMU's default (default 0)")
    _add_controller_options(p)
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="output folder; the FMU is DIR/<Name>.fmu")

    p = sub.add_parser("export-system", help="our plant FMU and an exported controller FMU, "
                       "connected, with a condition's start values, as an SSP package")
    p.add_argument("--controller-fmu", required=True, type=Path, metavar="FILE.fmu",
                   help="a controller FMU from cosim export-controller")
    p.add_argument("--condition", required=True, type=_condition, metavar="N",
                   help="condition 1 or 2 (constant disturbance and target)")
    p.add_argument("--seed", type=_seed, default=None, metavar="K",
                   help="the controller's seed parameter (default: the FMU's own)")
    p.add_argument("--plant", type=Path, default=None, metavar="FILE.fmu",
                   help="plant FMU (default: the project's quadrotor FMU, built on first use)")
    p.add_argument("--out", required=True, type=Path, metavar="FILE.ssp")


def cmd_export_controller(args: argparse.Namespace) -> int:
    """``cosim export-controller``: write the FMU (:mod:`cosim.controller_export`), print
    its path."""
    from cosim.controller_export import ExportError, export_controller

    _controller_config(args, [args.controller])  # flags and file checked: one line, exit 2
    try:
        path = export_controller(args.controller, args.out, seed=args.seed,
                                 config_path=args.controller_config,
                                 options=_flag_values(args))
    except ExportError as exc:
        raise UsageError(str(exc)) from None
    print(path)
    return EXIT_OK


def cmd_export_system(args: argparse.Namespace) -> int:
    """``cosim export-system``: write the SSP package (:mod:`cosim.fmi_system`), print its
    path."""
    from cosim.fmi_system import PairError, export_system, system_pair
    from cosim.plant import PlantLoadError
    from cosim.scenario import condition
    from plant_fmu.build import ensure_fmu

    plant = args.plant if args.plant is not None else ensure_fmu()
    try:
        pair = system_pair(plant, args.controller_fmu, condition(args.condition), seed=args.seed)
        print(export_system(pair, args.out))
    except (PairError, PlantLoadError) as exc:
        raise UsageError(str(exc).splitlines()[0]) from None
    return EXIT_OK


def _check_controller_map_use(names: list[str], controller_map: Path | None) -> None:
    """Refuse ``--controller-map`` when none of ``names`` is a controller FMU (exit 2)."""
    if controller_map is not None and not any(is_fmu_controller(n) for n in names):
        raise UsageError(f"--controller-map {controller_map}: applies to controller FMUs "
                         "(--controller fmu:PATH.fmu) only")


COMMANDS = {"run": cmd_run, "table": cmd_table, "build-plant": cmd_build_plant,
            "inspect": cmd_inspect, "campaign": cmd_campaign, "config": cmd_config,
            "export-controller": cmd_export_controller, "export-system": cmd_export_system,
            "identify": cmd_identify}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``cosim`` console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except UsageError as exc:
        print(f"cosim {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except MemoryError as exc:  # a size no check foresaw: still one line, nothing lost
        print(f"cosim {args.command}: error: not enough memory for these arguments "
              f"({exc or 'MemoryError'})", file=sys.stderr)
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
