"""Exception hierarchy shared by the sphere packages (pure, no ROS imports).

Nodes catch only :class:`SphereError` and its subclasses, log them, report them on
``/diagnostics`` and keep their last good state.
"""


class SphereError(Exception):
    """Base class of every error the sphere packages raise on purpose."""


class ParameterError(SphereError, ValueError):
    """A parameter value or a parameter file is invalid."""


class PlanningError(SphereError, ValueError):
    """A goal cannot be planned (bad path, infeasible length, limits that cannot be met)."""


class SimulationError(SphereError, RuntimeError):
    """The integrator failed or an input to the simulator is invalid."""


class BagError(SphereError, RuntimeError):
    """A bag cannot be written, read or recovered."""
