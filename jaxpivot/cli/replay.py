"""``jaxpivot replay PLAN_DIR``: replay a plan's pivots in MuJoCo; write replay.json + figures."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from jaxpivot.cli._common import integer, path_arg, real

NOISE_MODELS = ("paper", "paper-tracking", "none")
CONTROLLERS = ("robot", "computed-torque", "servo", "servo-ff", "lag")
SERVO_GAINS = (3000.0, 100.0)
"""--controller servo's default Kp (N m/rad) and Kd (N m s/rad): issue 30's measurement."""


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "replay",
        help="replay a plan folder's pivots in MuJoCo (needs pip install 'jaxpivot[mujoco]')",
        description="Execute a plan (a folder written by `jaxpivot plan --out`) on the full arm "
        "in MuJoCo: computed-torque tracking with the torques clipped at the URDF effort limits, "
        "the object on a hinge with viscous and Coulomb friction. Prints one line per pivot "
        "beside the plan's prediction; writes replay.json and replay_pivot<k>.png to --out. "
        "The Monte Carlo (-n) runs batched in mujoco.rollout (the arm on feed-forward + servo "
        "actuators; --engine step: computed torque from Python at every step), with a "
        "progress bar on a terminal.",
    )
    p.add_argument("plan_dir", help="the plan folder (plan.json, trajectory_<k>.json)")
    p.add_argument("--noise", choices=NOISE_MODELS, default=None,
                   help="Monte Carlo error model (paper: NoiseModel.paper(); paper-tracking: "
                   "NoiseModel.paper_tracking(), the paper's plus controller gain and latency "
                   "errors); needs -n")
    p.add_argument("-n", type=integer(1, 100_000), default=None,
                   help="Monte Carlo replays (default 200 with --noise, else none)")
    p.add_argument("--seed", type=integer(0), default=0, help="Monte Carlo seed (>= 0)")
    p.add_argument("--brake-ms", type=real(0.0, 5000.0, lo_open=True, unit="ms"), default=None,
                   help="stop the arm by a linear velocity ramp of this many ms (default: the "
                   "plan's own stop; 20 ms for a plan that ends at speed)")
    p.add_argument("--release-sigma-ms", type=real(0.0, 1000.0, unit="ms"), default=None,
                   help="release timing error, standard deviation in ms (default: the noise "
                   "model's, 5 ms for the paper's)")
    p.add_argument("--dt", type=real(1e-6, 1e-2, unit="s"), default=1e-4,
                   help="MuJoCo time step, s (default 1e-4; RK4 per step, implicitfast batched)")
    p.add_argument("--engine", choices=("batch", "step"), default=None,
                   help="how the Monte Carlo replays run: batch (the default: all at once in "
                   "mujoco.rollout, the arm on feed-forward + servo actuators) or step (one "
                   "after the other, the controller from Python at every step: the reference; "
                   "the default, and the only one, under --controller lag)")
    p.add_argument("--controller", choices=CONTROLLERS, default="robot",
                   help="the arm's controller: robot (default: the robot file's [controller]), "
                   "computed-torque, servo (PD + gravity compensation, no feed-forward), "
                   "servo-ff (the same plus the exported feed-forward efforts), lag (a "
                   "first-order tracking lag)")
    p.add_argument("--kp", type=real(0.0, 1e7, lo_open=True), default=None,
                   help="proportional gain, every joint: N m/rad for servo/servo-ff (default "
                   "3000), 1/s^2 for computed-torque (default 1e4)")
    p.add_argument("--kd", type=real(0.0, 1e6), default=None,
                   help="derivative gain, every joint: N m s/rad for servo/servo-ff (default "
                   "100), 1/s for computed-torque (default 200)")
    p.add_argument("--latency-ms", type=real(0.0, 1000.0, unit="ms"), default=None,
                   help="command latency of the controller, ms (default: the robot file's "
                   "with --controller robot, else 0)")
    p.add_argument("--lag-ms", type=real(0.0, 1000.0, lo_open=True, unit="ms"), default=20.0,
                   help="time constant of --controller lag, ms (default 20)")
    p.add_argument("--out", default=None,
                   type=path_arg, help="the folder replay.json and the PNGs go to "
                   "(default: the plan folder); refused if it is a file or already holds a "
                   "replay.json, unless --force")  # fmt: skip
    p.add_argument("--force", action="store_true",
                   help="replace an existing --out (a file there, or its replay files)")
    return p


def check_out(out, *, force: bool) -> None:
    """Refuse ``--out`` (before any replay) when it is an existing file, or a folder that holds
    a ``replay.json`` already, unless ``force`` (an existing file is then replaced by the
    folder when the replay is written: :func:`clear_out`). Nothing is changed here.

    Raises:
        OutputPathError: as above, or a parent that is a file or not writable.
    """
    from jaxpivot.errors import OutputPathError
    from jaxpivot.task.output import check_output

    out = Path(out)
    if out.exists() and not out.is_dir():
        if not force:
            raise OutputPathError(f"--out {str(out)!r} is an existing file; give a folder, or "
                                  f"--force to replace the file by one")  # fmt: skip
        return
    if (out / "replay.json").exists() and not force:
        raise OutputPathError(f"--out {str(out)!r} already holds a replay.json; use --force to "
                              f"replace it, or another folder")  # fmt: skip
    check_output(out, force=True)


def clear_out(out) -> None:
    """Remove an existing file at ``out`` (allowed by ``--force`` in :func:`check_out`)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        out.unlink()


