"""The plant side of the co-simulation.

* :mod:`~cosim.plant.fmu`: a plant FMU loaded with fmpy, behind the master's plant
  interface (:class:`~cosim.plant.fmu.FmuPlant`), and the load-time checks;
* :mod:`~cosim.plant.vehicle`: the whole-vehicle plant FMU (position, attitude, rotors)
  behind :class:`~cosim.plant.vehicle.FullVehiclePlant`;
* :mod:`~cosim.plant.maps`: plant maps, which name a third-party FMU's variables,
  units, scales and signs in ours;
* :mod:`~cosim.plant.isolation`: a plant FMU in its own worker process (a hang or a
  crash ends the run, not the master);
* :mod:`~cosim.plant.names`: the names our plant interface speaks and the load error;
* :mod:`~cosim.plant.inspection`: ``cosim inspect``, which suggests a plant map;
* :mod:`~cosim.plant.identify`: ``cosim identify``, which fits the prediction model to
  a plant FMU.
"""
