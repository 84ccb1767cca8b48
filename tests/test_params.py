"""Tests of ObjectParams: validation, pytree behaviour, the paper's values."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest

from jaxpivot.errors import InvalidInputError
from jaxpivot.pivot.params import ObjectParams

FIELDS = ("inertia", "mass", "r", "d0", "mu", "sigma_k", "sigma_k_static", "transmission")


def test_paper_values():
    p = ObjectParams.paper()
    assert (p.inertia, p.mass, p.r, p.d0, p.mu, p.sigma_k) == (
        0.000057248,
        0.024,
        0.084,
        0.0189,
        0.00568,
        11.976,
    )
    assert p.sigma_k_static is None and p.transmission == 1.0
    assert p.static_coefficient == p.sigma_k
    assert p.total_inertia == pytest.approx(0.000057248 + 0.024 * 0.084**2, rel=1e-15)
    assert p.gravity_torque(9.81) == pytest.approx(0.024 * 9.81 * 0.084, rel=1e-15)
    assert p.coulomb_torque(0.0179) == pytest.approx(11.976 * 0.001, rel=1e-12)


@pytest.mark.parametrize(
    "field", ["inertia", "mass", "r", "d0", "sigma_k", "sigma_k_static", "transmission"]
)
@pytest.mark.parametrize("bad", [-1.0, 0.0, float("nan"), float("inf")])
def test_rejects_non_positive_or_non_finite(field, bad):
    with pytest.raises(InvalidInputError, match=field):
        ObjectParams.paper().replace(**{field: bad})


@pytest.mark.parametrize("bad", ["a", object(), {"value": 1.0}])
def test_rejects_what_is_not_numbers(bad):
    """A string or another object was let through as if it were an abstract JAX value."""
    with pytest.raises(InvalidInputError, match="mu must be a number or an array of numbers"):
        ObjectParams.paper().replace(mu=bad)


def test_abstract_values_still_pass():
    import jax

    spec = jax.ShapeDtypeStruct((3,), np.float64)
    assert ObjectParams.paper().replace(mu=spec).mu is spec


def test_mu_may_be_zero_but_not_negative():
    assert ObjectParams.paper().replace(mu=0.0).mu == 0.0
    with pytest.raises(InvalidInputError, match="mu must be >= 0"):
        ObjectParams.paper().replace(mu=-1e-3)
    with pytest.raises(InvalidInputError, match="sigma_k"):
        ObjectParams.paper().replace(sigma_k=np.array([1.0, -2.0]))  # arrays are checked too


def test_error_is_a_value_error_with_the_value():
    with pytest.raises(ValueError, match=r"-0\.5"):
        ObjectParams.paper().replace(mass=-0.5)


def test_pytree_round_trip():
    p = ObjectParams.paper().replace(sigma_k_static=13.0, transmission=0.9)
    leaves, tree = jax.tree_util.tree_flatten(p)
    assert len(leaves) == len(FIELDS)
    assert jax.tree_util.tree_unflatten(tree, leaves) == p
    doubled = jax.tree_util.tree_map(lambda x: 2 * x, p)
    assert (
        isinstance(doubled, ObjectParams)
        and doubled.mu == 2 * p.mu
        and doubled.sigma_k_static == 26.0
    )
    # None (static level = dynamic) is an empty subtree, not a leaf
    assert len(jax.tree_util.tree_leaves(ObjectParams.paper())) == len(FIELDS) - 1


def test_traced_values_pass_unchecked():
    @jax.jit
    def f(mu):
        return ObjectParams.paper().replace(mu=mu).mu * 2

    assert float(f(-1.0)) == -2.0  # no validation inside jit (the pure core stays transformable)
    stacked = jax.vmap(lambda m: ObjectParams.paper().replace(mu=m).total_inertia + 0 * m)(
        np.ones(3)
    )
    assert stacked.shape == (3,)


def test_array_fields_and_to_dict():
    p = ObjectParams.paper().replace(mu=np.array([0.004, 0.006]))
    d = p.to_dict()
    assert d["mu"] == [0.004, 0.006] and d["inertia"] == 5.7248e-5 and d["sigma_k_static"] is None
    assert ObjectParams(**d).to_dict() == d
    assert "array(2,)" in repr(p) and set(d) == {f.name for f in dataclasses.fields(ObjectParams)}


def test_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        ObjectParams.paper().mu = 1.0  # type: ignore[misc]


def test_field_list_is_defined_once():
    """PARAM_FIELDS / PARAM_UNITS follow the dataclass (this test's own list is the reference);
    the sweep's units and the scene file's object keys use them."""
    from jaxpivot.pivot.params import PARAM_FIELDS, PARAM_UNITS
    from jaxpivot.sweeps.grid import UNITS
    from jaxpivot.task.scene import _OBJECT

    assert PARAM_FIELDS == FIELDS
    assert tuple(PARAM_UNITS) == FIELDS
    assert PARAM_UNITS["inertia"] == "kg m^2" and PARAM_UNITS["transmission"] == "-"
    assert {k: UNITS[k] for k in FIELDS} == PARAM_UNITS
    assert set(FIELDS) <= set(_OBJECT.keys)
