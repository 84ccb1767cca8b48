"""The timing family around a release (jaxpivot.timing.release_family) and its use by the
braking pivot: each member runs from rest to rest within every limit and cruises at its cap;
the planner keeps the member whose release is likeliest to land."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sweep_path import sampled_motion, shoulder_elbow_sweep

from jaxpivot.action.noise import NoiseModel
from jaxpivot.arm.robot import shared_robot
from jaxpivot.errors import TimingInputError
from jaxpivot.sim.execution import simulate
from jaxpivot.task.algorithm1 import plan_task
from jaxpivot.task.scene import load_scene
from jaxpivot.timing.release_family import (
    PLATEAU,
    check_shares,
    peak_speed,
    release_window,
    timing_family,
)

SHARES = (1.0, 0.9, 0.7)


@pytest.fixture(scope="module")
def robot():
    scene = load_scene("exp2")
    return shared_robot(scene.robot, scene.arm)


@pytest.fixture(scope="module")
def family(robot):
    """A 0.9 rad sweep of the shoulder and elbow from the neutral pose, three members."""
    path, tau = shoulder_elbow_sweep(robot)
    return timing_family(robot, path, SHARES, n_grid=200, torque_limits=tau), tau


def test_members_run_rest_to_rest_within_every_limit_and_cruise_at_their_cap(robot, family):
    members, tau = family
    assert [m.share for m in members] == list(SHARES)
    assert math.isinf(members[0].speed_cap)
    v_peak = float(peak_speed(robot, members[0].trajectory)[1].max())
    durations = []
    for m in members:
        tr = m.trajectory
        assert tr.feasible, tr.message
        _, q, qd, qdd, motor = sampled_motion(robot, tr)
        assert np.allclose(qd[0], 0.0, atol=1e-9) and np.allclose(qd[-1], 0.0, atol=1e-9)
        assert np.all(np.abs(qd) <= robot.velocity_limits * 1.01)
        assert np.all(np.abs(qdd) <= robot.acceleration_limits * 1.01)
        assert np.all(np.abs(motor) <= tau * 1.01)
        _, speed = peak_speed(robot, tr)
        if m.share < 1.0:
            assert m.speed_cap == pytest.approx(m.share * v_peak, rel=1e-9)
            assert speed.max() <= m.speed_cap * 1.01  # never faster than the cap ...
            cruise = np.mean(speed >= 0.98 * m.speed_cap)  # ... and at it for a while
            assert cruise > 0.2
        durations.append(tr.duration)
    assert durations == sorted(durations)  # a slower cruise takes longer


def test_the_release_window_opens_before_the_end_of_the_cruise(robot, family):
    members, _ = family
    lead = 0.1
    for m in members:
        tr = m.trajectory
        lo, hi, t_peak = release_window(robot, tr, 0.02, lead)
        assert hi == pytest.approx(tr.duration) and lo == pytest.approx(max(t_peak - lead, 0.02))
        t, speed = peak_speed(robot, tr, point=robot.pivot_point)
        top = speed.max()
        at = np.interp(t_peak, t, speed)
        assert at >= PLATEAU * top - 1e-9  # the last instant still at the peak speed
        assert np.all(speed[t > t_peak + 0.006] < PLATEAU * top)  # braking from then on
    with pytest.raises(TimingInputError, match="shorter than the finger delay"):
        release_window(robot, members[0].trajectory, 10.0, lead)


def test_bad_shares_are_refused():
    assert check_shares((0.8, 0.9, 0.8)) == (1.0, 0.9, 0.8)
    for bad in ((), (0.0,), (1.2,), ("fast",), (math.nan,)):
        with pytest.raises(TimingInputError, match=r"in \(0, 1\]"):
            check_shares(bad)


@pytest.mark.slow
def test_the_planner_keeps_the_likeliest_member_and_it_beats_the_optimum_alone():
    """exp2: the release on a cruise at 0.9 of the time optimum's peak speed lands far more
    often than any release during the optimum's braking (55 % before the family), on
    independent draws; the plan aims at theta_d and records the family's (screened)
    estimates."""
    delta = math.radians(2.86)
    wide = plan_task("exp2")
    alone = plan_task("exp2", action_options={"speed_shares": (1.0,)})
    info = wide.pivot.action.info
    shares, probs = zip(*info["family"], strict=True)
    assert shares[0] == 1.0 and len(shares) == 3
    assert info["speed_share"] == shares[int(np.argmax(probs))]
    # the family is ranked by a cheap screen; the chosen member is solved again in full
    assert wide.pivot.action.success_probability >= alone.pivot.action.success_probability + 0.15
    assert abs(wide.pivot.theta_f - wide.pivot.theta_d) <= delta / 4
    assert alone.pivot.action.info["family"] == ((1.0, alone.pivot.action.success_probability),)
    noise = NoiseModel.paper()
    rate_wide = simulate(wide, noise=noise, n=600, seed=5).success_rate
    rate_alone = simulate(alone, noise=noise, n=600, seed=5).success_rate
    assert rate_wide >= rate_alone + 0.15
    assert rate_wide >= 0.83
