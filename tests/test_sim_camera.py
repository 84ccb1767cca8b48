"""The camera model in ``simulate``: success on the true angle, the perceived rate beside it, and
the bound a camera error on theta0 sets (issue 18 B)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jaxpivot.action.noise import NoiseModel
from jaxpivot.pivot.dynamics import swing
from jaxpivot.pivot.params import ObjectParams
from jaxpivot.sim.execution import simulate
from jaxpivot.task.records import PivotEvent, Plan

P = ObjectParams.paper()
D, OMEGA0, THETA0 = 0.0179, 12.0, 0.0
N = 4000
TWO_DEG = math.radians(2.0)


def flat_plan() -> Plan:
    """A pivot in a horizontal rotation plane (g_p = 0): the swing turns the object by the same
    amount wherever it starts, so the landing inherits theta0's error one for one. theta_d is
    the nominal rest angle: the plan is exact."""
    theta_f = float(swing(P, THETA0, OMEGA0, D, 0.0, 0.0).theta_f)
    piv = PivotEvent(
        theta0=THETA0, theta_d=theta_f, d=D, omega0=OMEGA0, g_p=0.0, alpha=0.0, theta_f=theta_f,
        v_star=np.zeros(3), cos_phi=1.0, phi=0.0, q_stop=np.zeros(7), position=np.zeros(3),
        t_stop=1.0, segment=0, r_perp=np.zeros(3), gripper_end_speed=0.5,
    )  # fmt: skip
    return Plan("flat", "direct", (), (piv,), (), (), {}, ())


@pytest.fixture(scope="module")
def plan():
    p = flat_plan()
    assert p.pivot.theta_f - THETA0 > 0.3  # a real swing (rad)
    return p


def binomial_tol(p, n=N):
    return 4.0 * math.sqrt(p * (1 - p) / n)


def test_landing_inherits_the_initial_reading_error(plan):
    noise = NoiseModel(theta0=TWO_DEG)
    res = simulate(plan, noise, n=N, seed=1)
    # one for one, up to r_perp turning with the object (omega0 times cos(e), second order)
    e = res.record["theta0_error"]
    assert np.all(np.abs(res.errors + e) <= 0.1 * np.abs(e) + 1e-6)
    assert np.corrcoef(res.errors, -e)[0, 1] > 0.999
    bound = noise.success_bound(res.delta)  # P(|z| <= 2.86 / 2) = 0.848
    assert res.success_rate == pytest.approx(bound, abs=binomial_tol(bound))
    # more errors, independent of theta0's, only lower it: no action beats the bound
    worse = simulate(plan, noise.replace(speed=0.05, finger_distance=0.0002), n=N, seed=1)
    assert worse.success_rate < bound - binomial_tol(bound)


def test_a_bias_cancels_in_the_perceived_rate_not_in_the_true_one(plan):
    noise = NoiseModel(camera_bias=TWO_DEG)
    res = simulate(plan, noise, n=N, seed=2)
    b = res.record["camera_bias"]
    assert np.std(b) == pytest.approx(TWO_DEG, rel=0.05)
    np.testing.assert_array_equal(res.record["theta0_error"], b)  # the bias is the whole error
    assert np.all(np.abs(res.errors + b) <= 0.1 * np.abs(b) + 1e-6)  # lands off by -b ...
    seen = res.record["theta_f_perceived"] - plan.pivot.theta_d  # ... which the camera, off
    assert np.all(np.abs(seen) <= 0.1 * np.abs(b) + 1e-6)  # by +b, cannot see
    assert res.perceived_success_rate == 1.0
    bound = noise.success_bound(res.delta)
    assert res.success_rate == pytest.approx(bound, abs=binomial_tol(bound))
    # success is judged on the true angle
    assert res.success_rate == np.mean(np.abs(res.theta_f - plan.pivot.theta_d) <= res.delta)
    s = res.summary()
    assert s["perceived_success_rate"] == 1.0 and s["noise"]["camera_bias"] == TWO_DEG


def test_image_noise_does_not_cancel(plan):
    # independent per-image noise: the final reading's own error spoils the perceived rate too
    res = simulate(plan, NoiseModel(theta0=TWO_DEG, theta_f=TWO_DEG), n=N, seed=3)
    seen = res.record["theta_f_perceived"] - plan.pivot.theta_d
    assert np.std(seen) == pytest.approx(math.sqrt(2) * TWO_DEG, rel=0.05)
    assert res.perceived_success_rate < res.success_rate - 0.05


def test_corrections_cannot_remove_the_bias(plan):
    # a re-pivot aims the *perceived* angle at theta_d: the true one stays off by -b
    noise = NoiseModel(camera_bias=TWO_DEG, theta_f=math.radians(0.3), speed=0.03)
    full = simulate(plan, noise, n=1000, seed=4, corrective=True, repivot_threshold=0.0)
    assert full.repivot_rate > 0.5
    bound = NoiseModel(camera_bias=TWO_DEG).success_bound(full.delta)
    assert full.success_rate <= bound + binomial_tol(bound, 1000)
    assert full.perceived_success_rate > full.success_rate + 0.05
