"""FMI co-simulation of quadrotor attitude control (method.md sections 5, 6, 8).

From Python, one call runs an experiment: :func:`cosim.simulate` returns a
:class:`cosim.Result` (see :mod:`cosim.api`). Both load on first use, so
``import cosim`` stays light (no fmpy, numba or matplotlib).

* :mod:`cosim.api`: :func:`simulate` and :class:`Result`.
* :mod:`cosim.plant.fmu`: the plant FMU, loaded and stepped through fmpy.
* :mod:`cosim.scenario`: disturbances, targets, initial states and the
  paper's conditions 1-8.
* :mod:`cosim.master`: the co-simulation master (``run_closed_loop``).
* :mod:`cosim.experiment`: one picklable experiment run (``RunSpec``,
  ``run_spec``, ``run_one``).
* :mod:`cosim.indices`: ISE, ITAE, IAE and peak inputs.
* :mod:`cosim.results`: run results on disk, the paper's Table 4.
* :mod:`cosim.figures`: attitude and moment plots.
* :mod:`cosim.controller_config`: every controller option, the controller
  file (TOML) and its validation.
* :mod:`cosim.controllers`: the registry of controller names and
  ``make_controller(name, config, seed)``.
* :mod:`cosim.campaign.run`: campaigns on Dask; the file, the grid, the run
  folders, the executor and the summaries are :mod:`cosim.campaign.spec`,
  :mod:`cosim.campaign.grid`, :mod:`cosim.campaign.store`, :mod:`cosim.campaign.executor`
  and :mod:`cosim.campaign.summary`.
* :mod:`cosim.cli`: the ``cosim`` command line; :mod:`cosim.cli_parser`: its arguments.
* :mod:`cosim.safe_output`: one writer per output folder, runs published at once, and the
  stop signals; :mod:`cosim.limits`: the bounds of every number the user gives.
"""

from __future__ import annotations

TYPE_CHECKING = False  # typing.TYPE_CHECKING without importing typing: the command starts sooner
if TYPE_CHECKING:
    from typing import Any

    from cosim.api import Result, simulate

__all__ = ["Result", "simulate"]


def __getattr__(name: str) -> Any:
    """``cosim.simulate`` and ``cosim.Result``, imported from :mod:`cosim.api` on first use."""
    if name in __all__:
        from cosim import api

        return getattr(api, name)
    raise AttributeError(f"module 'cosim' has no attribute {name!r}")


def main(argv: list[str] | None = None) -> int:
    """The ``cosim`` console script: the stop-signal handlers first (so that a signal while
    the command loads ends it in one line too), then :func:`cosim.cli.main`; once it
    returns, stop signals are ignored while the process exits."""
    import sys

    try:
        import signal

        from cosim.safe_output import STOP_SIGNALS, install_stop_handlers, stop_signal, stop_status

        install_stop_handlers()
    except KeyboardInterrupt:  # while the stop handling itself loaded
        import signal

        signal.signal(signal.SIGINT, signal.SIG_IGN)
        print("cosim: interrupted while starting", file=sys.stderr)
        return 130
    try:
        from cosim.cli import main as cli_main

        code = cli_main(argv)
    except KeyboardInterrupt:  # before the command's own handling began
        print("cosim: interrupted while starting", file=sys.stderr)
        code = stop_status()
    except Exception:  # an import a stop signal broke ("initialization failed")
        if stop_signal() is None:
            raise
        print("cosim: interrupted while starting", file=sys.stderr)
        code = stop_status()
    for s in STOP_SIGNALS:
        signal.signal(s, signal.SIG_IGN)
    return code
