"""Execution error sources of a pivot (paper sec. VI-B): what differs between plan and reality.

:class:`NoiseModel` holds the spread of each error, in SI units and radians;
:meth:`NoiseModel.sample` draws ``n`` independent sets of errors with numpy (reproducible from
a seed), :func:`executed_omega` turns a commanded initial angular velocity into the one the
object actually gets.

The paper names the causes of its failures (sec. VI-B.2 and VI-B.3): the gripper's 0.5 mm
accuracy on the finger opening, errors and delays in the arm's actuation (the executed end
velocity differs from the commanded one in speed and direction), and the camera's accuracy on
the object angle (about 2 deg expected; 1 deg standard deviation here).

Model of one execution, with the planned action (d, omega0) and the planned velocity direction
at signed angle ``phi`` from r_perp (eq. 7, ``cos phi = v_p . r_perp / |v_p|``):

* true initial angle ``theta0_true = theta0_perceived - e_theta0`` (the plan was made for the
  perceived angle);
* finger distance ``d_true = d + e_d``;
* executed planar speed ``|v_p| (1 + e_speed)``, direction rotated in the rotation plane by
  ``e_dir``; the object's true r_perp is at the true angle, so (eq. 7), with
  ``dtheta = theta0_true - theta0_planned``,
  ``omega0_true = omega0 (1 + e_speed) cos(phi + e_dir - dtheta) / cos(phi)``;
* optionally the friction coefficients ``mu (1 + e_mu)``, ``sigma_k (1 + e_sigma)``;
* the angle the camera reports after the swing, ``theta_f + e_theta_f`` (used only by the
  corrective re-pivot to decide whether and how to correct).

The same model serves the robust action choice (:mod:`jaxpivot.action.robust`, which samples
the errors of :func:`noise_scales`) and the simulation of executions (:mod:`jaxpivot.sim`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from jaxpivot.errors import InvalidInputError

__all__ = ["NoiseModel", "NoiseSample", "executed_omega", "noise_scales"]

_FIELDS_DOC = {
    "finger_distance": "half-width of the uniform finger-distance error, m",
    "theta0": "standard deviation of the perceived initial angle's error, rad",
    "speed": "standard deviation of the relative end-speed error (0.05 = 5 %), dimensionless",
    "direction": "standard deviation of the end-velocity direction error in the plane, rad",
    "theta_f": "standard deviation of the perceived final angle's error, rad",
    "friction": "standard deviation of the relative error of mu and sigma_k (each), dimensionless",
    "release_time": "standard deviation of the finger release time's error, s",
}


@dataclasses.dataclass(frozen=True)
class NoiseModel:
    """Spreads of the execution errors (all >= 0, finite). Zero switches an error off.

    Attributes:
        finger_distance: the finger distance error is uniform in ``[-a, a]``, ``a`` in m.
        theta0: the perception error of the initial angle is normal, standard deviation in rad.
        speed: the end-speed tracking error is normal, relative to the commanded speed.
        direction: the end-velocity direction error (a rotation in the rotation plane) is
            normal, standard deviation in rad.
        theta_f: the perception error of the final angle is normal, standard deviation in rad;
            only the corrective re-pivot looks at it.
        friction: each of mu and sigma_k is scaled by ``1 + e``, e normal with this relative
            standard deviation (clipped to stay above -0.9): a model error, not an actuation one.
        release_time: the fingers reach the release distance ``e`` s late (normal, this
            standard deviation); only the stop model (a release during the braking) sees it.

    Example:
        >>> NoiseModel.paper().speed
        0.05
        >>> NoiseModel.paper().replace(friction=0.1).friction
        0.1
    """

    finger_distance: float = 0.0
    theta0: float = 0.0
    speed: float = 0.0
    direction: float = 0.0
    theta_f: float = 0.0
    friction: float = 0.0
    release_time: float = 0.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            try:
                x = float(value)
            except (TypeError, ValueError):
                raise InvalidInputError(
                    f"NoiseModel.{f.name} ({_FIELDS_DOC[f.name]}) must be a real number, "
                    f"got {value!r}") from None  # fmt: skip
            if not math.isfinite(x) or x < 0:
                raise InvalidInputError(
                    f"NoiseModel.{f.name} ({_FIELDS_DOC[f.name]}) must be finite and >= 0, "
                    f"got {value!r}")  # fmt: skip
            object.__setattr__(self, f.name, x)

    @classmethod
    def paper(cls) -> NoiseModel:
        """The error sources of the paper's experiments (sec. VI-A, VI-B).

        Finger distance uniform +-0.5 mm (the gripper's measured accuracy), initial-angle
        perception 1 deg (normal), end-speed tracking 5 % (normal), end-velocity direction
        3 deg (normal), final-angle perception 1 deg (normal, same camera as the initial
        angle), no friction model error. Release timing 5 ms (normal): not in the paper (its
        stop is instantaneous); our assumption for the jitter of a gripper command whose
        delay (one 10 Hz cycle) is known and compensated.
        """
        return cls(
            finger_distance=0.0005,
            theta0=math.radians(1.0),
            speed=0.05,
            direction=math.radians(3.0),
            theta_f=math.radians(1.0),
            friction=0.0,
            release_time=0.005,
        )

    @classmethod
    def none(cls) -> NoiseModel:
        """No error at all: execution reproduces the plan."""
        return cls()

    @property
    def is_zero(self) -> bool:
        """True when every spread is zero."""
        return all(getattr(self, f.name) == 0.0 for f in dataclasses.fields(self))

    def replace(self, **changes) -> NoiseModel:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, float]:
        """Plain dict of the fields (SI units, rad)."""
        return dataclasses.asdict(self)

    def sample(self, n: int, rng: np.random.Generator) -> NoiseSample:
        """``n`` independent error sets, each field an (n,) float64 array.

        The draws are made in a fixed order, one array per field, so that a field's samples do
        not change when another field's spread changes (common random numbers across models).
        """
        n = _count(n)
        unit_u = rng.uniform(-1.0, 1.0, n)
        z = rng.standard_normal((5, n))
        mu_f = np.maximum(1.0 + self.friction * z[3], 0.1)
        sk_f = np.maximum(1.0 + self.friction * rng.standard_normal(n), 0.1)
        release = self.release_time * rng.standard_normal(n)  # drawn last: the others unchanged
        return NoiseSample(
            d=self.finger_distance * unit_u,
            theta0=self.theta0 * z[0],
            speed=self.speed * z[1],
            direction=self.direction * z[2],
            theta_f=self.theta_f * z[4],
            mu_factor=mu_f,
            sigma_k_factor=sk_f,
            release_time=release,
        )


@dataclasses.dataclass(frozen=True)
class NoiseSample:
    """One draw of errors per execution, each (n,): see :class:`NoiseModel` for the meaning.

    Attributes:
        d: finger distance error, m. theta0: initial-angle perception error, rad.
        speed: relative end-speed error. direction: direction error, rad.
        theta_f: final-angle perception error, rad.
        mu_factor, sigma_k_factor: multipliers of the friction coefficients (1 = exact).
        release_time: release time error, s (the fingers open this much late).
    """

    d: np.ndarray
    theta0: np.ndarray
    speed: np.ndarray
    direction: np.ndarray
    theta_f: np.ndarray
    mu_factor: np.ndarray
    sigma_k_factor: np.ndarray
    release_time: np.ndarray


def executed_omega(omega0, phi, speed_error, direction_error, angle_error=0.0):
    """The initial angular velocity the object gets, rad/s (eq. 7 with execution errors).

    ``omega0_true = omega0 (1 + speed_error) cos(phi + direction_error - angle_error) / cos(phi)``

    Args:
        omega0: commanded (planned) initial angular velocity, rad/s.
        phi: signed angle between the planned planar velocity and r_perp at the planned object
            angle, rad (``cos phi`` has the sign of ``omega0``); |cos phi| must not be 0.
        speed_error: relative speed error. direction_error: rotation of the executed velocity
            in the rotation plane, rad.
        angle_error: true minus planned object angle, rad (r_perp turns with the object).

    All arguments broadcast (numpy arrays or floats); returns a float64 array.
    """
    phi = np.asarray(phi, dtype=float)
    c = np.cos(phi)
    if np.any(np.abs(c) < 1e-12):
        raise InvalidInputError(f"cos(phi) must be non-zero to transmit any velocity, phi={phi!r}")
    ratio = np.cos(phi + np.asarray(direction_error) - np.asarray(angle_error)) / c
    return np.asarray(omega0, dtype=float) * (1.0 + np.asarray(speed_error)) * ratio


def noise_scales(noise: NoiseModel | None) -> tuple[float, float, float]:
    """(finger-distance half-width m, relative omega0 sigma, theta0 sigma rad) of ``noise``.

    The Monte Carlo here draws the errors that change the swing of the planned action: the
    finger distance, the initial angle and the end speed. The direction error enters omega0 as
    ``cos(phi + e) / cos(phi) ~ 1 - tan(phi) e``, which is second order at phi = 0, the
    solver's assumption since it knows no arm: a planner that knows phi folds it into ``speed``
    (as :mod:`jaxpivot.task.algorithm2` does). ``theta_f`` (perception after the swing) does not
    decide a trial's success. Friction errors are not modelled, and refused.
    """
    noise = NoiseModel.paper() if noise is None else noise
    if not isinstance(noise, NoiseModel):
        raise InvalidInputError(f"noise must be a NoiseModel, got {type(noise).__name__}")
    if noise.friction != 0.0:
        raise InvalidInputError(
            f"noise.friction must be 0 for robust action choice (friction errors are not "
            f"modelled there), got {noise.friction!r}"
        )
    return noise.finger_distance, noise.speed, noise.theta0


def _count(n) -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise InvalidInputError(f"n (number of samples) must be an integer >= 1, got {n!r}")
    return int(n)
