"""Execution error sources of a pivot (paper sec. VI-B): what differs between plan and reality.

:class:`NoiseModel` holds the spread of each error, in SI units and radians;
:meth:`NoiseModel.sample` draws ``n`` independent sets of errors with numpy (reproducible from
a seed), :func:`executed_omega` turns a commanded initial angular velocity into the one the
object actually gets.

The paper names the causes of its failures (sec. VI-B.2 and VI-B.3): the gripper's 0.5 mm
accuracy on the finger opening, errors and delays in the arm's actuation (the executed end
velocity differs from the commanded one in speed and direction), and the camera's accuracy on
the object angle ("around 2 deg, due to the imprecision of the camera to robot calibration",
sec. VI-A). A calibration error is not independent per image: it is a **bias** ``b`` shared by
every reading of one run (one execution, with all its pivots and corrections), plus a smaller
per-image noise. A camera reading of the object angle is ``theta_true + b + n_image``.

Model of one execution, with the planned action (d, omega0) and the planned velocity direction
at signed angle ``phi`` from r_perp (eq. 7, ``cos phi = v_p . r_perp / |v_p|``):

* true initial angle ``theta0_true = theta0_perceived - e_theta0`` (the plan was made for the
  perceived angle), ``e_theta0 = b + n0`` (the run's calibration bias plus the image's noise);
* finger distance ``d_true = d + e_d``;
* executed planar speed ``|v_p| (1 + e_speed)``, direction rotated in the rotation plane by
  ``e_dir``; the object's true r_perp is at the true angle, so (eq. 7), with
  ``dtheta = theta0_true - theta0_planned``,
  ``omega0_true = omega0 (1 + e_speed) cos(phi + e_dir - dtheta) / cos(phi)``;
* optionally the friction coefficients ``mu (1 + e_mu)``, ``sigma_k (1 + e_sigma)``;
* the angle the camera reports after the swing, ``theta_f + e_theta_f``, ``e_theta_f = b + n_f``
  with the same ``b`` (used by the corrective re-pivot and the on-line executor to decide
  whether and how to correct, and for the *perceived* success rate; success itself is judged
  on the true angle).

Consequence (the bound of issue 18): the landing inherits theta0's error one for one wherever
the swing's rotation does not depend on where it starts (no gravity, g_p = 0): with a camera
error of standard deviation ``s`` on theta0 no action can land within ``delta`` more often than
``P(|z| <= delta / s)`` (z standard normal; other independent errors only lower it). A bias
cancels in the perceived rate (the final reading carries the same ``b``) but not in the true one.

The same model serves the robust action choice (:mod:`jaxpivot.action.robust`, which samples
the errors of :func:`noise_scales`) and the simulation of executions (:mod:`jaxpivot.sim`).
"""

from __future__ import annotations

import dataclasses
import math
import statistics

import numpy as np

import jaxpivot._checks as _checks
from jaxpivot.errors import InvalidInputError

__all__ = ["NoiseModel", "NoiseSample", "executed_omega", "noise_scales", "normal_quantile"]

_QUANTILE = np.frompyfunc(statistics.NormalDist().inv_cdf, 1, 1)


def normal_quantile(u) -> np.ndarray:
    """The standard normal quantile of ``u`` (any shape, each in (0, 1)), float64: the
    standard library's (scipy's ``ndtri`` gives the same to 1.3e-15, and importing
    ``scipy.special`` costs 0.2-0.3 CPU s of a cold plan)."""
    return _QUANTILE(np.asarray(u, float)).astype(np.float64)

_FIELDS_DOC = {
    "finger_distance": "half-width of the uniform finger-distance error, m",
    "theta0": "standard deviation of the per-image noise of the initial angle's reading, rad",
    "speed": "standard deviation of the relative end-speed error (0.05 = 5 %), dimensionless",
    "direction": "standard deviation of the end-velocity direction error in the plane, rad",
    "theta_f": "standard deviation of the per-image noise of the final angle's reading, rad",
    "friction": "standard deviation of the relative error of mu and sigma_k (each), dimensionless",
    "release_time": "standard deviation of the finger release time's error, s",
    "camera_bias": "standard deviation of the camera calibration bias shared by a run's "
                   "readings, rad",
    "tracking_gain": "standard deviation of the relative error of the arm controller's gains "
                     "(0.2 = 20 %), dimensionless",
    "latency_jitter": "standard deviation of the arm controller's command latency's error, s",
}


