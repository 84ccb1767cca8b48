"""Timing law: torque limits, the gripper speed limit, and the local repair (issue 17)."""

from __future__ import annotations

import numpy as np
import pytest

from jaxpivot.errors import TimingInputError
from jaxpivot.timing import grid_refine, topp
from jaxpivot.timing import torque as tq
from jaxpivot.timing.law import time_path
from jaxpivot.timing.trajectory import TimingStatus

TOL = 0.01


@pytest.fixture(scope="module")
def baxter():
    return pytest.importorskip("jaxpivot.arm.robot").load_robot("baxter")


class NoPin:
    """Baxter seen through its public dynamics methods only (no Pinocchio model)."""

    def __init__(self, robot):
        self._r = robot
        for k in ("joint_names", "nq", "lower", "upper", "velocity_limits",
                  "acceleration_limits", "effort_limits", "spring_mask", "gravity_compensated"):
            setattr(self, k, getattr(robot, k))

    def jacobian(self, q, point=None):
        return self._r.jacobian(q, point)

    def inverse_dynamics(self, q, qd, qdd):
        return self._r.inverse_dynamics(q, qd, qdd)


def sharp_path(robot, seed=3):
    """Two straight legs with 2 %-long segments at the corner: curvature in one place."""
    rng = np.random.default_rng(seed)
    a = robot.neutral + rng.uniform(-0.5, 0.5, robot.nq)
    b = a + rng.uniform(-0.6, 0.6, robot.nq)
    c = b + rng.uniform(-0.6, 0.6, robot.nq)
    wp = np.array([a, a + 0.5 * (b - a), b - 0.02 * (b - a), b, b + 0.02 * (c - b),
                   b + 0.5 * (c - b), c])
    return np.clip(wp, robot.lower + 0.05, robot.upper - 0.05)


def slow_path(robot):
    """Shoulder and elbow swing of ~0.9 rad (heavy links, little curvature); wrists still."""
    a = robot.neutral.copy()
    b = a + np.array([0.6, 0.5, 0.3, -0.6, 0.0, 0.0, 0.0])
    bump = 0.05 * np.sin(np.linspace(0, np.pi, 5))[:, None] * (np.arange(7) < 4)
    return np.linspace(a, b, 5) + bump


def rnea_dense(robot, traj, m=1500):
    """Independent dense check: robot.motor_torque (one RNEA per sample) along traj."""
    t = np.linspace(0.0, traj.duration, m)
    q, qd, qdd = traj.sample(t)
    return np.array([robot.motor_torque(*x) for x in zip(q, qd, qdd, strict=True)])


# --------------------------------------------------------------------------- RNEA coefficients
def test_path_coefficients_are_the_rnea_identity(baxter):
    rng = np.random.default_rng(7)
    M = 40
    q = baxter.neutral + rng.uniform(-0.8, 0.8, (M, 7))
    dq, ddq = rng.normal(size=(M, 7)), rng.normal(size=(M, 7))
    sdd, sd = rng.normal(size=M), rng.uniform(0.0, 2.0, M)
    A, B, g_m = tq.path_coefficients(baxter, q, dq, ddq)
    got = A * sdd[:, None] + B * (sd**2)[:, None] + g_m
    want = np.array([baxter.motor_torque(q[k], dq[k] * sd[k], dq[k] * sdd[k] + ddq[k] * sd[k]**2)
                     for k in range(M)])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * (1 + np.abs(want).max()))
    # the spring joint's gravity is not the motors' (and it is not zero for the rigid model)
    s1 = list(baxter.joint_names).index("right_s1")
    assert np.all(g_m[:, s1] == 0.0)
    assert np.abs(baxter.gravity_torque(q[0])[s1]) > 1.0
    # the batched path and the per-point fallback agree
    A2, B2, g2 = tq.path_coefficients(NoPin(baxter), q, dq, ddq)
    for x, y in ((A, A2), (B, B2), (g_m, g2)):
        np.testing.assert_allclose(x, y, atol=1e-10)


# ------------------------------------------------------------------------------- torque limits
def _binding_limits(robot, path, margin):
    """Effort limits just above the gravity load along the path (torque binds early)."""
    from jaxpivot.timing.spline import JointSpline

    q = JointSpline.from_waypoints(path)(np.linspace(0, 1, 400))
    z = np.zeros_like(q)
    _, _, g_m = tq.path_coefficients(robot, q, z, z)
    return np.abs(g_m).max(axis=0) + margin


