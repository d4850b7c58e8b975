"""FMI both ways: the project's controllers as FMUs, and FMUs as controllers.

* :mod:`~cosim.fmi.export`: ``cosim export-controller``, a controller as an FMI 2.0
  Co-Simulation FMU (pythonfmu), and :mod:`~cosim.fmi.slave`, the slave inside it;
* :mod:`~cosim.fmi.controller`: a controller FMU driven through the controller
  interface (``--controller fmu:PATH.fmu``);
* :mod:`~cosim.fmi.system`: ``cosim export-system``, plant and controller FMUs
  connected as an SSP package, and its run in libcosim.
"""
