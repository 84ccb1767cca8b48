"""Benchmark: pivoting-action solvers (jaxpivot.action.solve) against the paper's Q-learning.

Run:  .venv/bin/python benchmarks/actions.py [--repeats 7] [--tasks 1000]

Tasks: the paper's three experiments (exp1-exp3, sec. VI-B) with the paper's object, finger
distances (5) and omega_max = 21 rad/s, delta = 0.05 rad. Per task and method the warm latency
is the median over ``--repeats`` calls of ``solve_action`` (compile excluded: one call first),
then the median over the three tasks. Q-learning (omega step 0.1 rad/s, 1055 actions, batches
of 32 episodes per JAX call) is timed the same way (whole ``learn`` call, including the
``patience`` episodes that confirm a stable greedy action), and its time/episodes to the first
success and to the stable greedy action (the last change of the greedy action) are reported
beside it from the same runs. Ratio = Q-learning's whole-call time / the method's.

Batched: ``solve_actions`` on ``--tasks`` random tasks (theta0 uniform in [-pi, pi], theta_d =
theta0 + U(-1.5, 1.5) rad, g_p in [0, 9.81], alpha in [-pi, pi]), warm, median of 3.
Goals: refine <= 5 ms per task, robust <= 50 ms per task, 1000 tasks batched <= 1 s.
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

SCENARIOS = {
    "exp1": (math.radians(6), 0.0, 9.8, math.radians(-90)),
    "exp2": (math.radians(24), 0.0, 9.7, math.radians(-169)),
    "exp3": (math.radians(70), math.radians(90), 9.8, math.radians(-70)),
}


def timed(fn, repeats):
    fn()  # compile / warm
    ts = []
    out = None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts)), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--tasks", type=int, default=1000)
    args = ap.parse_args()

    from jaxpivot.action.qlearning import learn
    from jaxpivot.action.solve import solve_action, solve_actions
    from jaxpivot.pivot.params import ObjectParams

    P = ObjectParams.paper()
    print(f"# {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
    lat = {m: [] for m in ("qlearning", "refine", "grid", "robust")}
    qinfo = []
    rows = []
    for name, task in SCENARIOS.items():
        t, out = timed(lambda task=task: learn(P, *task, seed=0), args.repeats)
        lat["qlearning"].append(t)
        i = out.action.info
        qinfo.append(
            (
                i["time_to_first_success"],
                i["time_to_stable"],
                i["episodes_to_first_success"],
                i["episodes_to_stable"],
                out.action.episodes,
            )
        )
        for m in ("refine", "grid", "robust"):
            t, a = timed(lambda task=task, m=m: solve_action(P, *task, method=m), args.repeats)
            lat[m].append(t)
            rows.append(
                (name, m, a.d, a.omega0, a.theta_f - task[1], a.margin, a.success_probability)
            )
        a = out.action
        rows.append((name, "qlearning", a.d, a.omega0, a.theta_f - task[1], a.margin, None))

    med = {m: float(np.median(v)) for m, v in lat.items()}
    q = np.median(np.array(qinfo), axis=0)
    print(
        "\n| method | warm latency per task (median of exp1-3) | vs Q-learning (whole call) "
        "| goal |"
    )
    print("|---|---|---|---|")
    goals = {"refine": "<= 5 ms", "robust": "<= 50 ms", "grid": "-", "qlearning": "-"}
    for m in ("qlearning", "refine", "grid", "robust"):
        print(f"| {m} | {med[m] * 1e3:.2f} ms | {med['qlearning'] / med[m]:.2f}x | {goals[m]} |")
    print(
        f"| qlearning: to first success | {q[0] * 1e3:.2f} ms ({q[2]:.0f} episodes) | "
        f"{q[0] / med['refine']:.2f}x refine's latency | |"
    )
    print(
        f"| qlearning: to stable greedy | {q[1] * 1e3:.2f} ms "
        f"({q[3]:.0f} episodes of {q[4]:.0f}) | "
        f"{q[1] / med['refine']:.2f}x refine's latency | |"
    )

    rng = np.random.default_rng(1)
    n = args.tasks
    t0 = rng.uniform(-np.pi, np.pi, n)
    batch = (
        t0,
        t0 + rng.uniform(-1.5, 1.5, n),
        rng.uniform(0, 9.81, n),
        rng.uniform(-np.pi, np.pi, n),
    )
    print(f"\n| batched ({n} random tasks) | time | per task | feasible | goal |")
    print("|---|---|---|---|---|")
    for m, kw in (("refine", {}), ("grid", {})):
        t, a = timed(lambda m=m, kw=kw: solve_actions(P, *batch, method=m, **kw), 3)
        print(
            f"| {m} | {t:.3f} s | {t / n * 1e3:.3f} ms | {int(a.feasible.sum())} | "
            f"{'<= 1 s' if m == 'refine' else '-'} |"
        )
    nr = min(n, 64)
    t, a = timed(lambda: solve_actions(P, *(x[:nr] for x in batch), method="robust"), 1)
    print(
        f"| robust ({nr} tasks) | {t:.3f} s | {t / nr * 1e3:.2f} ms | {int(a.feasible.sum())} | - |"
    )

    print(
        "\n| scenario | method | d* [m] | omega0* [rad/s] | theta_f - theta_d [rad] "
        "| margin [rad/s] | P(success) |"
    )
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        p = "-" if r[6] is None else f"{r[6]:.3f}"
        print(f"| {r[0]} | {r[1]} | {r[2]:.4f} | {r[3]:+.4f} | {r[4]:+.2e} | {r[5]:.3f} | {p} |")


if __name__ == "__main__":
    main()