@pytest.mark.parametrize("frac", [0.0, 0.5])
def test_torque_binds_before_acceleration(baxter, frac):
    path = slow_path(baxter)
    tau = _binding_limits(baxter, path, np.array([4.0, 4.0, 3.0, 3.0, 15.0, 15.0, 15.0]))
    free = time_path(baxter, path, 0.0, acc_limits=0.5 * baxter.acceleration_limits)
    ref = time_path(baxter, path, 0.0, torque_limits=tau,
                    acc_limits=0.5 * baxter.acceleration_limits)
    speed = frac * ref.max_end_speed
    kw = {"torque_limits": tau, "acc_limits": 0.5 * baxter.acceleration_limits}
    traj = time_path(baxter, path, speed, **kw).raise_if_infeasible()
    assert traj.duration > 1.05 * free.duration                 # torque binds, not acceleration
    assert traj.violations["torque"] <= TOL and "torque" in traj.violations
    ratio = np.abs(rnea_dense(baxter, traj)) / tau
    assert ratio.max() <= 1 + TOL and ratio.max() > 0.98       # within, and active
    # torque binds before acceleration: the acceleration-only optimum needs more torque
    assert (np.abs(rnea_dense(baxter, free)) / tau).max() > 1.1
    prof = tq.trajectory_torques(baxter, traj, dense=300)
    assert prof.tau.shape == (300, 7) and prof.max_ratio == pytest.approx(
        (np.abs(prof.tau) / baxter.effort_limits).max())
    # the LP and the passes agree on the same grid (no refinement: the LP keeps its grid)
    p = time_path(baxter, path, speed, n_grid=200, refine=0, accuracy=None, **kw)
    lp = time_path(baxter, path, speed, n_grid=200, refine=0, solver="casadi", **kw)
    assert lp.feasible == p.feasible
    assert lp.duration <= p.duration * (1 + 1e-6)
    assert lp.duration == pytest.approx(p.duration, rel=2e-3)


def test_urdf_limits_and_the_stop(baxter):
    """Rest to rest with the URDF effort limits: within them densely, also without pin_model."""
    path = sharp_path(baxter, 5)
    traj = time_path(baxter, path, 0.0, torque_limits="urdf", n_grid=300).raise_if_infeasible()
    assert np.all(traj.qd[-1] == 0.0) and np.all(traj.qd[0] == 0.0)
    assert (np.abs(rnea_dense(baxter, traj, 600)) / baxter.effort_limits).max() <= 1 + TOL
    slow = time_path(NoPin(baxter), path, 0.0, torque_limits="urdf", n_grid=300, refine=0)
    fast = time_path(baxter, path, 0.0, torque_limits="urdf", n_grid=300, refine=0)
    assert slow.duration == pytest.approx(fast.duration, rel=1e-10)


def test_gravity_alone_exceeds_a_limit(baxter):
    path = slow_path(baxter)
    tau = np.full(7, 5.0)                               # e1 needs ~15 N·m against gravity
    out = time_path(baxter, path, 0.0, torque_limits=tau)
    assert (out.feasible, out.reason) == (False, TimingStatus.GRAVITY)
    assert "right_" in out.message and "N·m" in out.message and "limit is 5 N·m" in out.message
    assert np.isnan(out.violations["torque"])


@pytest.mark.parametrize("value, match", [("max", "torque_limits"), (-1.0, "torque_limits"),
                                          ([1.0, 2.0], "torque_limits"),
                                          (np.nan, "torque_limits")])
def test_bad_torque_limits(baxter, value, match):
    with pytest.raises(TimingInputError, match=match):
        time_path(baxter, slow_path(baxter), 0.0, torque_limits=value)


# ------------------------------------------------------------------------------ gripper speed
def _gripper_speed(robot, traj, m=800):
    q, qd, _ = traj.sample(np.linspace(0, traj.duration, m))
    return np.array([np.linalg.norm(robot.jacobian(x)[:3] @ v) for x, v in zip(q, qd, strict=True)])


