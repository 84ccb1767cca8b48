"""The on-line estimation loop (issue 18 C): pivots along the path on a mismatched object."""

from __future__ import annotations

import math
from types import SimpleNamespace as NS

import numpy as np
import pytest

from jaxpivot.action.noise import NoiseModel
from jaxpivot.errors import InvalidInputError
from jaxpivot.pivot.dynamics import swing
from jaxpivot.pivot.params import ObjectParams
from jaxpivot.sim.executor import Station, execute_online, mismatched, stations_along

P = ObjectParams.paper()
TRUE = mismatched(P)  # mu x 1.3, sigma_k x 0.8
THETA0, THETA_D = math.radians(24.0), 0.0
# gravity along a path like exp2's: the plane stays vertical, the gripper turns
ALPHAS = (-169.0, -150.0, -120.0, -169.0, -140.0, -160.0, -130.0, -169.0)
STATIONS = tuple(Station(9.7, math.radians(a)) for a in ALPHAS)
CAMERA = NoiseModel.paper().replace(finger_distance=0.0, speed=0.0, direction=0.0)


def test_mismatched_object():
    assert TRUE.mu == pytest.approx(1.3 * P.mu) and TRUE.sigma_k == pytest.approx(0.8 * P.sigma_k)
    assert TRUE.r == P.r and TRUE.d0 == P.d0
    with pytest.raises(InvalidInputError, match="mu_factor"):
        mismatched(P, 0.0)


@pytest.fixture(scope="module")
def learning():
    """Pivots at every station (accept = 0): 8 trials per run for the estimator, observed
    through the camera (bias and image noise), the arm exact."""
    return execute_online(STATIONS, THETA0, THETA_D, P, TRUE, n=8, seed=0, accept=0.0,
                          noise=CAMERA)


def test_estimate_converges_on_a_mismatched_object(learning):
    rows = learning.per_pivot()
    mu0 = abs(P.mu / TRUE.mu - 1)  # 0.23
    sk0 = abs(P.sigma_k / TRUE.sigma_k - 1)  # 0.25
    assert learning.pivoted.mean() >= 0.9  # a station may find no action for a run
    assert rows[-1]["mu_error"] < 0.3 * mu0 and rows[-1]["sigma_k_error"] < 0.4 * sk0, rows
    # the estimate moves towards the truth for (nearly) every run
    err = np.hypot(learning.mu / TRUE.mu - 1, learning.sigma_k / TRUE.sigma_k - 1)
    assert np.mean(err[:, -1] < err[:, 0]) >= 0.875
    assert np.all(learning.mu[:, 0] == P.mu)  # column 0: the prior


def test_the_loop_lands_where_the_nominal_single_shot_misses():
    res = execute_online(STATIONS, THETA0, THETA_D, P, TRUE, n=24, seed=1)
    rows = res.per_pivot()
    assert rows[0]["pivoting"] == 1.0 and rows[0]["success_rate"] < 0.8  # the nominal shot
    assert res.success_rate >= 0.9 and res.success_rate > rows[0]["success_rate"] + 0.2
    assert res.pivots.max() <= len(STATIONS) and res.pivots.min() >= 1
    # a run stops pivoting once its reading is within accept (delta / 2) of theta_d
    done = np.abs(res.perceived[:, :-1] - THETA_D) <= res.accept
    done[:, 0] = False
    assert not np.any(res.pivoted & done)
    # the success rate is the true angle's; the camera's view is reported beside it
    assert res.success_rate == np.mean(np.abs(res.theta[:, -1]) <= res.delta)
    assert 0.0 <= res.perceived_success_rate <= 1.0


def test_without_errors_the_known_object_lands_at_once():
    res = execute_online(STATIONS[:3], THETA0, THETA_D, P, P, noise=NoiseModel.none(), n=2,
                         learn=False)  # fmt: skip
    assert res.success_rate == 1.0 and np.all(res.pivots == 1)
    st = STATIONS[0]
    from jaxpivot.action.solve import solve_action

    a = solve_action(P, THETA0, THETA_D, st.g_p, st.alpha)
    want = float(swing(P, THETA0, a.omega0, a.d, st.g_p, st.alpha).theta_f)
    np.testing.assert_allclose(res.theta[:, 1], want, atol=1e-6)
    np.testing.assert_array_equal(res.mu, P.mu)  # learn=False: the nominal throughout


def test_infeasible_stations_are_skipped_and_a_dropped_object_fails():
    # at 18.3 mm friction cannot hold 0 deg against alpha = -90 deg: no action anywhere there
    bad = Station(9.81, math.radians(-90.0))
    res = execute_online((bad, STATIONS[0]), THETA0, THETA_D, P, TRUE, n=4,
                         d_set=(0.0183,), noise=NoiseModel.none())  # fmt: skip
    assert res.infeasible[:, 0].all() and not res.pivoted[:, 0].any()
    np.testing.assert_array_equal(res.theta[:, 1], res.theta[:, 0])
    # 18.3 mm with a 0.8 mm finger error (d0 = 18.9 mm) drops some objects: NaN, a failure
    drop = execute_online(STATIONS[:2], THETA0, THETA_D, P, TRUE, n=16, seed=2,
                          d_set=(0.0183,), noise=NoiseModel(finger_distance=0.0008))
    lost = np.isnan(drop.theta[:, -1])
    assert lost.any() and not drop.pivoted[lost, 1].any()
    assert drop.success_rate <= 1.0 - lost.mean()


