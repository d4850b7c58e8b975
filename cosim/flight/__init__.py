"""Flights of the whole vehicle: ``cosim fly`` and ``cosim fly-table`` (docs/flying.md).

* :mod:`cosim.flight.scenarios`: the scenarios (reference, wind, start, moment disturbance).
* :mod:`cosim.flight.master`: one flight, the cascade against the whole-vehicle FMU.
* :mod:`cosim.flight.results`: its record, indices, files and figures.
* :mod:`cosim.flight.table`: flights as campaign runs (Dask) and the flight table.
* :mod:`cosim.flight.commands`: the two subcommands.
"""
