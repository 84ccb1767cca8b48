"""Exception hierarchy.

Every error the library raises on purpose derives from :class:`JaxPivotError`. Errors about
bad user input also derive from :class:`ValueError`, so ``except ValueError`` keeps working.
Messages carry the offending value and the allowed range. Inside jitted, batched code the
library never raises: it returns a status code per lane instead (see
``jaxpivot.pivot.dynamics.Regime``).
"""

from __future__ import annotations


class JaxPivotError(Exception):
    """Base class of every jaxpivot error."""


class InvalidInputError(JaxPivotError, ValueError):
    """An argument is NaN, has the wrong shape, unit or range."""


class NotHeldError(InvalidInputError):
    """Finger distance d >= d0: the fingers exert no normal force, the object is not held."""


class InfeasibleActionError(JaxPivotError):
    """No pivoting action (d, omega0) lands the object within the tolerance of theta_d."""


class RobotFileError(JaxPivotError, ValueError):
    """A robot description file is malformed (unknown key, missing field, wrong unit)."""


class SceneFileError(JaxPivotError, ValueError):
    """A scene file is malformed (unknown key, missing field, wrong unit)."""


class TrialLogError(JaxPivotError, ValueError):
    """A trial log is malformed; the message names the row and column."""


class UnreachablePoseError(JaxPivotError):
    """Inverse kinematics found no joint vector within limits that reaches the pose."""


class PlanningError(JaxPivotError):
    """Base class of path-planning failures."""


class StartInCollisionError(PlanningError):
    """The start configuration collides (or violates joint limits)."""


class GoalInCollisionError(PlanningError):
    """The goal configuration collides (or violates joint limits)."""


class NoPathFoundError(PlanningError):
    """No collision-free path was found within the time limit."""


class TimingError(JaxPivotError):
    """The timing law cannot be imposed (path malformed, limits invalid)."""


class InfeasibleTrajectoryError(TimingError):
    """The requested end velocity cannot be reached within the joint limits."""


class TaskInfeasibleError(JaxPivotError):
    """The integrated planner found no plan; the message lists the fallbacks tried."""


class TimingInputError(TimingError, InvalidInputError):
    """Bad input to the timing law (NaN, wrong shape, negative end speed, non-positive limits)."""


class FitWarning(UserWarning):
    """A friction fit is doubtful: a coefficient is not identified by the trials, coefficients
    cannot be told apart, or the fit did not converge (``jaxpivot.fit.estimation``)."""


class OutputPathError(InvalidInputError):
    """An output path cannot be used: it is an existing file, its parent is not a writable
    folder, or it is a non-empty folder and replacing it was not asked for (``force``)."""


class CacheWarning(UserWarning):
    """The compilation cache's default folder cannot be used (a read-only home, a file in its
    place): the process runs without the cache (``jaxpivot.cache``)."""


class SceneWarning(UserWarning):
    """A scene file's value that is allowed but probably not meant: a nonzero ``_deg`` angle
    below 1 deg, which looks like radians (``theta0_deg = 0.1047`` for 6 deg)."""
