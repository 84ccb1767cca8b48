"""NoiseModel and executed_omega (the progress helper's tests are in test_progress.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jaxpivot.action.noise import NoiseModel, executed_omega, noise_scales
from jaxpivot.errors import InvalidInputError

FIELDS = ["finger_distance", "theta0", "speed", "direction", "theta_f", "friction",
          "release_time", "camera_bias"]  # fmt: skip


def test_paper_values_exactly():
    m = NoiseModel.paper()
    assert m.finger_distance == 0.0005
    assert m.camera_bias == math.radians(1.0)  # the calibration bias of a run
    assert m.theta0 == m.theta_f == math.radians(0.5)  # each image's own noise, smaller
    assert m.speed == 0.05
    assert m.direction == math.radians(3.0)
    assert m.friction == 0.0
    assert m.release_time == 0.005
    assert m.reading_std == pytest.approx(math.radians(math.sqrt(1.25)))
    assert m.final_reading_std == pytest.approx(m.reading_std)
    assert NoiseModel.none().is_zero and not m.is_zero
    assert not NoiseModel(camera_bias=0.01).is_zero


@pytest.mark.parametrize("field", FIELDS)
@pytest.mark.parametrize("bad", [-1e-3, math.nan, math.inf, "x"])
def test_validation(field, bad):
    with pytest.raises(InvalidInputError, match=field):
        NoiseModel(**{field: bad})
    with pytest.raises(InvalidInputError):
        NoiseModel.paper().replace(**{field: bad})


def test_sample_shapes_and_statistics():
    m = NoiseModel.paper().replace(friction=0.1)
    e = m.sample(20000, np.random.default_rng(1))
    assert e.d.shape == e.theta0.shape == e.mu_factor.shape == e.bias.shape == (20000,)
    assert np.abs(e.d).max() <= 0.0005
    assert abs(np.std(e.d) - 0.0005 / math.sqrt(3)) < 1e-5  # uniform in +-a
    assert abs(np.std(e.speed) - 0.05) < 2e-3
    assert abs(np.std(e.direction) - math.radians(3)) < 2e-3
    assert abs(np.std(e.mu_factor) - 0.1) < 5e-3
    # common random numbers: another spread, same underlying draws
    e2 = NoiseModel.paper().replace(speed=0.1).sample(20000, np.random.default_rng(1))
    np.testing.assert_allclose(e2.speed, 2 * e.speed)
    np.testing.assert_array_equal(e2.d, e.d)
    with pytest.raises(InvalidInputError):
        m.sample(0, np.random.default_rng(0))


def test_camera_bias_is_shared_by_a_runs_readings():
    m, n = NoiseModel.paper(), 40000
    one_deg, half = math.radians(1.0), math.radians(0.5)
    e = m.sample(n, np.random.default_rng(4))
    tol = 4 / math.sqrt(2 * n)  # relative standard error of a standard deviation, 4 sigma
    assert np.std(e.bias) == pytest.approx(one_deg, rel=tol)
    assert np.std(e.theta0 - e.bias) == pytest.approx(half, rel=tol)  # the image noise
    assert np.std(e.theta0) == pytest.approx(m.reading_std, rel=tol)  # a reading's whole error
    # two readings of one run differ only by their image noises: the bias cancels
    assert np.std(e.theta_f - e.theta0) == pytest.approx(math.sqrt(2) * half, rel=tol)
    # ... so they are correlated by var(b) / (var(b) + var(n)) = 0.8
    assert np.corrcoef(e.theta0, e.theta_f)[0, 1] == pytest.approx(0.8, abs=0.01)
    # a later stage of the same runs keeps their bias; every other draw is what it would be
    later = m.sample(n, np.random.default_rng(5), bias=e.bias)
    fresh = m.sample(n, np.random.default_rng(5))
    np.testing.assert_array_equal(later.bias, e.bias)
    np.testing.assert_allclose(later.theta_f - later.bias, fresh.theta_f - fresh.bias, atol=1e-15)
    np.testing.assert_array_equal(later.speed, fresh.speed)
    assert not np.allclose(fresh.bias, e.bias)
    # without a bias the readings are independent
    e0 = m.replace(camera_bias=0.0).sample(n, np.random.default_rng(4))
    assert np.all(e0.bias == 0.0) and abs(np.corrcoef(e0.theta0, e0.theta_f)[0, 1]) < 0.02


def test_success_bound_and_robust_scales():
    from scipy.stats import norm

    two = NoiseModel(theta0=math.radians(2.0))
    p_two = 2 * norm.cdf(0.05 / math.radians(2.0)) - 1  # P(|z| <= 2.86 / 2) = 0.848
    assert two.success_bound() == pytest.approx(p_two, abs=1e-12) and 0.84 < p_two < 0.85
    assert NoiseModel(camera_bias=math.radians(2.0)).success_bound() == pytest.approx(p_two)
    p_paper = 2 * norm.cdf(0.05 / math.radians(math.sqrt(1.25))) - 1
    assert NoiseModel.paper().success_bound() == pytest.approx(p_paper, abs=1e-12)
    assert two.success_bound(0.1) > p_two
    assert NoiseModel.none().success_bound() == 1.0
    with pytest.raises(InvalidInputError, match="delta"):
        two.success_bound(0.0)
    # the robust solvers see the reading's whole error on theta0
    assert noise_scales(NoiseModel.paper()) == (0.0005, 0.05, NoiseModel.paper().reading_std)


def test_executed_omega():
    # no error: exactly the command
    assert executed_omega(3.0, 0.4, 0.0, 0.0) == 3.0
    # along r_perp a direction error is second order; at phi=60 deg it is first order
    assert executed_omega(2.0, 0.0, 0.0, 0.05) == pytest.approx(2.0 * math.cos(0.05))
    phi = math.radians(60)
    want = 2.0 * 1.05 * math.cos(phi + 0.05 - 0.01) / math.cos(phi)
    assert executed_omega(2.0, phi, 0.05, 0.05, 0.01) == pytest.approx(want)
    out = executed_omega(np.ones(4), math.pi, np.zeros(4), np.zeros(4))
    assert out.shape == (4,)
    with pytest.raises(InvalidInputError):
        executed_omega(1.0, math.pi / 2, 0.0, 0.0)
