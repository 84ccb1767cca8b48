"""The names and SI units of a sweep's axes, without JAX: the CLI checks ``--axis`` with them
before JAX is imported (:mod:`jaxpivot.sweeps._lanes` runs the lanes)."""

from __future__ import annotations

from jaxpivot.pivot._param_values import FIELDS as PARAM_FIELDS
from jaxpivot.pivot._param_values import UNITS as PARAM_UNITS

TASK_FIELDS = ("theta0", "omega0", "d", "g_p", "alpha")
"""The swing's task inputs, in :func:`jaxpivot.pivot.dynamics.swing_core`'s order."""

NAMES = TASK_FIELDS + PARAM_FIELDS
"""Every name an axis (or a fixed input) may have: the task inputs, then the object's fields."""

UNITS = dict(theta0="rad", omega0="rad/s", d="m", g_p="m/s^2", alpha="rad", **PARAM_UNITS)
"""The SI unit of each name of :data:`NAMES`."""
