"""Simulated execution: exact replay without noise, loop equivalence, policies, re-pivots."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jaxpivot.action.noise import NoiseModel, executed_omega
from jaxpivot.errors import InvalidInputError
from jaxpivot.pivot.dynamics import swing
from jaxpivot.pivot.params import ObjectParams
from jaxpivot.sim.correction import plan_corrections
from jaxpivot.sim.execution import simulate
from jaxpivot.sim.report import plot_errors, success_table
from jaxpivot.task.records import PivotEvent, Plan

P = ObjectParams.paper()
# the paper's experiments: g_p (m/s^2), alpha, theta0, theta_d (deg), an assumed cos(phi)
CASES = {
    "exp1": (9.8, -90.0, 6.0, 0.0, -0.995),
    "exp2": (9.7, -169.0, 24.0, 0.0, -0.57),
    "exp3": (9.8, -70.0, 70.0, 90.0, 0.7),
}
ACTIONS = {"exp2": (0.0171, -15.58), "exp3": (0.0171, 14.01)}  # centres of the success bands
N = 1000  # one sample count for the statistical tests (one compilation)


TIGHT = {"rtol": 1e-11, "atol": 1e-12}  # integrator tolerances for exact comparisons


def hand_plan(name, d, omega0, *, q_stop=None, v_star=None, swing_options=None):
    """A one-pivot Plan built from the paper's numbers (no robot involved)."""
    g_p, alpha, t0, td, c = CASES[name]
    t0, td, alpha = (math.radians(x) for x in (t0, td, alpha))
    theta_f = float(swing(P, t0, omega0, d, g_p, alpha, **(swing_options or {})).theta_f)
    piv = PivotEvent(
        theta0=t0, theta_d=td, d=d, omega0=omega0, g_p=g_p, alpha=alpha, theta_f=theta_f,
        v_star=np.zeros(3) if v_star is None else v_star, cos_phi=c, phi=math.acos(c),
        q_stop=np.zeros(7) if q_stop is None else q_stop, position=np.zeros(3), t_stop=1.0,
        segment=0, r_perp=np.zeros(3), gripper_end_speed=0.5,
    )  # fmt: skip
    return Plan(name, "direct", (), (piv,), (), (), {}, ())


@pytest.fixture(scope="module")
def plans():
    return {k: hand_plan(k, *a) for k, a in ACTIONS.items()}


def test_zero_noise_reproduces_the_plan(plans):
    # the plan's theta_f and the simulation at the same (tight) integrator tolerance
    plan = hand_plan("exp2", *ACTIONS["exp2"], swing_options=TIGHT)
    res = simulate(plan, NoiseModel.none(), n=50, seed=3, swing_options=TIGHT)
    np.testing.assert_allclose(res.theta_f, plan.pivot.theta_f, rtol=0, atol=1e-9)
    assert res.success_rate == 1.0 and res.repivot_rate == 0.0
    for name in ACTIONS:
        # at the default tolerance (rtol 1e-6) a batch and a single swing agree to ~1e-7
        res = simulate(plans[name], NoiseModel.none(), n=50, seed=3, corrective=True)
        assert res.repivot_rate == 0.0  # nothing to correct
        np.testing.assert_allclose(res.theta_f, plans[name].pivot.theta_f, rtol=0, atol=1e-6)


def test_success_rate_matches_a_python_loop(plans):
    plan, n, seed = plans["exp2"], 50, 11
    noise = NoiseModel.paper()
    res = simulate(plan, noise, n=n, seed=seed)
    piv = plan.pivot
    e = noise.sample(n, np.random.default_rng(seed))  # simulate's first draw
    theta_f = []
    for i in range(n):
        # r_perp turns with the true angle: dtheta = true - planned = -e_theta0
        w = float(executed_omega(piv.omega0, piv.phi, e.speed[i], e.direction[i], -e.theta0[i]))
        r = swing(P, piv.theta0 - e.theta0[i], w, piv.d + e.d[i], piv.g_p, piv.alpha)
        theta_f.append(float(r.theta_f))
    theta_f = np.array(theta_f)
    np.testing.assert_allclose(res.theta_f, theta_f, rtol=0, atol=1e-6)  # integrator tolerance
    ok = np.abs(theta_f - piv.theta_d) <= 0.05
    assert res.success_rate == ok.mean()
    np.testing.assert_allclose(res.record["d"], piv.d + e.d)
    assert 0 < res.success_rate < 1  # the noise matters