def run(args) -> int:
    from jaxpivot.task.plan_json import read_plan_json

    t0 = time.perf_counter()
    read_plan_json(args.plan_dir)  # a folder that is not a plan's: one line, before JAX
    if args.out is not None:
        check_out(args.out, force=args.force)
    controller = controller_of(args, args.plan_dir)  # conflicting options, before JAX too
    from jaxpivot.sim.mujoco_model import mujoco_module

    mujoco_module()  # the extra, before any work
    from jaxpivot.action.noise import NoiseModel
    from jaxpivot.sim.mujoco_replay import replay

    n = args.n if args.n is not None else (200 if args.noise else 0)
    noise = None
    if n:
        noise = {"none": NoiseModel.none, "paper-tracking": NoiseModel.paper_tracking}.get(
            args.noise, NoiseModel.paper)()
    sigma = None if args.release_sigma_ms is None else args.release_sigma_ms / 1000.0
    report = replay(args.plan_dir, brake_ms=args.brake_ms, noise=noise, n=n, seed=args.seed,
                    dt=args.dt, release_sigma=sigma, engine=args.engine,
                    controller=controller)  # fmt: skip
    if args.out is not None:
        clear_out(args.out)
    files = report.write(args.out if args.out is not None else args.plan_dir)
    page = Path(args.plan_dir) / "replay.html"
    if args.out is None and page.is_file():  # the plan's 3D page: now with the replayed object
        from jaxpivot.viewer._mesh_cache import enable_mesh_cache
        from jaxpivot.viewer.view import write_replay_html

        enable_mesh_cache()
        files.append(write_replay_html(args.plan_dir))
    print(format_report(report))
    print(f"wrote {len(files)} files to {files[0].parent} "
          f"({time.perf_counter() - t0:.1f} s)", file=sys.stderr)  # fmt: skip
    return 0


def controller_of(args, plan_dir):
    """The controller record of ``--controller`` and its options (None: the robot file's,
    unless --kp/--kd/--latency-ms change it; then the plan's robot is read).

    Raises:
        UsageError: --kp/--kd with a lag, or changing a robot file's lag by gains.
    """
    import dataclasses

    import numpy as np

    from jaxpivot.arm.controller import ComputedTorque, FirstOrderLag, Servo, default_controller
    from jaxpivot.cli._common import UsageError

    kind, lat = args.controller, args.latency_ms
    gains = (args.kp, args.kd)
    if kind == "lag" and any(g is not None for g in gains):
        raise UsageError("--kp/--kd", "they set a servo's or computed torque's gains, not a "
                         "lag's (use --lag-ms)")  # fmt: skip
    L = 0.0 if lat is None else lat / 1000.0
    if kind == "robot":
        if lat is None and all(g is None for g in gains):
            return None
        from jaxpivot.arm.robot import shared_robot
        from jaxpivot.sim._replay_control import resolve
        from jaxpivot.sim._replay_input import read_plan

        rp = read_plan(plan_dir)
        ctrl = resolve(shared_robot(rp.robot, rp.arm), None)
        if isinstance(ctrl, FirstOrderLag) and any(g is not None for g in gains):
            raise UsageError("--kp/--kd", "the robot file's controller is a lag: they do not "
                             "apply (use --controller lag --lag-ms)")  # fmt: skip
        changes = {"latency": ctrl.latency if lat is None else L}
        changes.update({k: np.full(ctrl.kp.shape, g) for k, g in zip(("kp", "kd"), gains,
                                                                     strict=True) if g is not None})
        return dataclasses.replace(ctrl, **changes)
    if kind == "lag":
        return FirstOrderLag(np.array([args.lag_ms / 1000.0]), L)
    if kind == "computed-torque":
        base = default_controller(1)
        return ComputedTorque(base.kp if gains[0] is None else np.array([gains[0]]),
                              base.kd if gains[1] is None else np.array([gains[1]]), L)
    kp, kd = (d if g is None else g for g, d in zip(gains, SERVO_GAINS, strict=True))
    return Servo(np.array([kp]), np.array([kd]), gravity_compensation=True,
                 feed_forward=kind == "servo-ff", latency=L)


def format_report(report) -> str:
    """The report's lines, its notes, and a small table of the torque ratios per joint."""
    lines = list(report.lines())
    for p in report.pivots:
        lines.append(f"  pivot {p.index}: max |motor torque| / effort limit per joint "
                     "(controller; exact tracking of the reference):")  # fmt: skip
        for name, a, b in zip(p.joint_names, p.torque_ratio, p.reference_torque_ratio,
                              strict=True):  # fmt: skip
            flag = "  OVER" if a > 1.0 else ""
            lines.append(f"    {name:<10} {a:6.2f}  {b:6.2f}{flag}")
        lines.append(f"  pivot {p.index}: rest at t = {p.t_rest:.3f} s, release at "
                     f"{p.t_release:.3f} s, d = {p.d * 1000:.2f} mm, replayed in "
                     f"{p.wall_time:.2f} s ({p.steps} steps)")  # fmt: skip
    if report.monte_carlo is not None:
        mc = report.monte_carlo
        lines.append(f"  Monte Carlo: release timing sigma {mc.release_sigma * 1e3:g} ms, "
                     f"seed {mc.seed}, within 5 deg {100 * mc.within_5deg:.1f} %, "
                     f"max |error| {mc.summary()['max_abs_error_deg']:.2f} deg (the object held)")
    lines += [f"  note: {s}" for s in report.notes]
    return "\n".join(lines)
