"""Tests of the timing law (jaxpivot.timing: law, topp, spline, trajectory)."""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest

from jaxpivot.errors import InfeasibleTrajectoryError, TimingError, TimingInputError
from jaxpivot.timing import topp
from jaxpivot.timing.law import Trajectory, path_end_direction, path_end_velocity, time_path
from jaxpivot.timing.spline import JointSpline
from jaxpivot.timing.trajectory import TimingStatus, hermite5

TOL = 0.01


class PlanarArm:
    """Planar 3R arm in the world xy plane: links (m), limits (rad/s, rad/s²), analytic Jacobian."""

    joint_names = ("j1", "j2", "j3")
    nq = 3

    def __init__(self, lengths=(0.4, 0.3, 0.2), vmax=(1.5, 2.0, 3.0), amax=(4.0, 6.0, 8.0)):
        self.lengths = np.asarray(lengths, dtype=float)
        self.lower = np.full(3, -3.0)
        self.upper = np.full(3, 3.0)
        self.velocity_limits = np.asarray(vmax, dtype=float)
        self.acceleration_limits = np.asarray(amax, dtype=float)

    def gripper_pose(self, q):
        c = np.cumsum(q)
        T = np.eye(4)
        T[0, 3] = np.sum(self.lengths * np.cos(c))
        T[1, 3] = np.sum(self.lengths * np.sin(c))
        T[:2, :2] = [[np.cos(c[-1]), -np.sin(c[-1])], [np.sin(c[-1]), np.cos(c[-1])]]
        return T

    def jacobian(self, q):
        c = np.cumsum(q)
        J = np.zeros((6, 3))
        for k in range(3):
            J[0, k] = -np.sum(self.lengths[k:] * np.sin(c[k:]))
            J[1, k] = np.sum(self.lengths[k:] * np.cos(c[k:]))
            J[5, k] = 1.0
        return J


ARM_PATH = np.array([[0.0, 0.3, -0.2], [0.4, 0.9, 0.1], [1.1, 0.6, 0.5], [1.3, -0.2, 0.9],
                     [0.9, -0.6, 1.2]])


@pytest.fixture(scope="module")
def arm():
    return PlanarArm()


@pytest.fixture(scope="module")
def baxter():
    robot_mod = pytest.importorskip("jaxpivot.arm.robot")
    return robot_mod.load_robot("baxter")


