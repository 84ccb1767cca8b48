"""The demo's report on simulated executions: success rates per experiment and policy, and
the Fig.-6-style box plot of the reorientation errors (:func:`jaxpivot.sim.execution.simulate`).
"""

from __future__ import annotations

import math

import numpy as np

from jaxpivot.action.noise import NoiseModel
from jaxpivot.errors import InvalidInputError
from jaxpivot.progress import progress
from jaxpivot.sim.execution import simulate

__all__ = ["POLICIES", "plot_errors", "success_table"]

POLICIES = {
    "paper": ("qlearning", False),  # Q-learning's greedy action, single shot
    "robust": ("robust", False),  # jaxpivot's robust action, single shot
    "full": ("robust", True),  # robust action plus the corrective re-pivot
}
"""policy name -> (action method of the plan, corrective re-pivot)."""


def _policy_plans(item, methods, plan_options):
    """(scene or None, {method: Plan}) for one entry of ``success_table``."""
    from jaxpivot.task.records import Plan

    if isinstance(item, Plan):
        return None, {m: item for m in methods}
    if isinstance(item, dict):
        scene = item.get("scene")
        plans = {m: item[m] for m in methods if m in item}
        by_policy = {POLICIES[p][0]: item[p] for p in POLICIES if p in item}
        plans = {**by_policy, **plans}
        missing = [m for m in methods if m not in plans]
        if missing:
            raise InvalidInputError(f"success_table entry lacks plans for {missing}; give "
                                    f"'paper'/'robust' (or method-named) plans")  # fmt: skip
        return scene, plans
    from jaxpivot.task.algorithm1 import plan_task
    from jaxpivot.task.scene import load_scene
    from jaxpivot.task.scene_records import Scene

    scene = item if isinstance(item, Scene) else load_scene(item)
    return scene, {m: plan_task(scene, method=m, **(plan_options or {})) for m in methods}


def success_table(scenes_or_plans, n: int = 1000, seed: int = 0, *,
                  noise: NoiseModel | None = None, policies=("paper", "robust", "full"),
                  max_repivots: int | None = None, repivot_threshold: float | None = None,
                  plan_options: dict | None = None, return_results: bool = False):  # fmt: skip
    """Simulated success rates per experiment and policy (see ``POLICIES``), for the demo.

    Args:
        scenes_or_plans: entries, each a scene (name, path or Scene: planned with
            :func:`jaxpivot.task.plan_task` once per action method), a dict with plans under
            ``"paper"``/``"robust"`` (or ``"qlearning"``/``"robust"``) and optionally
            ``"scene"``, or a single Plan used for every policy.
        n, seed: samples per (experiment, policy) and the seed (the same samples for all).
        noise: default ``NoiseModel.paper()``.
        policies: which rows to make, in order. max_repivots, repivot_threshold: for the
            corrective policy (default: :func:`simulate`'s).
        plan_options: extra keywords for ``plan_task``.
        return_results: also return ``{(scene, policy): SimulationResult}`` (for
            :func:`plot_errors`).

    Returns:
        rows: list of dicts with ``scene``, ``policy``, ``method``, ``corrective``,
            ``success_rate`` (true angle), ``perceived_success_rate`` (the camera's view),
            ``within_5deg``, ``first_success_rate``, ``repivot_rate``,
            ``median_error_deg``, ``max_abs_error_deg``, ``d`` (m), ``omega0`` (rad/s; the
            impulse-equivalent one under the braking stop model), ``stop_model``, ``strategy``,
            ``n``, ``seed``; (rows, results) with ``return_results``.
    """
    unknown = [p for p in policies if p not in POLICIES]
    if unknown:
        raise InvalidInputError(f"unknown policies {unknown}; known: {sorted(POLICIES)}")
    methods = list(dict.fromkeys(POLICIES[p][0] for p in policies))
    rows, results = [], {}
    items = [scenes_or_plans] if isinstance(scenes_or_plans, str | dict) else scenes_or_plans
    for item in progress(list(items), "success table"):
        scene, plans = _policy_plans(item, methods, plan_options)
        for pol in policies:
            method, corr = POLICIES[pol]
            plan = plans[method]
            more = {} if max_repivots is None else {"max_repivots": max_repivots}
            res = simulate(plan, noise, n, seed, corrective=corr, **more,
                           repivot_threshold=repivot_threshold, scene=scene, label=pol)  # fmt: skip
            s = res.summary()
            piv = plan.pivots[0]
            rows.append({"scene": plan.scene, "policy": pol, "method": method,
                         "corrective": corr, **{k: s[k] for k in (
                             "success_rate", "perceived_success_rate", "within_5deg",
                             "first_success_rate",
                             "repivot_rate", "median_error_deg", "max_abs_error_deg")},
                         "d": float(piv.d), "omega0": float(piv.omega0),
                         "stop_model": str(piv.stop_model), "strategy": plan.strategy,
                         "n": n, "seed": seed})  # fmt: skip
            results[(plan.scene, pol)] = res
    return (rows, results) if return_results else rows


def plot_errors(results, path, *, title: str = "Reorientation error (simulated)"):
    """Box plot of the reorientation error per experiment/policy, in the style of Fig. 6.

    ``results``: ``{(scene, policy): SimulationResult}`` or a list of results (labelled by
    ``scene``/``label``). Errors theta_f - theta_d in degrees; green lines at +-delta (the
    first result's, e.g. 2.86 deg), red median, whiskers from the minimum to the maximum.
    Writes ``path`` (PNG, PDF, ... by extension) and returns it. Drawn on a
    ``matplotlib.figure.Figure`` with an Agg canvas: the caller's backend is left alone.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if isinstance(results, dict):
        labels = [f"{s}\n{p}" for s, p in results]
        values = list(results.values())
    else:
        values = list(results)
        labels = [f"{r.scene}\n{r.label}" if r.label else r.scene for r in values]
    if not values:
        raise InvalidInputError("plot_errors needs at least one SimulationResult")
    data = [r.errors_deg[np.isfinite(r.errors_deg)] for r in values]
    fig = Figure(figsize=(max(4.0, 1.3 * len(data)), 4.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.boxplot(data, whis=(0, 100), widths=0.5, medianprops={"color": "red"}, showfliers=False)
    ax.set_xticks(range(1, len(data) + 1), labels, fontsize=8)
    tol = math.degrees(values[0].delta)
    for y in (-tol, tol):
        ax.axhline(y, color="green", lw=1)
    ax.set_ylabel("θ_f − θ_d [deg]")
    # two lines, wrapped at the figure's edge: a few boxes make a narrow figure (issue 29)
    ax.set_title(f"{title}\ngreen: ±{tol:.2f} deg", fontsize=10, wrap=True)
    ax.grid(axis="y", alpha=0.3)
    fig.savefig(path, dpi=120)
    return path
