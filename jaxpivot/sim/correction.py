"""The corrective re-pivot (paper sec. VI-B.3: "running our algorithm a second time with a new
starting pose and initial angle"), planned once per plan and solved for many samples at once.

After the pivot the arm is at rest at the stop pose ``q_stop`` and the camera reports the
object's angle. If it misses theta_d by more than delta, the arm closes the fingers, backs off a
short straight line (``backoff`` m, constant orientation) and comes back along it to ``q_stop``
with the end velocity that gives the new omega0' (eqs. 6-10), stops and opens the fingers again.
g_p and alpha are those of the stop pose.

:func:`plan_corrections` plans the two return lines (one per rotation sign: the return motion
along +-r_perp(theta_d), or rotated in the rotation plane by up to 55 deg when that line is
blocked) with :func:`jaxpivot.path.cartesian.plan_cartesian_line` and
:func:`jaxpivot.timing.law.time_path`, which give the largest end speed and hence the largest
|omega0'|; the lines and the stop pose are checked for collisions with the object within
``angle_span`` of theta_d. Without a robot it assumes ideal lines (|cos phi| = 1) with a gripper
speed cap ``ideal_speed``. The result is cached per plan.

:meth:`CorrectionPlan.solve` chooses the action for a batch of perceived angles: for every
finger distance of ``d_set`` (the paper's five, or with the plan's continuous finger distances
``N_CONTINUOUS`` of them from the gripper's tightest grip up to where the object can rest within
delta of theta_d at the stop pose, closer together near that holding limit:
:mod:`jaxpivot.sim.correction_fingers`) the omega0' that lands exactly on theta_d (batched
bisection on :func:`jaxpivot.pivot.dynamics.swing`), then the distance whose success probability
is the highest under the noise model (Monte Carlo with common random numbers, one batched swing
call).

Not modelled: the time the correction takes (reported, not simulated), a change of the grasp
(pivot point, r) when the fingers close again, and errors of the back-off motion itself.
"""

from __future__ import annotations

import dataclasses
import math
import weakref
from typing import NamedTuple

import numpy as np

from jaxpivot.action.noise import NoiseModel, executed_omega
from jaxpivot.angles import wrap_angle
from jaxpivot.errors import InvalidInputError, JaxPivotError
from jaxpivot.pivot.batching import pad_lanes, padded_length
from jaxpivot.pivot.dynamics import swing
from jaxpivot.pivot.params import (
    PAPER_FINGER_DISTANCES,
    PAPER_OMEGA_MAX,
    PAPER_TOLERANCE,
    ObjectParams,
)
from jaxpivot.sim._errors import p_within
from jaxpivot.sim._errors import perturbed as _perturbed
from jaxpivot.sim.correction_fingers import N_CONTINUOUS, continuous_distances, finger_set

__all__ = ["N_CONTINUOUS", "CorrectionActions", "CorrectionPlan", "ReturnLine",
           "continuous_distances", "finger_set", "plan_corrections"]

_ROTATIONS_DEG = (0.0, 20.0, -20.0, 40.0, -40.0, 55.0, -55.0)
_BISECTIONS = 18
_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


@dataclasses.dataclass(frozen=True, eq=False)
class ReturnLine:
    """The straight return to the stop pose for one rotation sign.

    Attributes:
        sign: the rotation it serves, +1 (theta increases) or -1.
        phi: signed angle (rad) between the return motion's planar direction and
            r_perp(theta_ref) (eq. 7: cos phi has the sign of ``sign``).
        omega_cap: largest |omega0'| the line gives at theta_ref, rad/s (0: no line found).
        max_end_speed: largest gripper speed at the stop the joint limits allow, m/s.
        backoff: line length, m. rotation: in-plane rotation from +-r_perp, rad.
        direction: return motion direction, world frame, (3,) (None for an ideal line).
        path: joint path from the backed-off pose to q_stop, rad, (N, n) (None if ideal).
        duration: back-off at rest plus return at the largest end speed, s (NaN if ideal).
        status: ``"ok"``, ``"ideal"`` or why no line was found.
    """

    sign: float
    phi: float
    omega_cap: float
    max_end_speed: float
    backoff: float
    rotation: float = 0.0
    direction: np.ndarray | None = None
    path: np.ndarray | None = None
    duration: float = math.nan
    status: str = "ok"