def baxter_paths(robot, n=3, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        wp = robot.neutral + rng.uniform(-0.7, 0.7, size=(int(rng.integers(5, 11)), robot.nq))
        out.append(np.clip(wp, robot.lower + 0.05, robot.upper - 0.05))
    return out


def dense_limits_ok(robot, traj, m=4000, tol=TOL):
    """Independent dense check through the public sample() API."""
    q, qd, qdd = traj.sample(np.linspace(0.0, traj.duration, m))
    v = np.max(np.abs(qd) / robot.velocity_limits) - 1
    a = np.max(np.abs(qdd) / robot.acceleration_limits) - 1
    inside = np.all(q >= robot.lower - 1e-9) and np.all(q <= robot.upper + 1e-9)
    return v <= tol and a <= tol and inside


# ------------------------------------------------------------------------------------ spline
def test_spline_is_notaknot_and_interpolates():
    from scipy.interpolate import CubicSpline

    rng = np.random.default_rng(1)
    for k in (2, 3, 4, 7, 60):
        wp = rng.normal(size=(k, 3)) * rng.uniform(0.01, 1.0, size=(k, 1))  # uneven knots
        spl = JointSpline.from_waypoints(wp)
        np.testing.assert_allclose(spl(spl.knots), wp, atol=1e-12)
        ref = CubicSpline(spl.knots, wp, bc_type="not-a-knot")
        s = np.linspace(0, 1, 201)
        q, dq, ddq = spl.derivatives(s)
        np.testing.assert_allclose(q, ref(s), atol=1e-12)
        np.testing.assert_allclose(dq, ref(s, 1), atol=1e-10)
        np.testing.assert_allclose(ddq, ref(s, 2), atol=1e-8)
        assert np.all(np.abs(dq[-1]) > 0)            # not clamped: the path moves at s = 1


def test_duplicate_waypoints_are_dropped(arm):
    dup = np.repeat(ARM_PATH, [1, 2, 1, 3, 2], axis=0)
    a = time_path(arm, ARM_PATH, 0.2)
    b = time_path(arm, dup, 0.2)
    assert len(b.path.knots) == len(ARM_PATH)
    assert b.duration == pytest.approx(a.duration, rel=1e-12)
    with pytest.raises(TimingInputError, match="zero length"):
        time_path(arm, np.repeat(ARM_PATH[:1], 4, axis=0), 0.1)


# ------------------------------------------------------------------------------ core results
@pytest.mark.parametrize("frac", [0.0, 0.3, 0.9])
def test_boundary_conditions_and_limits_arm(arm, frac):
    vmax_end = time_path(arm, ARM_PATH, 0.0).max_end_speed
    speed = frac * vmax_end
    traj = time_path(arm, ARM_PATH, speed).raise_if_infeasible()
    assert traj.reason == "ok"
    np.testing.assert_array_equal(traj.qd[0], 0.0)                    # starts at rest
    np.testing.assert_allclose(traj.q[0], ARM_PATH[0], atol=1e-12)
    np.testing.assert_allclose(traj.q[-1], ARM_PATH[-1], atol=1e-12)
    # end speed: stored, and recomputed from the sampled end state through the Jacobian
    q1, qd1, _ = traj.sample(traj.duration)
    v_end = arm.jacobian(q1[0])[:3] @ qd1[0]
    for v in (traj.end_velocity, v_end):
        assert np.linalg.norm(v) == pytest.approx(speed, rel=1e-6, abs=1e-12)
    assert traj.final_velocity_nonzero == (speed > 0)
    if speed > 0:
        np.testing.assert_allclose(v_end / speed, path_end_direction(arm, ARM_PATH), atol=1e-9)
    assert dense_limits_ok(arm, traj)
    assert max(traj.violations.values()) <= TOL
    # passes through every waypoint: the knots are grid points, sample there
    times = topp.traversal_times(traj.b, np.diff(traj.s_grid))
    idx = np.searchsorted(traj.s_grid, traj.path.knots)
    np.testing.assert_allclose(traj.s_grid[idx], traj.path.knots, atol=1e-15)
    q_wp, _, _ = traj.sample(times[idx])
    np.testing.assert_allclose(q_wp, ARM_PATH, atol=1e-9)


def test_baxter_end_speed_rest_limits(baxter):
    for wp in baxter_paths(baxter, 2):
        speed = 0.6 * time_path(baxter, wp, 0.0).max_end_speed
        traj = time_path(baxter, wp, speed).raise_if_infeasible()
        assert np.linalg.norm(traj.end_velocity) == pytest.approx(speed, rel=1e-6)
        q1, qd1, _ = traj.sample(traj.duration)
        v = baxter.jacobian(q1[0])[:3] @ qd1[0]
        assert np.linalg.norm(v) == pytest.approx(speed, rel=1e-6)
        assert np.all(traj.qd[0] == 0.0)
        assert dense_limits_ok(baxter, traj)
        assert traj.joint_names == baxter.joint_names


# --------------------------------------------------------------------------------- TOPP-RA
def _toppra(robot, traj, sd_end, vmax=None, amax=None):
    """TOPP-RA on the same spline, grid and limits: (duration or None, sd)."""
    toppra = pytest.importorskip("toppra")
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    logging.getLogger("toppra").setLevel(logging.CRITICAL)
    v = np.asarray(robot.velocity_limits if vmax is None else vmax, dtype=float)
    a = np.asarray(robot.acceleration_limits if amax is None else amax, dtype=float)
    path = toppra.SplineInterpolator(traj.path.knots, traj.path.waypoints, bc_type="not-a-knot")
    inst = algo.TOPPRA([constraint.JointVelocityConstraint(np.stack([-v, v], 1)),
                        constraint.JointAccelerationConstraint(np.stack([-a, a], 1))],
                       path, gridpoints=np.asarray(traj.s_grid), solver_wrapper="seidel")
    _, sd, _ = inst.compute_parameterization(0.0, sd_end)
    if sd is None:
        return None, None
    return float(np.sum(2 * np.diff(traj.s_grid) / (sd[:-1] + sd[1:]))), sd


def _sd_end(traj_or_ref, robot, speed):
    spl = traj_or_ref.path
    _, dq, _ = spl.derivatives(np.array([1.0]))
    gain = np.linalg.norm(robot.jacobian(spl.waypoints[-1])[:3] @ dq[0])
    return speed / gain


@pytest.mark.parametrize("acc_scale", [1.0, 0.05])
def test_agrees_with_toppra(baxter, acc_scale):
    # fixed limits (not the robot file's, which may change): at 5 % the acceleration binds
    amax = acc_scale * np.array([4.0, 4.0, 4.0, 4.0, 8.0, 8.0, 8.0])
    reasons = set()
    for wp in baxter_paths(baxter, 3, seed=4):
        ref = time_path(baxter, wp, 0.0, n_grid=400, acc_limits=amax, accuracy=None)
        cap = ref.max_end_speed
        for frac in (0.0, 0.5, 0.98, 1.05):
            ours = time_path(baxter, wp, frac * cap, n_grid=400, acc_limits=amax, accuracy=None)
            d_top, _ = _toppra(baxter, ref, _sd_end(ref, baxter, frac * cap), amax=amax)
            reasons.add(ours.reason)
            if ours.reason == "end_velocity_cap":
                continue             # TOPP-RA may accept these: see the test below
            assert ours.feasible == (d_top is not None), (frac, ours.reason)
            if ours.feasible:
                assert ours.duration == pytest.approx(d_top, rel=5e-3)
                # same discretised problem: no refinement here, so they agree much closer
                assert ours.duration == pytest.approx(d_top, rel=1e-4)
    # both kinds of infeasibility occur: velocity cap at full limits, acceleration at 5 %
    assert reasons == {"ok", "end_velocity_cap" if acc_scale == 1.0 else "acceleration"}


def test_toppra_misses_the_end_velocity_bound(arm):
    # A path whose end speed is capped by joint 1's velocity limit; TOPP-RA imposes no velocity
    # bound at the last grid point, so it accepts an end speed 1 % above the cap.
    path = np.array([[0.0, 0.2, 0.1], [0.6, 0.4, 0.2], [1.4, 0.5, 0.35]])
    ref = time_path(arm, path, 0.0, n_grid=100)
    _, dq, _ = ref.path.derivatives(np.array([1.0]))
    j = np.argmin(arm.velocity_limits / np.abs(dq[0]))
    sd_cap = arm.velocity_limits[j] / abs(dq[0, j])
    speed_cap = sd_cap * np.linalg.norm(arm.jacobian(path[-1])[:3] @ dq[0])
    ours = time_path(arm, path, 1.01 * speed_cap, n_grid=100)
    assert not ours.feasible and ours.reason == "end_velocity_cap"
    assert ours.max_end_speed == pytest.approx(speed_cap, rel=1e-9)
    d_top, sd = _toppra(arm, ref, 1.01 * sd_cap)
    assert d_top is not None                                        # TOPP-RA says feasible ...
    assert abs(dq[0, j] * sd[-1]) > 1.009 * arm.velocity_limits[j]  # ... above the joint limit
    assert time_path(arm, path, 0.999 * speed_cap, n_grid=100).feasible


# ------------------------------------------------------------------------------- infeasible
def test_velocity_cap_bound_is_sharp(arm):
    path = np.array([[0.0, 0.2, 0.1], [0.6, 0.4, 0.2], [1.4, 0.5, 0.35]])
    cap = time_path(arm, path, 0.0).max_end_speed
    assert time_path(arm, path, 0.999 * cap).feasible
    bad = time_path(arm, path, 1.01 * cap)
    assert (bad.feasible, bad.reason) == (False, "end_velocity_cap")
    assert bad.max_end_speed == pytest.approx(cap, rel=1e-12)
    assert "velocity limit of joint" in bad.message
    with pytest.raises(InfeasibleTrajectoryError, match="end_velocity_cap"):
        bad.raise_if_infeasible()
    with pytest.raises(InfeasibleTrajectoryError):
        bad.sample(0.0)
    assert bad.t.shape == (0,) and bad.q.shape == (0, 3) and np.isnan(bad.duration)


@pytest.mark.parametrize("acc", [0.3, 1.0])
def test_acceleration_bound_is_sharp(arm, acc):
    # low acceleration limits: the arm cannot reach the velocity cap over this path
    ref = time_path(arm, ARM_PATH, 0.0, acc_limits=acc)
    vel_cap = time_path(arm, ARM_PATH, 0.0, acc_limits=1e6, n_grid=50).max_end_speed
    best = ref.max_end_speed
    assert 0 < best < 0.99 * vel_cap
    ok = time_path(arm, ARM_PATH, 0.999 * best, acc_limits=acc)
    assert ok.feasible and dense_limits_ok(PlanarArm(amax=(acc,) * 3), ok)
    bad = time_path(arm, ARM_PATH, 1.01 * best, acc_limits=acc)
    assert (bad.feasible, bad.reason) == (False, "acceleration")
    assert "binding at the end: acceleration of joint j" in bad.message
    assert bad.max_end_speed == pytest.approx(best, rel=1e-12)
    for solver in ("passes", "casadi"):
        edge = time_path(arm, ARM_PATH, best, acc_limits=acc, solver=solver)
        assert edge.feasible, solver


def test_refinement_and_limits_violated(arm):
    # a coarse grid overshoots between grid points; the local repair bisects the bad intervals
    raw = time_path(arm, ARM_PATH, 0.0, n_grid=12, refine=0)
    assert (raw.feasible, raw.reason) == (False, "limits_violated")
    assert max(raw.violations.values()) > TOL
    fixed = time_path(arm, ARM_PATH, 0.0, n_grid=12, refine=5)
    assert fixed.feasible and max(fixed.violations.values()) <= TOL
    assert "grid refined in" in fixed.message and fixed.n_grid > 12
    assert dense_limits_ok(arm, fixed)
    # with one repair only, the fallback (local tightening) fires instead; grid unchanged
    tight = time_path(arm, ARM_PATH, 0.0, n_grid=12, refine=1, accuracy=None)
    assert "limits tightened locally" in tight.message and tight.n_grid == 12
    assert max(tight.violations.values()) < max(raw.violations.values())
    # a spline that leaves the joint limits cannot be fixed by timing
    near = np.array([[0.0, 0.0, 0.0], [2.99, 0.0, 0.0], [2.99, 1.5, 0.0], [0.5, 1.5, 0.0]])
    out = time_path(arm, near, 0.0)
    assert out.reason == "limits_violated" and out.violations["position"] > TOL


def test_failed_repair_keeps_the_last_solution(arm):
    # at the largest end speed (acceleration-bound at the end) with tol = 0, tightening the
    # limits where they overshoot makes that end unreachable: the repair is not applied and
    # the unrepaired profile comes back, flagged
    kw = {"n_grid": 12, "accuracy": None, "acc_limits": 0.3, "tol": 0.0}
    best = time_path(arm, ARM_PATH, 0.0, **kw).max_end_speed
    raw = time_path(arm, ARM_PATH, best, refine=0, **kw)
    out = time_path(arm, ARM_PATH, best, refine=1, **kw)
    assert "not applied" in out.message and out.reason == "limits_violated"
    assert out.duration == raw.duration and out.n_grid == 12


def test_safety_factor_tightens_the_solver_limits(arm):
    full = time_path(arm, ARM_PATH, 0.0)
    safe = time_path(arm, ARM_PATH, 0.0, safety=0.8)
    assert safe.feasible and safe.duration > full.duration
    assert dense_limits_ok(PlanarArm(vmax=0.8 * arm.velocity_limits,
                                     amax=0.8 * arm.acceleration_limits), safe)
    assert safe.max_end_speed == pytest.approx(0.8 * full.max_end_speed, rel=1e-6)


# ------------------------------------------------------------------------------ CasADi LP
def test_casadi_lp_matches_passes_and_is_built_once(arm, baxter):
    n_grid = 137   # a grid size no other test uses
    before = topp.lp_build_count()
    a = time_path(arm, ARM_PATH, 0.2, n_grid=n_grid, solver="casadi")
    assert topp.lp_build_count() == before + 1
    b = time_path(arm, ARM_PATH[::-1], 0.1, n_grid=n_grid, solver="casadi", acc_limits=2.0)
    assert topp.lp_build_count() == before + 1          # same (N, n): reused, not rebuilt
    time_path(baxter, baxter_paths(baxter, 1)[0], 0.1, n_grid=n_grid, solver="casadi")
    assert topp.lp_build_count() == before + 2          # new n: one more build
    for t, args in ((a, (ARM_PATH, 0.2)), (b, (ARM_PATH[::-1], 0.1))):
        kw = {"acc_limits": 2.0} if t is b else {}
        p = time_path(arm, *args, n_grid=n_grid, refine=0, accuracy=None, **kw)
        lp = time_path(arm, *args, n_grid=n_grid, refine=0, solver="casadi", **kw)
        assert lp.feasible and lp.solver == "casadi"
        assert np.linalg.norm(lp.end_velocity) == pytest.approx(args[1], rel=1e-6)
        assert lp.duration <= p.duration * (1 + 1e-6)             # the LP optimum is no worse
        assert lp.duration == pytest.approx(p.duration, rel=5e-3)


# ------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kwargs, match", [
    ({"end_speed": float("nan")}, "end_speed"),
    ({"end_speed": -0.1}, "end_speed"),
    ({"end_speed": float("inf")}, "end_speed"),
    ({"path": np.zeros(3)}, "shape"),
    ({"path": np.zeros((1, 3))}, "N >= 2"),
    ({"path": np.zeros((4, 2))}, "shape"),
    ({"path": np.where(np.eye(3, 3) > 0, np.nan, 0.0)}, "non-finite"),
    ({"vel_limits": [1.0, 0.0, 1.0]}, "vel_limits"),
    ({"acc_limits": -1.0}, "acc_limits"),
    ({"acc_limits": [1.0, 2.0]}, "acc_limits"),
    ({"vel_limits": [1.0, np.nan, 1.0]}, "vel_limits"),
    ({"n_grid": 2}, "n_grid"),
    ({"n_grid": 10**9}, r"n_grid must be an integer in \[3, 20000\]; got 1000000000"),
    ({"solver": "ipopt"}, "solver"),
    ({"accuracy": 0.0}, "accuracy"),
    ({"gripper_speed_limit": float("nan")}, "gripper_speed_limit"),
])
def test_bad_input_raises(arm, kwargs, match):
    args = {"path": ARM_PATH, "end_speed": 0.1} | kwargs
    path, speed = args.pop("path"), args.pop("end_speed")
    with pytest.raises(TimingInputError, match=match) as info:
        time_path(arm, path, speed, **args)
    assert isinstance(info.value, TimingError) and isinstance(info.value, ValueError)


