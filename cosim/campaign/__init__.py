"""Campaigns: grids of runs over seeds, conditions, controllers, settings and plant
variations, on Dask.

* :mod:`~cosim.campaign.spec`: the campaign file (TOML), parsed and validated;
* :mod:`~cosim.campaign.grid`: the grid expanded into runs;
* :mod:`~cosim.campaign.store`: run folders on disk (resume, publish, refuse);
* :mod:`~cosim.campaign.executor`: the runs on a Dask cluster;
* :mod:`~cosim.campaign.summary`: ``summary.md``, ``summary.csv`` and ``runs.csv``;
* :mod:`~cosim.campaign.run`: ``cosim campaign``, all of the above in order.
"""
