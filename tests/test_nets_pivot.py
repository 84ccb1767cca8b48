"""Safety nets of the pivot side: the exact boundaries of the static test, the action
search's grid fallback, and the fit's identifiability warnings.

Part of issue 21's safety-net tests (tests/test_nets_*.py): each test makes one fallback,
re-check or retry happen on purpose and asserts what the user gets. Each docstring names the
mutation the test guards against (the net disabled, its verdict ignored, ``<=`` made ``<``,
...); each mutation was applied by hand and seen to fail the test. The tests are targeted (a
stand-in that rejects the first answer, a tiny scene, the exact boundary numbers), so they stay
fast.
"""

from __future__ import annotations

import numpy as np
import pytest

from jaxpivot.pivot.dynamics import Regime, swing
from jaxpivot.pivot.params import ObjectParams
from jaxpivot.pivot.statics import rest_band

# -- exact boundaries of the static test -----------------------------------------------------

# G = m g_p r = 2 N m and C = sigma_k (d0 - d) = 2 N m exactly; sin(pi/2) == 1.0 in floating point
EDGE = ObjectParams(inertia=1.0, mass=1.0, r=1.0, d0=1.5, mu=0.1, sigma_k=2.0)


def test_static_start_at_the_exact_friction_limit():
    """|G sin(theta0 + alpha)| == C_s exactly with omega0 = 0: the object never moves (STATIC,
    theta_f = theta0, t_stop = 0); a hair more gravity and it slides away.

    Guards against: the static start test ``<=`` made ``<`` (``_start_direction``).
    """
    r = swing(EDGE, np.pi / 2, 0.0, 0.5, 2.0, 0.0)
    assert Regime(int(r.regime)) == Regime.STATIC
    assert float(r.theta_f) == np.pi / 2 and float(r.t_stop) == 0.0
    moved = swing(EDGE, np.pi / 2, 0.0, 0.5, 2.0 * (1 + 1e-9), 0.0)
    assert Regime(int(moved.regime)) != Regime.STATIC and float(moved.theta_f) > np.pi / 2


def test_rest_band_at_the_exact_friction_limit():
    """C_s == G exactly: friction alone holds the object at every angle, so the rest band is
    the whole line (theta0 = 0 is static too); with G = 2 C it is the band of half-width
    arcsin(C / G) = pi/6 about the frictionless equilibrium pi - alpha, and the swing agrees
    on both sides of both edges.

    Guards against: ``Cthr >= G`` made ``>`` in ``rest_band`` (it would answer
    (pi/2, 3 pi/2), excluding angles where the object rests).
    """
    lo, hi = rest_band(EDGE, 0.5, 2.0, 0.0)
    assert (float(lo), float(hi)) == (-np.inf, np.inf)
    assert Regime(int(swing(EDGE, 0.0, 0.0, 0.5, 2.0, 0.0).regime)) == Regime.STATIC
    lo, hi = rest_band(EDGE, 0.5, 4.0, 0.0)  # C / G = 1/2: half-width pi/6
    np.testing.assert_allclose([lo, hi], [5 * np.pi / 6, 7 * np.pi / 6], rtol=0, atol=1e-12)
    for theta0, rests in ((lo + 1e-3, True), (lo - 1e-3, False), (hi - 1e-3, True),
                          (hi + 1e-3, False)):
        regime = Regime(int(swing(EDGE, float(theta0), 0.0, 0.5, 4.0, 0.0).regime))
        assert (regime == Regime.STATIC) == rests


# -- the action search: the coarse grid's run as a fallback for the Newton hit ---------------


