"""The one registry of controller names the command line uses.

``make_controller("rmcmpc", seed=3, samples=200)`` builds a controller that
implements :class:`rmcmpc.interface.Controller`. Sampling controllers
(``rmcmpc``, ``mcmpc``) start from the paper's Table 2 configuration and use
the ``paper-fit`` preset (sigma = 0.01, 3 sampling iterations; SPEC section 9)
unless a preset, sigma or iterations is given: then that preset (or Table 2's
own values) with the given overrides. Options a controller does not use are
refused with a clear message rather than ignored.

To register another controller, add an entry to :data:`CONTROLLERS`: a
:class:`ControllerEntry` with a factory taking :class:`ControllerOptions` and
the names of the options it accepts.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType

from rmcmpc.interface import Controller

DEFAULT_PRESET = "paper-fit"
OPTION_NAMES = ("preset", "sigma", "iterations", "samples", "horizon", "model", "noise",
                "ar_coeff")


@dataclass(frozen=True)
class ControllerOptions:
    """Options of :func:`make_controller`; None means the controller's default.

    dt [s]; seed (int); preset (name); sigma (sampling standard deviation,
    N m); iterations (sampling iterations per control step); samples (P);
    horizon (H, steps); model ("rigid6" | "lagged9"); noise: sampling noise
    structure ("iid" | "held" | "ar1", see :mod:`rmcmpc.sampling`); ar_coeff:
    the AR(1) coefficient in (-1, 1) of the ``ar1`` structure.
    """

    dt: float = 0.002
    seed: int = 0
    preset: str | None = None
    sigma: float | None = None
    iterations: int | None = None
    samples: int | None = None
    horizon: int | None = None
    model: str | None = None
    noise: str | None = None
    ar_coeff: float | None = None


@dataclass(frozen=True)
class ControllerEntry:
    """A registered controller: its factory and the options (of OPTION_NAMES) it accepts."""

    factory: Callable[[ControllerOptions], Controller]
    accepts: frozenset[str]
    description: str


def _sampling_config(config_cls: type, opts: ControllerOptions) -> object:
    from rmcmpc.config import PRESETS, apply_preset

    base = {"dt": opts.dt, "seed": opts.seed}
    if opts.model is not None:
        base["model"] = opts.model
    if opts.noise is not None:
        base["noise"] = opts.noise
    if opts.ar_coeff is not None:
        base["ar_coeff"] = opts.ar_coeff
    config = config_cls(**base)
    preset = opts.preset
    if preset is None and opts.sigma is None and opts.iterations is None:
        preset = DEFAULT_PRESET
    if preset is not None:
        config = apply_preset(config, preset)
    overrides = {k: getattr(opts, k) for k in ("sigma", "iterations", "samples", "horizon")
                 if getattr(opts, k) is not None}
    if overrides:
        config = dataclasses.replace(config, **overrides)
        named = PRESETS.get(config.preset or "", {})
        if any(getattr(config, k) != v for k, v in named.items()):
            config = dataclasses.replace(config, preset=None)  # no longer that preset
    return config


def _make_mcmpc(opts: ControllerOptions) -> Controller:
    from rmcmpc.config import MCMPCConfig
    from rmcmpc.mcmpc import MCMPC

    return MCMPC(_sampling_config(MCMPCConfig, opts))


def _make_rmcmpc(opts: ControllerOptions) -> Controller:
    from rmcmpc.config import RMCMPCConfig
    from rmcmpc.rmcmpc import RMCMPC

    return RMCMPC(_sampling_config(RMCMPCConfig, opts))


def _make_lqr(opts: ControllerOptions) -> Controller:
    from rmcmpc.lqr import LQR, LQRConfig

    return LQR(LQRConfig(dt=opts.dt))


def _make_smc(opts: ControllerOptions) -> Controller:
    from rmcmpc.smc import SMC, SMCConfig

    return SMC(SMCConfig(dt=opts.dt))


def _make_ismc(opts: ControllerOptions) -> Controller:
    from rmcmpc.ismc import ISMC, ISMCConfig

    return ISMC(ISMCConfig(dt=opts.dt))


_SAMPLING = frozenset(OPTION_NAMES)
#: The classic baselines take none of the sampling options (deterministic, model rigid6).
_BASELINE: frozenset[str] = frozenset()

#: Controller name -> entry. The CLI's ``--controller`` choices.
CONTROLLERS: Mapping[str, ControllerEntry] = MappingProxyType({
    "rmcmpc": ControllerEntry(_make_rmcmpc, _SAMPLING,
                              "Robust Monte Carlo MPC (the paper's proposal, SPEC section 4)"),
    "mcmpc": ControllerEntry(_make_mcmpc, _SAMPLING,
                             "conventional Monte Carlo MPC (SPEC section 3)"),
    "lqr": ControllerEntry(_make_lqr, _BASELINE,
                           "LQR on the hover linearisation (python-control; SPEC section 7)"),
    "smc": ControllerEntry(_make_smc, _BASELINE,
                           "sliding-mode control with boundary layer (SPEC section 7)"),
    "ismc": ControllerEntry(_make_ismc, _BASELINE,
                            "integral sliding-mode control around the LQR (SPEC section 7)"),
})


def controller_names() -> tuple[str, ...]:
    """Registered controller names."""
    return tuple(CONTROLLERS)


def make_controller(
    name: str,
    *,
    dt: float = 0.002,
    seed: int = 0,
    preset: str | None = None,
    sigma: float | None = None,
    iterations: int | None = None,
    samples: int | None = None,
    horizon: int | None = None,
    model: str | None = "rigid6",
    noise: str | None = None,
    ar_coeff: float | None = None,
) -> Controller:
    """Build the controller registered as ``name`` with control period ``dt`` [s].

    Raises ValueError naming the problem for an unknown name, an option the
    controller does not use, or an invalid value (from the controller's own
    validated configuration).
    """
    entry = CONTROLLERS.get(name)
    if entry is None:
        raise ValueError(f"unknown controller {name!r}; choose one of {', '.join(CONTROLLERS)}")
    opts = ControllerOptions(dt=dt, seed=seed, preset=preset, sigma=sigma, iterations=iterations,
                             samples=samples, horizon=horizon, model=model, noise=noise,
                             ar_coeff=ar_coeff)
    unused = [k for k in OPTION_NAMES if getattr(opts, k) is not None and k not in entry.accepts
              and not (k == "model" and opts.model == "rigid6")]
    if unused:
        raise ValueError(f"controller {name!r} does not take option(s) {', '.join(unused)}")
    try:
        return entry.factory(opts)
    except (TypeError, KeyError) as exc:
        raise ValueError(f"cannot configure controller {name!r}: {exc}") from exc
