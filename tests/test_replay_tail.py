"""The batched replay's tail on the hinge alone (jaxpivot.sim._hinge_ode, _replay_tail): the
numpy integration of the hinge's equation stops where MuJoCo's RK4 hinge (the per-step
engine's) stops, and the Monte Carlo with it agrees with the per-step engine on exp1-3."""

from __future__ import annotations

import math

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")  # installed by `make test` (the mujoco extra)

from plans import default_plan, line_plan  # noqa: E402
from swing_cases import random_swings  # noqa: E402

from jaxpivot.action.noise import NoiseModel  # noqa: E402
from jaxpivot.errors import InvalidInputError  # noqa: E402
from jaxpivot.pivot.params import ObjectParams  # noqa: E402
from jaxpivot.sim import _hinge_ode as ode  # noqa: E402
from jaxpivot.sim import mujoco_model as mm  # noqa: E402
from jaxpivot.sim.mujoco_replay import replay  # noqa: E402

P = ObjectParams.paper()
DT, CHUNK, TOL = 1e-4, 100, 1e-6


def _level(d):
    return np.maximum(float(P.sigma_k) * (float(P.d0) - np.asarray(d, float)), 0.0)


def _settle(theta0, omega0, d, g_p, alpha, t_max):
    n = len(theta0)
    lanes = ode.HingeLanes.of([P] * n, g_p, alpha, _level(d))
    return ode.settle(lanes, theta0, omega0, np.full(n, round(t_max / DT)), dt=DT,
                      chunk=CHUNK, omega_tol=TOL)  # fmt: skip


def test_the_equation_is_mujocos_hinge():
    # theta'' of the hinge model (no friction loss: MuJoCo's dry friction is a constraint)
    # at random states and planes, against the lanes' equation
    rng = np.random.default_rng(0)
    for _ in range(6):
        th, om, g_p, alpha = rng.uniform(-3, 3), rng.uniform(-5, 5), rng.uniform(0, 9.81), \
            rng.uniform(-math.pi, math.pi)  # fmt: skip
        model, data = mm.build_hinge_model(P, g_p, alpha, dt=DT)
        data.qpos[0], data.qvel[0] = th, om
        mujoco.mj_forward(model, data)
        lane = ode.HingeLanes.of([P], [g_p], [alpha], [0.0])
        assert lane.acc(np.array([th]), np.array([om]), 1.0)[0] == pytest.approx(
            data.qacc[0], rel=1e-9, abs=1e-9)  # fmt: skip


def _swings(n, seed):
    """Random swings, every third with a very weak grip under strong gravity (creep)."""
    return random_swings(n, seed, weak_every=3, omega_max=12.0)


def test_stops_where_mujocos_rk4_hinge_stops():
    # 8 sticking swings (some reverse first) and 3 creeping ones that settle within 3.5 s
    from jaxpivot.pivot.dynamics import Regime, swing

    pool = _swings(120, seed=4)
    sw = swing(P, *pool)
    regime, t_stop = np.asarray(sw.regime), np.asarray(sw.t_stop)
    pick = np.concatenate([np.flatnonzero((regime == Regime.STICK) & (t_stop < 1.0))[:8],
                           np.flatnonzero((regime == Regime.CREEP) & (t_stop < 3.5))[:3]])
    assert len(pick) == 11
    cases = tuple(x[pick] for x in pool)
    ref = mm.hinge_rest_angles(P, *cases, t_max=6.0)
    res = _settle(*cases, t_max=6.0)
    assert ref.settled.all() and res.settled.all()
    assert np.abs(res.theta_f - ref.theta_f).max() <= math.radians(1e-3)
    # the same check (10 ms) or the next one: MuJoCo's stuck object drifts at ~1e-7 rad/s
    assert np.abs(res.steps * DT - ref.t_rest).max() <= 0.0101


def test_a_lane_that_does_not_settle_stops_at_its_horizon():
    # a creeping slide (gravity just above the grip's level) cut at 0.3 s: not settled, on
    # the angle MuJoCo's hinge reaches then
    c = ([0.0, 0.2], [2.0, -1.0], [0.01888, 0.01887], [9.81, 9.0], [-1.0, -0.5])
    ref = mm.hinge_rest_angles(P, *c, t_max=0.295)  # its last 10 ms chunk ends at 0.3 s
    res = _settle(*c, t_max=0.3)
    assert not ref.settled.any() and not res.settled.any()
    assert ref.t_rest == pytest.approx([0.3, 0.3], abs=1e-9)
    assert list(res.steps) == [3000, 3000]
    assert np.abs(res.theta_f - ref.theta_f).max() <= math.radians(1e-3)


def test_a_lane_held_at_the_hand_over_stops_at_the_second_check():
    lanes = ode.HingeLanes.of([P, P], [9.81, 9.81], [0.0, 0.0], [0.03, 0.03])
    res = ode.settle(lanes, [0.1, 0.2], [0.0, 0.0], [10_000, 0], dt=DT, chunk=CHUNK,
                     omega_tol=TOL)  # fmt: skip
    assert res.theta_f[0] == pytest.approx(0.1, abs=1e-15) and res.settled[0]
    assert list(res.steps) == [2 * CHUNK, 0] and not res.settled[1]