@dataclasses.dataclass(frozen=True)
class NoiseModel:
    """Spreads of the execution errors (all >= 0, finite). Zero switches an error off.

    Attributes:
        finger_distance: the finger distance error is uniform in ``[-a, a]``, ``a`` in m.
        theta0: the per-image noise of the initial angle's reading is normal, standard
            deviation in rad (the reading's whole error adds the run's ``camera_bias``).
        speed: the end-speed tracking error is normal, relative to the commanded speed.
        direction: the end-velocity direction error (a rotation in the rotation plane) is
            normal, standard deviation in rad.
        theta_f: the per-image noise of each later reading (after a swing) is normal, standard
            deviation in rad; the reading's whole error adds the same ``camera_bias``.
        friction: each of mu and sigma_k is scaled by ``1 + e``, e normal with this relative
            standard deviation (clipped to stay above -0.9): a model error, not an actuation one.
        release_time: the fingers reach the release distance ``e`` s late (normal, this
            standard deviation); only the stop model (a release during the braking) sees it.
        camera_bias: the camera-to-robot calibration error on the object angle, normal with
            this standard deviation in rad, drawn once per run and shared by all its readings.
        tracking_gain: the arm controller's gains (Kp, Kd; a lag's 1/T) are scaled by
            ``1 + e``, e normal with this relative standard deviation (clipped to stay above
            -0.9): the executed trajectory's tracking error differs from the predicted one
            (:func:`jaxpivot.timing.tracking.predict_execution` with the scaled controller).
        latency_jitter: the controller's command latency is ``e`` s longer than its robot
            file says (normal, this standard deviation): the executed arm motion shifts in
            time against the finger command.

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
    camera_bias: float = 0.0
    tracking_gain: float = 0.0
    latency_jitter: float = 0.0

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

        Finger distance uniform +-0.5 mm (the gripper's measured accuracy), end-speed tracking
        5 % (normal), end-velocity direction 3 deg (normal), no friction model error.
        Camera (sec. VI-A, "around 2 deg, due to the imprecision of the camera to robot
        calibration"): a calibration bias per run, normal with sigma 1 deg (about +-2 deg is
        its 95 % band), plus a per-image noise of sigma 0.5 deg on every reading (an AprilTag's
        in-plane angle jitters by a few tenths of a degree between frames; the issue asks for
        it smaller than the bias). A reading's whole error then has sigma 1.12 deg, of which
        the bias is 80 % of the variance. Release timing 5 ms (normal): not in the paper (its
        stop is instantaneous); our assumption for the jitter of a gripper command whose
        delay (one 10 Hz cycle) is known and compensated.
        """
        return cls(
            finger_distance=0.0005,
            theta0=math.radians(0.5),
            speed=0.05,
            direction=math.radians(3.0),
            theta_f=math.radians(0.5),
            friction=0.0,
            release_time=0.005,
            camera_bias=math.radians(1.0),
        )

    @classmethod
    def paper_tracking(cls) -> NoiseModel:
        """:meth:`paper` plus the arm controller's tracking errors (issue 30), our assumption
        (no measured figure exists for the arm): gains off by 10 % (normal; a joint servo's
        effective stiffness moves with its amplifier and motor-constant calibration and the
        payload), command latency jitter 3 ms (normal, a total latency never below 0 s: under
        a robot file without latency a one-sided delay of mean 2.4 ms; about the standard
        deviation, 2.9 ms, of a delay uniform over one 100 Hz command cycle)."""
        return cls.paper().replace(tracking_gain=0.1, latency_jitter=0.003)

    @classmethod
    def none(cls) -> NoiseModel:
        """No error at all: execution reproduces the plan."""
        return cls()

    @property
    def is_zero(self) -> bool:
        """True when every spread is zero."""
        return all(getattr(self, f.name) == 0.0 for f in dataclasses.fields(self))

    @property
    def reading_std(self) -> float:
        """Standard deviation of one camera reading's whole error (bias and image noise of the
        initial reading), rad: ``hypot(camera_bias, theta0)``."""
        return math.hypot(self.camera_bias, self.theta0)

    @property
    def final_reading_std(self) -> float:
        """The same for a reading after a swing, rad: ``hypot(camera_bias, theta_f)``."""
        return math.hypot(self.camera_bias, self.theta_f)

    def success_bound(self, delta: float = 0.05) -> float:
        """The most often any single pivot can land within ``delta`` (rad; default the paper's
        tolerance, ``pivot.params.PAPER_TOLERANCE``) of theta_d when the
        landing inherits the initial reading's error one for one: ``P(|z| <= delta / s)``,
        ``s = reading_std`` (1.0 without camera error). E.g. 0.848 for s = 2 deg, 0.990 for
        ``paper()``. Other independent errors only lower the rate (Anderson's inequality for
        symmetric unimodal errors); where gravity pulls the rest angle towards a point that
        does not move with theta0 the landing inherits less and the bound need not hold.
        """
        if not (math.isfinite(delta) and delta > 0):
            raise InvalidInputError(f"delta must be a finite angle > 0 rad, got {delta!r}")
        s = self.reading_std
        return 1.0 if s == 0.0 else math.erf(delta / (s * math.sqrt(2.0)))

    def replace(self, **changes) -> NoiseModel:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, float]:
        """Plain dict of the fields (SI units, rad)."""
        return dataclasses.asdict(self)

    def sample(self, n: int, rng: np.random.Generator, *, bias=None) -> NoiseSample:
        """``n`` independent error sets (runs), each field an (n,) float64 array.

        ``theta0`` and ``theta_f`` of the result are the readings' whole errors: the run's
        calibration bias (``.bias``) plus each image's noise. ``bias`` (rad, (n,)): the bias
        of runs drawn before (a later stage of the same runs reuses it); default: drawn here.
        The draws are made in a fixed order, one array per field, so that a field's samples do
        not change when another field's spread changes (common random numbers across models).
        The tracking errors (``tracking_gain``, ``latency_jitter``) are drawn after all others
        and only when their spread is not zero: a model without them draws exactly what it
        did before they existed.
        """
        n = _count(n)
        unit_u = rng.uniform(-1.0, 1.0, n)
        z = rng.standard_normal((5, n))
        mu_f = np.maximum(1.0 + self.friction * z[3], 0.1)
        sk_f = np.maximum(1.0 + self.friction * rng.standard_normal(n), 0.1)
        release = self.release_time * rng.standard_normal(n)  # drawn late: the others unchanged
        b = self.camera_bias * rng.standard_normal(n)  # drawn last, always (same stream)
        if bias is not None:
            b = np.broadcast_to(np.asarray(bias, float), (n,)).copy()
        gain = (np.maximum(1.0 + self.tracking_gain * rng.standard_normal(n), 0.1)
                if self.tracking_gain else np.ones(n))
        latency = (self.latency_jitter * rng.standard_normal(n) if self.latency_jitter
                   else np.zeros(n))
        return NoiseSample(
            d=self.finger_distance * unit_u,
            theta0=b + self.theta0 * z[0],
            speed=self.speed * z[1],
            direction=self.direction * z[2],
            theta_f=b + self.theta_f * z[4],
            mu_factor=mu_f,
            sigma_k_factor=sk_f,
            release_time=release,
            bias=b,
            gain_factor=gain,
            latency=latency,
        )


