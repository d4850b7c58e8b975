"""The controller file: one definition of the options, defaults, layering, validation, TOML.

Every validation message of :mod:`cosim.controller_config` (and of the shared
helper :mod:`rmcmpc.validate` through it) has a case here; the command-line
and campaign ones are at the end.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import subprocess
import tomllib
from pathlib import Path

import cli_run
import numpy as np
import pytest

from cosim.controller_config import (
    FLAGS,
    ConfigError,
    ControllerConfig,
    accepted,
    build_config,
    check_period,
    load_controller_config,
    nest,
    options,
)
from cosim.controllers import make_controller, sampling_config, switching_design
from rmcmpc.baselines.lqr import LQRConfig
from rmcmpc.config import RMCMPCConfig
from rmcmpc.models import QuadrotorParams

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "controller.toml"


# --------------------------------------------------------------------------- defaults


def test_defaults_are_table_2_and_the_paper_fit_preset() -> None:
    c = ControllerConfig()
    t2 = RMCMPCConfig()
    assert c.dt == t2.dt and c.params() == QuadrotorParams()
    s = c.sampling
    assert (s.samples, s.horizon, s.elite, s.noise, s.dtype) == (500, 100, 10, "iid", "auto")
    assert (s.preset, s.sigma, s.iterations) == ("paper-fit", 0.01, 3)
    assert c.for_timing().sampling.dtype == "float64"  # the paper's experiment's
    for name in ("Q_n", "R_n", "S_n", "Q_s", "R_s"):
        assert getattr(c.weights, name) == getattr(t2, name)
    assert c.baselines.Q_lqr == LQRConfig().Q and c.baselines.R_lqr == LQRConfig().R
    assert c.model.name == "rigid6"


def test_auto_dtype_is_float32_only_in_a_timed_run() -> None:
    """``dtype = "auto"`` rolls out in float32 under a deadline or when paced, in float64
    otherwise; a dtype the user chose stays."""
    c = ControllerConfig()
    timed = c.with_overrides(deadline=0.0018)
    assert c.for_timing().sampling.dtype == "float64"
    assert c.for_timing(realtime=True).sampling.dtype == "float32"
    assert timed.for_timing().sampling.dtype == "float32"
    chosen = timed.with_overrides(dtype="float64")
    assert chosen.for_timing(realtime=True) == chosen
    assert sampling_config(timed, RMCMPCConfig).dtype == "float32"
    assert sampling_config(c, RMCMPCConfig).dtype == "float64"


def test_example_file_loads_and_equals_the_defaults() -> None:
    c = load_controller_config(EXAMPLE)
    assert c == ControllerConfig()
    assert c.file == str(EXAMPLE)
    assert c.file_sha256 == hashlib.sha256(EXAMPLE.read_bytes()).hexdigest()
    # it is a *full* example: every table and key of the schema is written in it
    text = EXAMPLE.read_text()
    doc = tomllib.loads(text)
    for opt in options():
        if opt.default is None:  # absent means "none": shown commented out
            assert f"# {opt.key} = " in text, opt.path
            continue
        assert (opt.key in doc) if not opt.table else (opt.key in doc[opt.table]), opt.path


def test_default_sampling_controllers_match_the_previous_construction() -> None:
    """make_controller() without options builds exactly Table 2 + apply_preset('paper-fit')."""
    from rmcmpc.config import apply_preset

    for name in ("rmcmpc", "mcmpc"):
        ctrl = make_controller(name, seed=4)
        assert ctrl.config == apply_preset(type(ctrl.config)(seed=4), "paper-fit")


# --------------------------------------------------------------------------- layering


def test_an_override_changes_only_the_key_it_names() -> None:
    # the old bug: --iterations 5 dropped the preset and sampled with sigma = 0.1
    cfg = make_controller("mcmpc", iterations=5).config
    assert (cfg.sigma, cfg.iterations, cfg.samples) == (0.01, 5, 500)
    assert cfg.preset is None  # no longer paper-fit's values
    # a preset fills sigma and iterations where no layer gives them ...
    lit = build_config(nest({"preset": "paper-literal"})).sampling
    assert (lit.sigma, lit.iterations) == (0.1, 1)
    # ... but not over a value a lower layer gave
    mixed = build_config({"sampling": {"sigma": 0.05}}, nest({"preset": "paper-literal"}))
    assert (mixed.sampling.sigma, mixed.sampling.iterations) == (0.05, 1)
    # later layers win, key by key
    c = build_config({"sampling": {"samples": 64, "horizon": 8}}, {"sampling": {"samples": 32}})
    assert (c.sampling.samples, c.sampling.horizon) == (32, 8)
    assert c.with_overrides(horizon=9).sampling == dataclasses.replace(c.sampling, horizon=9)


def test_flags_override_the_file_which_overrides_the_defaults(tmp_path: Path) -> None:
    f = tmp_path / "v.toml"
    f.write_text("[sampling]\nsamples = 64\nsigma = 0.02\n[model]\nJ_xx = 0.013\n")
    c = load_controller_config(f, {"samples": 32, "J_yy": 0.02})
    assert (c.sampling.samples, c.sampling.sigma, c.sampling.iterations) == (32, 0.02, 3)
    assert (c.model.J_xx, c.model.J_yy, c.model.J_zz) == (0.013, 0.02, 0.015)


def test_options_are_defined_once_and_everything_derives_from_them() -> None:
    from cosim.cli import build_parser

    names = [o.flag for o in options()]
    assert len(names) == len(set(names)) and set(names) == set(FLAGS)
    parser = build_parser()
    sub = parser._subparsers._group_actions[0].choices  # type: ignore[union-attr]
    for cmd in ("run", "table"):
        flags = {s for a in sub[cmd]._actions for s in a.option_strings}
        for o in options():
            assert (o.cli_flag in flags) if o.cli_flag else o.kind == "matrix", o.flag
        # the old flags keep their names
        assert {"--samples", "--horizon", "--preset", "--sigma", "--iterations", "--model",
                "--noise", "--ar-coeff", "--dtype", "--controller-config"} <= flags
    assert accepted("lqr") == {"dt", "J_xx", "J_yy", "J_zz", "Q_lqr", "R_lqr", "deadline",
                               "u_min", "u_max"}
    assert "sigma" in accepted("mcmpc") and "S_n" not in accepted("mcmpc")


# --------------------------------------------------------------------------- TOML out


def test_printed_toml_reads_back_to_the_same_configuration() -> None:
    odd = build_config({
        "dt": 0.004,
        "model": {"name": "lagged9", "J_xx": 0.013, "T_a": 0.03},
        "sampling": {"preset": "paper-literal", "samples": 64, "elite": 7, "noise": "ar1",
                     "ar_coeff": -0.25},
        "weights": {"Q_n": (np.eye(6) + 0.1 * np.ones((6, 6))).tolist(),
                    "S_n": [[10, 1, 0, 8, 0, 0], [0, 10, 0, 0, 8, 0], [0, 0, 10, 0, 0, 8]]},
        "baselines": {"switching_gain": [50.0, 40.0, 30.5], "boundary_layer": 1.5},
        "identification": {"residual": 1.5e-7, "confidence": 0.99, "plant": 'a "b" \\ c',
                           "guid": "{1234}", "ok": True, "n": 3},
    })
    for c in (ControllerConfig(), odd):
        text = c.to_toml()
        back = build_config(tomllib.loads(text))
        assert back == c, text
        assert back.identification == c.identification
    assert odd.baselines.boundary_layer == (1.5, 1.5, 1.5)
    # only some tables, as `cosim identify` writes a vehicle: the rest stays Table 2
    part = odd.to_toml(("model", "identification"), header="identified")
    doc = tomllib.loads(part)
    assert part.startswith("# identified\n") and set(doc) == {"model", "identification"}
    back = build_config(doc)
    assert back.model == odd.model and back.sampling == ControllerConfig().sampling
    assert back.identification == odd.identification
    with pytest.raises(ValueError, match="unknown table 'modle'"):
        odd.to_toml(("modle",))
    assert json.loads(json.dumps(odd.to_dict()))["identification"]["plant"] == 'a "b" \\ c'


def test_cosim_config_print(tmp_path: Path) -> None:
    f = tmp_path / "v.toml"
    f.write_text("[model]\nJ_xx = 0.013\n[identification]\nresidual = 2e-6\n")
    p = _cosim("config", "--print", str(f))
    assert p.returncode == 0, p.stderr
    back = build_config(tomllib.loads(p.stdout))
    assert back == load_controller_config(f) and back.identification == (("residual", 2e-6),)
    assert "J_xx = 0.013" in p.stdout and "samples = 500" in p.stdout
    p = _cosim("config", "--print")
    assert p.returncode == 0 and build_config(tomllib.loads(p.stdout)) == ControllerConfig()
    f.write_text("[sampling]\nsample = 3\n")
    p = _cosim("config", str(f))
    assert p.returncode == 2
    assert p.stderr.strip().splitlines() == [
        f"cosim config: error: {f}: [sampling] sample: unknown key (did you mean samples?)"]


def test_constraints_reach_the_sampling_configuration_and_read_back(tmp_path: Path) -> None:
    f = tmp_path / "c.toml"
    f.write_text("[constraints]\nu_min = -0.2\nu_max = [0.2, 0.3, 0.25]\nangle_max = 0.7\n")
    c = load_controller_config(f, {"rate_max": 4.0})
    k = c.constraints
    assert (k.u_min, k.u_max) == ((-0.2, -0.2, -0.2), (0.2, 0.3, 0.25))
    assert (k.angle_max, k.rate_max, k.penalty) == (0.7, (4.0, 4.0, 4.0), None)
    cfg = make_controller("rmcmpc", c).config
    assert (cfg.u_min, cfg.u_max, cfg.angle_max, cfg.rate_max) == (
        k.u_min, k.u_max, 0.7, (4.0, 4.0, 4.0))
    lo, hi = cfg.input_bounds()
    assert lo.tolist() == [-0.2] * 3 and hi.tolist() == [0.2, 0.3, 0.25]
    bounds, weight = cfg.state_bounds()
    assert bounds.tolist() == [0.7, 0.7, math.inf, 4.0, 4.0, 4.0] and weight == 1e6
    back = build_config(tomllib.loads(c.to_toml()))
    assert back == c and back.constraints == k
    # absent keys: no constraint in the controller either (the paper's configuration)
    plain = make_controller("mcmpc").config
    assert plain.input_bounds()[1].tolist() == [math.inf] * 3
    assert plain.state_bounds()[1] == 0.0
    p = _cosim("config", "--print", str(f))
    assert p.returncode == 0 and "u_max = [0.2, 0.3, 0.25]" in p.stdout
    assert "# penalty = ..." in p.stdout and "# rate_max = ..." in p.stdout


def test_a_bound_below_the_disturbance_is_a_warning_per_axis() -> None:
    from cosim.controller_config import constraint_warnings
    from cosim.experiment import _scale_disturbance
    from cosim.scenario import condition

    c = build_config({"constraints": {"u_min": [-0.2, -0.04, -0.2], "u_max": 0.06}})
    amp = condition(2).disturbance.amplitude  # 0.05 N m
    said = constraint_warnings(c, amp, "rmcmpc")
    assert len(said) == 1 and said[0].startswith("[constraints] u_min = -0.04 N m on y is below "
                                                 "the disturbance amplitude 0.05 N m")
    scaled = _scale_disturbance(condition(2), 2.0).disturbance.amplitude  # 0.1 N m
    assert len(constraint_warnings(c, scaled, "mcmpc")) == 4  # u_max on x, y, z; u_min on y
    assert constraint_warnings(c, condition(1).disturbance.__dict__.get(
        "amplitude", (0.0, 0.0, 0.0)), "rmcmpc") == []
    assert constraint_warnings(ControllerConfig(), scaled, "rmcmpc") == []


# --------------------------------------------------------------------------- validation


BAD = [
    ({"smapling": {}}, "[smapling]: unknown table (did you mean sampling"),
    ({"dtt": 0.002}, "dtt: unknown key (did you mean dt?)"),
    ({"zzz": 1}, "zzz: unknown key (expected one of dt, model"),
    ({"model": 3}, "model: must be a table [model], got 3"),
    ({"sampling": {"sample": 3}}, "[sampling] sample: unknown key (did you mean samples?)"),
    ({"weights": {"Q_n": [1.0, 2.0]}}, "[weights] Q_n: must have shape (6, 6) (or a list of 6"),
    ({"weights": {"S_n": [1.0, 2.0, 3.0]}}, "[weights] S_n: must have shape (3, 6), got"),
    ({"weights": {"R_n": "big"}}, "[weights] R_n: must be a 3x3 matrix of numbers or a list"),
    ({"weights": {"R_s": [1.0, math.nan, 1.0]}}, "[weights] R_s: has non-finite entries"),
    ({"weights": {"Q_s": [[1, 2, 0], [0, 1, 0], [0, 0, 1]]}}, "[weights] Q_s: must be symmetric"),
    ({"weights": {"Q_n": [1, 1, 1, 1, 1, -1]}},
     "[weights] Q_n: must be positive semi-definite (no negative weights); its smallest"),
    ({"baselines": {"R_lqr": [1.0, 0.0, 1.0]}},
     "[baselines] R_lqr: must be positive definite; its smallest eigenvalue is 0"),
    ({"weights": {"S_n": [[10, 0, 0, 0, 0, 0], [0, 10, 0, 0, 8, 0], [0, 0, 10, 0, 0, 8]]}},
     "[weights] S_n: gives a singular S_n g"),
    ({"model": {"J_xx": 0.0}}, "[model] J_xx: must be a positive finite number [kg m^2], got 0.0"),
    ({"model": {"T_a": math.inf}}, "[model] T_a: must be a positive finite number [s], got inf"),
    ({"model": {"J_yy": "big"}}, "[model] J_yy: must be a positive finite number"),
    ({"dt": -0.002}, "dt: must be a positive finite number [s], got -0.002"),
    ({"model": {"name": "rigid7"}}, "[model] name: must be one of rigid6, lagged9, got 'rigid7'"),
    ({"sampling": {"samples": 0}}, "[sampling] samples: must be an integer >= 1, got 0"),
    ({"sampling": {"horizon": 2.5}}, "[sampling] horizon: must be an integer >= 1, got 2.5"),
    ({"sampling": {"iterations": True}}, "[sampling] iterations: must be an integer >= 1"),
    ({"sampling": {"sigma": -0.1}}, "[sampling] sigma: must be a positive finite number [N m]"),
    ({"sampling": {"preset": "fast"}}, "[sampling] preset: must be one of paper-literal, "),
    ({"sampling": {"dtype": "float16"}}, "[sampling] dtype: must be one of auto, float64"),
    ({"sampling": {"ar_coeff": 1.0}}, "[sampling] ar_coeff: must be a finite number in (-1, 1)"),
    ({"sampling": {"elite": 600}}, "[sampling] elite: P* = 600 must not exceed samples P = 500"),
    ({"baselines": {"disturbance_bound": -0.01}},
     "[baselines] disturbance_bound: must be a finite number >= 0 [N m], got -0.01"),
    ({"baselines": {"switching_gain": "Auto"}},
     "[baselines] switching_gain: must be \"auto\", a positive number or 3 [rad/s], got 'Auto'"),
    ({"baselines": {"switching_gain": [60.0, 60.0]}},
     "[baselines] switching_gain: must be a positive number or 3 positive numbers [rad/s], "
     "got shape (2,)"),
    ({"baselines": {"boundary_layer": [1.0, -1.0, 1.0]}},
     "[baselines] boundary_layer: must be positive and finite on every axis [rad]"),
    ({"baselines": {"boundary_layer": [[1.0]]}},
     "[baselines] boundary_layer: must be a positive number or 3 positive numbers"),
    ({"baselines": {"switching_gain": True}},
     "[baselines] switching_gain: must be a positive number or 3 positive numbers [rad/s], "
     "got True"),
    ({"baselines": {"boundary_layer": ["a", "b", "c"]}},
     "[baselines] boundary_layer: must be a positive number or 3 positive numbers [rad], got"),
    ({"baselines": {"margin": 0}}, "[baselines] margin: must be a positive finite number"),
    ({"identification": {"fit": {"a": 1}}},
     "[identification] fit: must be a string, number or boolean (provenance only)"),
    ({"constraints": {"u_min": 0.2, "u_max": 0.2}},
     "[constraints] u_max: must be above u_min on every axis; on x u_min = 0.2 >= u_max = 0.2"),
    ({"constraints": {"u_min": [-0.2, 0.5, -0.2], "u_max": 0.3}},
     "[constraints] u_max: must be above u_min on every axis; on y u_min = 0.5 >= u_max = 0.3"),
    ({"constraints": {"u_max": [0.2, 0.2]}},
     "[constraints] u_max: must be a number or 3 numbers [N m], got shape (2,)"),
    ({"constraints": {"u_min": math.inf}}, "[constraints] u_min: must be finite on every axis"),
    ({"constraints": {"u_max": "big"}}, "[constraints] u_max: must be a number or 3 numbers"),
    ({"constraints": {"u_max": True}}, "[constraints] u_max: must be a number or 3 numbers"),
    ({"constraints": {"angle_max": 0.0}},
     "[constraints] angle_max: must be a positive finite number [rad], got 0.0"),
    ({"constraints": {"angle_max": 1.6}},
     "[constraints] angle_max: must be below pi/2 rad (the Euler-angle singularity), got 1.6"),
    ({"constraints": {"rate_max": [5.0, -1.0, 5.0]}},
     "[constraints] rate_max: must be positive and finite on every axis [rad/s]"),
    ({"constraints": {"penalty": -1.0, "angle_max": 0.5}},
     "[constraints] penalty: must be a positive finite number, got -1.0"),
    ({"constraints": {"penalty": 1e3}},
     "[constraints] penalty: weighs a state-constraint violation, so it needs angle_max or "
     "rate_max"),
    ({"constraints": {"u_mx": 0.2}}, "[constraints] u_mx: unknown key (did you mean u_max"),
]


@pytest.mark.parametrize(("doc", "needle"), BAD)
def test_each_bad_value_is_one_line_naming_table_and_key(doc: dict, needle: str) -> None:
    with pytest.raises(ConfigError) as info:
        build_config(doc)
    msg = str(info.value)
    assert msg.startswith(needle) and "\n" not in msg, msg


def test_a_bad_constraint_in_a_file_is_one_line_and_exit_2(tmp_path: Path) -> None:
    f = tmp_path / "c.toml"
    f.write_text("[constraints]\nangle_max = -0.5\n")
    p = _cosim("config", str(f))
    assert p.returncode == 2
    assert p.stderr.strip().splitlines() == [
        f"cosim config: error: {f}: [constraints] angle_max: must be a positive finite number "
        "[rad], got -0.5"]


def test_file_errors_name_the_file(tmp_path: Path) -> None:
    f = tmp_path / "v.toml"
    with pytest.raises(ConfigError, match=r"v.toml: cannot read the controller file"):
        load_controller_config(f)
    f.write_text("[sampling\n")
    with pytest.raises(ConfigError, match=r"v.toml: not valid TOML"):
        load_controller_config(f)
    f.write_text("[sampling]\nelite = 40\n")
    with pytest.raises(ConfigError, match=r"v.toml: \[sampling\] elite: P\* = 40 must not "
                                          r"exceed samples P = 32$"):
        load_controller_config(f, {"samples": 32})


def test_unknown_flat_option_and_wrong_table_type() -> None:
    with pytest.raises(ConfigError, match=r"sample: unknown option \(did you mean samples\b"):
        nest({"sample": 3})
    with pytest.raises(ConfigError, match=r"\[model\] must be a ModelTable"):
        ControllerConfig(model={"J_xx": 1.0})  # type: ignore[arg-type]


def test_control_period_must_be_a_multiple_of_the_step() -> None:
    assert check_period(0.002, 0.002) == 1 and check_period(0.006, 0.002) == 3
    for dt, step in ((0.003, 0.002), (0.001, 0.002)):
        with pytest.raises(ConfigError, match=f"dt: the control period {dt:g} s is not a "
                                              f"multiple of the communication step 0.002 s"):
            check_period(dt, step)


def test_the_kernel_limits_are_reported_by_make_controller() -> None:
    with pytest.raises(ConfigError, match=r"samples x horizon \(P H = .*\) must not exceed"):
        make_controller("mcmpc", samples=2**21, horizon=2**10 + 1)
    with pytest.raises(ValueError, match="does not take option.* sigma"):
        make_controller("lqr", sigma=0.1)


# --------------------------------------------------------------------------- baselines


def test_auto_switching_design_gives_table_2_values_exactly() -> None:
    assert switching_design(ControllerConfig()) == ((60.0, 60.0, 60.0), (2.4, 2.4, 2.4))
    smc = make_controller("smc")
    assert smc.config.K == (60.0, 60.0, 60.0) and smc.config.phi_b == (2.4, 2.4, 2.4)


def test_baselines_are_designed_for_the_configured_vehicle() -> None:
    J = (0.013, 0.0143, 0.0195)
    c = build_config({"model": {"J_xx": J[0], "J_yy": J[1], "J_zz": J[2], "T_a": 0.03},
                      "baselines": {"disturbance_bound": 0.08}})
    # the auto rule: K = 1.5 x max_i 8 d / J_i (the x axis needs most), phi_b = 2 K T_a
    K = float(f"{1.5 * 8 * 0.08 / J[0]:.6g}")
    assert switching_design(c) == ((K,) * 3, (float(f"{2 * K * 0.03:.6g}"),) * 3)
    ismc = make_controller("ismc", c)
    assert ismc.config.params.J_xx == J[0] and ismc.config.K == (K,) * 3
    d = ismc.describe()
    assert d["surface_poles_re"] == pytest.approx([-1.25] * 3)
    # LQR on the new double integrators: K_rate = sqrt(2 J sqrt(q/r) + q_w/r) per axis
    lqr = make_controller("lqr", c)
    q, r, qw = 1e3, 1.6e4, 1.0
    expect = [math.sqrt(2 * j * math.sqrt(q / r) + qw / r) for j in J]
    np.testing.assert_allclose(np.diag(lqr.K[:, 3:]), expect, rtol=1e-6)
    np.testing.assert_allclose(np.diag(lqr.K[:, :3]), math.sqrt(q / r), rtol=1e-6)
    assert np.all(np.asarray(lqr.describe()["poles_re"]) < 0)
    # explicit gains are used as given
    fixed = c.with_overrides(switching_gain=(70.0, 60.0, 50.0), boundary_layer=2.0)
    assert switching_design(fixed) == ((70.0, 60.0, 50.0), (2.0, 2.0, 2.0))


def test_auto_gain_of_a_zero_bound_is_refused() -> None:
    with pytest.raises(ValueError, match="switching-gain rule gives K = 0"):
        make_controller("smc", disturbance_bound=0.0)


def test_sampling_controllers_predict_with_the_configured_vehicle() -> None:
    c = build_config({"model": {"name": "lagged9", "J_zz": 0.02, "T_a": 0.03},
                      "sampling": {"samples": 16, "horizon": 4, "elite": 2},
                      "weights": {"R_s": [5.0, 5.0, 5.0]}})
    r = make_controller("rmcmpc", c, seed=7)
    assert r.config.model == "lagged9" and r.config.params.J_zz == 0.02
    assert r.config.params.T_a == 0.03 and r.config.R_s[0][0] == 5.0 and r.config.seed == 7


# --------------------------------------------------------------------------- command line


def _cosim(*args: str) -> subprocess.CompletedProcess[str]:
    """``cosim ARGS`` run in this process (tests/cli_run.py), as subprocess.run reports it."""
    return cli_run.run(list(args))


def test_cosim_run_records_the_file_options_gains_and_step(quadrotor_fmu: Path,
                                                           tmp_path: Path) -> None:
    f = tmp_path / "vehicle.toml"
    f.write_text("dt = 0.004\n[model]\nJ_xx = 0.013\n[identification]\nresidual = 3e-7\n")
    out = tmp_path / "run"
    p = _cosim("run", "--controller", "ismc", "--condition", "2", "--duration", "0.04",
               "--controller-config", str(f), "--step", "0.002", "--J-yy", "0.0143",
               "--plant", str(quadrotor_fmu), "--out", str(out))
    assert p.returncode == 0, p.stderr
    meta = json.loads((out / "run.json").read_text())
    cc = meta["controller_config"]
    assert cc["options"]["file"] == {"path": str(f),
                                     "sha256": hashlib.sha256(f.read_bytes()).hexdigest()}
    assert cc["options"]["model"]["J_xx"] == 0.013 and cc["options"]["model"]["J_yy"] == 0.0143
    assert cc["options"]["identification"] == {"residual": 3e-7}
    assert cc["params"]["J_xx"] == 0.013 and cc["K"] == [46.1538] * 3
    assert len(cc["K_lqr"]) == 3 and len(cc["poles_re"]) == 6
    assert meta["plant"]["communication_step"] == 0.002
    assert meta["rows"]["n_steps"] == 10  # 0.04 s at the 4 ms control period


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--controller", "lqr", "--sigma", "0.1"],
         "controller 'lqr' does not take option(s) --sigma"),
        (["--controller", "mcmpc", "--dt", "0.003", "--step", "0.002"],
         "dt: the control period 0.003 s is not a multiple of the communication step 0.002 s"),
        (["--controller", "mcmpc", "--elite", "40", "--samples", "20"],
         "[sampling] elite: P* = 40 must not exceed samples P = 20"),
        (["--controller", "smc", "--switching-gain", "-3"],
         "argument --switching-gain: value must be positive and finite on every axis"),
        (["--controller", "mcmpc", "--samples", "x"], "argument --samples: 'x' is not a number"),
        (["--controller", "mcmpc", "--u-min", "0.3", "--u-max", "0.1,0.4,0.4"],
         "[constraints] u_max: must be above u_min on every axis; on x u_min = 0.3"),
        (["--controller", "rmcmpc", "--rate-max", "1,2"],
         "argument --rate-max: value must be a positive number or 3 positive numbers"),
        (["--controller", "lqr", "--angle-max", "0.5"],
         "controller 'lqr' does not take option(s) --angle-max"),
    ],
)
def test_cosim_run_bad_controller_options_exit_2(args: list[str], needle: str,
                                                 quadrotor_fmu: Path) -> None:
    p = _cosim("run", "--condition", "1", "--plant", str(quadrotor_fmu), *args)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], p.stderr


def test_cosim_table_refuses_a_flag_no_controller_takes(quadrotor_fmu: Path) -> None:
    p = _cosim("table", "--controllers", "lqr,smc", "--noise", "held", "--plant",
               str(quadrotor_fmu))
    assert p.returncode == 2
    assert p.stderr.strip().endswith("no controller of lqr, smc takes option(s) --noise")


def test_control_period_of_several_communication_steps(quadrotor_fmu: Path) -> None:
    """dt = 4 ms over a 2 ms FMU step: two FMU steps per command, 100 rows for 0.4 s."""
    from cosim.experiment import RunSpec, run_spec

    options = build_config({"dt": 0.004})
    sub = run_spec(RunSpec("lqr", 1, str(quadrotor_fmu), duration=0.4, options=options,
                           step=0.002, figure=False))
    one = run_spec(RunSpec("lqr", 1, str(quadrotor_fmu), duration=0.4, options=options,
                           figure=False))
    assert sub.complete and sub.n_steps == one.n_steps == 100
    np.testing.assert_allclose(np.diff(sub.t), 0.004)
    assert sub.plant["communication_step"] == 0.002 and one.plant["communication_step"] == 0.004
    # the same loop; the FMU's RK4 over 2 ms steps differs from one 4 ms step by ~1e-6
    diff = np.abs(sub.outputs - one.outputs).max()
    assert 0 < diff < 1e-4, diff


def test_cosim_run_warns_where_a_bound_is_below_the_disturbance(quadrotor_fmu: Path,
                                                                tmp_path: Path) -> None:
    """A warning per axis at the start, not an error; the run goes on, records the bounds
    and the command stays in the box."""
    f = tmp_path / "c.toml"
    f.write_text("[constraints]\nu_min = -0.2\nu_max = [0.2, 0.03, 0.2]\n")
    out = tmp_path / "run"
    p = _cosim("run", "--controller", "ismc", "--condition", "3", "--duration", "0.2",
               "--controller-config", str(f), "--plant", str(quadrotor_fmu), "--out", str(out))
    assert p.returncode == 0, p.stderr
    warned = [line for line in p.stderr.splitlines() if line.startswith("cosim: warning:")]
    assert warned == ["cosim: warning: [constraints] u_max = 0.03 N m on y is below the "
                      "disturbance amplitude 0.05 N m: ismc cannot hold attitude on that axis, "
                      "and the run will drift"]
    meta = json.loads((out / "run.json").read_text())
    assert meta["controller_config"]["options"]["constraints"]["u_max"] == [0.2, 0.03, 0.2]
    import csv

    rows = list(csv.DictReader((out / "result.csv").open()))
    u_y = [float(r["u_y"]) for r in rows if r.get("u_y")]
    assert u_y and max(u_y) == 0.03  # clipped at the bound, never beyond
    p = _cosim("run", "--controller", "ismc", "--condition", "1", "--duration", "0.02",
               "--controller-config", str(f), "--plant", str(quadrotor_fmu), "--out",
               str(tmp_path / "quiet"))
    assert p.returncode == 0 and "warning" not in p.stderr  # no disturbance: nothing to say