# ---------------------------------------------------------------------------------- export
def test_json_round_trip(arm, tmp_path):
    traj = time_path(arm, ARM_PATH, 0.25)
    f = tmp_path / "traj.json"
    traj.to_json(f)
    doc = json.loads(f.read_text())
    assert doc["final_velocity_nonzero"] is True and "NOT zero" in doc["note"]
    assert doc["end_speed"] == 0.25 and len(doc["end_velocity"]) == 3
    last = doc["points"][-1]
    assert set(last) == {"positions", "velocities", "accelerations", "time_from_start"}
    assert last["time_from_start"] == traj.duration
    back = Trajectory.from_json(f)
    for name in ("t", "q", "qd", "qdd", "end_velocity", "b", "s_grid"):
        np.testing.assert_array_equal(getattr(back, name), getattr(traj, name))
    for name in ("joint_names", "duration", "end_speed", "feasible", "reason", "max_end_speed",
                 "violations", "message", "solver", "n_grid"):
        assert getattr(back, name) == getattr(traj, name), name
    tt = np.linspace(0, traj.duration, 37)
    for x, y in zip(back.sample(tt), traj.sample(tt), strict=True):
        np.testing.assert_allclose(x, y, atol=1e-12)
    # infeasible results (NaN duration) survive too
    bad = time_path(arm, ARM_PATH, 10.0)
    bad.to_json(f)
    back = Trajectory.from_json(f)
    assert np.isnan(back.duration) and back.reason == bad.reason and back.t.size == 0