class CorrectionActions(NamedTuple):
    """Corrective actions for a batch of m perceived angles (:meth:`CorrectionPlan.solve`).

    Every field is an (m,) array; lanes that need no correction hold d_set[0], omega0 0.
    """

    d: np.ndarray  # finger distance, m
    omega0: np.ndarray  # planned initial angular velocity, rad/s, signed
    phi: np.ndarray  # signed angle of the return motion against r_perp there, rad
    feasible: np.ndarray  # bool: the nominal swing lands within delta of theta_d
    theta_f: np.ndarray  # nominal rest angle, rad (the perceived angle where inactive)
    probability: np.ndarray  # estimated success probability under the noise (NaN inactive)


@dataclasses.dataclass(frozen=True, eq=False)
class CorrectionPlan:
    """What is needed to re-pivot at a plan's stop pose (see the module docstring).

    Attributes:
        params: object parameters. theta_d: desired angle, rad. theta_ref: angle the return
            lines were planned for (theta_d), rad. g_p (m/s^2), alpha (rad): at the stop pose.
        lines: ``{+1: ReturnLine, -1: ReturnLine}``.
        d_set: candidate finger distances, m. omega_max: |omega0'| bound, rad/s.
        delta: success tolerance, rad. n_mc: Monte-Carlo draws per candidate in ``solve``.
        swing_options: tolerances passed to ``swing`` (rtol, atol, max_steps).
    """

    params: ObjectParams
    theta_d: float
    theta_ref: float
    g_p: float
    alpha: float
    lines: dict
    d_set: tuple
    omega_max: float
    delta: float
    n_mc: int = 64
    swing_options: dict = dataclasses.field(default_factory=dict)

    def phi_at(self, theta_perceived, sign):
        """Signed phi (rad) of the return line of ``sign`` for objects at ``theta_perceived``."""
        base = np.where(np.asarray(sign) > 0, self.lines[1].phi, self.lines[-1].phi)
        return base - (np.asarray(theta_perceived, float) - self.theta_ref)

    def cap_at(self, theta_perceived, sign):
        """Largest |omega0'| (rad/s) per sample: the line's cap scaled by its cos phi there."""
        s = np.asarray(sign)
        cap = np.where(s > 0, self.lines[1].omega_cap, self.lines[-1].omega_cap)
        c_ref = np.abs(np.cos(np.where(s > 0, self.lines[1].phi, self.lines[-1].phi)))
        c = np.cos(self.phi_at(theta_perceived, s))
        ok = np.sign(c) == np.sign(s)
        return np.where(ok, np.minimum(self.omega_max, cap * np.abs(c) / c_ref), 0.0)

    def solve(self, theta_perceived, noise: NoiseModel, seed: int = 0, *,
              active=None) -> CorrectionActions:  # fmt: skip
        """Actions for a batch of perceived angles (rad, (m,)), all lanes solved together.

        ``active`` (m,) bool: lanes that need a correction (others get d_set[0], omega0 0).
        For every finger distance the omega0' that lands on theta_d nominally, then the
        distance with the highest estimated success probability (see the module docstring).
        Returns :class:`CorrectionActions` of (m,) arrays.
        """
        th = np.asarray(theta_perceived, float)
        act = np.ones(th.shape[0], bool) if active is None else np.asarray(active, bool)
        act = act & np.isfinite(th)
        ths = np.where(act, th, self.theta_d)
        sign = np.where(self.theta_d >= ths, 1.0, -1.0)
        cap = np.where(act, self.cap_at(ths, sign), 0.0)
        d = np.asarray(self.d_set, float)[None, :]  # (1, K)
        omega, nominal = self._on_target(ths, sign, cap, d)  # (m, K) each
        prob = self._success_probability(ths, sign, omega, d, noise, seed)  # (m, K)
        feas = np.abs(nominal - self.theta_d) <= self.delta
        score = prob + 1e-3 * feas  # ties: a nominally feasible one, then the tighter grip
        k = np.argmax(score, axis=1)
        pick = lambda a: np.take_along_axis(a, k[:, None], axis=1)[:, 0]  # noqa: E731
        return CorrectionActions(
            d=np.where(act, np.asarray(self.d_set, float)[k], self.d_set[0]),
            omega0=np.where(act, pick(omega), 0.0),
            phi=self.phi_at(ths, sign),
            feasible=act & pick(feas),
            theta_f=np.where(act, pick(nominal), th),
            probability=np.where(act, pick(prob), np.nan),
        )

    def step(self, j: int, theta_true, perceived, *, params, noise, draw, theta_d, delta,
             trigger, seed, swing_options=None):  # fmt: skip
        """Correction ``j`` of ``simulate``: re-pivot where the perceived angle misses theta_d
        by more than ``trigger`` and the correction is likelier to succeed than the object is
        to be within ``delta`` already (given the camera's error); the instantaneous stop.
        ``draw()`` gives the next stage's errors. Returns (true angles, perceived angles,
        executed mask, record entries), (n,) each."""
        need = np.isfinite(perceived) & (np.abs(perceived - theta_d) > trigger)
        act = self.solve(perceived, noise, seed=seed + 7919 * j, active=need)
        need = need & (act.probability > p_within(perceived - theta_d, delta,
                                                  noise.final_reading_std))  # fmt: skip
        e = draw()
        angle_err = theta_true - perceived  # true minus planned angle
        w = np.where(need, executed_omega(act.omega0, act.phi, e.speed, e.direction,
                                          angle_err), 0.0)  # fmt: skip
        tf, regime = swing_flat(
            _perturbed(params, e.mu_factor, e.sigma_k_factor, noise.friction),
            np.where(need, theta_true, theta_d), w, act.d + e.d, self.g_p, self.alpha,
            **(swing_options or {}))  # fmt: skip
        theta_true = np.where(need, tf, theta_true)
        rec = {f"repivot{j}_d": np.where(need, act.d + e.d, np.nan),
               f"repivot{j}_omega0": np.where(need, w, np.nan),
               f"repivot{j}_regime": np.where(need, regime, -1),
               f"repivot{j}_feasible": act.feasible}  # fmt: skip
        e = draw()
        return theta_true, np.where(need, theta_true + e.theta_f, perceived), need, rec

    def _landing(self, ths, sign, u, d):
        """sign * (theta_f - theta_d), rad, (m, K): increasing in the speed u >= 0 (rad/s)."""
        tf, _ = swing_flat(self.params, ths[:, None], sign[:, None] * u, d, self.g_p,
                           self.alpha, **self.swing_options)  # fmt: skip
        return sign[:, None] * (tf - self.theta_d)

    def _on_target(self, ths, sign, cap, d):
        """Signed omega0' (rad/s) per lane and distance that lands on theta_d (batched
        bisection on [0, cap]; the cap where even it falls short) and its nominal theta_f."""
        lo = np.zeros((ths.shape[0], d.shape[1]))
        hi = np.broadcast_to(cap[:, None], lo.shape).copy()
        reach = self._landing(ths, sign, hi, d)
        for _ in range(_BISECTIONS):
            mid = 0.5 * (lo + hi)
            above = np.nan_to_num(self._landing(ths, sign, mid, d), nan=np.inf) > 0
            hi = np.where(above, mid, hi)
            lo = np.where(above, lo, mid)
        u = np.where(np.nan_to_num(reach, nan=-np.inf) > 0, 0.5 * (lo + hi), hi)
        nominal = self._landing(ths, sign, u, d) * sign[:, None] + self.theta_d
        return sign[:, None] * u, nominal

    def _success_probability(self, ths, sign, omega, d, noise, seed):
        """Share of ``n_mc`` noisy executions within delta, (m, K): the same draws for every
        lane and distance (common random numbers), one batched swing per draw."""
        e = noise.sample(self.n_mc, np.random.default_rng(seed))
        phi = self.phi_at(ths, sign)[:, None]
        hits = np.zeros(omega.shape)
        for j in range(self.n_mc):
            true0 = ths[:, None] - e.theta_f[j]
            w = executed_omega(omega, phi, e.speed[j], e.direction[j], -e.theta_f[j])
            params = _perturbed(self.params, e.mu_factor[j], e.sigma_k_factor[j], noise.friction)
            tf, _ = swing_flat(params, true0, w, d + e.d[j], self.g_p, self.alpha,
                               **self.swing_options)  # fmt: skip
            hits += np.abs(tf - self.theta_d) <= self.delta  # NaN (not held) -> miss
        return hits / self.n_mc


