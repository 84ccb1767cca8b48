"""``jaxpivot plan SCENE --out DIR``: plan one scene and write its files."""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

from jaxpivot.cli import _interrupt
from jaxpivot.cli._common import fmt, integer, path_arg, require_extra
from jaxpivot.errors import OutputPathError


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "plan",
        help="plan one scene (Algorithms 1 and 2) and write trajectories, summary and figures",
        description="Plan a scene: path, pivoting action and timing law. Writes plan.json, "
        "trajectory_<k>.json/.csv per segment, joints/speed/swing figures and the 3D replay "
        "page replay.html to --out.",
    )
    p.add_argument("scene", help="scene name under robots/<robot>/scenes (exp1, exp2, exp3) or a "
                   ".toml path")  # fmt: skip
    p.add_argument("--out", required=True,
                   type=path_arg, help="output folder (created; must be new or empty "
                   "unless --force)")  # fmt: skip
    p.add_argument("--force", action="store_true",
                   help="replace the jaxpivot files of a non-empty --out folder")
    p.add_argument("--method", choices=("robust", "refine", "grid", "qlearning"), default=None,
                   help="action solver (default: the scene's, normally robust)")
    p.add_argument("--seed", type=integer(1), default=None, help="planner seed (>= 1)")
    p.add_argument("--stop-model", choices=("braking", "impulse", "paper"), default=None,
                   help="how the stop starts the swing: braking (default: the arm brakes to "
                   "rest within its effort limits and the fingers open to d at a chosen release "
                   "instant of the motion), "
                   "impulse or paper (instantaneous stop at v*; momentum or eq. 6)")
    p.add_argument("--strategy-order", choices=("ours", "paper"), default=None,
                   help="order of Algorithm 1's strategies: ours (default: direct, waypoints, "
                   "split) or paper (each path split before the next waypoint)")
    p.add_argument("--waypoint-retry", choices=("alone", "union"), default=None,
                   help="the second waypoint alone (default) or with the first (the paper's "
                   "w + P'_w)")
    p.add_argument("--split-rule", choices=("success", "eq12"), default=None,
                   help="where a split pivots: the likeliest success (default) or the point "
                   "of best transmission (the paper's eq. 12)")
    p.add_argument("--replans", type=integer(0, 10), default=None,
                   help="re-plans (new seed) of a path whose trajectory breaks the arm's "
                   "limits, before the next strategy (sec. V-C; default 2, at most 10)")
    p.add_argument("--finger-distances", choices=("continuous", "paper"), default=None,
                   help="the release's finger distances: continuous (from the gripper's "
                   "tightest grip to the object's holding limit) or paper (the scene's d_set, "
                   "the paper's five); default the scene's (continuous)")
    p.add_argument("--roll-tolerance-deg", type=float, default=None, metavar="DEG",
                   help="also try the goal rolled about the gripper's approach axis by up to "
                   "this (deg, 0 to 90; default the scene's roll_tolerance_deg, 0 = off) and "
                   "keep the likeliest success")
    p.add_argument("--undershoot-deg", type=float, default=None, metavar="DEG",
                   help="let the release aim up to this far short of theta_d (deg, 0 to 90; "
                   "default 0 = off; braking stop model only): a first shot for the full "
                   "strategy, which a corrective re-pivot finishes")
    p.add_argument("--no-flick", action="store_true",
                   help="do not try a flick at the stop pose (one wrist joint swung back and "
                   "forth, the release in its braking; braking stop model only), which "
                   "replaces the path's release where likelier and stands beside each "
                   "re-pivot's lines (on by default; exp1's simulated single shot 49 -> 90 %%)")
    p.add_argument("--repivot-from-deg", type=float, action="append", default=None,
                   metavar="DEG",
                   help="append a corrective re-pivot from the object read at DEG after the "
                   "plan's last pivot (grip, back-off, return with a release during its "
                   "braking; braking stop model only): its segments, gripper events and pivot "
                   "go into every output; repeat for one more re-pivot from each reading")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--no-html", action="store_true",
                   help="skip the 3D replay page replay.html (`jaxpivot view DIR` writes it later)")
    p.add_argument("--rosbag", metavar="DIR", default=None, type=path_arg,
                   help="also write the plan as a ROS 2 bag (rosbag2 folder DIR, must be new): "
                   "a trajectory_msgs/JointTrajectory per segment, the gripper commands and the "
                   "pivot events (needs the ros extra: pip install 'jaxpivot[ros]')")
    return p