def test_corrective_repivot_helps_and_only_where_needed(plans):
    for plan in plans.values():
        single = simulate(plan, n=N, seed=0)
        full = simulate(plan, n=N, seed=0, corrective=True)
        assert full.first_success_rate == single.success_rate  # same first-stage samples
        assert full.success_rate >= single.success_rate + 0.1
        rec = full.record
        same = ~rec["repivot"]
        np.testing.assert_array_equal(full.theta_f[same], rec["theta_f_first"][same])
        assert np.all(np.isnan(rec["repivot1_omega0"][same]))
        if plan.scene == "exp2":  # the default also corrects the lucky-looking ones
            zero = simulate(plan, n=N, seed=0, corrective=True, repivot_threshold=0.0)
            np.testing.assert_array_equal(zero.theta_f, full.theta_f)  # the default is 0
            half = simulate(plan, n=N, seed=0, corrective=True, repivot_threshold=0.025)
            seen = np.abs(rec["theta_f_perceived_first"] - plan.pivot.theta_d)
            assert not np.any(half.record["repivot"] & (seen <= 0.025))  # the gate holds
            assert np.any(rec["repivot"] & (seen <= 0.025))  # the default looks inside it
            assert full.repivot_rate > half.repivot_rate
            assert full.success_rate >= half.success_rate
            high = simulate(plan, n=N, seed=0, corrective=True, repivot_threshold=0.05)
            assert half.success_rate >= high.success_rate


@pytest.mark.slow  # the robust and Q-learning solvers compile for ~40 s on a cold start
def test_robust_beats_the_paper_policy():
    pytest.importorskip("jaxpivot.action.qlearning")
    from jaxpivot.action.solve import solve_actions

    g_p, alpha, t0, td, _ = (np.array(x) for x in zip(*CASES.values(), strict=True))
    tasks = (P, np.radians(t0), np.radians(td), g_p, np.radians(alpha))
    acts = {m: solve_actions(*tasks, method=m, seed=0) for m in ("qlearning", "robust")}
    for i, name in enumerate(CASES):
        rates = {m: simulate(hand_plan(name, float(a.d[i]), float(a.omega0[i])), n=N,
                             seed=0).success_rate for m, a in acts.items()}  # fmt: skip
        assert rates["robust"] >= rates["qlearning"], (name, rates)


def test_plan_corrections_ideal_and_cached(plans):
    plan = plans["exp2"]
    cp = plan_corrections(plan)
    assert cp is plan_corrections(plan)  # cached per plan
    assert cp.lines[1].status == cp.lines[-1].status == "ideal"
    assert cp.lines[1].omega_cap == pytest.approx(0.5 / P.r)
    act = cp.solve(np.radians([5.0, -5.0, 0.0]), NoiseModel.paper(), active=[True, True, False])
    assert act.omega0[0] < 0 < act.omega0[1] and act.omega0[2] == 0.0
    assert act.feasible[:2].all()
    np.testing.assert_allclose(act.theta_f[:2], 0.0, atol=1e-3)