def test_both_tails_on_hand_overs_at_and_before_the_horizon():
    # from the servo arm's state at the hand-over: one case with 30 ms left (still sliding
    # then), one handed over at its horizon itself (nothing left to run: not settled)
    from mujoco import rollout

    from jaxpivot.arm.robot import shared_robot
    from jaxpivot.sim._replay_servo import build_servo_arm
    from jaxpivot.sim._replay_tail import Handoff, run_tail

    sa = build_servo_arm(shared_robot("baxter", "right"), P)
    state = sa.initial_state(np.zeros(len(sa.dof_adr)), np.zeros(len(sa.dof_adr)), 0.3, 4.0)
    hand = [Handoff(0, 500, 800, state, P, 0.01), Handoff(1, 500, 500, state, P, 0.01)]
    with rollout.Rollout(nthread=1) as pool:
        old = run_tail(sa, hand, omega_tol=TOL, chunk=CHUNK, tail="mujoco", pool=pool)
    new = run_tail(sa, hand, omega_tol=TOL, chunk=CHUNK)
    for res in (old, new):
        assert list(res.steps) == [800, 500] and not res.settled.any()
        assert res.theta_f[1] == pytest.approx(0.3, abs=1e-15)
    assert abs(new.theta_f[0] - old.theta_f[0]) <= math.radians(1e-3)
    assert abs(new.theta_f[0] - 0.3) > 0.05  # it moved


# -- the Monte Carlo on the three scenes ---------------------------------------------------------


@pytest.fixture(scope="module")
def plans(tmp_path_factory):
    from jaxpivot.arm.robot import shared_robot
    from jaxpivot.task.output import write_plan

    out = {}
    for name in ("exp1", "exp2", "exp3"):
        plan = line_plan(name)  # exp1's line release creeps; its flick does not
        scene = plan.scene_data
        folder = tmp_path_factory.mktemp("tail") / name
        write_plan(plan, shared_robot(scene.robot, scene.arm), folder, figures=False)
        out[name] = folder
    return out


@pytest.fixture
def handed(monkeypatch):
    """The number of hand-overs each batched Monte Carlo's tail ran."""
    from jaxpivot.sim import _replay_batch as rb

    seen, run_tail = [], rb.run_tail

    def spy(sa, hand, **kw):
        seen.append(len(hand))
        return run_tail(sa, hand, **kw)

    monkeypatch.setattr(rb, "run_tail", spy)
    return seen


NOMINAL = {"noise": NoiseModel.none(), "n": 1, "release_sigma": 0.0}


@pytest.mark.parametrize(("scene", "n_noisy", "hand_overs"),
                         [("exp1", 4, 2), ("exp2", 0, 0), ("exp3", 4, 2)])  # fmt: skip
def test_the_monte_carlo_with_the_ode_tail_agrees_with_the_per_step_engine(
        plans, handed, scene, n_noisy, hand_overs):  # fmt: skip
    # the nominal plan (no error) and, on exp1 and exp3, 4 draws of the paper's noise of
    # which 2 go on on the hinge alone (on exp1 both creep until the 10 s horizon: not
    # settled): the same draws on the per-step engine land within 0.05 deg
    runs = [NOMINAL] + ([{"noise": NoiseModel.paper(), "n": n_noisy, "seed": 1}]
                        if n_noisy else [])  # fmt: skip
    for kw in runs:
        fast = replay(plans[scene], engine="batch", tail="ode", **kw).monte_carlo
        step = replay(plans[scene], engine="step", **kw).monte_carlo
        # the same draws dropped (fingers past d0: NaN) on both, the others within 0.05 deg
        np.testing.assert_allclose(fast.theta_f, step.theta_f, rtol=0, atol=math.radians(0.05))
        assert fast.settled_rate == step.settled_rate
    assert sum(handed) == hand_overs
    if scene == "exp1":
        assert step.settled_rate == 0.5  # the horizon path fired on both engines


def test_both_tails_land_on_the_same_angles(plans, handed):
    kw = {"noise": NoiseModel.paper(), "n": 4, "seed": 1}
    a, b = (replay(plans["exp1"], tail=t, **kw).monte_carlo for t in ("ode", "mujoco"))
    assert handed == [2, 2]
    assert np.abs(a.theta_f - b.theta_f).max() <= math.radians(1e-3)


def test_the_tail_option_is_checked(plans):
    from jaxpivot.arm.robot import shared_robot
    from jaxpivot.sim import _replay_batch as rb
    from jaxpivot.sim._replay_servo import build_servo_arm

    with pytest.raises(InvalidInputError, match="tail must be one of ode, mujoco"):
        replay(plans["exp1"], n=1, tail="euler")
    sa = build_servo_arm(shared_robot("baxter", "right"), P)
    with pytest.raises(InvalidInputError, match="tail must be one of ode, mujoco"):
        rb.run_batch(sa, [], tail="rk4")


def test_a_finger_error_past_d0_drops_the_object_in_the_monte_carlo_as_in_simulate():
    # fingers opened to d0 or wider no longer touch the object: the hinge would hold it (and
    # at a pose where gravity's equilibrium is theta_d, land it), but it falls out: NaN, a miss
    from jaxpivot.sim.execution import simulate

    plan = default_plan("exp2")
    gap = float(np.min(np.asarray(plan.scene_data.object.params.d0))) - plan.pivots[0].d
    noise = NoiseModel(finger_distance=2.0 * gap)  # about half the draws open past d0
    rep = replay(plan, noise=noise, n=12, seed=3, release_sigma=0.0)
    mc = rep.monte_carlo
    past = plan.pivots[0].d + mc.record["d_error"] >= plan.pivots[0].d + gap
    assert past.any() and (~past).any()  # both kinds drawn
    assert np.isnan(mc.theta_f[past]).all() and np.isfinite(mc.theta_f[~past]).all()
    assert mc.success_rate <= float(np.mean(~past))
    sim = simulate(plan, noise, n=12, seed=3)
    assert np.isnan(sim.theta_f).any()  # simulate drops such draws too
    assert "dropped" in mc.line(plan.scene_data.integration.delta)
