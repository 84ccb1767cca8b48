"""NoiseModel and executed_omega (the progress helper's tests are in test_progress.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jaxpivot.action.noise import NoiseModel, executed_omega
from jaxpivot.errors import InvalidInputError


def test_paper_values_exactly():
    m = NoiseModel.paper()
    assert m.finger_distance == 0.0005
    assert m.theta0 == math.radians(1.0)
    assert m.speed == 0.05
    assert m.direction == math.radians(3.0)
    assert m.theta_f == math.radians(1.0)
    assert m.friction == 0.0
    assert NoiseModel.none().is_zero and not m.is_zero


@pytest.mark.parametrize("field", ["finger_distance", "theta0", "speed", "direction", "theta_f",
                                   "friction"])
@pytest.mark.parametrize("bad", [-1e-3, math.nan, math.inf, "x"])
def test_validation(field, bad):
    with pytest.raises(InvalidInputError, match=field):
        NoiseModel(**{field: bad})
    with pytest.raises(InvalidInputError):
        NoiseModel.paper().replace(**{field: bad})


def test_sample_shapes_and_statistics():
    m = NoiseModel.paper().replace(friction=0.1)
    e = m.sample(20000, np.random.default_rng(1))
    assert e.d.shape == e.theta0.shape == e.mu_factor.shape == (20000,)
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
