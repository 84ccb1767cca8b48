"""The on-line loop's station pivots as real motions under the braking stop model (issue 28,
part 4): the arm brakes into each station (or re-pivots there), the release solver chooses
with the run's estimate, torques and collisions are checked, the estimator learns from
stop-model trials; and the CLI writes a plan extended by a re-pivot."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from plans import default_plan

from jaxpivot.action.noise import NoiseModel
from jaxpivot.arm.robot import shared_robot
from jaxpivot.errors import InvalidInputError
from jaxpivot.pivot.stop import stop_swing
from jaxpivot.sim.executor import execute_online, mismatched, stations_along
from jaxpivot.sim.online_braking import PATH, REPIVOT, online_context, station_motions


@pytest.fixture(scope="module")
def exp2():
    plan = default_plan("exp2")
    robot = shared_robot(plan.scene_data.robot, plan.scene_data.arm)
    return plan, stations_along(plan, robot)


def test_a_station_pivot_lands_where_the_braking_model_predicts(exp2):
    """The true object is the nominal one and nothing errs: the first station's pivot (the
    arm braking into it along the path) lands exactly where the stop model predicts for the
    chosen release on that motion's forcing table, within delta of theta_d."""
    plan, st = exp2
    sc = plan.scene_data
    P = sc.object.params
    res = execute_online(st, sc.theta0, sc.theta_d, P, P, noise=NoiseModel.none(), n=1,
                         plan=plan, max_pivots=1)  # fmt: skip
    assert res.stop_model == "braking" and res.pivoted[0, 0]
    assert res.motion[0, 0] in (PATH, REPIVOT)
    np.testing.assert_allclose(res.theta[0, 1], res.predicted[0, 0], atol=1e-9)
    assert abs(res.theta[0, 1] - sc.theta_d) <= sc.integration.delta
    # the prediction is the stop model's on the station's motion (the path's braking here)
    ctx = online_context(plan, None, NoiseModel.none())
    m = station_motions(ctx, plan, st[:1])[0]
    assert res.motion[0, 0] == PATH and m.window[0] <= res.t_release[0, 0] <= m.window[1]
    want = float(stop_swing(P, sc.theta0, res.d[0, 0], m.forcing, res.t_release[0, 0]).theta_f)
    assert res.theta[0, 1] == pytest.approx(want, abs=1e-9)
    # the motion is rest to rest, within the joint limits, into the station's pose
    tr = m.trajectory
    assert tr.feasible and not tr.final_velocity_nonzero
    np.testing.assert_allclose(m.path[-1], m.q, atol=0)
    # the paper's instantaneous loop stays available on the same stations
    old = execute_online(st, sc.theta0, sc.theta_d, P, P, noise=NoiseModel.none(), n=1,
                         plan=plan, max_pivots=1, stop_model="instantaneous")  # fmt: skip
    assert old.stop_model == "instantaneous" and np.isnan(old.t_release).all()


def test_where_the_paths_braking_cannot_land_the_run_re_pivots_at_the_station(exp2):
    """A station whose release window is cut to the arm's last millisecond (the object is
    let go once the arm is at rest: gravity alone turns it, away from theta_d = 0 below it)
    cannot land an object read at -5 deg: the run re-pivots at the station instead (grip,
    back-off, return with a release during its braking), and the release is the stop model's
    landing on the return's table, solved with the run's estimate."""
    from jaxpivot.sim.braking_correction import BrakingCorrections
    from jaxpivot.sim.online_braking import station_release

    plan, st = exp2
    sc = plan.scene_data
    P = sc.object.params
    ctx = online_context(plan, None, NoiseModel.none())
    m = station_motions(ctx, plan, st[:1])[0]
    hi = m.window[1]
    cut = dataclasses.replace(m, window=(hi - 1e-3, hi))
    reps = BrakingCorrections(plan, ctx, sc.theta_d, sc.integration.delta, m.q)
    theta = math.radians(-5.0)
    run = P.replace(mu=P.mu * 1.2)  # the run's estimate, not the nominal
    rel = station_release(ctx, cut, reps, theta, run)
    assert rel.kind == REPIVOT
    rp = reps.motion(int(reps.bin_of(np.array([theta]))[0]))
    assert rel.forcing is rp.forcing and rel.trajectory is rp.segments[1].trajectory
    got = float(stop_swing(run, theta, rel.action.d, rp.forcing, rel.action.t_release).theta_f)
    assert got == pytest.approx(rel.action.theta_f, abs=1e-9)
    assert abs(got - sc.theta_d) <= sc.integration.delta
    # the uncut station lands it on the path's own braking
    assert station_release(ctx, m, reps, theta, run).kind == PATH


