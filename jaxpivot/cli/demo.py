"""``jaxpivot demo``: the main job — plan the paper's three experiments and report.

Plans exp1, exp2 and exp3 (robots/baxter/scenes) with the braking stop model, prints a table
(scene, strategy, d*, release time, pivot speed at the release, predicted theta_f, duration,
planning time), writes each plan's files to ``--out/<scene>/``, the simulated success rates
under the paper's error sources (``--n`` executions per policy: the robust release single shot
and with at most two corrective re-pivots; a second table, rates in %) with a Fig.-6-style box
plot, the single shot's success against the finger error's half-width (0 to 1 mm;
``robustness.png``) and each plan's release on the success map of its alternatives
(``<scene>/release_map.png``; a third table), each plan replayed on the full arm in MuJoCo (an
independent engine: the nominal replay, plus ``--replay-n`` noisy ones) beside the prediction
and the simulated rate (the last table), and each plan's 3D replay page
(``<scene>/replay.html``). It takes about a minute.
``--full`` adds the study a user would not wait for (several minutes): the paper's own policy
(Q-learning's action under the paper's instantaneous stop, planned again), the full
strategy's curve against the finger error and the maps at the library's resolution, 100 noisy
MuJoCo replays per scene and the on-line estimation loop on a mismatched object pivot by pivot
(100 runs per scene; another table); an explicit ``--n``, ``--replay-n`` or ``--online-n``
wins.
The MuJoCo replay needs the ``mujoco`` extra: without it the demo says so in one line before
any work and skips the replay (an explicit ``--replay-n`` is then an error, exit 2).
``--out`` must be new or empty (``--force`` replaces an earlier demo's files); it is checked
before any planning and written as a whole at the end.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import textwrap
import time
from pathlib import Path

SCENES = ("exp1", "exp2", "exp3")
QUICK = {"n": 1000, "replay_n": 0, "online_n": 0, "policies": ("robust", "full")}
"""The default demo's sample counts and simulated policies (about a minute on 2 cores)."""
FULL = {"n": 1000, "replay_n": 100, "online_n": 20, "policies": ("paper", "robust", "full")}
"""``--full``: the study (several minutes: the paper policy's plans, 100 MuJoCo replays and the
on-line loop per scene)."""
MUJOCO_HINT = "pip install 'jaxpivot[mujoco]'"


def add_parser(sub) -> argparse.ArgumentParser:
    from jaxpivot.cli._common import integer, path_arg

    p = sub.add_parser("demo", help="plan the paper's three experiments and report",
                       description=__doc__.split("\n\n")[1])  # fmt: skip
    p.add_argument("--out", default="demo_out",
                   type=path_arg, help="output folder (default demo_out; must be "
                   "new or empty unless --force)")  # fmt: skip
    p.add_argument("--force", action="store_true",
                   help="replace the jaxpivot files of a non-empty --out folder")
    p.add_argument("--scenes", default=",".join(SCENES), help="comma-separated scene names")
    p.add_argument("--full", action="store_true",
                   help="the whole study (several minutes): also the paper's policy, the full "
                   "strategy against the finger error, the release maps at full resolution, "
                   "100 noisy MuJoCo replays and 100 on-line loop runs per scene")  # fmt: skip
    p.add_argument("--n", type=integer(1), default=None,
                   help=f"simulated executions per policy (>= 1; default {QUICK['n']})")
    p.add_argument("--seed", type=integer(0), default=0, help="simulation seed (>= 0)")
    p.add_argument("--no-sim", action="store_true",
                   help="skip the simulated success rates and the on-line loop")
    p.add_argument("--replay-n", type=integer(0), default=None,
                   help="noisy MuJoCo replays per scene for the replay's success rate (>= 0; "
                   f"default {QUICK['replay_n']}: the nominal replay only; --full: "
                   f"{FULL['replay_n']})")  # fmt: skip
    p.add_argument("--no-replay", action="store_true",
                   help="skip the MuJoCo replay (needs the mujoco extra)")
    p.add_argument("--online-n", type=integer(0), default=None,
                   help="simulated runs of the on-line estimation loop per scene on a "
                   "mismatched object (mu x 1.3, sigma_k x 0.8; >= 0, default "
                   f"{QUICK['online_n']}, --full {FULL['online_n']}; 0 or --no-sim skips "
                   "it)")  # fmt: skip
    p.add_argument("--no-html", action="store_true",
                   help="skip the 3D replay pages (<scene>/replay.html)")
    return p


