"""The executed trajectory under the arm's controller (``jaxpivot.timing.tracking``, issue 30):
checked against exact tracking, an independent stiff integrator, the first-order lag's
convolution integral and a pure delay."""

from __future__ import annotations

import types

import numpy as np
import pytest

from jaxpivot.arm.controller import ComputedTorque, FirstOrderLag, Servo, default_controller
from jaxpivot.errors import TimingInputError
from jaxpivot.timing.law import time_path
from jaxpivot.timing.tracking import executed_trajectory, predict_execution

N = 7


@pytest.fixture(scope="module")
def baxter():
    return pytest.importorskip("jaxpivot.arm.robot").load_robot("baxter")


@pytest.fixture(scope="module")
def swing(baxter):
    """A rest-to-rest, torque-limited swing of every joint (0.58 s): the effort limits bind."""
    a = baxter.neutral.copy()
    b = a + np.array([0.6, 0.5, 0.3, -0.6, 0.4, 0.5, 0.6])
    path = np.linspace(a, b, 5) + 0.05 * np.sin(np.linspace(0, np.pi, 5))[:, None]
    traj = time_path(baxter, path, 0.0, torque_limits="urdf")
    assert traj.feasible
    return traj


def servo(kp, kd, **kw):
    return Servo(np.full(N, kp), np.full(N, kd), **kw)


def test_computed_torque_and_a_servo_with_feed_forward_follow_the_reference(baxter, swing):
    T = swing.duration + 0.1
    ct = predict_execution(baxter, swing, t_end=T)          # the robot file's: computed torque
    assert isinstance(ct.controller, ComputedTorque) and ct.controller.kp[0] == pytest.approx(1e4)
    assert ct.max_error < 1e-5
    ff = predict_execution(baxter, swing, servo(3000.0, 100.0, feed_forward=True), t_end=T)
    assert ff.max_error < 1e-5
    # the same servo without the efforts lags the braking by about a hundredth of a radian
    # (issue 30 measured 0.013 rad in MuJoCo on the default plans)
    lag = predict_execution(baxter, swing, servo(3000.0, 100.0), t_end=T)
    assert 3e-3 < lag.max_error < 0.05
    assert lag.max_error > 1000 * ff.max_error
    # it asks for more torque than the motors have: the prediction clips as a motor does
    assert lag.max_effort_ratio(baxter.effort_limits) > 1.0
    assert ff.max_effort_ratio(baxter.effort_limits) < 1.0 + 1e-3


def test_the_servo_prediction_agrees_with_an_independent_stiff_integrator(baxter, swing):
    """The ODE written out again here, solved by scipy's Radau at tight tolerances."""
    import pinocchio as pin
    from scipy.integrate import solve_ivp

    ctrl = servo(800.0, 40.0, latency=0.004)
    ex = predict_execution(baxter, swing, ctrl, t_end=0.3)   # the acceleration, into the swing
    model = baxter.pin_model
    data = model.createData()
    spring = np.asarray(baxter.spring_mask)
    limit = np.asarray(baxter.effort_limits)

    def rhs(t, x):
        q, v = x[:N], x[N:]
        tr = min(max(t - ctrl.latency, 0.0), swing.duration)
        q_r, qd_r, _ = (y[0] for y in swing.sample(tr))
        moving = 0.0 < t - ctrl.latency < swing.duration
        g = pin.computeGeneralizedGravity(model, data, q).copy()
        tau = 800.0 * (q_r - q) + 40.0 * ((qd_r if moving else 0.0) - v) + np.where(spring, 0, g)
        tau = np.clip(tau, -limit, limit) + np.where(spring, g, 0.0)
        return np.concatenate([v, pin.aba(model, data, q, v, tau)])

    x0 = np.concatenate([swing.q[0], np.zeros(N)])
    pick = np.linspace(0, ex.t.size - 1, 12).astype(int)   # the prediction's own steps
    sol = solve_ivp(rhs, (0.0, ex.t[-1]), x0, method="Radau", t_eval=ex.t[pick], rtol=1e-8,
                    atol=1e-10)  # fmt: skip
    assert sol.success
    np.testing.assert_allclose(ex.q[pick].T, sol.y[:N], atol=1e-6)
    np.testing.assert_allclose(ex.qd[pick].T, sol.y[N:], atol=1e-4)
    # the recorded accelerations are the dynamics at the recorded states
    for k in pick:
        x = np.concatenate([ex.q[k], ex.qd[k]])
        np.testing.assert_allclose(ex.qdd[k], rhs(ex.t[k], x)[N:], atol=1e-8)
    assert ex.max_error > 1e-3     # a real tracking error, not a copy of the reference


