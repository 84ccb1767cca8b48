"""Path-planning time on the Baxter scenes (robots/baxter/scenes/exp*.toml).

For each case and each of ``--seeds`` seeds (default 25): the goal pose is resolved to a joint
vector by IK (timed apart, column "IK ms"), then the plan is timed from that joint vector:
RRTConnect (or the straight joint-space segment when it is free) + simplification + the dense
re-check of every returned row (max joint step 0.01 rad) + gripper positions. "coll" is the
share of the plan time spent in collision checks. Every plan is also verified afterwards.

Baselines, same cases, same seeds, same process:
* "pairwise": the same planner with a checker that tests every collision pair one by one
  (``pin.computeCollisions`` on the GeometryModel) instead of the broad-phase manager;
* "rrt only": ``try_direct=False`` (always RRTConnect, even when the straight segment is free).

Run: ``.venv/bin/python benchmarks/planning.py [--seeds 25]``. Target: median <= 20 ms per plan.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import pinocchio as pin

from jaxpivot.arm.robot import load_robot
from jaxpivot.path.cartesian import plan_cartesian_line
from jaxpivot.path.check import TimedChecker, resolve_target, verify_path
from jaxpivot.path.rrt import plan_path
from jaxpivot.task.scene import load_scene


class PairwiseChecker:
    """Baseline: the scene checker's pairs, tested one by one (no broad phase).

    Reuses the broad-phase checker's models (same pairs, margins and object placement).
    """

    def __init__(self, checker):
        self.c = checker

    def is_free(self, q, object_angle=None):
        c = self.c
        q = c.robot.check_q(q)
        c._set_object(object_angle)
        return not pin.computeCollisions(c._model, c._data, c._geom_model, c._geom_data, q, True)

    def colliding_pairs(self, q, object_angle=None):
        return self.c.colliding_pairs(q, object_angle)


def cases(robot):
    """(label, scene, checker, waypoints) for each benchmarked case."""
    out = []
    for name in ("exp2", "exp3"):
        s = load_scene(name)
        out.append((name, s, s.collision_checker(robot), ()))
    s = load_scene("exp2")
    w = s.goal.pose.copy()
    w[2, 3] += s.integration.h  # the waypoint 0.3 m above the cup
    out.append(("exp2 + waypoint", s, s.collision_checker(robot), (w,)))
    return out


VARIANTS = ("ours", "pairwise", "rrt only")


def run_case(robot, scene, checker, waypoints, seeds):
    """Per variant: median/p90 plan time (ms), collision share, IK time (ms), rows.

    The variants run back to back for each seed (rotating order), so machine-load drifts hit
    them alike; the goal is resolved by IK once per seed and shared.
    """
    pairwise = PairwiseChecker(checker)
    setups = {"ours": (checker, {}), "pairwise": (pairwise, {}),
              "rrt only": (checker, {"try_direct": False})}
    stats = {v: {"t": [], "share": [], "rows": []} for v in VARIANTS}
    iks = []
    for k, seed in enumerate(seeds):
        check = TimedChecker(robot, checker, scene.theta0)
        t0 = time.perf_counter()
        q_goal = resolve_target(robot, check, scene.goal.value, q_seed=scene.start.q, seed=seed)
        iks.append(time.perf_counter() - t0)
        for v in VARIANTS[k % 3:] + VARIANTS[:k % 3]:
            chk, kw = setups[v]
            res = plan_path(robot, chk, scene.start.q, q_goal, waypoints=waypoints,
                            object_angle=scene.theta0, seed=seed, **kw)
            if not res.ok or verify_path(robot, checker, res.q,
                                         object_angle=scene.theta0) is not None:
                raise RuntimeError(f"{scene.name} seed {seed} {v}: invalid path returned")
            stats[v]["t"].append(res.planning_time - res.ik_time)
            stats[v]["share"].append(res.collision_share)
            stats[v]["rows"].append(len(res.q))
    out = {}
    for v, st in stats.items():
        out[v] = {"median": statistics.median(st["t"]) * 1e3,
                  "p90": float(np.percentile(st["t"], 90)) * 1e3,
                  "coll": statistics.median(st["share"]),
                  "ik": statistics.median(iks) * 1e3,
                  "rows": int(statistics.median(st["rows"]))}
    return out


def run_cartesian(robot, seeds):
    s = load_scene("exp1")
    checker = s.collision_checker(robot)
    q0 = robot.ik(s.start.pose)
    times, shares, rows = [], [], []
    for _ in seeds:  # deterministic: repeated for timing only
        res = plan_cartesian_line(robot, checker, q0, s.goal.pose, object_angle=s.theta0)
        times.append(res.planning_time)
        shares.append(res.collision_share)
        rows.append(len(res.q))
    return {"median": statistics.median(times) * 1e3,
            "p90": float(np.percentile(times, 90)) * 1e3,
            "coll": statistics.median(shares), "ik": float("nan"),
            "rows": int(statistics.median(rows))}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=25)
    args = ap.parse_args()
    seeds = range(1, args.seeds + 1)
    robot = load_robot("baxter")
    all_cases = cases(robot)
    # warm-up: imports, OMPL library load, first-call costs
    for _, s, c, w in all_cases:
        run_case(robot, s, c, w, range(1, 3))

    header = (f"{'case':<18} {'variant':<10} {'median ms':>9} {'p90 ms':>7} {'coll':>5} "
              f"{'IK ms':>6} {'rows':>5} {'x ours':>7}")
    print(f"planning benchmark, {args.seeds} seeds per case (plan time excludes IK)")
    print(header)
    print("-" * len(header))
    r = run_cartesian(robot, seeds)
    print(f"{'exp1 line':<18} {'ours':<10} {r['median']:9.2f} {r['p90']:7.2f} {r['coll']:5.2f} "
          f"{'-':>6} {r['rows']:5d} {1.0:7.2f}")
    for label, s, c, w in all_cases:
        res = run_case(robot, s, c, w, seeds)
        for variant in VARIANTS:
            r = res[variant]
            ratio = r["median"] / res["ours"]["median"]
            print(f"{label:<18} {variant:<10} {r['median']:9.2f} {r['p90']:7.2f} "
                  f"{r['coll']:5.2f} {r['ik']:6.1f} {r['rows']:5d} {ratio:7.2f}")
    print("x ours: median time of the variant / median time of ours (> 1: ours is faster)")


if __name__ == "__main__":
    main()