def test_refine_falls_back_to_the_grid_run_when_the_hit_is_narrow():
    """Oriented errors on an omega grid 0..10 rad/s (delta 0.1 rad) with a wide success
    plateau on 0..6 rad/s that never crosses zero, and four Newton hits (one per finger
    distance): outside the plateau with a narrow band (0.05 rad/s), the grid's plateau centre
    (3 rad/s, margin 3) is used instead; inside the plateau, or outside with exactly half the
    grid's margin (1.5), the hit is kept; a hit that missed the band (|e| = 0.2 > delta) is
    replaced even inside the plateau.

    Guards against: the grid fallback removed (``use_hit = hit_ok``), ``>=`` made ``>`` in
    the half-margin rule, a failed hit used.
    """
    import jax.numpy as jnp

    from jaxpivot.action._search import _hit_or_grid

    omegas = jnp.arange(11.0)
    row = jnp.array([0.05] * 7 + [0.5, 0.2, -0.5, -0.6])  # |e| <= 0.1 on 0..6 only
    e = jnp.broadcast_to(row, (1, 4, 11))
    x = jnp.array([[[8.0, 7.95, 8.05], [3.0, 2.95, 3.05], [8.0, 6.5, 9.5], [2.0, 1.9, 2.1]]])
    g = jnp.array([[[0.0, 0.1, -0.1]] * 3 + [[0.2, 0.1, -0.1]]])  # the last hit missed
    out = _hit_or_grid(x, g, jnp.ones((1, 4, 3), int), jnp.ones((1, 4, 3), bool), e, omegas,
                       0.1)
    np.testing.assert_array_equal(out.hit[0], [False, True, True, False])
    np.testing.assert_array_equal(out.omega[0], [3.0, 3.0, 8.0, 3.0])
    np.testing.assert_allclose(out.margin[0], [3.0, 0.05, 1.5, 3.0], atol=1e-6)  # float32
    np.testing.assert_allclose(out.lo[0], [0.0, 2.95, 6.5, 0.0], atol=1e-6)
    np.testing.assert_allclose(out.hi[0], [6.0, 3.05, 9.5, 6.0], atol=1e-6)
    np.testing.assert_array_equal(out.ok[0], [True] * 4)


# -- the fit's identifiability warnings ------------------------------------------------------


def _repeated_trial(n=6, noise=0.03, seed=0):
    """One trial's inputs logged n times, its rest angle measured with noise (rad): the
    trials cannot tell mu from sigma_k apart."""
    from jaxpivot.fit.synthetic import simulate_trials
    from jaxpivot.fit.trials import load_trials
    from jaxpivot.pivot.dynamics import rest_angle

    paper = ObjectParams.paper()
    a = [float(np.asarray(x)[0]) for x in simulate_trials(paper, 2, seed=1).arrays()[:5]]
    rest = float(rest_angle(paper, *a))
    rng = np.random.default_rng(seed)
    keys = ("theta0", "omega0", "d", "g_p", "alpha")
    return load_trials([dict(zip(keys, a, strict=True), theta_f=rest + noise * e)
                        for e in rng.standard_normal(n)])


def test_collinear_coefficients_warn():
    """Six logs of one and the same swing: mu and sigma_k are fitted from one equation, the
    fit warns that they are collinear (FitWarning, and in ``warnings``).

    Guards against: the condition-number warning removed (or its threshold raised past
    the singular case).
    """
    from jaxpivot.errors import FitWarning
    from jaxpivot.fit.estimation import fit_friction

    with pytest.warns(FitWarning, match=r"\('mu', 'sigma_k'\) are nearly collinear"):
        res = fit_friction(_repeated_trial(), ObjectParams.paper())
    assert any("nearly collinear" in m for m in res.warnings)


def test_a_batch_fit_warns_once_naming_the_flagged_fits():
    """A batch of two problems, a well-posed one and the collinear one: one FitWarning
    counting the flagged fits and quoting the first message; the well-posed fit has none.

    Guards against: the batch summary warning removed (a flagged batch fit would be silent).
    """
    from jaxpivot.errors import FitWarning
    from jaxpivot.fit.estimation import fit_friction_batch
    from jaxpivot.fit.synthetic import simulate_trials
    from jaxpivot.fit.trials import Trials

    good = simulate_trials(ObjectParams.paper(), 6, seed=3)
    batch = Trials.stack([good, _repeated_trial()])
    with pytest.warns(FitWarning, match=r"^1 of 2 fits have warnings, e\.g\.: the fitted "
                                        r"coefficients \('mu', 'sigma_k'\) are nearly collinear"):
        res = fit_friction_batch(batch, ObjectParams.paper())
    assert res.warnings[0] == () and res.warnings[1]