def test_a_latency_delays_the_execution_by_itself(baxter, swing):
    L = 0.012
    ex = predict_execution(baxter, swing, ComputedTorque(np.full(N, 1e4), np.full(N, 200.0), L))
    late = np.clip(ex.t - L, 0.0, swing.duration)
    np.testing.assert_allclose(ex.q, swing.sample(late)[0], atol=2e-5)
    assert ex.max_error > 100 * 2e-5


def test_a_first_order_lag_is_the_convolution_of_the_reference(baxter, swing):
    """q(t) = q0 e^{-t/T} + (1/T) ∫_0^t e^{-(t-s)/T} r(s - L) ds (r: the start pose before 0)."""
    from scipy.integrate import quad

    tau_c = np.array([0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07])
    L = 0.02
    ex = predict_execution(baxter, swing, FirstOrderLag(tau_c, L))
    q0 = swing.q[0]
    for t in (0.1, 0.3, swing.duration):
        k = int(np.argmin(np.abs(ex.t - t)))
        t = ex.t[k]
        for j in range(N):
            def ref(s, j=j):
                return swing.sample(min(max(s - L, 0.0), swing.duration))[0][0, j]

            integral = quad(lambda s, j=j, t=t: np.exp(-(t - s) / tau_c[j]) * ref(s),
                            0.0, t, limit=200, epsabs=1e-12)[0]  # fmt: skip
            want = q0[j] * np.exp(-t / tau_c[j]) + integral / tau_c[j]
            assert ex.q[k, j] == pytest.approx(want, abs=1e-7), (t, j)
    # q̇ and q̈ are the lag's own law
    q_r, qd_r, _ = swing.sample(np.clip(ex.t - L, 0, swing.duration))
    qd_r[(ex.t - L < 0) | (ex.t - L > swing.duration)] = 0.0
    np.testing.assert_allclose(ex.qd, (q_r - ex.q) / tau_c, atol=1e-12)
    np.testing.assert_allclose(ex.qdd, (qd_r - ex.qd) / tau_c, atol=1e-9)


def test_a_robot_without_a_file_controller_gets_the_default(baxter, swing):
    bare = types.SimpleNamespace(pin_model=baxter.pin_model, spring_mask=baxter.spring_mask,
                                 effort_limits=baxter.effort_limits, nq=N)  # fmt: skip
    ex = predict_execution(bare, swing, t_end=0.05)
    want = default_controller(N)
    np.testing.assert_allclose(ex.controller.kp, want.kp)
    np.testing.assert_allclose(ex.controller.kd, want.kd)


@pytest.mark.parametrize("kw", [{"t_end": 0.0}, {"t_end": float("nan")}, {"dt": -1e-3}])
def test_bad_times_are_refused(baxter, swing, kw):
    with pytest.raises(TimingInputError, match="t_end > 0 s and dt > 0 s"):
        predict_execution(baxter, swing, **kw)


def test_the_execution_as_a_trajectory_samples_its_steps(baxter, swing):
    ex = predict_execution(baxter, swing, servo(800.0, 40.0), t_end=swing.duration + 0.2)
    tr = executed_trajectory(ex, swing)
    assert tr.duration == pytest.approx(swing.duration + 0.2)
    assert tr.joint_names == swing.joint_names and "servo" in tr.message
    pick = np.arange(0, ex.t.size, 97)
    q, qd, qdd = tr.sample(ex.t[pick])
    np.testing.assert_allclose(q, ex.q[pick], atol=1e-12)
    np.testing.assert_allclose(qd, ex.qd[pick], atol=1e-10)
    np.testing.assert_allclose(qdd, ex.qdd[pick], atol=1e-8)