@dataclasses.dataclass(frozen=True)
class NoiseSample:
    """One draw of errors per execution, each (n,): see :class:`NoiseModel` for the meaning.

    Attributes:
        d: finger distance error, m. theta0: the initial reading's whole error (bias + image
        noise), rad. speed: relative end-speed error. direction: direction error, rad.
        theta_f: a later reading's whole error (the same bias + its own image noise), rad.
        mu_factor, sigma_k_factor: multipliers of the friction coefficients (1 = exact).
        release_time: release time error, s (the fingers open this much late).
        bias: the run's camera calibration bias, rad (part of ``theta0`` and ``theta_f``).
        gain_factor: multiplier of the arm controller's gains (1 = as in the robot file).
        latency: extra command latency of the arm controller, s (0 = as in the robot file).
    """

    d: np.ndarray
    theta0: np.ndarray
    speed: np.ndarray
    direction: np.ndarray
    theta_f: np.ndarray
    mu_factor: np.ndarray
    sigma_k_factor: np.ndarray
    release_time: np.ndarray
    bias: np.ndarray
    gain_factor: np.ndarray | None = None
    latency: np.ndarray | None = None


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

    The theta0 sigma is the initial reading's whole error, ``noise.reading_std`` (the
    calibration bias and the image noise: the true angle is off the perceived one by both).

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
    return noise.finger_distance, noise.speed, noise.reading_std


def _count(n) -> int:
    return _checks.integer("n (number of samples)", n, 1, _checks.MAX_DRAWS)
