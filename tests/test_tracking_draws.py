"""The tracking-error source drawn through the servo (issue 30): ``simulate`` swings each
sample on the servo's predicted execution at its gain factor, the arm late by its latency
draw; the MuJoCo Monte Carlo runs each sample's perturbed controller. One plan made here for
a robot file whose baxter runs a 3000/100 servo without feed-forward (module fixture)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from servo_robot import servo_plan

from jaxpivot.action.noise import NoiseModel
from jaxpivot.sim import tracking_draws as td
from jaxpivot.sim.execution import simulate


@pytest.fixture(scope="module")
def servo_case(tmp_path_factory):
    """(plan, robot) for exp1 under a robot file whose controller is the 3000/100 servo."""
    return servo_plan(tmp_path_factory, "exp1")


def test_the_servo_plan_aims_at_theta_d(servo_case):
    # issue 30: the plan made for the servo predicts a rest within 1 deg of theta_d (its
    # replay under that servo lands within 0.5 deg of the prediction: test_replay_controllers)
    plan, _ = servo_case
    p = plan.pivots[0]
    assert p.stop is not None
    assert abs(p.theta_f - p.theta_d) < math.radians(1.0)


def _sim(case, noise, n, seed=0):
    """``simulate`` of the case's plan on its robot and object."""
    plan, robot = case
    return simulate(plan, noise, n=n, seed=seed, robot=robot, params=plan.scene_data.object.params)


def _direct(plan, robot, gain: float, t_shift: float = 0.0):
    """The nominal swing on the executed motion under the servo at ``gain``, the release
    ``t_shift`` s earlier against the arm (rad)."""
    from jaxpivot.arm.controller import perturbed
    from jaxpivot.pivot.stop import stop_swing
    from jaxpivot.task.braking import EXECUTED_TAIL, forcing_table
    from jaxpivot.timing.tracking import executed_trajectory, predict_execution

    p = plan.pivots[0]
    traj = plan.segments[p.segment].trajectory
    ex = predict_execution(robot, traj, perturbed(robot.spec.controller, gain),
                           t_end=traj.duration + EXECUTED_TAIL)  # fmt: skip
    f = forcing_table(robot, executed_trajectory(ex, traj), p.stop.forcing.t0, bucket=False)
    params = plan.scene_data.object.params
    return float(stop_swing(params, p.theta0, p.d, f, p.stop.t_release - t_shift).theta_f)


def test_a_gain_error_moves_each_landing_as_the_servo_predicts(servo_case):
    plan, robot = servo_case
    none = _sim(servo_case, NoiseModel.none(), n=8, seed=1)
    res = _sim(servo_case, NoiseModel(tracking_gain=0.2), n=64, seed=1)
    gain = res.record["gain_factor"]
    np.testing.assert_allclose(gain, NoiseModel(tracking_gain=0.2).sample(
        64, np.random.default_rng(1)).gain_factor)  # the draws, in simulate's record
    assert np.ptp(none.theta_f) < 1e-9
    assert np.std(res.theta_f) > math.radians(0.05)   # the gains draw a spread of landings
    # the direction: a softer servo lands on the side the softer servo's prediction says,
    # further the softer it is (exp1: short of the nominal landing)
    soft = _direct(plan, robot, 0.7) - none.theta_f[0]
    assert abs(soft) > math.radians(0.1)
    assert np.all(np.sign(res.theta_f[gain < 0.9] - none.theta_f[0]) == np.sign(soft))
    assert np.all(np.sign(res.theta_f[gain > 1.1] - none.theta_f[0]) == -np.sign(soft))
    ranks = np.argsort(np.argsort(gain)), np.argsort(np.argsort(res.theta_f))
    assert np.corrcoef(*ranks)[0, 1] * np.sign(soft) < -0.95
    # one sample against its own prediction at its exact factor (the nodes' interpolation)
    i = int(np.argmin(gain))
    assert res.theta_f[i] == pytest.approx(_direct(plan, robot, float(gain[i])),
                                           abs=math.radians(0.02))  # fmt: skip


