"""Position control of the whole quadrotor: an outer loop over the attitude controllers.

* :mod:`rmcmpc.position.config`: :class:`PositionConfig`, the outer loops' parameters.
* :mod:`rmcmpc.position.model`: the linear translational prediction model.
* :mod:`rmcmpc.position.mixer`: the "+" rotor allocation and its inverse.
* :mod:`rmcmpc.position.thrust`: desired acceleration to collective thrust and attitude.
* :mod:`rmcmpc.position.outer`: the outer loops (MCMPC, RMCMPC, LQR) on that model.
* :mod:`rmcmpc.position.cascade`: outer loop, attitude controller and mixer together.

Like the rest of :mod:`rmcmpc`, nothing here knows of FMUs.
"""