def test_csv_round_trip(arm, tmp_path):
    traj = time_path(arm, ARM_PATH, 0.25)
    f = tmp_path / "traj.csv"
    traj.to_csv(f)
    lines = f.read_text().splitlines()
    assert any(ln.startswith("#") and "final_velocity_nonzero: true" in ln for ln in lines)
    header = next(ln for ln in lines if not ln.startswith("#"))
    assert header.split(",")[:2] == ["t", "q_j1"] and header.endswith("qdd_j3")
    back = Trajectory.from_csv(f)
    for name in ("t", "q", "qd", "qdd", "end_velocity"):
        np.testing.assert_array_equal(getattr(back, name), getattr(traj, name))
    assert (back.duration, back.end_speed, back.reason) == (traj.duration, 0.25, "ok")
    # without the spline, sample() interpolates the samples (quintic Hermite)
    q, qd, qdd = back.sample(traj.t)
    np.testing.assert_allclose(q, traj.q, atol=1e-12)
    tt = np.linspace(0, traj.duration, 301)
    (q1, qd1, _), (q2, qd2, _) = back.sample(tt), traj.sample(tt)
    np.testing.assert_allclose(q1, q2, atol=1e-5)       # qdd jumps between samples: not compared
    np.testing.assert_allclose(qd1, qd2, atol=1e-2)


