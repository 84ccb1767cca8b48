"""NoiseModel's tracking-error source (issue 30): the controller's gain error and latency
jitter, off by default and then drawing exactly what the model drew before they existed."""

from __future__ import annotations

import numpy as np
import pytest

from jaxpivot.action.noise import NoiseModel
from jaxpivot.errors import InvalidInputError


def _old_draws(rng: np.random.Generator, n: int) -> None:
    """The draws NoiseModel.sample made before the tracking errors: uniform, 5 normals,
    the sigma_k, release and bias normals (in that order)."""
    rng.uniform(-1.0, 1.0, n)
    rng.standard_normal((5, n))
    for _ in range(3):
        rng.standard_normal(n)


def test_without_tracking_errors_the_stream_is_the_old_one():
    n = 50
    rng, ref = np.random.default_rng(11), np.random.default_rng(11)
    s = NoiseModel.paper().sample(n, rng)
    _old_draws(ref, n)
    assert rng.standard_normal() == ref.standard_normal()    # the caller's next draw unchanged
    np.testing.assert_array_equal(s.gain_factor, np.ones(n))
    np.testing.assert_array_equal(s.latency, np.zeros(n))
    assert NoiseModel().tracking_gain == 0.0 and NoiseModel().latency_jitter == 0.0
    assert NoiseModel.paper().to_dict()["tracking_gain"] == 0.0


def test_tracking_errors_are_drawn_after_the_others():
    n = 20000
    base = NoiseModel.paper()
    noisy = base.replace(tracking_gain=0.2, latency_jitter=0.004)
    assert not NoiseModel(latency_jitter=0.001).is_zero
    a = base.sample(n, np.random.default_rng(5))
    b = noisy.sample(n, np.random.default_rng(5))
    for field in ("d", "theta0", "speed", "direction", "theta_f", "release_time", "bias"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert np.std(b.gain_factor) == pytest.approx(0.2, rel=0.05)
    assert np.mean(b.gain_factor) == pytest.approx(1.0, abs=0.01)
    assert np.min(b.gain_factor) >= 0.1                          # clipped: gains stay positive
    assert np.std(b.latency) == pytest.approx(0.004, rel=0.05)
    assert abs(np.corrcoef(b.gain_factor, b.latency)[0, 1]) < 0.03


@pytest.mark.parametrize("field", ["tracking_gain", "latency_jitter"])
def test_bad_tracking_spreads_are_refused(field):
    with pytest.raises(InvalidInputError, match=f"NoiseModel.{field} .*must be finite and >= 0"):
        NoiseModel(**{field: -0.1})


def test_a_draw_perturbs_the_controller_and_the_execution_follows():
    from jaxpivot.arm.controller import ComputedTorque, FirstOrderLag, Servo, perturbed
    from jaxpivot.arm.robot import load_robot
    from jaxpivot.timing.law import time_path
    from jaxpivot.timing.tracking import predict_execution

    servo = Servo(np.full(7, 800.0), np.full(7, 40.0), latency=0.002)
    s = NoiseModel(tracking_gain=0.2, latency_jitter=0.004).sample(3, np.random.default_rng(2))
    for g, lat in zip(s.gain_factor, s.latency, strict=True):
        p = perturbed(servo, g, lat)
        assert isinstance(p, Servo) and p.feed_forward is False and p.gravity_compensation
        np.testing.assert_allclose(p.kp, 800.0 * g)
        np.testing.assert_allclose(p.kd, 40.0 * g)
        assert p.latency == pytest.approx(max(0.002 + lat, 0.0))
    lag = perturbed(FirstOrderLag(np.full(7, 0.02)), 2.0, -0.5)     # twice the bandwidth
    np.testing.assert_allclose(lag.time_constant, 0.01)
    assert lag.latency == 0.0                                       # never negative
    ct = perturbed(ComputedTorque(np.full(7, 1e4), np.full(7, 200.0)), 0.5)
    np.testing.assert_allclose(ct.kp, 5e3)
    with pytest.raises(InvalidInputError, match="gain_factor must be finite and > 0"):
        perturbed(servo, 0.0)
    # a softer servo than the robot file says lags more: what the planner's robustness sees
    robot = load_robot("baxter")
    a = robot.neutral
    path = np.linspace(a, a + np.array([0.5, 0.4, 0.3, -0.5, 0.3, 0.4, 0.5]), 4)
    traj = time_path(robot, path, 0.0, torque_limits="urdf")
    nominal = predict_execution(robot, traj, servo, t_end=traj.duration)
    soft = predict_execution(robot, traj, perturbed(servo, 0.7), t_end=traj.duration)
    assert soft.max_error > 1.2 * nominal.max_error > 1e-3


def test_the_tracking_preset_is_the_papers_plus_the_controller_errors():
    t, p = NoiseModel.paper_tracking().to_dict(), NoiseModel.paper().to_dict()
    assert t.pop("tracking_gain") == pytest.approx(0.1)
    assert t.pop("latency_jitter") == pytest.approx(0.003)
    assert t == {k: v for k, v in p.items() if k not in ("tracking_gain", "latency_jitter")}
    assert p["tracking_gain"] == 0.0 and p["latency_jitter"] == 0.0     # paper() unchanged
    from jaxpivot.cli.replay import NOISE_MODELS

    assert "paper-tracking" in NOISE_MODELS
