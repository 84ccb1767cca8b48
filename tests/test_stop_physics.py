"""Tests of the stop model (jaxpivot.pivot.forcing, jaxpivot.pivot.stop).

The reference (tests/reference.py: ``BrakingMotion``, ``reference_stop``) integrates the motion
in the WORLD frame, from explicit rotation matrices and Newton's law for the centre of mass, with
scipy's event-based solve_ivp (DOP853 at rtol 1e-12); it shares no code with jaxpivot.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from reference import PAPER, BrakingMotion, _axis_rotation, _hinge_torque, reference_stop

from jaxpivot.errors import InvalidInputError, NotHeldError
from jaxpivot.pivot.dynamics import Regime, rest_angle, swing
from jaxpivot.pivot.forcing import Forcing, impulse_omega, paper_omega
from jaxpivot.pivot.params import ObjectParams
from jaxpivot.pivot.stop import _stop_jit, hold_margin, hold_torque, stop_swing, stop_trace

P = ObjectParams.paper()
J = P.inertia + P.mass * P.r**2

# Braking cases (world frame): R0 = Rot(axis, angle) is the plane at the start of braking, v the
# pivot velocity in plane coordinates then; ``tilt`` (plane coordinates) is the gripper's turning
# axis where it is not the plane normal (then Omega_x, Omega_y != 0). ``kinds``: the events the
# reference must see during braking, so that each case tests what it is meant to.
CASES = {
    "sticks_then_breaks_away": dict(
        axis=(1.281, 0.744, -0.737), angle=2.353, v=(1.328, 0.957), omega_g=-2.282,
        t_brake=0.447, theta0=0.213, d=0.01877, t_release=0.0124, mu_scale=1.0,
        kinds={"stick", "breakaway"}),
    "reverses": dict(
        axis=(0.214, 2.613, -0.068), angle=1.990, v=(-0.324, -0.993), omega_g=0.386,
        t_brake=0.597, theta0=1.426, d=0.01851, t_release=0.0972, mu_scale=0.1,
        kinds={"reverse"}),
    "reverses_turning": dict(
        axis=(-0.047, 0.629, 0.095), angle=1.757, v=(1.030, -0.673), omega_g=2.322,
        t_brake=0.417, theta0=-1.118, d=0.01870, t_release=0.0509, mu_scale=0.1,
        kinds={"reverse"}),
    "slides_through_braking": dict(
        axis=(1.0, 0.3, -0.2), angle=1.1, v=(1.5, -1.0), omega_g=3.0, t_brake=0.2,
        theta0=1.0, d=0.0171, t_release=0.02, mu_scale=1.0, kinds=set()),
    "sticks_during_braking": dict(
        axis=(1.0, 0.0, 0.0), angle=math.pi / 2, v=(3.0, 0.0), omega_g=0.5, t_brake=0.8,
        theta0=-math.pi / 2, d=0.0183, t_release=0.0, mu_scale=0.1, kinds={"stick"}),
    "held_then_breaks_away": dict(  # held at the release; the turning gripper wins later
        axis=(1.0, 0.0, 0.0), angle=math.pi / 2, v=(0.0, 0.0), omega_g=3.0, t_brake=0.5,
        theta0=-1.0, d=0.017767, t_release=0.0, mu_scale=1.0, kinds={"breakaway"}),
    "tilted_turn": dict(
        axis=(0.3, -1.0, 0.4), angle=0.7, v=(1.2, 0.8), omega_g=-2.5, t_brake=0.3,
        theta0=0.4, d=0.0186, t_release=0.0, mu_scale=1.0, kinds={"breakaway"},
        tilt=(0.4, 0.3, 1.0)),
}  # fmt: skip


def _setup(case):
    R0 = _axis_rotation(case["axis"], case["angle"])
    turn_axis = R0 @ np.asarray(case.get("tilt", (0.0, 0.0, 1.0)))
    motion = BrakingMotion(R0=R0, v0=R0 @ np.array([*case["v"], 0.0]), axis=turn_axis,
                           omega_g=case["omega_g"], t_brake=case["t_brake"])  # fmt: skip
    obj = dict(PAPER, mu=PAPER["mu"] * case["mu_scale"])
    return motion, obj, ObjectParams(**obj)


def _field_at_start(motion):
    g = motion.R0.T @ motion.g_world
    return math.hypot(g[0], g[1]), math.pi - math.atan2(g[1], g[0])


@pytest.fixture(scope="module", params=sorted(CASES))
def braking(request):
    case = CASES[request.param]
    motion, obj, params = _setup(case)
    args = dict(theta0=case["theta0"], d=case["d"], t_release=case["t_release"])
    ref, info = reference_stop(obj, motion, **args)
    return case, motion, params, args, ref, info


# -- against the independent reference -----------------------------------------------------


def test_matches_world_frame_reference(braking):
    """K = 64 samples, defaults: rest angle and the state at the end of braking <= 1e-5 rad."""
    case, motion, params, args, ref, info = braking
    assert case["kinds"] <= set(info["kinds"]), info["kinds"]  # the case tests what it claims
    if case["kinds"] == {"breakaway"}:
        assert info["kinds"][0] == "breakaway"
    res = stop_swing(params, forcing=Forcing(**motion.table(64)), **args)
    assert abs(float(res.theta_f) - ref) <= 1e-5
    assert abs(float(res.theta_rest) - info["theta_rest"]) <= 1e-5
    assert abs(float(res.omega_rest) - info["omega_rest"]) <= 1e-4
    assert abs(float(res.max_slip) - info["slip"]) <= 1e-4


@pytest.mark.parametrize("name", sorted(k for k, c in CASES.items() if "tilt" not in c))
def test_line_brake_table_equals_world_table(name):
    """Forcing.line_brake reproduces the world-frame table where the turn is about the normal;
    the same stop results."""
    case = CASES[name]
    motion, _, params = _setup(case)
    args = dict(theta0=case["theta0"], d=case["d"], t_release=case["t_release"])
    g_p, alpha = _field_at_start(motion)
    lb = Forcing.line_brake(g_p, alpha, case["v"], case["omega_g"], case["t_brake"], K=64)
    world = Forcing(**motion.table(64))
    for name in ("gravity", "accel", "omega", "omega_dot"):
        np.testing.assert_allclose(getattr(lb, name), getattr(world, name), rtol=0, atol=1e-12)
    assert lb.dt == pytest.approx(world.dt, rel=1e-15)
    a, b = stop_swing(params, forcing=lb, **args), stop_swing(params, forcing=world, **args)
    assert float(a.theta_f) == pytest.approx(float(b.theta_f), abs=1e-10)


def test_hold_torque_matches_world_frame():
    """The plane torque T at the table's samples equals the world-frame Newton computation
    (tilted turn: centrifugal terms included)."""
    motion, obj, params = _setup(CASES["tilted_turn"])
    f = Forcing(**motion.table(33))
    t = np.linspace(0.0, motion.t_brake, 33)
    for theta in (0.4, -2.0):
        T_world = np.array([abs(_hinge_torque(motion, obj, theta, 0.0, x)) for x in t])
        T_max, t_max = hold_torque(params, theta, f)
        assert float(T_max) == pytest.approx(T_world.max(), rel=1e-10)
        assert float(t_max) == pytest.approx(t[np.argmax(T_world)], abs=1e-12)


def test_tilted_turn_exercises_the_centrifugal_terms():
    """In the tilted case the table's Omega_x, Omega_y matter (zeroing them moves the state at
    the end of braking 40x beyond the 1e-5 rad tolerance), so matching the reference checks the
    centrifugal terms."""
    case = CASES["tilted_turn"]
    motion, _, params = _setup(case)
    args = dict(theta0=case["theta0"], d=case["d"], t_release=case["t_release"])
    table = motion.table(64)
    assert np.abs(table["omega"]).max() > 0.5
    flat = Forcing(**{**table, "omega": np.zeros_like(table["omega"])})
    full = stop_swing(params, forcing=Forcing(**table), **args)
    cut = stop_swing(params, forcing=flat, **args)
    assert abs(float(full.theta_rest) - float(cut.theta_rest)) > 4e-4


# -- limits and continuity ---------------------------------------------------------------


@pytest.mark.parametrize("omega_g", [0.0, -1.96])
def test_impulsive_limit(omega_g):
    """t_brake -> 0 converges to the swing from impulse_omega (first order in t_brake), not to
    the paper's eq. 6. Bound: over a stop of length t_b the object loses at most
    (G + C + mu w0) t_b / J of theta' beyond the impulsive transfer, which moves the rest angle
    by |d theta_f / d omega0| times that (first order)."""
    g_p, alpha, d, th0 = 9.81, math.radians(-169.0), 0.0179, 0.2
    r_perp = np.array([-math.sin(th0), math.cos(th0)])
    v = 0.9 * r_perp + 0.3 * np.array([math.cos(th0), math.sin(th0)])  # some radial speed too
    w0 = impulse_omega(P, float(v @ r_perp), omega_g)
    target = float(rest_angle(P, th0, w0, d, g_p, alpha))
    errors = []
    for t_b in (0.2, 0.05, 0.01, 0.002):
        f = Forcing.line_brake(g_p, alpha, v, omega_g, t_b)
        errors.append(abs(float(stop_swing(P, th0, d, f, 0.0).theta_f) - target))
    assert all(b < a for a, b in zip(errors, errors[1:], strict=False)), errors
    with jax.enable_x64(True):
        _, slope = jax.jvp(lambda w: rest_angle(P, th0, w, d, g_p, alpha), (w0,), (1.0,))
    G, C = P.mass * g_p * P.r, P.sigma_k * (P.d0 - d)
    bound = abs(float(slope)) * (G + C + P.mu * abs(w0)) * 0.002 / J
    assert errors[-1] <= bound, (errors, bound)
    assert 0.1 <= errors[-1] / errors[-2] <= 0.35  # first order: ratio ~ 0.002 / 0.01
    paper = float(rest_angle(P, th0, paper_omega(P, float(v @ r_perp)), d, g_p, alpha))
    assert abs(paper - target) > 20 * errors[-1]


def test_impulse_and_paper_omega():
    """Closed forms: omega_g + (m r^2 / J) v_perp / r, and v_perp / r."""
    assert float(impulse_omega(P, 1.0, 0.5)) == pytest.approx(0.5 + P.mass * P.r**2 / J / P.r)
    assert P.mass * P.r**2 / J == pytest.approx(0.747, abs=1e-3)
    assert float(paper_omega(P, 1.0)) == pytest.approx(1.0 / P.r)
    expect = [P.mass * P.r / J * k for k in (1, 2)]
    np.testing.assert_allclose(impulse_omega(P, np.array([1.0, 2.0])), expect, rtol=1e-14)


@pytest.mark.parametrize("K", [2, 9])
def test_at_rest_equals_rest_angle(K):
    """A motionless table is the constant swing from (theta0, 0): rest_angle to 1e-9."""
    alpha, d = math.radians(-169.0), np.array([0.0171, 0.0179, 0.0187])
    theta0 = np.array([0.0, 0.3, 1.0, 2.5, -1.2])[:, None]
    f = Forcing.at_rest(9.81, alpha, t0=0.3, K=K)
    res = stop_swing(P, theta0, d, f, 0.35)
    expect = rest_angle(P, theta0, 0.0, d, 9.81, alpha)
    np.testing.assert_allclose(res.theta_f, expect, rtol=0, atol=1e-9)
    sw = swing(P, theta0, 0.0, d, 9.81, alpha)
    np.testing.assert_array_equal(res.regime, sw.regime)
    np.testing.assert_allclose(res.t_rest, sw.t_stop, atol=1e-12)
    assert np.any(sw.regime != int(Regime.STATIC))  # some of them slide


def test_motionless_tail_and_late_release():
    """Released where the table is motionless from then on, or after t_end: rest_angle in the
    final field, to 1e-9."""
    lb = Forcing.line_brake(9.81, -1.2, (0.8, 0.4), 1.5, 0.2, K=17)
    g_p, alpha = lb.final_field()
    n = 8
    rest_g = np.tile(lb.gravity[-1], (n, 1))
    tail = Forcing(t0=lb.t0, dt=lb.dt, gravity=np.vstack([lb.gravity, rest_g]),
                   accel=np.vstack([lb.accel, np.zeros((n, 2))]), omega=np.zeros((17 + n, 2)),
                   omega_dot=np.concatenate([lb.omega_dot, np.zeros(n)]))  # fmt: skip
    theta0 = np.array([0.1, 1.0, 2.0])
    expect = rest_angle(P, theta0, 0.0, 0.018, g_p, alpha)
    late = stop_swing(P, theta0, 0.018, tail, lb.t_end + 2.5 * lb.dt)
    np.testing.assert_allclose(late.theta_f, expect, atol=1e-9)
    after = stop_swing(P, theta0, 0.018, lb, lb.t_end + 0.1)
    np.testing.assert_allclose(after.theta_f, expect, atol=1e-9)
    np.testing.assert_array_equal(after.theta_rest, theta0)


def test_speed_scale_and_turn_are_table_transformations():
    """speed_scale k == the same line braked k times faster (v k, omega_g k, t_brake / k);
    turn b == braking along v rotated by b."""
    th0, d, tr = 0.3, 0.0183, 0.01
    v, wg, tb, k, b = np.array([1.0, 0.6]), -1.5, 0.3, 1.2, 0.2
    base = Forcing.line_brake(9.81, -2.0, v, wg, tb)
    fast = Forcing.line_brake(9.81, -2.0, k * v, k * wg, tb / k)
    a = stop_swing(P, th0, d, base, tr, speed_scale=k)
    b_fast = stop_swing(P, th0, d, fast, tr)
    assert float(a.theta_f) == pytest.approx(float(b_fast.theta_f), abs=1e-10)
    assert float(a.theta_rest) == pytest.approx(float(b_fast.theta_rest), abs=1e-10)
    rot = np.array([[math.cos(b), -math.sin(b)], [math.sin(b), math.cos(b)]])
    turned = Forcing.line_brake(9.81, -2.0, rot @ v, wg, tb)
    c = stop_swing(P, th0, d, base, tr, turn=b)
    b_turned = stop_swing(P, th0, d, turned, tr)
    assert float(c.theta_f) == pytest.approx(float(b_turned.theta_f), abs=1e-10)
    assert float(c.theta_rest) == pytest.approx(float(b_turned.theta_rest), abs=1e-10)
    plain = stop_swing(P, th0, d, base, tr)
    assert abs(float(a.theta_rest) - float(plain.theta_rest)) > 1e-2  # k matters
    assert abs(float(c.theta_rest) - float(plain.theta_rest)) > 1e-3  # b matters


# -- transformations -----------------------------------------------------------------------


def _smooth_case():
    f = Forcing.line_brake(9.81, math.radians(-150.0), (0.9, 0.2), -1.0, 0.25)
    return f, 0.3, 0.0179, 0.02


_JVP_ARGS = ("theta0", "d", "t_release", "mu")


def _theta_f_of(x):
    """theta_f of the smooth case as a function of (theta0, d, t_release, mu): one traced
    program, whichever direction a jvp takes through it (the tangents are dense arrays)."""
    f, *_ = _smooth_case()
    th0, d, tr, mu = x
    return stop_swing(P.replace(mu=mu), th0, d, f, tr).theta_f


@pytest.mark.parametrize("name, h", [("theta0", 1e-6), ("t_release", 1e-6), ("d", 1e-8),
                                     ("mu", 1e-7)])  # fmt: skip
def test_jvp_matches_central_differences(name, h):
    _, th0, d, tr = _smooth_case()
    x0 = np.array([th0, d, tr, P.mu])
    one = np.eye(4)[_JVP_ARGS.index(name)]
    with jax.enable_x64(True):
        _, tangent = jax.jvp(_theta_f_of, (jnp.asarray(x0),), (jnp.asarray(one),))
    fd = (float(_theta_f_of(x0 + h * one)) - float(_theta_f_of(x0 - h * one))) / (2 * h)
    assert float(tangent) == pytest.approx(fd, rel=1e-4, abs=1e-6)
    assert abs(fd) > 1e-3  # the derivative is not trivially zero


def test_jvp_batched_through_sorted_chunks():
    """A batch large enough for the sorted, chunked run: elementwise jvp == central differences."""
    f, _, d, _ = _smooth_case()
    rng = np.random.default_rng(3)
    th0, tr = rng.uniform(-1.0, 1.0, 300), rng.uniform(0.0, 0.24, 300)

    def fn(x):
        return stop_swing(P, x, d, f, tr).theta_f

    with jax.enable_x64(True):
        _, tangent = jax.jvp(fn, (jnp.asarray(th0),), (jnp.ones(300),))
    h = 1e-6
    mid, up, down = (np.asarray(fn(th0 + k * h)) for k in (0, 1, -1))
    fd = (up - down) / (2 * h)
    smooth = np.abs((up - mid) - (mid - down)) / h < 1e-3 * (1 + np.abs(fd))  # no switch inside
    assert smooth.sum() > 280 and (np.abs(fd[smooth]) > 1e-3).sum() > 50
    np.testing.assert_allclose(np.asarray(tangent)[smooth], fd[smooth], rtol=1e-3, atol=1e-5)


def test_vmap_and_batch_equal_loop_and_no_retrace():
    f, _, d, _ = _smooth_case()
    rng = np.random.default_rng(0)
    th0, tr = rng.uniform(-1.5, 1.5, 12), rng.uniform(0.0, 0.25, 12)
    loop = np.array([float(stop_swing(P, a, d, f, b).theta_f)
                     for a, b in zip(th0, tr, strict=True)])  # fmt: skip
    batch = stop_swing(P, th0, d, f, tr).theta_f
    np.testing.assert_allclose(batch, loop, rtol=0, atol=1e-12)
    with jax.enable_x64(True):
        one = jax.vmap(lambda a, b: stop_swing(P, a, d, f, b).theta_f)
        vm = one(jnp.asarray(th0), jnp.asarray(tr))
    np.testing.assert_allclose(vm, loop, rtol=0, atol=1e-12)
    from jaxpivot.kernels import store as _kernel_store

    compiled = lambda: _stop_jit._cache_size() + len(_kernel_store._LOADED)  # noqa: E731
    n = compiled()  # (with the persistent cache on, the kernel store holds the kernels)
    f2 = Forcing.line_brake(9.0, 0.4, (0.2, 1.1), 2.0, 0.4)  # same K, new values
    stop_swing(P.replace(mu=0.004), th0 + 0.1, d - 1e-4, f2, tr + 0.01)
    assert compiled() == n


# -- outcomes, grip, trace ---------------------------------------------------------------


def test_regimes_and_safety_net():
    """Never moves: STATIC; slides then sticks during braking: STICK with t_rest inside the
    braking; too few iterations for its events: MAX_STEPS, t_rest NaN."""
    case = CASES["sticks_then_breaks_away"]
    motion, _, params = _setup(case)
    f = Forcing(**motion.table(64))
    args = dict(d=case["d"], t_release=case["t_release"])
    firm = stop_swing(params, case["theta0"], 0.0171, f, case["t_release"])
    assert int(firm.regime) == Regime.STATIC and float(firm.max_slip) == 0.0
    res = stop_swing(params, case["theta0"], forcing=f, **args)
    assert int(res.n_events) >= 2 and int(res.regime) == Regime.STICK
    cut = stop_swing(params, case["theta0"], forcing=f, slack=0, **args)
    assert int(cut.regime) == Regime.MAX_STEPS and math.isnan(float(cut.t_rest))
    stick = CASES["sticks_during_braking"]
    m2, obj, p2 = _setup(stick)
    args = dict(theta0=stick["theta0"], d=stick["d"], t_release=stick["t_release"])
    r2 = stop_swing(p2, forcing=Forcing(**m2.table(64)), **args)
    _, info = reference_stop(obj, m2, **args)
    assert int(r2.regime) == Regime.STICK and info["kinds"][-1] == "stick"
    assert float(r2.t_rest) == pytest.approx(info["times"][-1] - stick["t_release"], abs=1e-5)
    assert float(r2.t_rest) < stick["t_brake"]


def test_hold_margin_flags_a_slipping_carry():
    """A weak d_hold slips under the braking (margin < 0, and the model does slip); a firm one
    holds (margin > 0, and the object stays put)."""
    f = Forcing.line_brake(9.81, math.radians(-120.0), (1.2, 0.5), -2.0, 0.2)
    theta = 0.5
    weak, firm = P.d0 - 2e-4, 0.014
    assert float(hold_margin(P, theta, weak, f)) < 0
    assert float(hold_margin(P, theta, firm, f)) > 0
    assert float(stop_swing(P, theta, weak, f, 0.0).max_slip) > 1e-3
    assert int(stop_swing(P, theta, firm, f, 0.0).regime) == Regime.STATIC
    T_all, _ = hold_torque(P, theta, f)
    T_late, t_late = hold_torque(P, theta, f, t_start=0.1)
    assert float(T_late) <= float(T_all) and float(t_late) >= 0.1
    Cs = P.sigma_k * (P.d0 - firm)
    assert float(hold_margin(P, theta, firm, f)) == pytest.approx(Cs - float(T_all), rel=1e-12)


def test_trace_runs_from_release_to_rest():
    f, th0, d, tr = _smooth_case()
    t, theta, omega = stop_trace(P, th0, d, f, tr)
    res = stop_swing(P, th0, d, f, tr)
    assert t[0] == tr and theta[0] == th0 and omega[0] == 0.0
    assert np.all(np.diff(t) > 0)
    assert theta[-1] == pytest.approx(float(res.theta_f), abs=1e-5)
    assert t[-1] - tr == pytest.approx(float(res.t_rest), rel=1e-2)
    inside = t <= f.t_end
    assert inside.sum() > 10 and np.interp(f.t_end, t, theta) == pytest.approx(
        float(res.theta_rest), abs=1e-4)


# -- bad input -----------------------------------------------------------------------------


def _table(**changes):
    base = dict(t0=0.0, dt=0.01, gravity=np.zeros((4, 2)), accel=np.zeros((4, 2)),
                omega=np.zeros((4, 2)), omega_dot=np.zeros(4))  # fmt: skip
    return {**base, **changes}


@pytest.mark.parametrize("changes, match", [
    (dict(gravity=np.full((4, 2), np.nan)), "gravity must be finite"),
    (dict(dt=0.0), "dt must be > 0"),
    (dict(dt=-0.1), "dt must be > 0"),
    (dict(accel=np.zeros((4, 3))), r"accel must have shape \(K, 2\)"),
    (dict(omega_dot=np.zeros((4, 1))), r"omega_dot must have shape \(K,\)"),
    (dict(omega=np.zeros((5, 2))), "share one length"),
    (dict(gravity=np.zeros((1, 2)), accel=np.zeros((1, 2)), omega=np.zeros((1, 2)),
          omega_dot=np.zeros(1)), "K >= 2"),
    (dict(t0=np.inf), "t0 must be finite"),
])  # fmt: skip
def test_bad_tables_raise(changes, match):
    with pytest.raises(InvalidInputError, match=match):
        Forcing(**_table(**changes))


def test_bad_stop_inputs_raise():
    f = Forcing.line_brake(9.81, 0.0, (1.0, 0.0), 0.0, 0.2, t0=1.0)
    with pytest.raises(NotHeldError, match="not below d0"):
        stop_swing(P, 0.0, P.d0, f, 1.0)
    with pytest.raises(InvalidInputError, match="theta0 must be finite"):
        stop_swing(P, np.nan, 0.018, f, 1.0)
    with pytest.raises(InvalidInputError, match="before the forcing table's start"):
        stop_swing(P, 0.0, 0.018, f, 0.5)
    with pytest.raises(InvalidInputError, match="speed_scale must be > 0"):
        stop_swing(P, 0.0, 0.018, f, 1.0, speed_scale=0.0)
    with pytest.raises(InvalidInputError, match="unknown option"):
        stop_swing(P, 0.0, 0.018, f, 1.0, substep=2)
    with pytest.raises(InvalidInputError, match=r"rtol must be a tolerance in \(0, 1\), got nan"):
        stop_swing(P, 0.0, 0.018, f, 1.0, rtol=np.nan)
    with pytest.raises(InvalidInputError, match=r"max_steps must be an integer in \[1, 1000000\]"):
        stop_swing(P, 0.0, 0.018, f, 1.0, max_steps=10**9)
    with pytest.raises(InvalidInputError, match="t_brake must be"):
        Forcing.line_brake(9.81, 0.0, (1.0, 0.0), 0.0, 0.0)
    with pytest.raises(InvalidInputError, match=r"line_brake's K \(samples\) must be an integer "
                                                r"in \[2, 1000000\], got 1000000000"):
        Forcing.line_brake(9.81, 0.0, (1.0, 0.0), 0.0, 0.1, K=10**9)  # was 1e9 samples built
    with pytest.raises(InvalidInputError, match="no forcing sample"):
        hold_torque(P, 0.0, f, t_start=5.0)
    with pytest.raises(InvalidInputError, match="forcing must be a Forcing"):
        stop_swing(P, 0.0, 0.018, "table", 1.0)


def test_host_results_are_the_device_results_as_numpy():
    """``stop_swing(host=True)``: the same bits as numpy arrays; refused under a trace."""
    fo = Forcing.line_brake(9.7, np.deg2rad(-169), (0.0, 1.5), 0.0, 0.08, K=64)
    th, d = np.linspace(0.2, 0.5, 300).reshape(3, 100), np.full((3, 100), 0.0178)
    dev = stop_swing(P, th, d, fo, 0.01)
    host = stop_swing(P, th, d, fo, 0.01, host=True)
    for a, b in zip(dev, host, strict=True):
        assert isinstance(b, np.ndarray) and b.shape == (3, 100)
        np.testing.assert_array_equal(np.asarray(a), b)
    empty = stop_swing(P, np.zeros(0), 0.0178, fo, 0.01, host=True)
    assert isinstance(empty.theta_f, np.ndarray) and empty.theta_f.shape == (0,)
    with pytest.raises(InvalidInputError, match=r"host=True\) needs concrete inputs"):
        jax.jit(lambda x: stop_swing(P, x, 0.0178, fo, 0.01, host=True).theta_f)(0.3)
