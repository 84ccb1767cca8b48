"""Benchmark: the MuJoCo replay (jaxpivot.sim.mujoco_replay) and its hinge check.

Run:  .venv/bin/python benchmarks/replay.py [--scenes exp1,exp2,exp3] [--n 10] [--cases 40]
      [--compare 20] [--mc 1000] [--tail-n 1000] [--tables 1,2,3,4]

Needs the ``mujoco`` extra (``pip install '.[mujoco]'``).

Table 1, the hinge alone: ``--cases`` random swings of the paper's object (as in
tests/test_replay.py: theta0, omega0, d, g_p, alpha uniform, every fourth with a very weak grip,
so both sticking and creeping cases), rest angles by MuJoCo (``hinge_rest_angles``: RK4 at
dt = 1e-4 s, one case after the other, stopped when |theta'| <= 1e-6 rad/s twice 10 ms apart)
beside ``jaxpivot.pivot.dynamics.rest_angle`` on the same cases in the same run, batched (one
call) and one case per call (warm: compile apart). Columns: cases/s, the ratio to MuJoCo, the
largest |difference| of the rest angles, the simulated seconds MuJoCo needed.

Table 2, replays: each scene is planned in-process (``plan_task``), written to a temporary
folder and replayed from it: the nominal replay (the whole segment from rest; wall time, MuJoCo
steps, microseconds per step, simulated time) and ``--n`` Monte Carlo samples with the paper's
noise (median wall time per sample: each starts 50 ms before the release), beside the wall time
per sample of ``simulate`` (jaxpivot's own model, n = 1000 warm) on the same plan.

Table 3, the Monte Carlo's two engines side by side (issue 29): on each scene ``--compare``
samples with the paper's noise (same seed, so the same draws) on the per-step engine (a Python
loop per 0.1 ms step, computed torque) and on the batched one (``mujoco.rollout``, feed-forward
+ servo actuators), in the same run: wall time per sample of each, their ratio, the largest
|difference| of the rest angles; then ``--mc`` samples (default 1000) on the batched engine
alone: the Monte Carlo's wall time (the nominal replay excluded) and samples/s.

Table 4, the batched engine's two tails side by side (issue 29 §3, second round): on each scene
``--tail-n`` samples (default 1000) with the paper's noise (seed 1) on the batched engine with
the swing after the arm's rest on MuJoCo's RK4 hinge (``tail="mujoco"``, the old path) and as
the hinge's equation in numpy (``tail="ode"``, the default), in the same run: each one's
Monte Carlo wall time and CPU seconds (user + system of the process, all threads), the ratios,
the largest |difference| of the rest angles, the settled shares.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import tempfile
import time

import numpy as np


def _cases(n, seed=3):
    rng = np.random.default_rng(seed)
    weak = np.arange(n) % 4 == 3
    theta0 = rng.uniform(-1.0, 1.0, n)
    omega0 = rng.uniform(-15.0, 15.0, n)
    d = np.where(weak, rng.uniform(0.01887, 0.01889, n), rng.uniform(0.0165, 0.0187, n))
    g_p = np.where(weak, rng.uniform(8.0, 9.81, n), rng.uniform(0.0, 9.81, n))
    alpha = rng.uniform(-math.pi, math.pi, n)
    return theta0, omega0, d, g_p, alpha


def _median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def hinge_table(n_cases: int) -> None:
    from jaxpivot.pivot.dynamics import Regime, rest_angle, swing
    from jaxpivot.pivot.params import ObjectParams
    from jaxpivot.sim.mujoco_model import hinge_rest_angles

    P = ObjectParams.paper()
    cases = _cases(n_cases)
    regime = np.asarray(swing(P, *cases).regime)
    t = time.perf_counter()
    mj = hinge_rest_angles(P, *cases)
    t_mj = time.perf_counter() - t
    ref = np.asarray(rest_angle(P, *cases))  # compiles the batch
    t_batch = _median_time(lambda: np.asarray(rest_angle(P, *cases)), 7)
    one = [tuple(x[i] for x in cases) for i in range(n_cases)]
    rest_angle(P, *one[0])
    t_one = _median_time(lambda: [float(rest_angle(P, *c)) for c in one], 3)
    err = float(np.abs(mj.theta_f - ref).max())
    print(f"\nhinge alone: {n_cases} cases ({(regime == Regime.STICK).sum()} stick, "
          f"{(regime == Regime.CREEP).sum()} creep), all settled: {bool(mj.settled.all())}, "
          f"simulated {mj.t_rest.sum():.1f} s in MuJoCo")  # fmt: skip
    print(f"{'method':<34}{'cases/s':>12}{'x MuJoCo':>10}{'max |dtheta_f| rad':>20}")
    for name, secs in (("MuJoCo hinge (RK4, dt 1e-4)", t_mj),
                       ("rest_angle, batched", t_batch),
                       ("rest_angle, one case per call", t_one)):  # fmt: skip
        print(f"{name:<34}{n_cases / secs:>12.1f}{t_mj / secs:>10.1f}"
              f"{(err if name.startswith('rest') else 0.0):>20.2e}")


def replay_table(scenes, n: int) -> None:
    from jaxpivot.arm.robot import shared_robot
    from jaxpivot.sim.execution import simulate
    from jaxpivot.sim.mujoco_replay import replay
    from jaxpivot.task.algorithm1 import plan_task
    from jaxpivot.task.output import write_plan
    from jaxpivot.task.scene import load_scene

    print(f"\nreplays (Monte Carlo: {n} samples, paper noise; simulate: n = 1000, warm)")
    print(f"{'scene':<7}{'nominal s':>10}{'steps':>8}{'us/step':>9}{'sim s':>7}"
          f"{'MC s/sample':>13}{'simulate s/sample':>19}{'ratio':>9}  rest (deg) / predicted")
    with tempfile.TemporaryDirectory() as tmp:
        for name in scenes:
            scene = load_scene(name)
            plan = plan_task(scene)
            folder = os.path.join(tmp, name)
            write_plan(plan, shared_robot(scene.robot, scene.arm), folder, figures=False)
            nominal = replay(folder)  # warm-up of the robot, the model and the prediction
            nominal = replay(folder)
            p = nominal.pivots[0]
            mc = replay(folder, n=n, seed=1, engine="step").monte_carlo
            simulate(plan, n=1000, scene=scene)
            t_sim = _median_time(lambda: simulate(plan, n=1000, scene=scene), 3) / 1000  # noqa: B023
            wall = sum(q.wall_time for q in nominal.pivots)
            steps = sum(q.steps for q in nominal.pivots)
            print(f"{name:<7}{wall:>10.3f}{steps:>8d}{1e6 * wall / steps:>9.1f}"
                  f"{steps * nominal.dt:>7.2f}{mc.wall_per_replay:>13.3f}{t_sim:>19.2e}"
                  f"{mc.wall_per_replay / t_sim:>9.0f}  {math.degrees(p.theta_f):+.2f} / "
                  f"{math.degrees(p.theta_f_predicted):+.2f}")  # fmt: skip


def _plan_folder(tmp, name):
    from jaxpivot.arm.robot import shared_robot
    from jaxpivot.task.algorithm1 import plan_task
    from jaxpivot.task.output import write_plan
    from jaxpivot.task.scene import load_scene

    scene = load_scene(name)
    folder = os.path.join(tmp, name)
    write_plan(plan_task(scene), shared_robot(scene.robot, scene.arm), folder, figures=False)
    return folder


def engines_table(scenes, n_compare: int, n_mc: int) -> None:
    from jaxpivot.sim.mujoco_replay import replay

    print(f"\nMonte Carlo engines (paper noise, seed 1): {n_compare} samples on both, then "
          f"{n_mc} on the batched engine alone; {os.cpu_count()} CPUs")
    print(f"{'scene':<7}{'step s/sample':>14}{'batch s/sample':>15}{'ratio':>7}"
          f"{'max |dtheta_f| deg':>20}{'stepped':>9}{f'batch {n_mc} s':>13}{'samples/s':>11}")
    with tempfile.TemporaryDirectory() as tmp:
        for name in scenes:
            folder = _plan_folder(tmp, name)
            replay(folder)  # warm-up: the robot, the model
            step = replay(folder, n=n_compare, seed=1, engine="step").monte_carlo
            batch = replay(folder, n=n_compare, seed=1, engine="batch").monte_carlo
            diff = math.degrees(float(np.abs(step.theta_f - batch.theta_f).max()))
            big = replay(folder, n=n_mc, seed=1, engine="batch").monte_carlo
            print(f"{name:<7}{step.wall_per_replay:>14.3f}{batch.wall_per_replay:>15.4f}"
                  f"{step.wall_per_replay / batch.wall_per_replay:>7.1f}{diff:>20.4f}"
                  f"{batch.stepped:>9d}{big.wall_time:>13.1f}{n_mc / big.wall_time:>11.1f}")


def _timed_mc(folder, n, **kw):
    """(MonteCarloReplay, CPU s of the call: user + system, all threads)."""
    from jaxpivot.sim.mujoco_replay import replay

    c = os.times()
    mc = replay(folder, n=n, seed=1, **kw).monte_carlo
    c2 = os.times()
    return mc, (c2.user + c2.system) - (c.user + c.system)


def tails_table(scenes, n: int) -> None:
    from jaxpivot.sim.mujoco_replay import replay

    print(f"\nthe batched engine's tails (paper noise, seed 1, n = {n}; {os.cpu_count()} CPUs): "
          f"MuJoCo's RK4 hinge (old) beside the hinge's equation in numpy (new), same run")
    print(f"{'scene':<7}{'old wall s':>11}{'old CPU s':>10}{'new wall s':>11}{'new CPU s':>10}"
          f"{'wall x':>8}{'CPU x':>7}{'max |dtheta_f| deg':>20}{'settled old/new':>17}")
    with tempfile.TemporaryDirectory() as tmp:
        for name in scenes:
            folder = _plan_folder(tmp, name)
            replay(folder)  # warm-up: the robot, the model
            old, c_old = _timed_mc(folder, n, tail="mujoco")
            new, c_new = _timed_mc(folder, n, tail="ode")
            diff = math.degrees(float(np.abs(old.theta_f - new.theta_f).max()))
            print(f"{name:<7}{old.wall_time:>11.1f}{c_old:>10.1f}{new.wall_time:>11.1f}"
                  f"{c_new:>10.1f}{old.wall_time / new.wall_time:>8.2f}{c_old / c_new:>7.2f}"
                  f"{diff:>20.6f}{old.settled_rate:>9.3f}/{new.settled_rate:.3f}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="exp1,exp2,exp3")
    ap.add_argument("--n", type=int, default=10, help="Monte Carlo samples per scene")
    ap.add_argument("--cases", type=int, default=40, help="hinge cases")
    ap.add_argument("--compare", type=int, default=20,
                    help="Monte Carlo samples per scene on both engines (table 3)")
    ap.add_argument("--mc", type=int, default=1000,
                    help="Monte Carlo samples per scene on the batched engine (table 3)")
    ap.add_argument("--tail-n", type=int, default=1000,
                    help="Monte Carlo samples per scene on each tail (table 4)")
    ap.add_argument("--tables", default="1,2,3,4", help="which tables to print")
    args = ap.parse_args()
    import logging

    logging.getLogger("jax").setLevel(logging.ERROR)
    import mujoco

    print(f"mujoco {mujoco.__version__}; CPUs {os.cpu_count()}; load average "
          f"{', '.join(f'{x:.2f}' for x in os.getloadavg())}")  # fmt: skip
    scenes = [s for s in args.scenes.split(",") if s]
    tables = set(args.tables.split(","))
    if "1" in tables:
        hinge_table(args.cases)
    if "2" in tables:
        replay_table(scenes, args.n)
    if "3" in tables:
        engines_table(scenes, args.compare, args.mc)
    if "4" in tables:
        tails_table(scenes, args.tail_n)


if __name__ == "__main__":
    main()