def swing_flat(params: ObjectParams, theta0, omega0, d, g_p, alpha, **options):
    """:func:`jaxpivot.pivot.dynamics.swing` on the broadcast arguments, flattened and padded to a
    power-of-two lane count so that batches of nearby sizes share one compilation.

    Array fields of ``params`` broadcast too. Returns (theta_f, regime) as numpy arrays of the
    broadcast shape (rad; ``Regime`` codes).
    """
    fields = {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}
    arrays = {k: v for k, v in fields.items() if v is not None and np.ndim(v) > 0}
    args = [np.asarray(a, float) for a in (theta0, omega0, d, g_p, alpha)]
    shape = np.broadcast_shapes(*(a.shape for a in args), *(np.shape(v) for v in arrays.values()))
    size = int(np.prod(shape))
    lanes = padded_length(size, minimum=64, power_of_two=True)

    def flat(a):
        return pad_lanes(np.broadcast_to(np.asarray(a, float), shape).reshape(-1), lanes)

    if arrays:
        params = params.replace(**{k: flat(v) for k, v in arrays.items()})
    r = swing(params, *(flat(a) for a in args), **options)
    cut = lambda x: np.asarray(x)[:size].reshape(shape)  # noqa: E731
    return cut(r.theta_f), cut(r.regime)