def test_gripper_speed_limit_is_honoured_densely(baxter):
    path = sharp_path(baxter, 4)
    free = time_path(baxter, path, 0.0)
    peak = _gripper_speed(baxter, free).max()
    limit = 0.6 * peak
    traj = time_path(baxter, path, 0.0, gripper_speed_limit=limit).raise_if_infeasible()
    v = _gripper_speed(baxter, traj)
    assert v.max() <= limit * (1 + TOL) and v.max() > 0.97 * limit
    assert traj.violations["gripper_speed"] <= TOL and traj.duration > free.duration
    # an end speed above the limit is capped in closed form
    end = time_path(baxter, path, 1.2 * limit, gripper_speed_limit=limit)
    assert (end.feasible, end.reason) == (False, "end_velocity_cap")
    assert "gripper speed limit" in end.message
    with pytest.raises(TimingInputError, match="gripper_speed_limit"):
        time_path(baxter, path, 0.0, gripper_speed_limit=0.0)


# ------------------------------------------------------------------------- repair, accuracy
def _reference(robot, path, speed):
    """Fine-grid reference: the same discretisation at N = 4000 and 8000, Richardson O(1/N)."""
    t = [time_path(robot, path, speed, n_grid=n, refine=0, accuracy=None, dense_factor=1)
         .duration for n in (4000, 8000)]
    return 2 * t[1] - t[0]


def test_concentrated_curvature_is_repaired_locally_and_near_optimal(baxter):
    path = sharp_path(baxter, 3)
    speed = 0.5 * time_path(baxter, path, 0.0).max_end_speed
    ref = _reference(baxter, path, speed)
    traj = time_path(baxter, path, speed).raise_if_infeasible()
    assert max(traj.violations.values()) <= TOL
    q, qd, qdd = traj.sample(np.linspace(0, traj.duration, 6000))
    assert (np.abs(qdd) / baxter.acceleration_limits).max() <= 1 + TOL
    assert (np.abs(qd) / baxter.velocity_limits).max() <= 1 + TOL
    assert traj.duration / ref - 1 < 0.005
    assert traj.duration >= ref * (1 - 1e-3)            # a dense-feasible profile cannot beat it
    # without the refinement for time the same grid is slower; the refinement is local
    plain = time_path(baxter, path, speed, accuracy=None)
    assert plain.duration > traj.duration and "grid refined for time" in traj.message
    assert traj.n_grid < 2 * 500


def test_loss_estimate_and_bisection():
    # one interval of a two-row problem loses time: the estimate points at it
    s = np.linspace(0.0, 1.0, 6)
    c = np.ones((5, 2))
    d = np.zeros((5, 2))
    lo, hi = -np.ones((5, 2)), np.ones((5, 2))
    hi[2, 1] = 0.5              # the right end of interval 2 binds harder than its left end
    prob = topp.build_problem(s, c, d, lo, hi, np.full(6, 1e30))
    b = topp.solve_passes(prob, topp.max_end_b(prob)[0])      # accelerates all the way
    loss = grid_refine.interval_loss(prob, b)
    assert np.argmax(loss) == 2 and loss[2] > 0
    parts = grid_refine.duration_refinement(prob, b, 1e-9, budget=10)
    assert parts[2] == parts.max() > 1 and (parts - 1).sum() <= 10      # most points there
    assert np.all(grid_refine.duration_refinement(prob, b, 1.0, budget=10) == 1)
    assert np.all(grid_refine.duration_refinement(prob, b, 1e-9, budget=0) == 1)
    grid, fac = grid_refine.subdivide(s, {"x": np.arange(6.0)[:, None]}, parts)
    assert grid.shape[0] == 6 + (parts - 1).sum() and np.all(np.diff(grid) > 0)
    assert np.all(np.isin(s, grid))
    inside = (grid > 0.4) & (grid < 0.6)
    assert inside.sum() == parts[2] - 1 and np.all(fac["x"][inside] == 2.0)   # min(2, 3)
    grid2, _ = grid_refine.bisect(s, {}, np.arange(5) == 1)
    np.testing.assert_allclose(grid2, [0.0, 0.2, 0.3, 0.4, 0.6, 0.8, 1.0])


def test_pair_cap_newton_equals_all_pairs():
    """The a-interval cap by Newton on max − min equals the brute-force minimum over pairs."""
    rng = np.random.default_rng(11)
    N, R = 200, 12
    kappa, wl, wu = rng.normal(size=(N, R)), -rng.random((N, R)), rng.random((N, R))
    kappa[:, 0], wl[:, 0], wu[:, 0] = 0.0, -np.inf, np.inf          # a row that bounds nothing
    b_hi = np.where(np.arange(N) % 3 == 0, 0.05, 1e30)
    want = np.full(N, np.inf)
    for r in range(R):
        for r2 in range(R):
            dk = kappa[:, r2] - kappa[:, r]
            with np.errstate(divide="ignore", invalid="ignore"):
                want = np.minimum(want, np.where(dk > 0, (wu[:, r2] - wl[:, r]) / dk, np.inf))
    got = topp._pair_cap(kappa, wl, wu, b_hi)
    np.testing.assert_allclose(got, np.minimum(want, b_hi), rtol=1e-12)
    assert np.any(got < b_hi) and np.any(got == 0.05)


