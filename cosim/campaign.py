"""Campaigns: conditions x controllers x seeds x settings x plant variations, run on Dask.

A single seeded run says little about a Monte Carlo controller (SPEC section
8), so a campaign runs a grid of them. It is described by a TOML file::

    [campaign]
    name = "paper-10-seeds"        # optional label (default: the file's stem)
    conditions = "1-8"             # "1-8", "1,3,5-8" or a list [1, 2]
    controllers = ["rmcmpc", "mcmpc"]
    seeds = 10                     # a count (seeds seed..seed+N-1) or a list [0, 3, 7]
    seed = 0                       # base seed when seeds is a count (default 0)
    duration = 30.0                # simulated time per run [s]
    dt = 0.002                     # communication step [s] (default 0.002)
    plant = "Quadrotor.fmu"        # optional; relative to this file (default: project FMU)
    plant_map = "map.toml"         # optional plant map of a third-party FMU
    outlier_factor = 10.0          # divergence flag, see cosim.results (default 10)
    figures = false                # attitude.png per run (default false)

    [controller]                   # controller options (cosim.controller_config)
    controller_config = "vehicle.toml"  # optional controller file, relative to this file
    preset = "paper-fit"           # any option by its flat name (the command-line flag
    samples = 500                  #   without --, e.g. samples, sigma, J_xx, dt, Q_n)
    noise = ["iid", "held"]        # a list makes a grid axis (not for matrices and gains)

    [controller.model]             # or by table and key, as in the controller file
    J_xx = 0.013

    [variations]                   # plant mismatch; every key is a list (a grid axis)
    J_scale = [1.0, 1.3]           # the plant's J_xx, J_yy, J_zz = scale x Table 2
    T_a = [0.02, 0.03]             # the plant's actuator lag [s]
    disturbance_scale = [1.0, 2.0] # x the condition's disturbance amplitude (0.05 N m)

Every run's controller configuration is the controller file (if any), then
the ``[controller]`` options over it, then Table 2 for the rest
(:func:`cosim.controller_config.build_config`). Every ``[controller]`` value
may be a scalar (used by every run) or a list (a grid axis; matrices and
gains are values, never axes); options apply to the controllers that use
them (lqr takes none of the sampling options, so their axes do not multiply
its runs). The control period ``dt`` must be a multiple of the
communication step ``[campaign] dt``.
Plant variations set FMU start values (J_xx, J_yy, J_zz, T_a) or scale the
disturbance input; the controllers' prediction model keeps the nominal
Table 2 parameters: a variation is a plant mismatch the controller does not
know about. J_scale and T_a need the project's FMU (no ``plant_map``).
Unknown keys, empty grids and bad values raise :class:`CampaignError`, one
message naming the file, the key and the value.

Each run has a stable id such as ``c2-rmcmpc-s4`` or
``c2-rmcmpc-noise_held-J_scale_1.3-s4``: condition, controller, then every
grid axis (keys given as lists) that applies to the controller, then the
seed. Scalar settings are not in the id but are recorded in the run's
``spec.json``; a resumed campaign refuses an existing run folder made with
other settings.

Execution (:func:`execute_runs`): each run is one Dask task on a
``LocalCluster`` of worker processes (one Dask thread each) sized so that
workers x compiled-kernel threads does not exceed the cores, or on an
existing cluster given by its scheduler address. A task writes its run into
``OUT/runs/.tmp-<id>-<random>/`` and renames it to ``OUT/runs/<id>/`` when
complete (``result.csv``, ``run.json``, ``spec.json``), so a half-written
run is never taken as done. A run that raises is recorded as
``OUT/runs/<id>/failed.json`` (message and traceback) and the others go on.
Started again, a campaign skips the runs that are done and retries the
failed ones. At the end, ``summary.md`` and ``summary.csv``: per variant,
condition, controller and angle the mean and sample standard deviation of
every index over the seeds (per-step convention), diverged runs counted and
kept out of the means (SPEC section 8, :func:`cosim.results.divergence_reasons`),
failed runs counted, and the campaign's wall time (``campaign.json`` keeps
every session's).
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import itertools
import json
import math
import os
import shutil
import signal
import sys
import threading
import time
import traceback
import uuid
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cosim.experiment import RunSpec, run_one
from cosim.indices import ANGLES, AXES, INDEX_NAMES, Indices
from cosim.preflight import PreflightError, check_out_dir, check_run_memory
from cosim.results import (
    RESULT_CSV,
    RUN_JSON,
    RunRecord,
    build_table,
    divergence_reasons,
    format_table_md,
    write_json,
)

if TYPE_CHECKING:
    from dask.distributed import LocalCluster

    from cosim.controller_config import ControllerConfig

SPEC_JSON = "spec.json"
FAILED_JSON = "failed.json"
TMP_PREFIX = ".tmp-"
SUMMARY_MD = "summary.md"
SUMMARY_CSV = "summary.csv"
RUNS_CSV = "runs.csv"
CAMPAIGN_JSON = "campaign.json"

CAMPAIGN_KEYS = ("name", "conditions", "controllers", "seeds", "seed", "duration", "dt",
                 "plant", "plant_map", "outlier_factor", "figures")
VARIATION_KEYS = ("J_scale", "T_a", "disturbance_scale")
TABLES = ("campaign", "controller", "variations")


class CampaignError(ValueError):
    """A campaign file or folder is invalid; the message names the file, key and value."""


# --------------------------------------------------------------------------- the campaign


@dataclass(frozen=True)
class Setting:
    """One controller setting or plant variation: its values and whether it is a grid axis.

    ``axis`` is True when the file gave a list: the value is then part of
    the run id.
    """

    name: str
    values: tuple[object, ...]
    axis: bool


@dataclass(frozen=True)
class Campaign:
    """A validated campaign file (see the module docstring for the keys and units).

    ``dt``: the communication step [s]; ``settings``: the ``[controller]``
    options by flat name (:data:`cosim.controller_config.FLAGS`);
    ``controller_file`` / ``controller_doc`` / ``controller_sha256``: the
    controller file named by ``[controller] controller_config``, its parsed
    TOML (the base layer of every run's configuration) and its SHA-256.
    """

    name: str
    conditions: tuple[int, ...]
    controllers: tuple[str, ...]
    seeds: tuple[int, ...]
    duration: float
    dt: float = 0.002
    settings: tuple[Setting, ...] = ()
    variations: tuple[Setting, ...] = ()
    controller_file: str | None = None
    controller_doc: Mapping[str, Any] = field(default_factory=dict, compare=False)
    controller_sha256: str | None = None
    plant: str | None = None
    plant_map: str | None = None
    outlier_factor: float = 10.0
    figures: bool = False
    source: str = "<campaign>"


@dataclass(frozen=True)
class CampaignRun:
    """One run of a campaign: a stable id, what to run, and its grid coordinates.

    ``spec.out_dir`` is ignored (the executor decides where the run goes);
    ``variant`` holds the axis values other than condition, controller and
    seed, as ``(("noise", "held"), ...)`` (empty for the nominal grid).
    """

    run_id: str
    spec: RunSpec
    variant: tuple[tuple[str, object], ...] = ()


def _fail(source: str, where: str, what: str, value: object = None, *, show: bool = True) -> None:
    tail = f", got {value!r}" if show else ""
    raise CampaignError(f"{source}: {where}: {what}{tail}")


def _is_number(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(float(v))


def _parse_conditions(value: object, src: str) -> tuple[int, ...]:
    from cosim.scenario import CONDITION_NUMBERS, parse_condition_list

    where = "[campaign] conditions"
    items: list[int] = []
    if isinstance(value, str):
        try:
            items = parse_condition_list(value)
        except ValueError as exc:
            _fail(src, where, f"must be a list of condition numbers or a string such as "
                  f"'1-8' or '1,3,5-8' ({exc})", value)
    elif isinstance(value, list):
        for v in value:
            if isinstance(v, bool) or not isinstance(v, int):
                _fail(src, where, f"{v!r} is not a condition number (1-8)", value)
            items.append(v)
    else:
        _fail(src, where, "must be a list of condition numbers or a string such as '1-8'", value)
    if not items:
        _fail(src, where, "is empty: give at least one condition (1-8)", value)
    for v in items:
        if v not in CONDITION_NUMBERS:
            _fail(src, where, f"condition {v} does not exist (1-8)", value)
    if len(set(items)) != len(items):
        _fail(src, where, "lists a condition twice", value)
    return tuple(sorted(items))


def _parse_controllers(value: object, src: str) -> tuple[str, ...]:
    from cosim.controllers import controller_names

    where = "[campaign] controllers"
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list):
        _fail(src, where, "must be a list of controller names", value)
    if not value:
        _fail(src, where, "is empty: give at least one of " + ", ".join(controller_names()),
              value)
    for v in value:
        if v not in controller_names():
            _fail(src, where, f"unknown controller {v!r}; choose from "
                  + ", ".join(controller_names()), value, show=False)
    if len(set(value)) != len(value):
        _fail(src, where, "lists a controller twice", value)
    return tuple(value)


def _parse_seeds(value: object, base: object, src: str) -> tuple[int, ...]:
    where = "[campaign] seeds"
    if isinstance(base, bool) or not isinstance(base, int) or base < 0:
        _fail(src, "[campaign] seed", "must be an integer >= 0", base)
    if isinstance(value, bool):
        _fail(src, where, "must be a count >= 1 or a list of seeds (integers >= 0)", value)
    if isinstance(value, int):
        if value < 1:
            _fail(src, where, "must be a count >= 1 (the grid would be empty)", value)
        return tuple(range(base, base + value))  # type: ignore[operator]
    if not isinstance(value, list):
        _fail(src, where, "must be a count >= 1 or a list of seeds (integers >= 0)", value)
    if not value:
        _fail(src, where, "is empty: give a count >= 1 or at least one seed", value)
    for v in value:
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            _fail(src, where, f"seed {v!r} is not an integer >= 0", value)
    if len(set(value)) != len(value):
        _fail(src, where, "lists a seed twice", value)
    return tuple(value)


def _flat_settings(table: Mapping[str, object], src: str) -> dict[str, object]:
    """``[controller]`` as flat option names: its keys and those of its sub-tables."""
    from cosim.controller_config import FLAGS, TABLES, _suggest

    flat: dict[str, object] = {}
    by_path = {(o.table, o.key): o.flag for o in FLAGS.values()}
    for key, raw in table.items():
        if key == "controller_config":
            continue
        if isinstance(raw, dict) and key in TABLES and key != "identification":
            items = [(by_path.get((key, k)), k, val) for k, val in raw.items()]
            for name, k, val in items:
                if name is None:
                    known = [o.key for o in FLAGS.values() if o.table == key]
                    _fail(src, f"[controller.{key}] {k}", f"unknown key; {_suggest(k, known)}",
                          show=False)
                if name in flat:
                    _fail(src, f"[controller.{key}] {k}", f"is given twice (also as {name})",
                          show=False)
                flat[name] = val  # type: ignore[index]
        elif key in FLAGS:
            if key in flat:
                _fail(src, f"[controller] {key}", "is given twice", show=False)
            flat[key] = raw
        else:
            known = ["controller_config", *FLAGS, *(t for t in TABLES if t != "identification")]
            _fail(src, f"[controller] {key}", f"unknown key; {_suggest(key, known)}", show=False)
    return flat


def _parse_settings(table: Mapping[str, object], src: str) -> tuple[Setting, ...]:
    """The ``[controller]`` options: a list is a grid axis, except for matrices and gains."""
    from cosim.controller_config import FLAGS, ConfigError

    out = []
    for name, raw in _flat_settings(table, src).items():
        opt = FLAGS[name]
        axis = isinstance(raw, list) and opt.kind not in ("matrix", "gain")
        values = list(raw) if axis else [raw]  # type: ignore[call-overload]
        where = f"[controller] {name}"
        if not values:
            _fail(src, where, "is an empty list: give at least one value", raw)
        try:
            values = [opt.check(v, f"{where}:") for v in values]
        except ConfigError as exc:
            raise CampaignError(f"{src}: {exc}") from None
        if len(set(values)) != len(values):
            _fail(src, where, "lists a value twice", raw)
        out.append(Setting(name, tuple(values), axis))
    return tuple(out)


def _parse_variations(table: Mapping[str, object], src: str) -> tuple[Setting, ...]:
    out = []
    for name in VARIATION_KEYS:
        if name not in table:
            continue
        raw = table[name]
        where = f"[variations] {name}"
        if not isinstance(raw, list):
            _fail(src, where, f"must be a list of values, e.g. {name} = [1.0, 1.3]", raw)
        if not raw:
            _fail(src, where, "is an empty list: give at least one value", raw)
        for v in raw:
            if not _is_number(v):
                _fail(src, where, "must hold finite numbers", v)
            if name == "disturbance_scale" and float(v) < 0:
                _fail(src, where, "must be >= 0", v)
            if name != "disturbance_scale" and float(v) <= 0:
                _fail(src, where, "must be > 0", v)
        values = tuple(float(v) for v in raw)
        if len(set(values)) != len(values):
            _fail(src, where, "lists a value twice", raw)
        out.append(Setting(name, values, True))
    return tuple(out)


def _positive(table: Mapping[str, object], key: str, default: float | None, src: str) -> float:
    v = table.get(key, default)
    if v is None:
        _fail(src, f"[campaign] {key}", "is missing (a positive number of seconds)", show=False)
    if not _is_number(v) or float(v) <= 0:  # type: ignore[arg-type]
        _fail(src, f"[campaign] {key}", "must be a positive finite number", v)
    return float(v)  # type: ignore[arg-type]


def parse_campaign(data: Mapping[str, object], source: str = "<campaign>",
                   base_dir: Path | None = None) -> Campaign:
    """Validate a parsed campaign document (the TOML as a dict) into a :class:`Campaign`.

    ``source`` names the file in error messages; ``base_dir`` is where
    relative ``plant``/``plant_map`` paths start (default: the current
    folder). Raises :class:`CampaignError` on the first problem.
    """
    src = source
    for key in data:
        if key not in TABLES:
            _fail(src, f"[{key}]" if isinstance(data[key], dict) else key,
                  f"unknown table or key; the file has tables {', '.join(TABLES)}", show=False)
    for key in TABLES:
        if key in data and not isinstance(data[key], dict):
            _fail(src, key, f"must be a table [{key}]", data[key])
    camp = data.get("campaign")
    if not isinstance(camp, dict):
        _fail(src, "[campaign]", "is missing (it names conditions, controllers, seeds, "
              "duration)", show=False)
    ctrl_table = data.get("controller", {})
    var_table = data.get("variations", {})
    for table, keys, label in ((camp, CAMPAIGN_KEYS, "campaign"),
                               (var_table, VARIATION_KEYS, "variations")):
        for key in table:  # type: ignore[union-attr]
            if key not in keys:
                _fail(src, f"[{label}] {key}", "unknown key; known keys: " + ", ".join(keys),
                      show=False)
    for key in ("conditions", "controllers", "seeds", "duration"):
        if key not in camp:  # type: ignore[operator]
            _fail(src, f"[campaign] {key}", "is missing", show=False)
    assert isinstance(camp, dict) and isinstance(ctrl_table, dict)
    assert isinstance(var_table, dict)
    name = camp.get("name", Path(source).stem)
    if not isinstance(name, str) or not name.strip():
        _fail(src, "[campaign] name", "must be a non-empty string", name)
    conditions = _parse_conditions(camp["conditions"], src)
    controllers = _parse_controllers(camp["controllers"], src)
    seeds = _parse_seeds(camp["seeds"], camp.get("seed", 0), src)
    duration = _positive(camp, "duration", None, src)
    dt = _positive(camp, "dt", 0.002, src)
    if int(round(duration / dt)) < 1:
        _fail(src, "[campaign] duration", f"is shorter than one step of {dt} s", duration)
    outlier = _positive(camp, "outlier_factor", 10.0, src)
    figures = camp.get("figures", False)
    if not isinstance(figures, bool):
        _fail(src, "[campaign] figures", "must be true or false", figures)
    base = Path(".") if base_dir is None else Path(base_dir)
    paths: dict[str, str | None] = {}
    for key in ("plant", "plant_map"):
        v = camp.get(key)
        if v is None:
            paths[key] = None
            continue
        if not isinstance(v, str) or not v:
            _fail(src, f"[campaign] {key}", "must be a file path", v)
        p = Path(v) if Path(v).is_absolute() else base / v
        if not p.is_file():
            _fail(src, f"[campaign] {key}", f"file {p} does not exist", show=False)
        paths[key] = str(p)
    settings = _parse_settings(ctrl_table, src)
    variations = _parse_variations(var_table, src)
    ctrl_file, ctrl_doc, ctrl_sha = _controller_file(ctrl_table.get("controller_config"), base,
                                                     src)
    if paths["plant_map"] is not None:
        for v in variations:
            if v.name in ("J_scale", "T_a"):
                _fail(src, f"[variations] {v.name}", "sets start values of the project's FMU "
                      "(J_xx, J_yy, J_zz, T_a) and cannot be used with a plant_map", show=False)
    campaign = Campaign(name=name.strip(), conditions=conditions, controllers=controllers,
                        seeds=seeds, duration=duration, dt=dt, settings=settings,
                        variations=variations, controller_file=ctrl_file,
                        controller_doc=ctrl_doc, controller_sha256=ctrl_sha, plant=paths["plant"],
                        plant_map=paths["plant_map"], outlier_factor=outlier, figures=figures,
                        source=source)
    _check_controllers(campaign)
    return campaign


def _controller_file(value: object, base: Path,
                     src: str) -> tuple[str | None, dict[str, Any], str | None]:
    """(path, parsed TOML, SHA-256) of ``[controller] controller_config`` (relative to ``base``)."""
    from cosim.controller_config import ConfigError, build_config, read_controller_file

    if value is None:
        return None, {}, None
    where = "[controller] controller_config"
    if not isinstance(value, str) or not value:
        _fail(src, where, "must be the path of a controller file (TOML)", value)
    p = Path(value) if Path(value).is_absolute() else base / value  # type: ignore[arg-type]
    if not p.is_file():
        _fail(src, where, f"file {p} does not exist", show=False)
    try:
        doc, digest = read_controller_file(p)
        build_config(doc)
    except ConfigError as exc:
        msg = str(exc)
        raise CampaignError(f"{src}: {where}: {msg if msg.startswith(str(p)) else f'{p}: {msg}'}"
                            ) from None
    return str(p), doc, digest


def load_campaign(path: str | Path) -> Campaign:
    """Read and validate a campaign TOML file (see the module docstring)."""
    from cosim.controller_config import ConfigError, read_toml

    p = Path(path)
    try:
        data, _ = read_toml(p, "campaign file")
    except ConfigError as exc:
        raise CampaignError(str(exc)) from None
    return parse_campaign(data, str(p), p.parent)


def _setting_combos(campaign: Campaign, controller: str) -> list[dict[str, object]]:
    """Every combination of the settings ``controller`` takes (one empty dict if none)."""
    from cosim.controller_config import accepted

    take = [st for st in campaign.settings if st.name in accepted(controller)]
    return [dict(zip([st.name for st in take], combo, strict=True))
            for combo in itertools.product(*(st.values for st in take))]


def _options(campaign: Campaign, combo: Mapping[str, object]) -> ControllerConfig:
    """The configuration of one run: the controller file, then the ``[controller]`` settings."""
    from cosim.controller_config import build_config, nest

    return build_config(campaign.controller_doc, nest(combo), file=campaign.controller_file,
                        file_sha256=campaign.controller_sha256)


def _check_controllers(campaign: Campaign) -> None:
    """Build every controller x settings combination once, to catch invalid combinations."""
    from cosim.controller_config import check_period
    from cosim.controllers import make_controller

    for ctrl in campaign.controllers:
        for combo in _setting_combos(campaign, ctrl):
            try:
                options = _options(campaign, combo)
                make_controller(ctrl, options)
                check_period(options.dt, campaign.dt)
            except ValueError as exc:
                shown = ", ".join(f"{k} = {v!r}" for k, v in combo.items()) or "defaults"
                raise CampaignError(f"{campaign.source}: [controller] ({shown}) for {ctrl}: "
                                    f"{exc}") from None


# --------------------------------------------------------------------------- grid expansion


def _id_value(v: object) -> str:
    return repr(v) if isinstance(v, float) else str(v)


def _start_values(variant: Mapping[str, float]) -> tuple[tuple[str, float], ...]:
    from rmcmpc.models import QuadrotorParams

    nominal = QuadrotorParams()
    out: list[tuple[str, float]] = []
    if "J_scale" in variant:
        s = float(variant["J_scale"])
        out += [("J_xx", s * nominal.J_xx), ("J_yy", s * nominal.J_yy),
                ("J_zz", s * nominal.J_zz)]
    if "T_a" in variant:
        out.append(("T_a", float(variant["T_a"])))
    return tuple(out)


def expand(campaign: Campaign, plant: str | Path | None = None) -> list[CampaignRun]:
    """The campaign's runs in a stable order (variations, settings, condition, controller, seed).

    ``plant``: the FMU to use when the campaign file names none. Runs of
    controllers that take no setting are not multiplied by setting axes.
    """
    plant_path = campaign.plant or (None if plant is None else str(plant))
    if plant_path is None:
        raise CampaignError(f"{campaign.source}: no plant: give [campaign] plant or a plant FMU")
    runs: list[CampaignRun] = []
    seen: set[str] = set()
    var_names = [v.name for v in campaign.variations]
    axis_settings = {s.name for s in campaign.settings if s.axis}
    for var_combo in itertools.product(*(v.values for v in campaign.variations)):
        variation = dict(zip(var_names, var_combo, strict=True))
        start = _start_values(variation)
        dscale = float(variation.get("disturbance_scale", 1.0))
        for c in campaign.conditions:
            for ctrl in campaign.controllers:
                for combo in _setting_combos(campaign, ctrl):
                    options = _options(campaign, combo)
                    variant = tuple((k, v) for k, v in combo.items() if k in axis_settings)
                    variant += tuple(variation.items())
                    tags = "".join(f"-{k}_{_id_value(v)}" for k, v in variant)
                    for seed in campaign.seeds:
                        run_id = f"c{c}-{ctrl}{tags}-s{seed}"
                        if run_id in seen:
                            continue
                        seen.add(run_id)
                        spec = RunSpec(
                            controller=ctrl, condition=c, plant=plant_path,
                            duration=campaign.duration, seed=seed, options=options,
                            step=campaign.dt, out_dir=None, figure=campaign.figures,
                            plant_map=campaign.plant_map, start_values=start,
                            disturbance_scale=dscale,
                        )
                        runs.append(CampaignRun(run_id, spec, variant))
    return runs


# --------------------------------------------------------------------------- one run (a task)


@dataclass(frozen=True)
class RunOutcome:
    """What became of one run: a record (done) or an error message (failed).

    ``resumed``: the run was found done on disk and not made again.
    """

    run_id: str
    record: RunRecord | None
    error: str | None = None
    resumed: bool = False
    variant: tuple[tuple[str, object], ...] = ()

    @property
    def failed(self) -> bool:
        """True when the run raised instead of producing a result."""
        return self.record is None


def spec_document(run: CampaignRun) -> dict[str, object]:
    """The JSON document ``spec.json`` of a run (its id, variant and RunSpec without out_dir)."""
    spec = dataclasses.asdict(run.spec)
    spec.pop("out_dir")
    spec["start_values"] = [list(p) for p in run.spec.start_values]
    return json.loads(json.dumps({"format": "cosim-campaign-run/1", "run_id": run.run_id,
                                  "variant": [list(p) for p in run.variant], "spec": spec}))


def _set_numba_threads(n: int | None) -> None:
    if n is None:
        return
    import numba

    numba.set_num_threads(max(1, min(int(n), int(numba.config.NUMBA_NUM_THREADS))))


def _publish(tmp: Path, final: Path) -> None:
    """Move a finished run folder into place (replacing a failed or stale one)."""
    if final.exists():
        shutil.rmtree(final)
    os.rename(tmp, final)


def execute_run(run: CampaignRun, runs_dir: str, numba_threads: int | None = None) -> RunOutcome:
    """Make one run into ``runs_dir/<run_id>/`` (the Dask task); never raises for a run error.

    The run is written into a temporary folder and renamed when complete.
    When the run raises, ``runs_dir/<run_id>/failed.json`` records the
    message and traceback instead. ``numba_threads``: compiled-kernel
    threads in this worker (None: leave as is).
    """
    _set_numba_threads(numba_threads)
    root = Path(runs_dir)
    root.mkdir(parents=True, exist_ok=True)
    final = root / run.run_id
    tmp = root / f"{TMP_PREFIX}{run.run_id}-{uuid.uuid4().hex[:10]}"
    tmp.mkdir()
    try:
        record = run_one(dataclasses.replace(run.spec, out_dir=str(tmp)))
        if record.interrupted:
            raise RuntimeError(record.error or "interrupted")
        write_json(tmp / SPEC_JSON, spec_document(run))
        _publish(tmp, final)
        return RunOutcome(run.run_id, dataclasses.replace(record, out_dir=str(final)),
                          variant=run.variant)
    except Exception as exc:  # a failing run is recorded, the others go on
        message = f"{type(exc).__name__}: {exc}"
        shutil.rmtree(tmp, ignore_errors=True)
        record_failure(run, root, message, traceback.format_exc())
        return RunOutcome(run.run_id, None, message, variant=run.variant)


def record_failure(run: CampaignRun, runs_dir: Path, message: str, trace: str = "") -> None:
    """Write ``runs_dir/<run_id>/failed.json`` (atomically) with the run's error message."""
    tmp = Path(runs_dir) / f"{TMP_PREFIX}{run.run_id}-{uuid.uuid4().hex[:10]}"
    tmp.mkdir(parents=True)
    doc = spec_document(run)
    doc.update({"error": message, "traceback": trace,
                "failed_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())})
    write_json(tmp / FAILED_JSON, doc)
    _publish(tmp, Path(runs_dir) / run.run_id)


def run_status(run_dir: Path) -> str | None:
    """``"done"``, ``"failed"`` or None (not made) for a run folder."""
    if all((run_dir / f).is_file() for f in (RESULT_CSV, RUN_JSON, SPEC_JSON)):
        return "done"
    if (run_dir / FAILED_JSON).is_file():
        return "failed"
    return None


def load_record(run_dir: Path, condition: int) -> RunRecord:
    """The :class:`RunRecord` of a finished run folder, from its ``run.json``."""
    meta = json.loads((run_dir / RUN_JSON).read_text())
    n_steps = int(meta["rows"]["n_steps"])
    peak = meta.get("max_abs_angle_deg") or {}
    return RunRecord(
        controller=meta["controller"], condition=condition, seed=int(meta["seed"] or 0),
        complete=bool(meta["complete"]), interrupted=bool(meta["interrupted"]),
        error=meta["error"],
        indices=Indices.from_dict(meta["indices"]) if n_steps > 0 else None,
        max_abs_angle_deg=tuple(math.nan if peak.get(a) is None else float(peak[a])
                                for a in ANGLES),  # type: ignore[arg-type]
        own_divergence=meta["divergence"],
        wall_time=math.nan if meta.get("wall_time_s") is None else float(meta["wall_time_s"]),
        out_dir=str(run_dir),
    )


# --------------------------------------------------------------------------- many runs


@dataclass(frozen=True)
class CampaignResult:
    """Outcome of :func:`execute_runs`: one :class:`RunOutcome` per run that got one.

    ``wall_time`` [s] of this session; ``workers`` x ``threads`` the
    cluster used (threads None on an external cluster); ``interrupted``:
    stopped by Ctrl-C before every run finished.
    """

    runs: tuple[CampaignRun, ...]
    outcomes: tuple[RunOutcome, ...]
    wall_time: float
    workers: int
    threads: int | None
    scheduler: str
    interrupted: bool = False
    made: int = 0
    resumed: int = 0
    extra: dict = field(default_factory=dict)

    @property
    def records(self) -> list[RunRecord]:
        """Records of the runs that produced a result, in run order."""
        return [o.record for o in self.outcomes if o.record is not None]

    @property
    def failures(self) -> list[RunOutcome]:
        """Runs that raised."""
        return [o for o in self.outcomes if o.failed]


def cluster_size(workers: int | None = None, cores: int | None = None) -> tuple[int, int]:
    """(worker processes, compiled-kernel threads per worker) for a local cluster.

    Default: one worker per core, one thread each; with ``workers`` given,
    threads = cores // workers (at least 1), so workers x threads <= cores
    whenever workers <= cores.
    """
    if cores is None:
        try:
            cores = len(os.sched_getaffinity(0))
        except AttributeError:  # not on Linux
            cores = os.cpu_count() or 1
    if workers is None:
        workers = cores
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise CampaignError(f"workers must be an integer >= 1, got {workers!r}")
    return workers, max(1, cores // workers)


@contextlib.contextmanager
def _workers_ignore_ctrl_c() -> Iterator[None]:
    """Ignore SIGINT while worker processes are started, so that they inherit it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _check_existing(run: CampaignRun, run_dir: Path) -> None:
    stored = json.loads((run_dir / SPEC_JSON).read_text())
    old = dict(stored.get("spec") or {})
    new = dict(spec_document(run)["spec"])  # type: ignore[call-overload]
    for doc in (old, new):  # what does not change the result
        for loose in ("figure", "plant_process", "step_timeout"):
            doc.pop(loose, None)
        for key in ("file", "file_sha256", "identification"):  # provenance, not options
            doc.get("options", {}).pop(key, None)
    old, new = _leaves(old), _leaves(new)
    if old != new:
        diff = [k for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)]
        k = diff[0] if diff else "?"
        raise CampaignError(
            f"{run_dir}: this run was made with other settings ({k}: {old.get(k)!r} there, "
            f"{new.get(k)!r} now); use another --out folder or delete the old one")


def _leaves(doc: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """A nested dict flattened to dotted keys (``options.sampling.samples``)."""
    out: dict[str, Any] = {}
    for k, val in doc.items():
        if isinstance(val, Mapping):
            out.update(_leaves(val, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = val
    return out


def local_cluster(n_workers: int, threads: int) -> LocalCluster:
    """A Dask ``LocalCluster`` of ``n_workers`` processes, one Dask thread each, whose
    compiled kernels run ``threads`` numba threads.

    The thread count must be in a worker's environment before its process starts
    (it may import numba while it starts, e.g. by re-importing the ``cosim`` script,
    and numba refuses a changed NUMBA_NUM_THREADS at its first compile), so it goes
    through ``distributed.nanny.pre-spawn-environ``, not ``env=`` (applied after the
    start). The nanny writes those variables into this process's environment too;
    they are put back.
    """
    import dask
    from dask.distributed import LocalCluster

    spawn_env = {**dask.config.get("distributed.nanny.pre-spawn-environ", {}),
                 "NUMBA_NUM_THREADS": str(threads)}
    saved = os.environ.get("NUMBA_NUM_THREADS")
    try:
        with dask.config.set({"distributed.nanny.pre-spawn-environ": spawn_env}):
            return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                dashboard_address=None, silence_logs=40)
    finally:
        if saved is None:
            os.environ.pop("NUMBA_NUM_THREADS", None)
        else:
            os.environ["NUMBA_NUM_THREADS"] = saved
def _finished_on_disk(run: CampaignRun, run_dir: Path, since: float) -> RunOutcome | None:
    """The outcome of ``run`` when its folder holds a run with its settings finished
    after ``since`` (``time.time()``)."""
    if run_status(run_dir) != "done" or (run_dir / RUN_JSON).stat().st_mtime < since:
        return None
    try:
        _check_existing(run, run_dir)
    except CampaignError:
        return None
    return RunOutcome(run.run_id, load_record(run_dir, run.spec.condition), variant=run.variant)


def execute_runs(
    runs: Sequence[CampaignRun],
    runs_dir: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = True,
    desc: str = "campaign",
    redo_changed: bool = False,
    resume: bool = True,
    log: Callable[[str], None] | None = None,
    on_outcome: Callable[[RunOutcome], None] | None = None,
) -> CampaignResult:
    """Run ``runs`` as Dask tasks into ``runs_dir/<run_id>/``, skipping those already done.

    ``scheduler``: address of a running Dask scheduler (``tcp://host:8786``);
    None starts a ``LocalCluster`` of ``workers`` processes (see
    :func:`cluster_size`) with one Dask thread each and the compiled
    kernel's threads set per worker. Runs found done are loaded, not made
    again; failed ones are retried. A done run folder made with other
    settings raises :class:`CampaignError`, or is made again when
    ``redo_changed``; with ``resume=False`` every run is made again.
    ``progress``: a progress bar with ETA on stderr; ``log``: where the
    one-line notes go (default stderr); ``on_outcome``: called with each
    :class:`RunOutcome` as it arrives (resumed ones first). Ctrl-C stops the
    campaign and returns what finished (``interrupted``), including runs
    that a worker finished on disk while the session shut down.
    """
    from tqdm import tqdm

    say = log or (lambda text: print(text, file=sys.stderr))
    t0 = time.perf_counter()
    session_start = time.time()
    root = Path(runs_dir)
    root.mkdir(parents=True, exist_ok=True)
    ids = [r.run_id for r in runs]
    if len(set(ids)) != len(ids):
        raise CampaignError("two runs of the campaign have the same run id")
    for stale in root.glob(f"{TMP_PREFIX}*"):  # half-written runs of an interrupted session
        shutil.rmtree(stale, ignore_errors=True)
    done: dict[str, RunOutcome] = {}
    todo: list[CampaignRun] = []
    retried = 0
    for run in runs:
        run_dir = root / run.run_id
        status = run_status(run_dir)
        if status == "done" and resume:
            try:
                _check_existing(run, run_dir)
            except CampaignError:
                if not redo_changed:
                    raise
                todo.append(run)
                continue
            done[run.run_id] = RunOutcome(run.run_id, load_record(run_dir, run.spec.condition),
                                          resumed=True, variant=run.variant)
        else:
            retried += status == "failed"
            todo.append(run)
    outcomes: dict[str, RunOutcome] = dict(done)
    if on_outcome is not None:
        for o in done.values():
            on_outcome(o)
    interrupted = False
    if not todo:
        n_workers, threads = 0, None
        where = "nothing to run"
    elif scheduler is None:
        n_workers, threads = cluster_size(workers, None)
        n_workers = max(1, min(n_workers, len(todo))) if workers is None else n_workers
        where = f"LocalCluster of {n_workers} worker process(es) x {threads} kernel thread(s)"
    else:
        n_workers, threads = 0, None
        where = f"Dask scheduler {scheduler}"
    if done or retried:
        say(f"{desc}: {len(runs)} runs; {len(done)} already done (skipped), {retried} failed "
            f"before (retried), {len(todo)} to run")
    if todo:
        say(f"{desc}: {len(todo)} run(s) on {where}")
        cluster = client = None
        bar = tqdm(total=len(todo), unit="run", desc=desc, file=sys.stderr, disable=not progress,
                   smoothing=0.0)
        try:
            from dask.distributed import Client, as_completed

            if scheduler is None:
                with _workers_ignore_ctrl_c():  # Ctrl-C stops the client, which closes them
                    cluster = local_cluster(n_workers, threads)
                client = Client(cluster)
            else:
                try:
                    client = Client(scheduler, timeout=30)
                except (OSError, TimeoutError) as exc:
                    raise CampaignError(f"cannot connect to the Dask scheduler {scheduler}: "
                                        f"{exc}") from None
                n_workers = len(client.scheduler_info().get("workers", {}))
            futures = {
                client.submit(execute_run, run, str(root), threads, pure=False,
                              key=f"{run.run_id}-{uuid.uuid4().hex[:8]}"): run
                for run in todo
            }
            failed = 0
            for fut in as_completed(futures):
                run = futures[fut]
                try:
                    out = fut.result()
                except Exception as exc:  # the worker died (crash in the FMU, killed, ...)
                    message = f"worker lost: {type(exc).__name__}: {exc}"
                    record_failure(run, root, message)
                    out = RunOutcome(run.run_id, None, message, variant=run.variant)
                outcomes[run.run_id] = out
                failed += out.failed
                if on_outcome is not None:
                    on_outcome(out)
                bar.set_postfix_str(f"last {run.run_id}" + (f", {failed} failed" if failed
                                                            else ""), refresh=False)
                bar.update(1)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            bar.close()
            if client is not None:
                client.close()
            if cluster is not None:
                cluster.close()
    if interrupted:  # runs that finished while the session shut down are on disk
        for run in todo:
            if run.run_id not in outcomes:
                found = _finished_on_disk(run, root / run.run_id, session_start)
                if found is not None:
                    outcomes[run.run_id] = found
    ordered = tuple(outcomes[r.run_id] for r in runs if r.run_id in outcomes)
    return CampaignResult(
        runs=tuple(runs), outcomes=ordered, wall_time=time.perf_counter() - t0,
        workers=n_workers, threads=threads, scheduler=scheduler or "LocalCluster",
        interrupted=interrupted, made=len(ordered) - len(done), resumed=len(done),
    )


# --------------------------------------------------------------------------- summary


def variant_label(variant: Iterable[tuple[str, object]]) -> str:
    """``"noise = held, J_scale = 1.3"``; ``"nominal"`` for the empty variant."""
    parts = [f"{k} = {_id_value(v)}" for k, v in variant]
    return ", ".join(parts) if parts else "nominal"


@dataclass(frozen=True)
class SummaryRow:
    """Statistics of one (variant, condition, controller, angle) over seeds, per-step convention.

    ``mean``/``std``: index name -> value over non-diverged runs (std ddof = 1,
    NaN with fewer than two); ``peak_u_*``: peak |u| [N m] of the axis
    belonging to the angle (phi - x, theta - y, psi - z).
    """

    variant: tuple[tuple[str, object], ...]
    condition: int
    controller: str
    angle: str
    runs: int
    diverged: int
    failed: int
    mean: dict[str, float]
    std: dict[str, float]
    peak_u_mean: float
    peak_u_std: float


def _groups(result: CampaignResult) -> dict[tuple, list[RunOutcome]]:
    """Outcomes per variant of the grid.

    The groups are the variants not contained in a larger one; a run joins
    every group its own variant agrees with, so a baseline (which takes no
    controller setting) appears beside the sampling controllers of each
    setting axis value.
    """
    variants = list(dict.fromkeys(r.variant for r in result.runs))
    sets = [set(v) for v in variants]
    keys = [v for v, sv in zip(variants, sets, strict=True)
            if not any(sv < other for other in sets)]
    groups: dict[tuple, list[RunOutcome]] = {k: [] for k in keys}
    variant_of = {r.run_id: set(r.variant) for r in result.runs}
    for o in result.outcomes:
        for k in keys:
            if variant_of[o.run_id] <= set(k):
                groups[k].append(o)
    return groups


def summary_rows(result: CampaignResult, outlier_factor: float = 10.0) -> list[SummaryRow]:
    """Per variant, condition, controller and angle: mean and std of every index over seeds."""
    rows: list[SummaryRow] = []
    conds = list(dict.fromkeys(r.spec.condition for r in result.runs))
    ctrls = list(dict.fromkeys(r.spec.controller for r in result.runs))
    cell_of = {r.run_id: (r.spec.condition, r.spec.controller) for r in result.runs}
    for variant, outs in _groups(result).items():
        recs = [o.record for o in outs if o.record is not None]
        reasons = divergence_reasons(recs, outlier_factor)
        for c in sorted(conds):
            for ctrl in ctrls:
                mine = [i for i, r in enumerate(recs) if r.condition == c and r.controller == ctrl]
                n_failed = sum(1 for o in outs if o.failed and cell_of[o.run_id] == (c, ctrl))
                if not mine and not n_failed:
                    continue
                good = [recs[i].indices for i in mine if reasons[i] is None]
                for a, angle in enumerate(ANGLES):
                    mean, std = {}, {}
                    for name, attr in zip(INDEX_NAMES, ("ise", "itae", "iae"), strict=True):
                        vals = np.array([getattr(g, attr)[a] for g in good])
                        mean[name], std[name] = _mean_std(vals)
                    pm, ps = _mean_std(np.array([g.peak_u[a] for g in good]))
                    rows.append(SummaryRow(variant, c, ctrl, angle, len(mine) + n_failed,
                                           sum(reasons[i] is not None for i in mine), n_failed,
                                           mean, std, pm, ps))
    return rows


def _mean_std(vals: np.ndarray) -> tuple[float, float]:
    mean = float(vals.mean()) if vals.size else math.nan
    std = float(vals.std(ddof=1)) if vals.size > 1 else math.nan
    return mean, std


def _num(v: float) -> str:
    return f"{v:.10g}" if math.isfinite(v) else ""


def write_summary(result: CampaignResult, out_dir: str | Path, *, title: str,
                  outlier_factor: float = 10.0, source: str | None = None,
                  sessions: Sequence[Mapping[str, object]] = ()) -> dict[str, Path]:
    """Write ``summary.md``, ``summary.csv`` and ``runs.csv`` into ``out_dir``; return paths.

    ``sessions``: earlier and this session's records of ``campaign.json``
    (their wall times are summed in summary.md).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = summary_rows(result, outlier_factor)
    axes = list(dict.fromkeys(k for r in result.runs for k, _ in r.variant))
    with open(out / SUMMARY_CSV, "w", newline="") as fh:
        w = csv.writer(fh)
        head = ["variant", *axes, "condition", "controller", "angle", "runs", "diverged",
                "failed"]
        for n in INDEX_NAMES:
            head += [f"{n}_mean", f"{n}_std"]
        head += ["peak_u_axis", "peak_u_mean_Nm", "peak_u_std_Nm"]
        w.writerow(head)
        for r in rows:
            v = dict(r.variant)
            line: list[object] = [variant_label(r.variant),
                                  *[_id_value(v[k]) if k in v else "" for k in axes],
                                  r.condition, r.controller, r.angle, r.runs, r.diverged,
                                  r.failed]
            for n in INDEX_NAMES:
                line += [_num(r.mean[n]), _num(r.std[n])]
            line += [AXES[ANGLES.index(r.angle)], _num(r.peak_u_mean), _num(r.peak_u_std)]
            w.writerow(line)

    groups = _groups(result)
    spec_of = {r.run_id: r.spec for r in result.runs}
    with open(out / RUNS_CSV, "w", newline="") as fh:
        w = csv.writer(fh)
        head = ["run_id", "variant", "condition", "controller", "seed", "status", "reason"]
        head += [f"{n}_{a}" for n in INDEX_NAMES for a in ANGLES]
        head += [f"peak_u_{ax}" for ax in AXES] + ["wall_time_s"]
        w.writerow(head)
        for variant, outs in groups.items():
            recs = [o for o in outs if o.record is not None]
            reasons = dict(zip([o.run_id for o in recs],
                               divergence_reasons([o.record for o in recs],  # type: ignore[misc]
                                                  outlier_factor), strict=True))
            for o in outs:
                s = spec_of[o.run_id]
                line = [o.run_id, variant_label(variant), s.condition, s.controller, s.seed]
                if o.record is None:
                    line += ["failed", o.error or ""] + [""] * 13
                else:
                    why = reasons[o.run_id]
                    line += ["diverged" if why else "done", why or ""]
                    ind = o.record.indices
                    if ind is None:
                        line += [""] * 12
                    else:
                        line += [_num(float(getattr(ind, n.lower())[i])) for n in INDEX_NAMES
                                 for i in range(3)]
                        line += [_num(float(v)) for v in ind.peak_u]
                    line.append(_num(o.record.wall_time))
                w.writerow(line)

    n_runs, n_out = len(result.runs), len(result.outcomes)
    failures = result.failures
    lines = [f"# {title}", ""]
    if source:
        lines.append(f"Campaign file: `{source}`.")
    lines += [
        f"Runs: {n_runs} in the grid; {n_out - len(failures)} with a result "
        f"({result.resumed} resumed from disk, {result.made - len(failures)} made in this "
        f"session), {len(failures)} failed, {n_runs - n_out} not run"
        + (" (interrupted)" if result.interrupted else "") + ".",
        f"Wall time of this session: {result.wall_time:.1f} s ({_where(result)}); "
        f"sum of the run wall times: {_run_wall(result):.1f} s.",
    ]
    if len(sessions) > 1:
        total = sum(float(s.get("wall_time_s") or 0.0) for s in sessions)  # type: ignore[arg-type]
        lines.append(f"Wall time over all {len(sessions)} sessions of this campaign: "
                     f"{total:.1f} s.")
    lines.append("")
    conds = sorted(dict.fromkeys(r.spec.condition for r in result.runs))
    ctrls = list(dict.fromkeys(r.spec.controller for r in result.runs))
    for variant, outs in groups.items():
        recs = [o.record for o in outs if o.record is not None]
        table = build_table(recs, conds, ctrls, outlier_factor)
        text = format_table_md(table, f"Variant: {variant_label(variant)}")
        lines += ["#" + text.rstrip("\n"), ""]
    if failures:
        lines += ["## Failed runs (retried when the campaign is started again)", ""]
        lines += [f"- {o.run_id}: {o.error}" for o in failures]
        lines.append("")
    (out / SUMMARY_MD).write_text("\n".join(lines))
    return {"md": out / SUMMARY_MD, "csv": out / SUMMARY_CSV, "runs": out / RUNS_CSV}


def _where(result: CampaignResult) -> str:
    if result.made == 0:
        return "nothing left to run"
    if result.scheduler == "LocalCluster":
        return f"a LocalCluster of {result.workers} worker(s) x {result.threads} thread(s)"
    return f"the Dask cluster at {result.scheduler} ({result.workers} worker(s))"


def _run_wall(result: CampaignResult) -> float:
    return float(sum(o.record.wall_time for o in result.outcomes
                     if o.record is not None and math.isfinite(o.record.wall_time)))


def _append_session(out: Path, campaign: Campaign, result: CampaignResult) -> list[dict]:
    path = out / CAMPAIGN_JSON
    doc: dict[str, object] = {"format": "cosim-campaign/1", "name": campaign.name,
                              "source": campaign.source, "sessions": []}
    if path.is_file():
        with contextlib.suppress(json.JSONDecodeError):
            doc = json.loads(path.read_text())
    sessions = list(doc.get("sessions", []))  # type: ignore[call-overload]
    sessions.append({
        "started_utc": result.extra.get("started_utc"),
        "wall_time_s": result.wall_time, "scheduler": result.scheduler,
        "workers": result.workers, "threads_per_worker": result.threads,
        "runs": len(result.runs), "made": result.made, "resumed": result.resumed,
        "failed": len(result.failures), "interrupted": result.interrupted,
    })
    doc["sessions"] = sessions
    doc["total_wall_time_s"] = float(sum(s["wall_time_s"] for s in sessions))
    write_json(path, doc)
    return sessions


def run_campaign(
    campaign: Campaign,
    out_dir: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    plant: str | Path | None = None,
    progress: bool = True,
    runs: Sequence[CampaignRun] | None = None,
) -> CampaignResult:
    """Run a whole campaign into ``out_dir`` (``runs/<id>/``, ``summary.md``/``.csv``).

    ``plant``: the FMU when the campaign names none; ``runs``: the runs to
    make (default :func:`expand`); see :func:`execute_runs` for the rest.
    """
    out = Path(out_dir)
    the_runs = list(expand(campaign, plant)) if runs is None else list(runs)
    started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    result = execute_runs(the_runs, out / "runs", scheduler=scheduler, workers=workers,
                          progress=progress, desc=campaign.name)
    result.extra["started_utc"] = started
    src = Path(campaign.source)
    if src.is_file() and src.resolve() != (out / "campaign.toml").resolve():
        shutil.copyfile(src, out / "campaign.toml")
    sessions = _append_session(out, campaign, result)
    write_summary(result, out, title=f"Campaign {campaign.name}: {campaign.duration:g} s per run",
                  outlier_factor=campaign.outlier_factor, source=campaign.source,
                  sessions=sessions)
    return result


def default_out_dir(campaign: Campaign) -> Path:
    """``results/<campaign name>`` (characters other than letters, digits, ``._-`` as ``_``)."""
    safe = "".join(ch if ch.isalnum() or ch in "._-" else "_" for ch in campaign.name)
    return Path("results") / (safe or "campaign")


def campaign_command(spec_file: str | Path, *, scheduler: str | None = None,
                     workers: int | None = None, out: str | Path | None = None) -> int:
    """``cosim campaign SPEC.toml``: run, summarise, print; returns the exit status.

    0: every run has a result (diverged runs included); 1: some runs failed
    (recorded in their folder, retried when started again); 130: interrupted.
    Raises :class:`CampaignError` for a bad campaign file or folder.
    """
    campaign = load_campaign(spec_file)
    if workers is not None and scheduler is not None:
        raise CampaignError("--workers sizes a local cluster; it cannot be used with "
                            "--scheduler (the external cluster has its own workers)")
    plant = None
    if campaign.plant is None:
        from plant_fmu.build import ensure_fmu

        plant = ensure_fmu()
    out_dir = Path(out) if out is not None else default_out_dir(campaign)
    try:
        check_run_memory(campaign.duration, campaign.dt, "[campaign] duration")
        check_out_dir(out_dir)
    except PreflightError as exc:
        raise CampaignError(str(exc)) from None
    result = run_campaign(campaign, out_dir, scheduler=scheduler, workers=workers, plant=plant)
    print((out_dir / SUMMARY_MD).read_text(), end="")
    print(f"wrote {out_dir / SUMMARY_MD}, {out_dir / SUMMARY_CSV}, {out_dir / RUNS_CSV} and "
          f"{len(result.outcomes)} run folder(s) under {out_dir / 'runs'}")
    if result.interrupted:
        print("cosim campaign: interrupted; finished runs are kept, start it again to go on",
              file=sys.stderr)
        return 130
    if result.failures:
        print(f"cosim campaign: {len(result.failures)} run(s) failed (see their failed.json); "
              "they are retried when the campaign is started again", file=sys.stderr)
        return 1
    return 0
