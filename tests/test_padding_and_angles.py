"""The one batch-padding rule (jaxpivot.pivot.batching) and the one wrap_angle (jaxpivot.angles),
and that every former copy now uses them."""

import inspect
import math

import numpy as np
import pytest

from jaxpivot.angles import wrap_angle
from jaxpivot.errors import InvalidInputError
from jaxpivot.pivot.batching import pad_lanes, padded_length


@pytest.mark.parametrize(
    "n, kw, want",
    [
        (1, dict(minimum=8, power_of_two=True), 8),
        (8, dict(minimum=8, power_of_two=True), 8),
        (9, dict(minimum=8, power_of_two=True), 16),
        (1000, dict(minimum=64, power_of_two=True), 1024),
        (3, dict(minimum=64, power_of_two=True), 64),
        (5, dict(multiple=5), 5),
        (6, dict(multiple=5), 10),
        (257, dict(multiple=256), 512),
        (7, {}, 7),
        (0, dict(minimum=64, power_of_two=True), 0),
        (3, dict(minimum=5, power_of_two=True, multiple=3), 9),  # 5 -> 8 -> 9
    ],
)
def test_padded_length(n, kw, want):
    assert padded_length(n, **kw) == want


def test_padded_length_is_the_least_bucket():
    for n in range(1, 300):
        L = padded_length(n, minimum=8, power_of_two=True)
        assert L >= max(n, 8) and L & (L - 1) == 0 and (L == 8 or L // 2 < n)
        M = padded_length(n, multiple=7)
        assert M % 7 == 0 and n <= M < n + 7


def test_padding_errors_and_lanes():
    for kw in (dict(n=-1), dict(n=3, minimum=0), dict(n=3, multiple=0)):
        with pytest.raises(InvalidInputError):
            padded_length(**kw)
    x = np.arange(6.0).reshape(3, 2)
    y = pad_lanes(x, 5)
    np.testing.assert_array_equal(y, [[0, 1], [2, 3], [4, 5], [4, 5], [4, 5]])
    assert pad_lanes(x, 3) is x
    with pytest.raises(InvalidInputError, match="down"):
        pad_lanes(x, 2)


def test_wrap_angle():
    assert wrap_angle(-math.pi) == math.pi and wrap_angle(math.pi) == math.pi
    for a in np.linspace(-20.0, 20.0, 401):
        w = wrap_angle(a)
        assert -math.pi < w <= math.pi
        assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-12)
        assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-12)


def test_one_definition_each():
    """The former copies import the shared functions instead of defining their own."""
    from jaxpivot.action import solve
    from jaxpivot.arm import transmission
    from jaxpivot.fit import _lm
    from jaxpivot.sim import correction
    from jaxpivot.sweeps import _lanes as _sweep_lanes  # the sweep's lanes (padding) since issue 19

    assert transmission.wrap_angle is wrap_angle and correction.wrap_angle is wrap_angle
    assert not hasattr(correction, "_wrap") and not hasattr(correction, "_bucket")
    for mod in (solve, correction, _sweep_lanes, _lm):
        src = inspect.getsource(mod)
        assert "padded_length(" in src and "bit_length" not in src and "np.pad(" not in src