def plan_corrections(plan, scene_or_robot=None, *, params: ObjectParams | None = None,
                     backoff: float = 0.15, d_set=PAPER_FINGER_DISTANCES,
                     omega_max: float = PAPER_OMEGA_MAX, delta: float = PAPER_TOLERANCE,
                     ideal_speed: float = 0.5, angle_span: float = math.radians(10.0),
                     n_mc: int = 64, swing_options: dict | None = None,
                     finger_distances: str | None = None, d_range=None,
                     noise: NoiseModel | None = None, instantaneous: bool = False):  # fmt: skip
    """Plan the corrective re-pivot at the last pivot's stop pose of ``plan`` (cached per plan).

    A plan whose last pivot uses the braking stop model gets its re-pivots under the same
    model: a :class:`jaxpivot.sim.braking_correction.BrakingCorrections` (real motions, planned
    per bin of perceived angles as draws need them, releases chosen robustly under ``noise``,
    default the paper's; the line and finger options here are the instantaneous model's).
    Every other plan, or any with ``instantaneous=True`` (the model used before, kept for
    comparisons), gets the instantaneous re-pivot described in the module docstring.

    Args:
        plan: a :class:`jaxpivot.task.records.Plan` (its last pivot event is used).
        scene_or_robot: a Scene (its robot and obstacles), a scene name, a loaded robot (no
            obstacles), or None for ideal return lines.
        params: object parameters (default: the scene's object, else ``ObjectParams.paper()``).
        backoff: length of the back-off line, m (shorter ones are tried if it is blocked).
        d_set: finger distances, m. omega_max: |omega0'| bound, rad/s. delta: tolerance, rad.
        ideal_speed: gripper speed cap of an ideal line, m/s (only without a robot).
        angle_span: object angles theta_d +- this (rad) are checked for collisions.
        n_mc: Monte-Carlo draws per candidate when choosing the finger distance.
        swing_options: tolerances for ``swing`` (rtol, atol, max_steps).
        finger_distances: ``"paper"`` (``d_set``) or ``"continuous"``; default the plan's
            (``plan.settings["finger_distances"]``, else ``"paper"``; the plan's continuous
            choice falls back to ``d_set`` where no finger range is known, e.g. ideal lines
            without a robot).
        d_range: (tightest, widest) finger distance of the gripper, m, for a continuous
            choice (default the robot's ``d_range``; ``N_CONTINUOUS`` values up to the holding
            limit, see :func:`continuous_distances`).

    Example:
        >>> cp = plan_corrections(plan, "exp2")                 # doctest: +SKIP
        >>> cp.lines[-1].omega_cap                              # doctest: +SKIP
    """
    if not plan.pivots:
        raise InvalidInputError(f"plan for {plan.scene!r} has no pivot event to correct")
    if not (math.isfinite(backoff) and backoff > 0):
        raise InvalidInputError(f"backoff must be > 0 m, got {backoff!r}")
    if plan.pivots[-1].stop is not None and not instantaneous:
        from jaxpivot.sim.braking_correction import braking_corrections

        scene, _ = _scene_robot(scene_or_robot)
        return braking_corrections(plan, scene, params=params, delta=delta, noise=noise)
    scene, robot = _scene_robot(scene_or_robot)
    if params is None:
        params = scene.object.params if scene is not None else ObjectParams.paper()
    swing_options = dict(swing_options or {})
    key = (id(scene_or_robot), repr(params.to_dict()), backoff, tuple(d_set), omega_max, delta,
           ideal_speed, angle_span, n_mc, repr(sorted(swing_options.items())), finger_distances,
           None if d_range is None else tuple(d_range))  # fmt: skip
    per_plan = _CACHE.setdefault(plan, {})
    if key in per_plan:
        return per_plan[key]
    piv = plan.pivots[-1]
    d_set = finger_set(plan, robot, params, d_set, delta, piv.theta_d, piv.g_p, piv.alpha,
                       choice=finger_distances, d_range=d_range)  # fmt: skip
    r = float(np.asarray(params.r))
    if robot is None:
        cap = min(omega_max, ideal_speed / r)
        lines = {s: ReturnLine(s, 0.0 if s > 0 else math.pi, cap, ideal_speed, backoff,
                               status="ideal") for s in (1, -1)}  # fmt: skip
    else:
        checker = scene.collision_checker(robot) if scene is not None else robot.collision_checker()
        lines = {s: _return_line(robot, checker, piv.q_stop, piv.theta_d, s, backoff, r,
                                 omega_max, angle_span) for s in (1, -1)}  # fmt: skip
    out = CorrectionPlan(params, float(piv.theta_d), float(piv.theta_d), float(piv.g_p),
                         float(piv.alpha), lines, tuple(float(x) for x in d_set),
                         float(omega_max), float(delta), int(n_mc), swing_options)  # fmt: skip
    per_plan[key] = out
    return out