def resolve_counts(args) -> argparse.Namespace:
    """``args`` with the sample counts and policies filled in: an explicit option, else
    ``FULL`` with ``--full``, else ``QUICK``."""
    base = FULL if args.full else QUICK
    for key in ("n", "replay_n", "online_n"):
        if getattr(args, key) is None:
            setattr(args, key, base[key])
    args.policies = base["policies"]
    return args


def missing_mujoco() -> str | None:
    """Why the ``mujoco`` module cannot be imported (not installed, or broken), or None."""
    try:
        import mujoco  # noqa: F401
    except ImportError as exc:
        return str(exc) or type(exc).__name__
    return None


def check_extras(args, explicit_replay: bool) -> list[str]:
    """The optional extras, checked before any work: the parts skipped (one line printed per
    part); InvalidInputError where an explicitly asked part cannot run."""
    from jaxpivot.errors import InvalidInputError

    skipped = []
    if not args.no_replay and missing_mujoco() is not None:
        if explicit_replay:
            raise InvalidInputError(f"--replay-n needs the MuJoCo replay, and the 'mujoco' "
                                    f"package is not installed: {MUJOCO_HINT}, or leave "
                                    f"--replay-n out (the demo then skips the replay)")  # fmt: skip
        print(f"jaxpivot demo: skipping the MuJoCo replay: the 'mujoco' package is not "
              f"installed ({MUJOCO_HINT})", file=sys.stderr)  # fmt: skip
        args.no_replay = True
        skipped.append(f"MuJoCo replay: the 'mujoco' package is not installed ({MUJOCO_HINT})")
    return skipped


def _demo_owned(entry: Path) -> bool:
    """An entry of the demo's folder that an earlier demo wrote (replaced as a whole)."""
    from jaxpivot.task.output import is_plan_file

    if entry.is_dir():
        return (entry / "plan.json").exists() or any(is_plan_file(c.name) for c in entry.iterdir())
    return entry.name in ("demo.json", "errors_boxplot.png", "robustness.png")


def run(args) -> int:
    from jaxpivot.errors import InvalidInputError
    from jaxpivot.task.output import check_output, staged_folder
    from jaxpivot.task.scene import load_scene

    names = [s.strip() for s in args.scenes.split(",") if s.strip()]
    if not names:
        raise InvalidInputError(f"--scenes needs at least one scene name, got {args.scenes!r}")
    if len(set(names)) != len(names):
        raise InvalidInputError(f"--scenes names a scene twice: {args.scenes!r}")
    check_output(args.out, force=args.force)  # before the planning, which takes minutes
    explicit_replay = args.replay_n is not None
    args = resolve_counts(args)
    skipped = check_extras(args, explicit_replay)
    scenes = {name: load_scene(name) for name in names}  # bad names fail before any planning
    with staged_folder(args.out, force=args.force, owned=_demo_owned) as tmp:
        _run(scenes, args, tmp, skipped)
    print(f"\noutputs in {args.out}/", file=sys.stderr)
    return 0