def test_a_latency_draw_is_the_release_that_much_earlier_against_the_arm(servo_case):
    # a robot file servo with 300 ms of latency and a large jitter: a shorter latency than the
    # file's (the arm early) is a release later against the arm, past exp1's cruise (the
    # braking starts 0.1 s after the release) into the braking; a longer one (the arm late) a
    # release earlier, within the cruise, where the held object does not move until the
    # braking: the landing is unchanged
    import copy
    import dataclasses

    from jaxpivot.pivot.stop import stop_swing

    plan, robot = servo_case
    late_file = copy.copy(robot)
    late_file.spec = dataclasses.replace(
        robot.spec, controller=dataclasses.replace(robot.spec.controller, latency=0.3))
    noise = NoiseModel(latency_jitter=0.15)
    case = (plan, late_file)
    res = _sim(case, noise, n=8, seed=2)
    s = td.delays(0.3, res.record["latency_error"])
    assert np.any(s < 0.0) and np.any(s > 0.0)
    p = plan.pivots[0]
    want = stop_swing(plan.scene_data.object.params, p.theta0, p.d, p.stop.forcing,
                      np.maximum(p.stop.t_release - s, p.stop.forcing.t0)).theta_f
    np.testing.assert_allclose(res.theta_f, np.asarray(want), atol=1e-9)
    base = _sim(case, NoiseModel.none(), n=1).theta_f[0]
    np.testing.assert_allclose(res.theta_f[s > 0.0], base, atol=1e-6)
    assert np.count_nonzero(s < -0.12) >= 1
    assert np.min(np.abs(res.theta_f[s < -0.12] - base)) > math.radians(0.2)


def test_without_tracking_errors_simulate_is_unchanged(servo_case):
    plan, robot = servo_case
    paper = _sim(servo_case, NoiseModel.paper(), n=200, seed=4)
    zero = _sim(servo_case, NoiseModel.paper().replace(tracking_gain=0.0, latency_jitter=0.0),
                n=200, seed=4)  # fmt: skip
    np.testing.assert_array_equal(paper.theta_f, zero.theta_f)          # the same run
    # and continuous at zero: a vanishing source takes the tracked path to the same landings
    # (the node at gain 1 is the plan's own table)
    tiny = _sim(servo_case, NoiseModel.paper().replace(tracking_gain=1e-9, latency_jitter=1e-12),
                n=200, seed=4)  # fmt: skip
    np.testing.assert_allclose(tiny.theta_f, paper.theta_f, atol=1e-7)
    assert tiny.success_rate == paper.success_rate


def test_gain_nodes_and_weights():
    nodes = td.gain_nodes(np.array([0.8, 1.05, 1.5]), spread=0.1)
    np.testing.assert_allclose(nodes[[0, -1]], [0.7, 1.5])
    assert nodes.size == td.GAIN_NODES
    assert td.gain_nodes(np.ones(4)).size == 1
    i0, i1, w = td.node_weights(nodes, np.array([0.7, 1.0, 1.5, 2.0]))
    x = (1 - w) * nodes[i0] + w * nodes[i1]
    np.testing.assert_allclose(x, [0.7, 1.0, 1.5, 1.5])            # clipped into the span
    vals = np.stack([np.full(4, f) for f in nodes])               # a value linear in g
    np.testing.assert_allclose(td.interpolate(vals, (i0, i1, w)), x)
    np.testing.assert_allclose(td.delays(0.002, np.array([-0.005, 0.001])), [-0.002, 0.001])


mujoco = pytest.importorskip("mujoco")  # the replay's half: installed by `make test`


def test_the_monte_carlo_runs_each_samples_perturbed_servo(servo_case):
    # the same draws as simulate (same seed): each replayed sample lands within 0.1 deg of
    # simulate's on the same gain factor, and the gains spread the landings in MuJoCo too
    from jaxpivot.errors import InvalidInputError
    from jaxpivot.sim.mujoco_replay import replay

    plan, robot = servo_case
    noise = NoiseModel(tracking_gain=0.3)
    with pytest.raises(InvalidInputError, match="the batch engine runs one set of controller"):
        replay(plan, robot=robot, noise=noise, n=2, engine="batch")
    rep = replay(plan, robot=robot, noise=noise, n=3, seed=0)
    mc = rep.monte_carlo
    assert mc.engine == "step"
    np.testing.assert_allclose(mc.record["gain_factor"],
                               noise.sample(3, np.random.default_rng(0)).gain_factor)
    sim = _sim(servo_case, noise, n=3, seed=0)
    offset = rep.pivots[0].theta_f - plan.pivots[0].theta_f      # the replay's own bias
    np.testing.assert_allclose(mc.theta_f - offset, sim.theta_f, atol=math.radians(0.1))
    assert np.ptp(mc.theta_f) > math.radians(0.1)