def test_stations_along_a_plan():
    path = np.linspace(0.0, 1.0, 21)[:, None] * np.ones((1, 7))
    seg = NS(path=path)
    piv = NS(segment=0, g_p=9.7, alpha=-2.9)
    plan = NS(scene="stub", pivots=(piv,), segments=(seg, NS(path=path[::-1])))
    robot = NS(gravity_in_plane=lambda q: (9.81 * float(q[0]), -1.0))
    st = stations_along(plan, robot, count=4)
    assert [s.index for s in st] == [5, 10, 15, 20]
    assert st[0].g_p == pytest.approx(9.81 * 0.25) and st[0].alpha == -1.0
    assert (st[-1].g_p, st[-1].alpha) == (9.7, -2.9)  # the plan's own pivot pose
    with pytest.raises(InvalidInputError, match="no pivot"):
        stations_along(NS(scene="x", pivots=(), segments=()), robot)


def test_input_errors():
    with pytest.raises(InvalidInputError, match="g_p"):
        Station(-1.0, 0.0)
    with pytest.raises(InvalidInputError, match="stations"):
        execute_online((), THETA0, THETA_D, P, TRUE)
    with pytest.raises(InvalidInputError, match="max_pivots"):
        execute_online(STATIONS, THETA0, THETA_D, P, TRUE, max_pivots=0)
    with pytest.raises(InvalidInputError, match="accept"):
        execute_online(STATIONS, THETA0, THETA_D, P, TRUE, accept=-0.1)
    with pytest.raises(InvalidInputError, match="theta0"):
        execute_online(STATIONS, math.nan, THETA_D, P, TRUE)
    with pytest.raises(InvalidInputError, match="noise"):
        execute_online(STATIONS, THETA0, THETA_D, P, TRUE, noise={"speed": 0.1})
    with pytest.raises(InvalidInputError, match="theta_d must be a finite angle .*'abc'"):
        execute_online(STATIONS, THETA0, "abc", P, TRUE)
    # the run count and the seed before any station's motion is planned (a braking plan's
    # stations are real motions: seconds each), not numpy's error after them
    with pytest.raises(InvalidInputError, match=r"n \(number of samples\) must be an integer "
                                                r"in \[1, 1000000\], got 0"):
        execute_online(STATIONS, THETA0, THETA_D, P, TRUE, n=0, plan=_NOT_A_PLAN)
    with pytest.raises(InvalidInputError, match="seed must be an integer >= 0, got -3"):
        execute_online(STATIONS, THETA0, THETA_D, P, TRUE, seed=-3, plan=_NOT_A_PLAN)


class _Refused:
    """A plan that fails the test if the loop reads it (the inputs come first)."""

    def __getattr__(self, name):
        raise AssertionError(f"the plan was read ({name}) before the inputs were checked")


_NOT_A_PLAN = _Refused()


def test_demo_table_pivot_by_pivot(monkeypatch, capsys):
    import argparse

    import jaxpivot.arm.robot as robot_mod
    import jaxpivot.sim.executor as executor
    from jaxpivot.cli import demo

    monkeypatch.setattr(robot_mod, "shared_robot", lambda *a: None)
    monkeypatch.setattr(executor, "stations_along", lambda plan, robot: STATIONS[:3])
    integ = NS(d_set=(0.0171, 0.0175, 0.0179), omega_max=21.0, delta=0.05, action_method="refine")
    scene = NS(robot="baxter", arm="left", integration=integ, object=NS(params=P),
               theta0=THETA0, theta_d=THETA_D)  # fmt: skip
    rows = demo._online({"exp2": (scene, None)}, argparse.Namespace(online_n=4, seed=0))
    assert [r["pivot"] for r in rows] == [1, 2, 3] and rows[0]["pivoting"] == 1.0
    assert rows[0]["success_rate"] == rows[0]["nominal_success_rate"]  # the same first shot
    text = capsys.readouterr().out
    assert "mu error [%]" in text and "nominal success [%]" in text
    assert len([ln for ln in text.splitlines() if ln.startswith("exp2")]) == 3


def test_the_demo_gives_the_online_loop_the_plans_finger_distances():
    """The demo's on-line loop uses the plan's finger-distance choice: the scene's d_set, or
    the robot's range up to the holding limit at the first station (tighter grips included)."""
    SimpleNamespace = NS

    from jaxpivot.action.holding import band_limit
    from jaxpivot.cli.demo import _online_distances
    from jaxpivot.sim.executor import Station
    from jaxpivot.task.scene import load_scene

    sc = load_scene("exp1")
    robot = SimpleNamespace(d_range=(0.0065, 0.0482))
    st = [Station(9.81, -np.pi / 2)]
    plan = SimpleNamespace(settings={"finger_distances": "paper"}, params=sc.object.params)
    assert _online_distances(plan, sc, robot, st) == tuple(sc.integration.d_set)
    plan.settings["finger_distances"] = "continuous"
    ds = np.array(_online_distances(plan, sc, robot, st))
    limit = band_limit(sc.object.params, sc.theta_d, sc.integration.delta, 9.81, -np.pi / 2)
    assert ds.max() == pytest.approx(min(limit, float(sc.object.params.d0) - 1e-6), abs=1e-12)
    assert ds.min() == pytest.approx(0.0065)  # grips far tighter than the paper's 17.1 mm