def test_a_re_pivot_at_the_station_is_taken_where_the_path_cannot_land(exp2):
    """Under the paper's errors the short piece of path into exp2's first station lands the
    object read at 24 deg only with a grip so loose that the +-0.5 mm finger error opens it
    past d0 (a drop): the path's release is refused, naming the widest grip it may use, and
    the re-pivot motion at the station is taken. Without the finger error the path lands."""
    from jaxpivot.sim.braking_correction import BrakingCorrections
    from jaxpivot.sim.online_braking import _checked_release, station_release
    from jaxpivot.task._context import CandidateFailed

    plan, st = exp2
    sc = plan.scene_data
    P = sc.object.params
    ctx = online_context(plan, None, NoiseModel.paper())
    m = station_motions(ctx, plan, st[:1])[0]
    reps = BrakingCorrections(plan, ctx, sc.theta_d, sc.integration.delta, m.q)
    rel = station_release(ctx, m, reps, sc.theta0, P)
    assert rel.kind == REPIVOT and rel.action.feasible
    assert rel.action.d + 0.0005 < P.d0
    with pytest.raises(CandidateFailed, match=r"no release .* 18\.40\] mm lands"):
        _checked_release(ctx, m.trajectory, m.forcing, m.window, sc.theta0, PATH)
    exact = online_context(plan, None, NoiseModel.paper().replace(finger_distance=0.0))
    path = _checked_release(exact, m.trajectory, m.forcing, m.window, sc.theta0, PATH)
    assert path.action.feasible and path.action.d > P.d0 - 0.0005


def test_the_estimate_converges_toward_the_true_friction_over_stations(exp2):
    """A constructed mismatch (mu x 1.5, sigma_k x 0.6), a pivot at every station (accept = 0)
    seen through the camera: the stop-model trials move every run's estimate toward the
    truth, sigma_k most (the swings in a braking gripper are short: mu, the viscous term,
    is barely observable in them)."""
    plan, st = exp2
    sc = plan.scene_data
    P = sc.object.params
    T = mismatched(P, 1.5, 0.6)
    camera = NoiseModel.paper().replace(finger_distance=0.0, speed=0.0, direction=0.0,
                                        release_time=0.0)  # fmt: skip
    res = execute_online(st[:4], sc.theta0, sc.theta_d, P, T, noise=camera, n=2, seed=3,
                         plan=plan, accept=0.0)  # fmt: skip
    assert res.pivoted.all()
    err = np.hypot(res.mu / T.mu - 1, res.sigma_k / T.sigma_k - 1)  # (n, K + 1)
    assert np.all(err[:, -1] < 0.6 * err[:, 0]), err
    sk_err = np.abs(res.sigma_k / T.sigma_k - 1)
    assert np.all(sk_err[:, -1] < 0.35 * sk_err[:, 0]), sk_err
    assert np.all(res.mu[:, 0] == P.mu)  # column 0: the prior
    # without learning the same loop keeps the nominal coefficients
    fixed = execute_online(st[:1], sc.theta0, sc.theta_d, P, T, noise=camera, n=2, seed=3,
                           plan=plan, accept=0.0, learn=False)  # fmt: skip
    assert np.all(fixed.mu == P.mu) and np.all(fixed.sigma_k == P.sigma_k)


