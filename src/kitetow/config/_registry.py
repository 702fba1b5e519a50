"""Names that the configuration validates against, kept free of heavy imports.

The kernels' registries (``kitetow.physics.integrators.INTEGRATORS`` and friends) are checked
against these tuples by the tests, so the two cannot drift apart.
"""

INTEGRATOR_NAMES: tuple[str, ...] = ("semi_implicit_euler", "rk4")
WIND_KINDS: tuple[str, ...] = ("constant", "linear", "log", "lognoise", "gridded", "synthetic")