def run(args) -> int:
    from jaxpivot.task.output import check_output, output_lock
    from jaxpivot.task.scene import load_scene

    t0 = time.perf_counter()
    # every check before any work: extras, paths, options, the scene file (before JAX loads)
    if args.rosbag is not None:
        require_extra("rosbags.rosbag2", "ros", "--rosbag")
        if os.path.lexists(args.rosbag):
            raise OutputPathError(f"--rosbag {args.rosbag!r} exists; give a new folder for "
                                  f"the bag")  # fmt: skip
        check_output(args.rosbag)  # its parent: a writable folder
    check_output(args.out, force=args.force)
    options = plan_options(args)
    repivots = _readings(args.repivot_from_deg, str(options.stop_model))
    scene = load_scene(args.scene)
    with output_lock(args.out):  # a second run on the same --out fails here, at once
        from jaxpivot.arm.robot import shared_robot
        from jaxpivot.task.algorithm1 import plan_task
        from jaxpivot.task.output import preload_figures

        preload = None if args.no_figures else preload_figures()  # beside the planning
        plan = plan_task(scene, options=options, seed=args.seed)
        plan = _repivots(plan, scene, repivots)
        if preload is not None:
            preload.join()
        files = _write(plan, shared_robot(scene.robot, scene.arm), args)
    print(format_plan(plan, time.perf_counter() - t0))
    print(f"wrote {len(files)} files to {args.out}"
          + (f" and the bag {args.rosbag}" if args.rosbag else ""), file=sys.stderr)  # fmt: skip
    return 0


def _write(plan, robot, args) -> list:
    """Every output (plan files, replay.html, the bag) staged, then put in place together
    after the last check for a Ctrl-C: all of them or none."""
    import contextlib
    from pathlib import Path

    from jaxpivot.task.output import staged_folder, staged_new, write_plan_files

    with contextlib.ExitStack() as stack:
        bag, put_bag = (stack.enter_context(staged_new(args.rosbag)) if args.rosbag
                        else (None, None))  # fmt: skip

        def commit() -> None:
            _interrupt.commit()  # a Ctrl-C until here: nothing is written (exit 130)
            if put_bag is not None:
                put_bag()

        with staged_folder(args.out, force=args.force, before_swap=commit) as tmp:
            write_plan_files(plan, robot, tmp, figures=not args.no_figures)
            if not args.no_html:
                from jaxpivot.viewer._mesh_cache import enable_mesh_cache
                from jaxpivot.viewer.view import REPLAY_HTML, write_replay_html

                enable_mesh_cache()
                write_replay_html(plan, tmp / REPLAY_HTML, robot=robot)
            if bag is not None:
                from jaxpivot.task.rosbag import write_rosbag

                write_rosbag(plan, bag, robot=robot)
            names = sorted(p.name for p in tmp.iterdir())
    return [Path(args.out) / n for n in names] + ([Path(args.rosbag)] if args.rosbag else [])


def plan_options(args):
    """The :class:`~jaxpivot.task.options.PlanOptions` the flags ask for (a flag left out: the
    record's default, or the scene's where the record defers to it); degrees typed on the
    command line become rad. InvalidInputError names the flag of an angle out of range."""
    from jaxpivot.task.options import ActionOptions, PlanOptions, StrategyOptions

    def given(**kw):
        return {k: v for k, v in kw.items() if v is not None}

    strategy = given(strategy_order=args.strategy_order, waypoint_retry=args.waypoint_retry,
                     split_rule=args.split_rule, replans=args.replans)  # fmt: skip
    if args.roll_tolerance_deg is not None:
        strategy["roll_tolerance"] = _deg_in(args.roll_tolerance_deg, "--roll-tolerance-deg")
    action = given(method=args.method, finger_distances=args.finger_distances)
    if args.undershoot_deg is not None:
        action["undershoot"] = _deg_in(args.undershoot_deg, "--undershoot-deg")
    if args.no_flick:
        action["flick_angles"] = ()
    return PlanOptions(StrategyOptions(**strategy), ActionOptions(**action),
                       **given(stop_model=args.stop_model))


def _readings(degs, stop_model: str) -> tuple[float, ...]:
    """--repivot-from-deg readings in rad; InvalidInputError for a non-finite or out-of-turn
    value, or with a stop model other than braking."""
    from jaxpivot.errors import InvalidInputError

    if not degs:
        return ()
    if stop_model != "braking":
        raise InvalidInputError(f"--repivot-from-deg needs --stop-model braking (a re-pivot "
                                f"starts at the braking stop's rest pose), got {stop_model!r}")
    for deg in degs:
        if not (math.isfinite(deg) and abs(deg) <= 360.0):
            raise InvalidInputError(f"--repivot-from-deg must be a finite angle in [-360, 360] "
                                    f"deg, got {deg!r}")  # fmt: skip
    return tuple(math.radians(d) for d in degs)


def _repivots(plan, scene, readings):
    """``plan`` extended by one braking re-pivot per reading (rad), in order
    (:func:`jaxpivot.sim.executor.replan`)."""
    from jaxpivot.sim.executor import replan
    from jaxpivot.task.repivot import repivot_context

    if not readings:
        return plan
    ctx = repivot_context(plan, scene)
    for theta in readings:
        plan = replan(plan, theta, max_pivots=len(plan.pivots) + 1, ctx=ctx)
    return plan