def _run(scenes, args, out: Path, skipped=()) -> None:
    """Plan, print the tables and write every file into folder ``out``."""
    from jaxpivot.arm.robot import shared_robot
    from jaxpivot.cli._demo_robustness import robustness
    from jaxpivot.cli.plan import format_plan
    from jaxpivot.task.algorithm1 import plan_task
    from jaxpivot.task.output import write_plan

    rows, plans = [], {}
    for name, scene in scenes.items():
        t0 = time.perf_counter()
        plan = plan_task(scene)
        dt = time.perf_counter() - t0
        plans[name] = (scene, plan)
        write_plan(plan, shared_robot(scene.robot, scene.arm), out / name)
        p = plan.pivot
        t_release = p.t_stop - p.stop.braking[1] + p.stop.t_release if p.stop else None
        rows.append((name, plan.strategy, p.d * 1000, t_release, p.speed, p.omega0,
                     math.degrees(p.theta_f), math.degrees(p.theta_d), plan.duration, dt))
        print(format_plan(plan, dt), file=sys.stderr)
    head = ("scene", "strategy", "d* [mm]", "release [s]", "|v| release [m/s]",
            "omega0 equiv. [rad/s]", "theta_f [deg]", "theta_d [deg]", "duration [s]",
            "planning [s]")  # fmt: skip
    print(_table(head, rows, ("", "", ".2f", ".3f", ".3f", "+.2f", ".2f", ".2f", ".3f", ".1f"),
                 caption=PLAN_CAPTION))  # fmt: skip
    summary = {"plans": [dict(zip(head, r, strict=True)) for r in rows],
               "skipped": list(skipped)}  # fmt: skip
    sim_rows = []
    if not args.no_sim:
        sim_rows = _simulate(plans, args, out)
        print()
        print(_table(SIM_HEAD, [_sim_cells(r) for r in sim_rows], SIM_SPECS,
                     caption=sim_caption(args.n, args.policies)))  # fmt: skip
        summary["simulation"] = sim_rows
        summary["robustness"] = robustness(plans, args, out, _table)
    if args.online_n and not args.no_sim:
        summary["online"] = _online(plans, args)
    if not args.no_replay:
        summary["replay"] = _replay(plans, args, out, sim_rows)
    if not args.no_html:
        _write_views(plans, out)
    (out / "demo.json").write_text(json.dumps(summary, indent=2, default=float))


PLAN_CAPTION = ("Plans (braking stop model): d* the finger distance at the release, |v| the pivot "
                "point's speed then, omega0 the impulse-equivalent swing speed, theta_f the "
                "predicted rest angle beside the wanted theta_d.")
POLICY_WORDS = {"paper": "paper = Q-learning's action under the paper's instantaneous stop",
                "robust": "robust = our release, single shot",
                "full": "full = robust + at most two corrective re-pivots (braking motions)"}


def sim_caption(n: int, policies) -> str:
    """The simulation table's caption: the sample count and the policies shown."""
    return (f"Simulated success under the paper's error sources (n = {n} executions per row): "
            f"true and perceived (camera) rates within delta, within 5 deg, re-pivots. "
            f"Policies: {'; '.join(POLICY_WORDS[p] for p in policies)}.")


def online_caption(n: int) -> str:
    return (f"On-line estimation loop on a mismatched object (mu x 1.3, sigma_k x 0.8; n = {n} "
            f"runs per scene), pivot by pivot: the share of runs pivoting there, the "
            f"estimate's median error, the landing error and the success after it, beside the "
            f"loop that keeps the nominal coefficients.")


def replay_caption(n: int) -> str:
    rate = (f"the success rate of {n} noisy replays beside the simulated robust rate" if n else
            "no noisy replays (their success: --replay-n N, or --full)")
    return (f"MuJoCo replay of each plan on the full arm (an independent engine): the nominal "
            f"replay's rest angle beside jaxpivot's prediction, the largest motor torque over "
            f"its limit; {rate}.")


SIM_HEAD = ("scene", "policy", "method", "stop", "success [%]", "perceived [%]",
            "within 5 deg [%]", "re-pivot [%]", "median error [deg]", "d [mm]",
            "omega0 [rad/s]")  # fmt: skip
"""The printed simulation table's columns, with units (demo.json keeps the plain keys)."""
SIM_SPECS = ("", "", "", "", ".1f", ".1f", ".1f", ".1f", "+.2f", ".1f", "+.3f")


