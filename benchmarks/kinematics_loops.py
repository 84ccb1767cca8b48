"""The arm side's two hot kinematics loops against their plain form, in the same run.

* **Tracking** (``jaxpivot.path.cartesian._track``, every Cartesian line and turn: the
  re-pivots' back-offs and turned poses): Pinocchio called directly, against the same loop on
  ``robot.gripper_pose`` and ``robot.jacobian`` (input checks and copies each call). Both
  give the same rows bit for bit (checked here and in tests/test_planning.py).
* **IK that cannot converge** (``Robot.ik`` on reachable positions with orientations the wrist
  cannot take, as the turned pivot poses of exp3 often are): tries ending at a stall
  (``robot.STALL_STEP``) against every try run to ``max_iters`` (``STALL_STEP = -1``). The
  same message and the same joints for reachable poses (checked here and in
  tests/test_robot.py).

Medians of ``--repeats`` rounds, the two variants alternating within each round; the ratio is
plain ÷ ours per round, its median and range.

Run: ``.venv/bin/python benchmarks/kinematics_loops.py [--repeats 7]``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import pinocchio as pin

from jaxpivot.arm import robot as robot_module
from jaxpivot.arm.robot import load_robot
from jaxpivot.errors import UnreachablePoseError
from jaxpivot.path.cartesian import _track


def _track_plain(robot, q, target, lower, upper, *, tol, max_iter, damping):
    """The tracking loop on the robot's public kinematics (what _track computes)."""
    reg = damping**2 * np.eye(6)
    e = np.empty(6)
    for _ in range(max_iter):
        T = robot.gripper_pose(q)
        e[:3] = target[:3, 3] - T[:3, 3]
        e[3:] = pin.log3(target[:3, :3] @ T[:3, :3].T)
        if np.abs(e).max() < tol:
            return q
        J = robot.jacobian(q)
        q = q + J.T @ np.linalg.solve(J @ J.T + reg, e)
        if (q < lower - 1e-9).any() or (q > upper + 1e-9).any():
            return None
    return None


def _tracking_cases(robot, n: int):
    """(q0, target) pairs: a pose 1-10 mm and up to 0.01 rad from q0's, as a line's step is."""
    rng = np.random.default_rng(3)
    out = []
    for _ in range(n):
        q0 = robot.neutral + 0.3 * rng.uniform(-1, 1, robot.nq)
        T = robot.gripper_pose(q0)
        T[:3, :3] = pin.exp3(0.01 * rng.uniform(-1, 1, 3)) @ T[:3, :3]
        T[:3, 3] += 0.01 * rng.uniform(-1, 1, 3)
        out.append((q0, T))
    return out


def _unreachable(robot, n: int):
    """Poses at reachable positions whose orientation the IK cannot reach (as in the test)."""
    T0, rng = robot.gripper_pose(robot.neutral), np.random.default_rng(0)
    out = []
    while len(out) < n:
        T = T0.copy()
        axis = rng.standard_normal(3)
        T[:3, :3] = pin.exp3(axis / np.linalg.norm(axis) * rng.uniform(1.5, 3.1)) @ T0[:3, :3]
        T[:3, 3] += rng.uniform(-0.3, 0.3, 3)
        try:
            robot.ik(T, restarts=3)
        except UnreachablePoseError:
            out.append(T)
    return out


def _time(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    robot = load_robot("baxter")
    lo, hi = robot.lower, robot.upper
    opts = dict(tol=1e-7, max_iter=30, damping=1e-4)
    cases = _tracking_cases(robot, 300)
    for q0, T in cases:  # the same rows, bit for bit
        a, b = _track(robot, q0, T, lo, hi, **opts), _track_plain(robot, q0, T, lo, hi, **opts)
        assert (a is None and b is None) or a.tobytes() == b.tobytes()
    far = _unreachable(robot, 12)

    def ik_all():
        for T in far:
            try:
                robot.ik(T, restarts=3)
            except UnreachablePoseError:
                pass

    rows = {"tracking (300 poses)": [], "IK, 12 unreachable poses": []}
    stall = robot_module.STALL_STEP
    for _ in range(args.repeats):
        ours = _time(lambda: [_track(robot, q, T, lo, hi, **opts) for q, T in cases])
        plain = _time(lambda: [_track_plain(robot, q, T, lo, hi, **opts) for q, T in cases])
        rows["tracking (300 poses)"].append((ours, plain))
        ours = _time(ik_all)
        robot_module.STALL_STEP = -1.0
        try:
            plain = _time(ik_all)
        finally:
            robot_module.STALL_STEP = stall
        rows["IK, 12 unreachable poses"].append((ours, plain))
    print(f"{args.repeats} rounds, medians")
    print("| loop | ours ms | plain ms | plain ÷ ours, median (range) |")
    print("|---|---:|---:|---:|")
    for name, pairs in rows.items():
        ratios = [p / o for o, p in pairs]
        print(f"| {name} | {1e3 * statistics.median(o for o, _ in pairs):.1f} | "
              f"{1e3 * statistics.median(p for _, p in pairs):.1f} | "
              f"{statistics.median(ratios):.2f} ({min(ratios):.2f}-{max(ratios):.2f}) |")


if __name__ == "__main__":
    main()