def test_a_station_needing_more_torque_than_allowed_is_refused(exp2):
    """One joint's torque limit set below what holding the first station's pose against
    gravity takes: the motion into that station is refused with the timing law's reason, no
    run pivots there (the runs keep their angle) and the refusal is reported."""
    plan, st = exp2
    sc = plan.scene_data
    ctx = online_context(plan, None, NoiseModel.none())
    tau = np.asarray(ctx.timing_options["torque_limits"], float)
    assert np.all(tau <= ctx.robot.effort_limits)  # the planner's limits: within the efforts
    q1 = station_motions(ctx, plan, st[:1])[0].q
    hold = np.abs(ctx.robot.motor_torque(q1, np.zeros_like(q1), np.zeros_like(q1)))
    j = int(np.argmax(hold))
    weak = tau.copy()
    weak[j] = 0.8 * hold[j]
    weak_ctx = dataclasses.replace(ctx, timing_options={**ctx.timing_options,
                                                        "torque_limits": weak})
    (m,) = station_motions(weak_ctx, plan, st[:1])
    assert not m.ok and "timing law infeasible" in m.reason, m.reason
    P = sc.object.params
    res = execute_online(st[:1], sc.theta0, sc.theta_d, P, P, noise=NoiseModel.none(), n=2,
                         plan=plan, ctx=weak_ctx)  # fmt: skip
    assert not res.pivoted.any() and res.infeasible.all()
    np.testing.assert_array_equal(res.theta[:, -1], res.theta[:, 0])
    assert res.refused[0][0].startswith("station 1: the motion into the station: timing law")
    # the planner's own limits plan the same station
    assert station_motions(ctx, plan, st[:1])[0].ok


def test_bad_choices_are_refused(exp2):
    plan, st = exp2
    sc = plan.scene_data
    P = sc.object.params
    with pytest.raises(InvalidInputError, match="stop_model must be"):
        execute_online(st, sc.theta0, sc.theta_d, P, P, plan=plan, stop_model="eq6")
    with pytest.raises(InvalidInputError, match="needs the braking plan"):
        execute_online(st, sc.theta0, sc.theta_d, P, P, stop_model="braking")
    with pytest.raises(InvalidInputError, match="not the plan's scene's"):
        execute_online(st, sc.theta0, sc.theta_d + 0.1, P, P, plan=plan)
    ctx = online_context(plan, None, NoiseModel.none())
    with pytest.raises(InvalidInputError, match="increasing indices"):
        station_motions(ctx, plan, st[::-1])


def test_the_cli_writes_a_plan_extended_by_a_repivot(tmp_path, capsys):
    """``jaxpivot plan exp2 --repivot-from-deg 6``: the plan's files hold the re-pivot's
    segments (a grip first; the return with its release; at a turned pose the turns around
    them) and its pivot; the folder reads back as a replay's input."""
    from jaxpivot.cli.app import main
    from jaxpivot.sim._replay_input import read_plan

    out = tmp_path / "p"
    assert main(["plan", "exp2", "--out", str(out), "--no-html", "--no-figures",
                 "--repivot-from-deg", "6"]) == 0  # fmt: skip
    text = capsys.readouterr().out
    assert "pivot 1: theta 6.00 ->" in text
    doc = json.loads((out / "plan.json").read_text())
    assert len(doc["pivots"]) == 2
    k, n0 = doc["pivots"][1]["segment"], doc["pivots"][0]["segment"] + 1
    events = [[e["what"] for e in json.loads((out / f"trajectory_{j}.json").read_text())
               ["gripper_events"]] for j in range(n0, len(list(out.glob("trajectory_*.json"))))]
    # a grip, then the return's release; a re-pivot at a turned pose grips again to turn back
    assert events[0] == ["grip"] and events[k - n0] == ["release"]
    assert [w for ev in events for w in ev] in (["grip", "release"], ["grip", "release", "grip"])
    back = read_plan(out)
    assert len(back.pivots) == 2 and back.pivots[1].stop_model == "braking"
    assert back.pivots[1].theta0 == pytest.approx(math.radians(6.0))
    # and the MuJoCo replay runs it, the re-pivot as the plan's second pivot
    assert main(["replay", str(out), "--out", str(tmp_path / "r")]) == 0
    rep = json.loads((tmp_path / "r" / "replay.json").read_text())
    assert len(rep["pivots"]) == 2
    assert abs(rep["pivots"][1]["theta_f"] - doc["pivots"][1]["theta_f"]) < math.radians(0.5)
    capsys.readouterr()
    # bad readings and stop models: one line, exit 2, before any planning
    for extra in (["--repivot-from-deg", "nan"], ["--repivot-from-deg", "400"],
                  ["--repivot-from-deg", "6", "--stop-model", "paper"]):  # fmt: skip
        assert main(["plan", "exp2", "--out", str(tmp_path / "q"), *extra]) == 2
        assert "--repivot-from-deg" in capsys.readouterr().err