def _sim_cells(row: dict) -> tuple:
    """One simulation row in the units of SIM_HEAD (rates in %, d in mm)."""
    pct = lambda k: 100.0 * row[k] if k in row else None  # noqa: E731
    return (row["scene"], row["policy"], row["method"], row.get("stop_model", ""),
            pct("success_rate"), pct("perceived_success_rate"), pct("within_5deg"),
            pct("repivot_rate"), row.get("median_error_deg"),
            None if "d" not in row else 1000.0 * row["d"], row.get("omega0"))  # fmt: skip


def _simulate(plans, args, out):
    """Success rates under NoiseModel.paper() for the policies ``args.policies`` (issue 9):
    the paper's (Q-learning action with the paper's instantaneous stop, simulated as the paper
    assumes it; planned again, so only with ``--full``), the robust release of the braking
    stop model (single shot), and the full strategy (robust + at most two corrective re-pivots,
    ``simulate(corrective=True)`` at its defaults)."""
    from jaxpivot.sim import report as sim
    from jaxpivot.task.algorithm1 import plan_task

    policies = tuple(args.policies)
    entries = []
    for _name, (scene, plan) in plans.items():
        entry = {"scene": scene, "robust": plan}
        if "paper" in policies:
            entry["paper"] = plan_task(scene, method="qlearning", stop_model="paper")
        entries.append(entry)
    rows, results = sim.success_table(entries, n=args.n, seed=args.seed, return_results=True,
                                      policies=policies)  # fmt: skip
    sim.plot_errors(results, out / "errors_boxplot.png")
    keep = ("scene", "policy", "method", "success_rate", "perceived_success_rate",
            "within_5deg", "repivot_rate",
            "median_error_deg", "d", "omega0", "stop_model")  # fmt: skip
    return [{k: r[k] for k in keep if k in r} for r in rows]


ONLINE_HEAD = ("scene", "pivot", "pivoting [%]", "mu error [%]", "sigma_k error [%]",
               "landing error [deg]", "success [%]", "perceived [%]",
               "nominal success [%]")  # fmt: skip
ONLINE_SPECS = ("", "", ".0f", ".1f", ".1f", ".2f", ".1f", ".1f", ".1f")


def _online_distances(plan, scene, robot, stations) -> tuple:
    """The finger distances of the on-line loop: the plan's choice, as a re-pivot makes it
    (``jaxpivot.sim.correction.finger_set``), at the first station."""
    from jaxpivot.sim.correction import finger_set

    first, integ = stations[0], scene.integration
    return finger_set(plan, robot, scene.object.params, integ.d_set, integ.delta, scene.theta_d,
                      first.g_p, first.alpha)  # fmt: skip


def _online(plans, args) -> list[dict]:
    """The on-line estimation loop (:func:`jaxpivot.sim.executor.execute_online`) per scene,
    pivot by pivot: the estimate's median error, the median landing error of the runs that
    pivot there, the true (and perceived) success after it, beside the same loop that keeps
    the nominal coefficients. A braking plan's station pivots are real motions under the
    braking stop model (:mod:`jaxpivot.sim.online_braking`)."""
    from jaxpivot.arm.robot import shared_robot
    from jaxpivot.sim.executor import execute_online, mismatched, stations_along

    rows, cells = [], []
    for name, (scene, plan) in plans.items():
        robot = shared_robot(scene.robot, scene.arm)
        st = stations_along(plan, robot)
        integ, nominal = scene.integration, scene.object.params
        kw = dict(n=args.online_n, seed=args.seed, d_set=_online_distances(plan, scene, robot, st),
                  omega_max=integ.omega_max, delta=integ.delta,
                  method=integ.action_method)  # fmt: skip
        runs = [execute_online(st, scene.theta0, scene.theta_d, nominal, mismatched(nominal),
                               learn=learn, plan=plan, **kw)
                for learn in (True, False)]  # fmt: skip
        for r, base in zip(*(x.per_pivot() for x in runs), strict=True):
            rows.append({"scene": name, **r, "nominal_success_rate": base["success_rate"]})
            cells.append((name, str(r["pivot"]), 100 * r["pivoting"], 100 * r["mu_error"],
                          100 * r["sigma_k_error"], r["landing_error_deg"],
                          100 * r["success_rate"], 100 * r["perceived_success_rate"],
                          100 * base["success_rate"]))  # fmt: skip
    print()
    print(_table(ONLINE_HEAD, cells, ONLINE_SPECS, caption=online_caption(args.online_n)))
    return rows