def test_plan_corrections_with_the_robot():
    from jaxpivot.path.check import TimedChecker, resolve_target
    from jaxpivot.task.scene import load_scene

    scene = load_scene("exp2")
    from jaxpivot.sim.correction import _scene_robot

    _, robot = _scene_robot(scene)
    check = TimedChecker(robot, scene.collision_checker(robot), scene.theta0)
    q_stop = resolve_target(robot, check, scene.goal.value, n_seeds=8, seed=1)
    plan = hand_plan("exp2", *ACTIONS["exp2"], q_stop=q_stop)
    cp = plan_corrections(plan, scene)
    for s in (1, -1):
        line = cp.lines[s]
        assert line.status == "ok" and line.omega_cap > 3.0, line
        assert np.sign(math.cos(line.phi)) == s
        assert line.path.shape[1] == 7
        np.testing.assert_allclose(line.path[-1], q_stop)  # returns to the stop pose
        assert math.isfinite(line.duration) and line.duration > 0


def test_success_table_and_plot(plans, tmp_path):
    entries = [{"paper": p, "robust": p} for p in plans.values()]
    rows, results = success_table(entries, n=N, seed=0, return_results=True)
    assert [(r["scene"], r["policy"]) for r in rows] == [
        (s, p) for s in ("exp2", "exp3") for p in ("paper", "robust", "full")]
    for r in rows:
        assert 0 <= r["success_rate"] <= r["within_5deg"] <= 1
    out = plot_errors(results, tmp_path / "errors.png")
    assert out.stat().st_size > 1000
    with pytest.raises(InvalidInputError):
        success_table(entries, policies=("nope",))


def test_input_errors(plans):
    plan = plans["exp2"]
    with pytest.raises(InvalidInputError):
        simulate(plan, n=0)
    with pytest.raises(InvalidInputError):
        simulate(plan, noise={"speed": 0.05})
    with pytest.raises(InvalidInputError):
        simulate(plan, delta=-1.0)
    # a typo is refused before any draw: not numpy's error, not a run of 10^12 samples
    with pytest.raises(InvalidInputError, match=r"n \(number of samples\) must be an integer "
                                                r"in \[1, 1000000\], got 1000000000000"):
        simulate(plan, n=10**12)
    with pytest.raises(InvalidInputError, match="seed must be an integer >= 0, got -1"):
        simulate(plan, seed=-1)
    with pytest.raises(InvalidInputError, match="seed must be an integer >= 0, got 'x'"):
        simulate(plan, seed="x")
    with pytest.raises(InvalidInputError, match="plan must be a Plan .*, got str"):
        simulate("exp2")
    empty = Plan("x", "direct", (), (), (), (), {}, ())
    with pytest.raises(InvalidInputError):
        simulate(empty)


def test_without_a_scene_the_plans_own_scene_gives_the_object_and_the_tolerance(plans):
    # a plan made for a scene whose object is not the paper's: simulate(plan) must swing that
    # object (not ObjectParams.paper()) and judge with that scene's tolerance
    import dataclasses

    from jaxpivot.task.scene import load_scene

    scene = load_scene("exp2")
    heavy = dataclasses.replace(P, sigma_k=2.0 * float(P.sigma_k))
    obj = dataclasses.replace(scene.object, params=heavy)
    tight = dataclasses.replace(scene.integration, delta=0.01)
    own = dataclasses.replace(scene, object=obj, integration=tight)
    plan = dataclasses.replace(plans["exp2"], scene_data=own)
    res = simulate(plan, NoiseModel.none(), n=4, seed=0)
    want = float(swing(heavy, plan.pivot.theta0, plan.pivot.omega0, plan.pivot.d,
                       plan.pivot.g_p, plan.pivot.alpha).theta_f)  # fmt: skip
    assert abs(want - plan.pivot.theta_f) > 0.05  # the two objects land apart
    np.testing.assert_allclose(res.theta_f, want, rtol=0, atol=1e-6)
    assert res.delta == 0.01
    # a scene given explicitly still wins over the plan's own
    res = simulate(plan, NoiseModel.none(), n=4, seed=0, scene=scene)
    np.testing.assert_allclose(res.theta_f, plan.pivot.theta_f, rtol=0, atol=1e-6)
    assert res.delta == pytest.approx(scene.integration.delta)