def _scene_robot(obj):
    """(scene or None, robot or None) from a Scene, a scene name/path, a robot or None."""
    if obj is None:
        return None, None
    from jaxpivot.task.scene import load_scene
    from jaxpivot.task.scene_records import Scene

    if isinstance(obj, str) or hasattr(obj, "__fspath__"):
        obj = load_scene(obj)
    if isinstance(obj, Scene):
        from jaxpivot.arm.robot import shared_robot

        return obj, shared_robot(obj.robot, obj.arm)
    if hasattr(obj, "plane_frame") and hasattr(obj, "gripper_pose"):
        return None, obj
    raise InvalidInputError(f"scene_or_robot must be a Scene, a scene name, a robot or None, "
                            f"got {type(obj).__name__}")  # fmt: skip


def _return_line(robot, checker, q_stop, theta_ref, sign, backoff, r, omega_max, span):
    """The best-transmitting collision-free straight return to ``q_stop`` for one sign."""
    from jaxpivot.path.cartesian import plan_cartesian_line
    from jaxpivot.timing.law import time_path

    q_stop = np.asarray(q_stop, float)
    R = robot.plane_frame(q_stop)[:3, :3]
    p_stop = robot.gripper_pose(q_stop)[:3, 3]
    reasons = []
    for length in (backoff, 0.5 * backoff):
        for rot_deg in _ROTATIONS_DEG:
            rot = math.radians(rot_deg)
            a = theta_ref + math.pi / 2 + (0.0 if sign > 0 else math.pi) + rot
            u = R @ np.array([math.cos(a), math.sin(a), 0.0])  # return motion direction
            where = f"{length:.3g} m at {rot_deg:+.0f} deg"
            try:
                res = plan_cartesian_line(robot, checker, q_stop, p_stop - length * u,
                                          object_angle=theta_ref)  # fmt: skip
                path = np.asarray(res.q)[::-1].copy()
                for q in path[::4]:
                    for th in (theta_ref - span, theta_ref + span):
                        if not checker.is_free(q, object_angle=th):
                            deg = math.degrees(th)
                            raise InvalidInputError(f"object collides at {deg:.1f} deg")
                probe = time_path(robot, path, 0.0)
            except (JaxPivotError, ValueError) as e:
                reasons.append(f"{where}: {type(e).__name__}")
                continue
            vmax = float(probe.max_end_speed)
            phi = wrap_angle(a - theta_ref - math.pi / 2)
            cap = min(omega_max, 0.98 * vmax * abs(math.cos(phi)) / r)
            if cap <= 0:
                reasons.append(f"{where}: end speed 0")
                continue
            back = time_path(robot, path[::-1], 0.0)
            ret = time_path(robot, path, 0.98 * vmax)
            duration = float(back.duration) + float(ret.duration)
            return ReturnLine(float(sign), phi, cap, vmax, length, rot, u, path, duration)
    return ReturnLine(float(sign), 0.0 if sign > 0 else math.pi, 0.0, 0.0, backoff,
                      status="no line: " + "; ".join(reasons))  # fmt: skip