REPLAY_HEAD = ("scene", "theta_d [deg]", "predicted [deg]", "MuJoCo [deg]", "error [deg]",
               "off prediction [deg]", "torque / limit", "MuJoCo success [%]",
               "simulate success [%]")  # fmt: skip
REPLAY_SPECS = ("", ".2f", ".2f", ".2f", "+.2f", "+.2f", ".2f", ".1f", ".1f")


def _replay(plans, args, out: Path, sim_rows) -> list[dict]:
    """Each plan replayed on the full arm in MuJoCo (nominal, then ``--replay-n`` noisy
    executions): a table beside the prediction and simulate's robust single-shot rate; the
    report files go to ``out/<scene>/``."""
    from jaxpivot.action.noise import NoiseModel
    from jaxpivot.sim.mujoco_replay import replay

    sim = {r["scene"]: r["success_rate"] for r in sim_rows if r["policy"] == "robust"}
    rows, cells = [], []
    for name, (_scene, plan) in plans.items():
        n = int(args.replay_n)
        rep = replay(plan, noise=NoiseModel.paper() if n else None, n=n, seed=args.seed)
        rep.write(out / name)
        for line in rep.lines():
            print(line, file=sys.stderr)
        p, mc = rep.pivots[0], rep.monte_carlo
        rate = None if mc is None else float(mc.success_rate)
        row = {"scene": name, "theta_d_deg": math.degrees(p.theta_d),
               "predicted_deg": math.degrees(p.theta_f_predicted),
               "mujoco_deg": math.degrees(p.theta_f), "error_deg": math.degrees(p.error),
               "prediction_error_deg": math.degrees(p.prediction_error),
               "torque_ratio": float(max(p.torque_ratio)), "torque_ok": bool(p.torque_ok),
               "mujoco_success_rate": rate, "n": n, "simulate_success_rate": sim.get(name)}
        rows.append(row)
        pct = lambda x: None if x is None else 100.0 * x  # noqa: E731
        cells.append((name, row["theta_d_deg"], row["predicted_deg"], row["mujoco_deg"],
                      row["error_deg"], row["prediction_error_deg"], row["torque_ratio"],
                      pct(rate), pct(sim.get(name))))  # fmt: skip
    print()
    print(_table(REPLAY_HEAD, cells, REPLAY_SPECS, caption=replay_caption(args.replay_n)))
    return rows


def _write_views(plans, out: Path) -> None:
    """Each scene's 3D replay page, ``out/<scene>/replay.html``, from its folder (so that the
    MuJoCo replay's object is drawn beside the predicted one)."""
    from jaxpivot.viewer._mesh_cache import enable_mesh_cache
    from jaxpivot.viewer.view import write_replay_html

    enable_mesh_cache()
    for name in plans:
        write_replay_html(out / name)


def _table(head, rows, specs=None, caption: str | None = None) -> str:
    """A plain-text table; floats formatted with ``specs`` (one format per column, default
    ``.4g``) without ``-0`` or ``nan`` (see :func:`jaxpivot.cli._common.fmt`); ``caption``
    above it, wrapped at 100 characters."""
    from jaxpivot.cli._common import fmt

    specs = specs or (".4g",) * len(head)

    def cell(v, spec):
        return fmt(v, spec) if v is None or isinstance(v, float) else str(v)

    cells = [list(map(str, head))]
    cells += [[cell(v, sp) for v, sp in zip(r, specs, strict=True)] for r in rows]
    widths = [max(len(c[i]) for c in cells) for i in range(len(head))]
    lines = textwrap.wrap(caption, 100) if caption else []
    lines.append("  ".join(c.ljust(w) for c, w in zip(cells[0], widths, strict=True)))
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in cells[1:]]
    return "\n".join(line.rstrip() for line in lines)