def _deg_in(deg: float, flag: str) -> float:
    """An angle option typed in degrees, in rad; InvalidInputError outside [0, 90] deg (or
    NaN), naming the flag."""
    from jaxpivot.errors import InvalidInputError

    if not 0.0 <= deg <= 90.0:
        raise InvalidInputError(f"{flag} must lie in [0, 90] deg, got {deg!r}")
    return math.radians(deg)


def format_plan(plan, seconds: float | None = None) -> str:
    """The plan as a few lines of text: strategy, duration and each pivot (deg, mm, SI) with
    the action's success probability; with ``seconds`` (the command's wall time, s) where the
    time went: plan.json's stage times and the rest (reading the scene, writing the files)."""
    f = fmt
    lines = [f"scene {plan.scene}: strategy {plan.strategy}, duration {f(plan.duration, '.3f')} s"]
    for k, p in enumerate(plan.pivots):
        head = (f"  pivot {k}: theta {f(math.degrees(p.theta0), '.2f')} -> "
                f"{f(math.degrees(p.theta_f), '.2f')} deg (wanted "
                f"{f(math.degrees(p.theta_d), '.2f')}; {_success(p)}), "
                f"d = {f(p.d * 1000, '.2f')} mm, ")
        where = (f"cos(phi) = {f(p.cos_phi, '+.3f')}, g_p = {f(p.g_p, '.3f')} m/s^2, alpha = "
                 f"{f(math.degrees(p.alpha), '.1f')} deg")
        if p.stop is None:
            lines.append(head + f"omega0 = {f(p.omega0, '+.3f')} rad/s, |v*| = "
                         f"{f(p.speed, '.3f')} m/s, {where}, stop at t = {f(p.t_stop, '.3f')} s")
            continue
        t0 = p.t_stop - p.stop.braking[1]
        lines.append(head + f"release at t = {f(t0 + p.stop.t_release, '.3f')} s with |v| = "
                     f"{f(p.speed, '.3f')} m/s (impulse-equivalent omega0 "
                     f"{f(p.omega0, '+.2f')} rad/s), arm at rest at t = {f(p.t_stop, '.3f')} s, "
                     f"{where}, grip margin {f(p.stop.hold_margin * 1000, '.1f')} mN m")
    if not plan.pivots:  # a carry plan (theta0 = theta_d)
        lines.append(f"  {plan.stop_caption()}")
    for a in plan.attempts:  # the split's pivot pose, where it was turned (pivot_pose)
        if getattr(a, "strategy", "") == "pivot_pose" and a.status == "used":
            axis = ", ".join(f(v, "+.3f") for v in a.turn_axis)
            lines.append(f"  pivot pose: {a.base} about ({axis}): g_p = {f(a.g_p, '.3f')} "
                         f"m/s^2, alpha = {f(math.degrees(a.alpha), '.1f')} deg; {a.reason}")
        if getattr(a, "strategy", "") == "flick" and a.status == "used":  # (task.flick)
            lines.append(f"  pivot by a flick at the {a.base}: {a.reason}")
    for fb in plan.fallbacks:
        lines.append(f"  fallback: {_shortened(fb)}")
    if seconds is not None:
        lines.append(_time_spent(plan, seconds))
    return "\n".join(lines)


FALLBACK_CHARS = 300  # a fallback's line in the summary, at most (plan.json keeps it whole)


def _shortened(reason: str, limit: int = FALLBACK_CHARS) -> str:
    """``reason`` cut to about ``limit`` characters for the summary: whole "; "-separated parts
    (a split's rejected points are one part each), then how many more plan.json holds."""
    if len(reason) <= limit:
        return reason
    parts = reason.split("; ")
    kept, size = [], 0
    for part in parts:
        if kept and size + len(part) > limit:
            break
        kept.append(part if len(part) <= limit else part[:limit].rstrip() + " ...")
        size += len(part) + 2
    more = len(parts) - len(kept)
    tail = f"; ... ({more} more in plan.json's fallbacks)" if more else ""
    return "; ".join(kept) + tail


def _success(pivot) -> str:
    """``P(success) 0.203``: the action's estimate (plan.json's action_success_probability)."""
    prob = pivot.success_probability
    return "P(success) not estimated" if prob is None else f"P(success) {fmt(prob, '.3f')}"


_STAGES = (("planning", "paths"), ("action", "action"), ("timing", "timing law"),
           ("other", "other"))  # fmt: skip


def _time_spent(plan, seconds: float) -> str:
    """Where the command's ``seconds`` went: plan.json's timings (they add up to its total)
    and the rest of the command (the scene read, the files written)."""
    times = plan.stage_times()
    if "total" not in times:
        return f"  done in {seconds:.2f} s"
    parts = ", ".join(f"{label} {times[k]:.2f}" for k, label in _STAGES if k in times)
    return (f"  planned in {times['total']:.2f} s ({parts}); {seconds:.2f} s in all with "
            f"reading the scene and writing the files "
            f"({seconds - times['total']:.2f} s)")
