"""The plant of SPEC section 1 as an FMI 2.0 Co-Simulation FMU built from C source.

``plant_fmu.build.build_fmu(out_dir)`` compiles ``Quadrotor.fmu``;
``plant_fmu.build.ensure_fmu()`` returns the default build, rebuilding it when
its sources changed.
"""