def test_coefficient_cache_evaluates_only_new_points(baxter):
    from jaxpivot.timing.spline import JointSpline

    class Counting(NoPin):
        calls = 0

        def inverse_dynamics(self, q, qd, qdd):
            Counting.calls += 1
            return super().inverse_dynamics(q, qd, qdd)

    robot = Counting(baxter)
    spl = JointSpline.from_waypoints(slow_path(baxter))
    cache = tq.CoefficientCache(robot, spl)
    g1 = np.linspace(0.0, 1.0, 11)
    cache(g1)
    assert Counting.calls == 3 * 11
    g2 = np.sort(np.concatenate([g1, [0.05, 0.55]]))
    got = cache(g2)
    assert Counting.calls == 3 * 13                      # two new points, three RNEA each
    want = tq.path_coefficients(baxter, *spl.derivatives(g2))
    for x, y in zip(got, want, strict=True):
        np.testing.assert_allclose(x, y, atol=1e-10)


def test_overshoot_parts():
    parts = grid_refine.overshoot_parts(np.array([-0.1, 0.005, 0.011, 0.08, 5.0]), 0.01)
    np.testing.assert_array_equal(parts, [1, 1, 2, 4, grid_refine.MAX_PARTS])


# ------------------------------------------------------------------ feed-forward efforts (issue 30)
def test_feedforward_efforts_are_the_motor_torques_and_round_trip(baxter, tmp_path):
    from jaxpivot.timing.trajectory import Trajectory

    traj = time_path(baxter, slow_path(baxter), 0.3, torque_limits="urdf")
    assert traj.effort is None           # the timing law does not compute them
    ff = tq.with_efforts(baxter, traj)
    want = np.array([baxter.motor_torque(*x) for x in zip(traj.q, traj.qd, traj.qdd,
                                                          strict=True)])  # fmt: skip
    assert ff.effort.shape == (traj.t.size, 7)
    np.testing.assert_allclose(ff.effort, want, atol=1e-9)
    np.testing.assert_allclose(tq.feedforward_efforts(NoPin(baxter), traj), want, atol=1e-9)
    s1 = list(baxter.joint_names).index("right_s1")       # the spring carries s1's gravity
    full = baxter.inverse_dynamics(traj.q[0], traj.qd[0], traj.qdd[0])
    assert abs(full[s1] - ff.effort[0, s1]) == pytest.approx(
        abs(baxter.gravity_torque(traj.q[0])[s1]), rel=1e-9)
    assert abs(baxter.gravity_torque(traj.q[0])[s1]) > 1.0
    ff.to_json(tmp_path / "t.json")
    ff.to_csv(tmp_path / "t.csv")
    traj.to_csv(tmp_path / "plain.csv")
    for back in (Trajectory.from_json(tmp_path / "t.json"),
                 Trajectory.from_csv(tmp_path / "t.csv")):
        np.testing.assert_allclose(back.effort, ff.effort, rtol=1e-15, atol=0)
        np.testing.assert_allclose(back.q, traj.q, rtol=1e-15, atol=0)
    assert Trajectory.from_csv(tmp_path / "plain.csv").effort is None
    lines = (tmp_path / "t.csv").read_text().splitlines()
    assert "N m (effort)" in lines[0]
    header = next(x for x in lines if x.startswith("t,")).split(",")
    assert header[-7:] == [f"effort_{j}" for j in baxter.joint_names]


def test_a_csv_with_missing_columns_is_refused(baxter, tmp_path):
    from jaxpivot.timing.trajectory import Trajectory

    traj = tq.with_efforts(baxter, time_path(baxter, slow_path(baxter), 0.0))
    traj.to_csv(tmp_path / "t.csv")
    text = (tmp_path / "t.csv").read_text().replace(f",effort_{baxter.joint_names[-1]}", "")
    (tmp_path / "bad.csv").write_text(text)
    with pytest.raises(TimingInputError, match="header has 28 columns, expected 29"):
        Trajectory.from_csv(tmp_path / "bad.csv")