def test_hermite5_reproduces_quintics():
    c = np.random.default_rng(2).normal(size=(6, 2))       # two quintics, coefficients by power
    P = np.polynomial.polynomial

    def deriv(t, k):
        return P.polyval(t, P.polyder(c, k)).T              # (len(t), 2)

    t = np.array([0.0, 0.3, 1.1, 1.5])
    tq = np.linspace(0, 1.5, 50)
    got = hermite5(tq, t, deriv(t, 0), deriv(t, 1), deriv(t, 2))
    for k, g in enumerate(got):
        np.testing.assert_allclose(g, deriv(tq, k), atol=1e-9)


# ------------------------------------------------------------ path end velocity, status codes
class OffsetArm(PlanarArm):
    """PlanarArm whose Jacobian can give the velocity of a point fixed in the gripper frame."""

    def jacobian(self, q, point=None):
        J = super().jacobian(q)
        if point is not None:
            r = self.gripper_pose(q)[:3, :3] @ np.asarray(point, dtype=float)
            J[0] -= r[1] * J[5]  # w x r for w along z
            J[1] += r[0] * J[5]
        return J


def test_path_end_velocity_matches_finite_differences():
    """J_lin(q(1), point) q'(1) against a second-order backward difference of the point's
    world position along the spline."""
    arm = OffsetArm()
    h = 1e-4
    q = JointSpline.from_waypoints(ARM_PATH).derivatives(np.array([1 - 2 * h, 1 - h, 1.0]))[0]
    for point in (None, np.array([0.05, -0.03, 0.0])):
        def pos(qi, point=point):
            T = arm.gripper_pose(qi)
            return T[:3, 3] + (0.0 if point is None else T[:3, :3] @ point)

        fd = (3 * pos(q[2]) - 4 * pos(q[1]) + pos(q[0])) / (2 * h)
        v = path_end_velocity(arm, ARM_PATH, point=point)
        np.testing.assert_allclose(v, fd, atol=1e-6)
        np.testing.assert_allclose(path_end_direction(arm, ARM_PATH, point=point),
                                   v / np.linalg.norm(v), atol=1e-15)
    offset = path_end_velocity(arm, ARM_PATH, point=[0.05, -0.03, 0.0])
    assert np.linalg.norm(offset - path_end_velocity(arm, ARM_PATH)) > 1e-3  # the gripper turns


