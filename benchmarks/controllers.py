"""Benchmark: the executed trajectory under the arm's controller (issue 30), on the demo's plans.

Run:  .venv/bin/python benchmarks/controllers.py [--scenes exp1 exp2 exp3]

For each scene's default plan (braking stop model), the pivot segment's reference is tracked by
``jaxpivot.timing.tracking.predict_execution`` under: the robot file's computed torque (what
``jaxpivot replay`` runs; the baseline), a gravity-compensated servo without feed-forward at
Kp 3000 N m/rad, Kd 100 N m s/rad and at Kp 800, Kd 40 (the issue's MuJoCo set-ups), and the
Kp 800, Kd 40 servo with the exported feed-forward efforts. Columns: the largest tracking error
over the segment and 0.3 s after it (rad), the error at the planned release (rad), the
pivot-point velocity at the release against the plan's (|Δv| m/s, and relative to |v|), the
largest commanded motor torque over the effort limit, the time of one prediction (s), and the
landing: the planned release (theta0, d, t_release) swung by the stop model on the forcing
table of the *executed* trajectory (``executed_trajectory`` → ``forcing_table`` →
``stop_swing``), minus the plan's predicted theta_f (deg). A last line times the efforts'
export (``with_efforts`` on every segment).

``--mujoco``: also replay each scene's plan in MuJoCo under the same controllers
(``jaxpivot.sim.mujoco_replay.replay(plan, controller=...)``, the nominal replay) and print the
rest angle minus theta_d and minus the prediction (deg), the largest tracking error (rad), the
largest motor torque demand over the effort limits, and the replay's wall time (s).

``--servo-plan`` (instead of the rows above): plan each scene for a robot file whose
controller is the gravity-compensated servo without feed-forward (Kp 3000, Kd 100; a copy of
robots/ with that ``[controller]`` table; the planner slows every rest-to-rest timing it
executes until the servo's predicted torques fit the limits at 1 + 3 sigma of the speed error,
:mod:`jaxpivot.timing.servo_reserve`), replay it in MuJoCo under that servo (MuJoCo's step
divided where the servo's fastest mode needs it, ``jaxpivot.sim._replay_control.servo_step``)
and print the
plan's predicted rest minus theta_d, the replay's rest minus theta_d and minus the prediction
(deg), the largest tracking error and motor torque demand over the effort limits. With
``--mc N`` also the single-shot success of N ``simulate`` samples and of N MuJoCo Monte Carlo
replays (per-step engine, seed 0: the same draws) under ``NoiseModel.paper()`` and
``NoiseModel.paper_tracking()`` (the tracking-error source drawn through the servo,
:mod:`jaxpivot.sim.tracking_draws`), and the share of replays whose torques stayed within the
limits.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np


def _controllers():
    from jaxpivot.arm.controller import Servo

    def servo(kp, kd, ff=False):
        return Servo(np.full(7, kp), np.full(7, kd), feed_forward=ff)

    return [("computed torque (file)", None), ("servo 3000/100", servo(3000.0, 100.0)),
            ("servo 800/40", servo(800.0, 40.0)), ("servo 800/40 + ff", servo(800.0, 40.0, True))]


def _landing(robot, plan, pivot, ex, traj) -> float:
    """Landing under the executed trajectory minus the predicted theta_f, deg."""
    from jaxpivot.pivot.stop import stop_swing
    from jaxpivot.task.braking import forcing_table
    from jaxpivot.timing.tracking import executed_trajectory

    t_r = pivot.stop.t_release
    forcing = forcing_table(robot, executed_trajectory(ex, traj), max(t_r - 0.05, 0.0))
    rest = stop_swing(plan.params, pivot.theta0, pivot.d, forcing, t_r).theta_rest
    return float(np.degrees(float(rest) - pivot.theta_f))


def _row(robot, plan, seg, pivot, name, ctrl):
    from jaxpivot.timing.tracking import predict_execution

    traj = seg.trajectory
    t0 = time.perf_counter()
    ex = predict_execution(robot, traj, ctrl, t_end=traj.duration + 0.3)
    wall = time.perf_counter() - t0
    t_r = pivot.stop.t_release
    k = int(np.argmin(np.abs(ex.t - t_r)))

    def v(q, qd):
        return robot.jacobian(q, point=robot.pivot_point)[:3] @ qd

    v_ref, v_ex = v(ex.q_ref[k], ex.qd_ref[k]), v(ex.q[k], ex.qd[k])
    dv = float(np.linalg.norm(v_ex - v_ref))
    return (f"| {name} | {ex.max_error:.2e} | {np.max(np.abs(ex.error[k])):.2e} | {dv:.4f} | "
            f"{dv / np.linalg.norm(v_ref):.1%} | {ex.max_effort_ratio(robot.effort_limits):.2f} "
            f"| {wall:.2f} | {_landing(robot, plan, pivot, ex, traj):+.2f} |")


def _mujoco_rows(plan, scene) -> None:
    """The nominal MuJoCo replay of ``plan`` under each controller (module docstring)."""
    from jaxpivot.sim.mujoco_replay import replay

    print(f"\n{scene} in MuJoCo (nominal replay)")
    print("| controller | rest - theta_d deg | rest - prediction deg | max tracking error rad "
          "| max effort ratio | wall s |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, ctrl in _controllers():
        t0 = time.perf_counter()
        rep = replay(plan, controller=ctrl)
        p = rep.pivots[0]
        print(f"| {name} | {np.degrees(p.error):+.2f} | {np.degrees(p.prediction_error):+.2f} | "
              f"{p.tracking_error:.2e} | {rep.max_effort_ratio:.2f} | "
              f"{time.perf_counter() - t0:.1f} |")


SERVO_TABLE = ('kind = "servo"\nkp = "3000 Nm/rad"\nkd = "100 Nm*s/rad"\n'
               'gravity_compensation = true\nfeed_forward = false\n')  # fmt: skip


def _servo_robots(tmp) -> str:
    """A copy of the robots folder whose baxter runs the 3000/100 servo (module docstring)."""
    import shutil
    from pathlib import Path

    import jaxpivot

    dst = Path(tmp) / "robots"
    shutil.copytree(Path(jaxpivot.__file__).resolve().parents[1] / "robots", dst)
    toml = dst / "baxter" / "robot.toml"
    ct = 'kind = "computed_torque"\nkp = "10000 1/s^2"\nkd = "200 1/s"\n'
    toml.write_text(toml.read_text().replace(ct, SERVO_TABLE))
    return str(dst)


def _servo_plans(scenes, mc: int) -> None:
    """The ``--servo-plan`` rows (module docstring)."""
    import tempfile

    import jaxpivot as jp
    import jaxpivot.arm.robot as robot_mod
    from jaxpivot.action.noise import NoiseModel
    from jaxpivot.sim.execution import simulate
    from jaxpivot.sim.mujoco_replay import replay

    with tempfile.TemporaryDirectory() as tmp:
        os.environ["JAXPIVOT_ROBOTS"] = robots = _servo_robots(tmp)
        robot_mod._SHARED.clear()
        print("\nplans made for the servo Kp 3000, Kd 100 (no feed-forward), replayed under it")
        print("| scene | predicted - theta_d deg | rest - theta_d deg | rest - prediction deg "
              "| max tracking error rad | max effort ratio | plan s |")
        print("|---|---:|---:|---:|---:|---:|---:|")
        for scene in scenes:
            t0 = time.perf_counter()
            plan = jp.plan_task(jp.load_scene(f"{robots}/baxter/scenes/{scene}.toml"))
            wall = time.perf_counter() - t0
            rep, pv = replay(plan), plan.pivots[0]
            r = rep.pivots[0]
            print(f"| {scene} | {np.degrees(pv.theta_f - pv.theta_d):+.2f} | "
                  f"{np.degrees(r.error):+.2f} | {np.degrees(r.prediction_error):+.2f} | "
                  f"{r.tracking_error:.2e} | {rep.max_effort_ratio:.2f} | {wall:.0f} |")
            robot = robot_mod.shared_robot(plan.scene_data.robot, plan.scene_data.arm)
            for noise, name in ((NoiseModel.paper(), "paper"),
                                (NoiseModel.paper_tracking(), "paper_tracking")):  # fmt: skip
                if not mc:
                    break
                sim = simulate(plan, noise, n=mc, seed=0, robot=robot,
                               params=plan.scene_data.object.params)  # fmt: skip
                t0 = time.perf_counter()
                m = replay(plan, noise=noise, n=mc, seed=0).monte_carlo
                print(f"  {name}: simulate {sim.first_success_rate:.1%}, MuJoCo "
                      f"{m.success_rate:.1%} (torques within limits {m.torque_ok_rate:.0%}, "
                      f"{time.perf_counter() - t0:.0f} s)")
        robot_mod._SHARED.clear()
        del os.environ["JAXPIVOT_ROBOTS"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="+", default=["exp1", "exp2", "exp3"])
    ap.add_argument("--mujoco", action="store_true", help="also replay in MuJoCo (module doc)")
    ap.add_argument("--servo-plan", action="store_true",
                    help="plan for the 3000/100 servo and replay under it (module doc)")
    ap.add_argument("--mc", type=int, default=0,
                    help="with --servo-plan: simulate and MuJoCo Monte Carlo samples per scene")
    args = ap.parse_args()
    import jaxpivot as jp
    from jaxpivot.arm.robot import shared_robot
    from jaxpivot.timing.torque import with_efforts

    print(f"cpus {os.cpu_count()}, load {os.getloadavg()[0]:.2f}")
    if args.servo_plan:
        _servo_plans(args.scenes, args.mc)
        return
    for scene in args.scenes:
        plan = jp.plan_task(jp.load_scene(scene))
        robot = shared_robot(plan.scene_data.robot, plan.scene_data.arm)
        pivot = plan.pivots[0]
        seg = plan.segments[pivot.segment]
        print(f"\n{scene}: pivot segment {pivot.segment}, {seg.duration:.3f} s, release at "
              f"{pivot.stop.t_release:.3f} s")
        print("| controller | max error rad | error at release rad | abs dv release m/s "
              "| rel. dv | max effort ratio | s per prediction | landing - prediction deg |")
        print("|---|---:|---:|---:|---:|---:|---:|---:|")
        for name, ctrl in _controllers():
            print(_row(robot, plan, seg, pivot, name, ctrl))
        t0 = time.perf_counter()
        for s in plan.segments:
            with_efforts(robot, s.trajectory)
        print(f"efforts of {len(plan.segments)} segments: "
              f"{1e3 * (time.perf_counter() - t0):.2f} ms")
        if args.mujoco:
            _mujoco_rows(plan, scene)


if __name__ == "__main__":
    main()
