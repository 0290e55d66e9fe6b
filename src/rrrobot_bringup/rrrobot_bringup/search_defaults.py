"""The defaults of the gait search, in one place: :class:`rrrobot_bringup.optimize.FourierSpace`,
``Limits`` and ``Settings``, :class:`rrrobot_bringup.gait_eval.Window` and
:func:`rrrobot_bringup.sweep.sweep` take them from here, and so do the options of ``rrrobot
optimize`` and ``rrrobot sweep``, whose parser reads them without importing the optimiser (it
loads the simulator and matplotlib). The limits that are the hardware's (``max_leg_speed``,
``friction_coefficient``, ``leg_length``) are the simulator parameters' defaults
(``rrrobot_msgs_py.parameters.SIMULATOR``)."""

HARMONICS = 2
"""Fourier harmonics per leg."""
PERIOD_RANGE = (0.4, 3.0)
"""Period search range, s."""
POPULATION = 12
GENERATIONS = 20
SIGMA = 0.08
"""CMA-ES's initial step in the [0, 1] code."""
SEED = 1
"""CMA-ES's seed (a seed reproduces a search exactly)."""
CLEARANCE = 0.01
"""Least leg-mass height above the floor, m."""
TRACKING_ERROR = 0.2
"""Largest leg tracking error, rad."""
ROBUSTNESS = 0.1
"""Relative change of each body parameter in the winner's robustness check."""
SETTLE = 3.0
"""Seconds after the envelope before measuring."""
MEASURE = 4.0
"""At least this many seconds of whole cycles measured."""
SWEEP_FACTORS = (0.7, 0.85, 1.0, 1.15, 1.3)
"""The factors ``rrrobot sweep`` scales each body parameter by."""
REOPTIMIZE_BUDGET = (8, 6)
"""(population, generations) of a sweep's re-optimisation per body."""