def test_path_end_direction_needs_a_translating_end():
    class Frozen(PlanarArm):
        def jacobian(self, q):
            return np.zeros((6, 3))

    with pytest.raises(TimingInputError, match="does not translate"):
        path_end_direction(Frozen(), ARM_PATH)


def test_timing_status_is_a_str_enum_written_as_its_value(arm, tmp_path):
    assert [s.value for s in TimingStatus] == [
        "ok", "end_velocity_cap", "acceleration", "limits_violated", "gravity"]
    assert time_path(arm, ARM_PATH, 0.1).reason is TimingStatus.OK
    bad = time_path(arm, ARM_PATH, 10.0)
    assert bad.reason is TimingStatus.END_VELOCITY_CAP and bad.reason == "end_velocity_cap"
    f, c = tmp_path / "t.json", tmp_path / "t.csv"
    bad.to_json(f)
    bad.to_csv(c)
    doc = json.loads(f.read_text())
    assert doc["reason"] == "end_velocity_cap" and type(doc["reason"]) is str
    assert Trajectory.from_json(f).reason is TimingStatus.END_VELOCITY_CAP
    assert Trajectory.from_csv(c).reason is TimingStatus.END_VELOCITY_CAP
    doc["reason"] = "too_fast"
    f.write_text(json.dumps(doc))
    with pytest.raises(TimingInputError, match="unknown reason 'too_fast'"):
        Trajectory.from_json(f)
