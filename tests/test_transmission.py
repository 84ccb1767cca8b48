"""Tests of jaxpivot.arm.transmission: eq. 1 gravity convention and eqs. 6-10."""

import math

import numpy as np
import pytest

from jaxpivot.arm.transmission import (
    cos_phi,
    direction_acceptable,
    end_velocity,
    gravity_in_plane,
    omega_from_velocity,
    planar_projection,
    planar_speed_for_omega,
    r_perp_world,
    wrap_angle,
)
from jaxpivot.errors import InvalidInputError

G = np.array([0.0, 0.0, -9.81])
# plane x horizontal (world x), plane y up (world z), plane z = world -y: experiment 1
R_EXP1 = np.column_stack([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])


def random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q @ np.diag(np.sign(np.diag(r)))
    return q if np.linalg.det(q) > 0 else -q


def vertical_plane_with_gravity_at(beta):
    """A vertical plane (z = world -y) whose in-plane gravity direction angle is beta."""
    a = math.atan2(-math.cos(beta), -math.sin(beta))
    x = [math.cos(a), 0.0, math.sin(a)]
    y = [-math.sin(a), 0.0, math.cos(a)]
    return np.column_stack([x, y, np.cross(x, y)])


def test_experiment_1_gravity():
    g_p, alpha = gravity_in_plane(R_EXP1)
    assert g_p == pytest.approx(9.81)
    assert alpha == pytest.approx(-math.pi / 2)


def test_experiment_2_alpha_gives_rest_at_minus_11_deg():
    R = vertical_plane_with_gravity_at(math.radians(-11.0))
    g_p, alpha = gravity_in_plane(R)
    assert g_p == pytest.approx(9.81)
    assert math.degrees(alpha) == pytest.approx(-169.0)
    assert math.degrees(wrap_angle(math.pi - alpha)) == pytest.approx(-11.0)


def test_tilted_plane_hand_computed():
    # plane tilted by 30 deg about plane x (horizontal): g_p = 9.81 cos 30, gravity still along -y
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    R = R_EXP1 @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    g_p, alpha = gravity_in_plane(R)
    assert g_p == pytest.approx(9.81 * c)
    assert alpha == pytest.approx(-math.pi / 2)
    # rotated by 20 deg about plane z: gravity direction beta = -90 - 20 deg, alpha = -70 deg
    c, s = math.cos(math.radians(20)), math.sin(math.radians(20))
    g_p, alpha = gravity_in_plane(R_EXP1 @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]))
    assert g_p == pytest.approx(9.81)
    assert math.degrees(alpha) == pytest.approx(-70.0)


def test_horizontal_plane_has_no_gravity():
    assert gravity_in_plane(np.eye(3)) == (0.0, 0.0)


def test_eq1_torque_matches_cross_product():
    """m g_p r sin(theta + alpha) equals the z-torque of gravity on the COM, for any plane."""
    rng = np.random.default_rng(0)
    m, r = 0.024, 0.084
    for _ in range(50):
        R, theta = random_rotation(rng), rng.uniform(-math.pi, math.pi)
        g_p, alpha = gravity_in_plane(R)
        com = r * R @ np.array([math.cos(theta), math.sin(theta), 0.0])
        torque_z = np.cross(com, m * G) @ R[:, 2]
        assert m * g_p * r * math.sin(theta + alpha) == pytest.approx(torque_z, abs=1e-12)


def test_r_perp_is_com_velocity_direction():
    rng = np.random.default_rng(1)
    R, theta, h = random_rotation(rng), 0.7, 1e-6
    com = lambda t: R @ np.array([math.cos(t), math.sin(t), 0.0])  # noqa: E731
    fd = (com(theta + h) - com(theta - h)) / (2 * h)
    np.testing.assert_allclose(r_perp_world(R, theta), fd, atol=1e-8)
    assert np.linalg.norm(r_perp_world(R, theta)) == pytest.approx(1.0)


def test_planar_projection_eq9():
    tilde, norm = planar_projection([0.0, 0.6, 0.8], R_EXP1)   # world y = plane -z
    np.testing.assert_allclose(tilde, [0.0, 0.8])
    assert norm == pytest.approx(0.8)
    assert planar_projection([0.0, 1.0, 0.0], R_EXP1)[1] == pytest.approx(0.0)


def test_end_velocity_round_trip():
    """Imposing v* for omega0* and re-deriving omega0 from v* (eq. 6) returns omega0*."""
    rng = np.random.default_rng(2)
    r, n = 0.084, 0
    while n < 100:
        R, theta = random_rotation(rng), rng.uniform(-math.pi, math.pi)
        d, w = rng.normal(size=3), rng.uniform(-20.0, 20.0)
        c = cos_phi(d, R, theta)
        if np.sign(c) != np.sign(w):                 # wrong direction for this rotation
            with pytest.raises(InvalidInputError):
                end_velocity(d, R, theta, r, w)
            continue
        if abs(c) < 0.05:                            # nearly orthogonal: huge speeds, skip
            continue
        v = end_velocity(d, R, theta, r, w)
        assert omega_from_velocity(v, R, theta, r) == pytest.approx(w, rel=1e-10)
        np.testing.assert_allclose(np.cross(v, d), 0.0, atol=1e-9)          # along direction
        assert planar_projection(v, R)[1] == pytest.approx(planar_speed_for_omega(w, c, r))
        n += 1


def test_end_velocity_rejects_bad_directions():
    with pytest.raises(InvalidInputError, match="no component"):
        end_velocity([0.0, 1.0, 0.0], R_EXP1, 0.0, 0.084, 2.0)      # along the closing axis
    with pytest.raises(InvalidInputError, match="same sign"):
        end_velocity([0.0, 0.0, -1.0], R_EXP1, 0.0, 0.084, 2.0)     # down, wants +rotation
    np.testing.assert_allclose(end_velocity([0, 0, -1.0], R_EXP1, 0.0, 0.084, -2.0),
                               [0, 0, -0.168])


def test_planar_speed_eq8():
    assert planar_speed_for_omega(2.0, 0.5, 0.084) == pytest.approx(0.336)
    assert planar_speed_for_omega(-2.0, -1.0, 0.084) == pytest.approx(0.168)
    assert planar_speed_for_omega(0.0, 0.0, 0.084) == 0.0
    with pytest.raises(InvalidInputError):
        planar_speed_for_omega(2.0, -0.5, 0.084)


@pytest.mark.parametrize("c, s, expected", [
    (1.0, 1.0, True), (0.5, 1.0, True), (0.7, 2.0, True), (0.49, 1.0, False),
    (0.0, 1.0, False), (-0.7, 1.0, False), (-0.7, -1.0, True), (-1.0, -3.0, True),
    (-0.3, -1.0, False), (0.9, -1.0, False),
])
def test_direction_acceptable_truth_table(c, s, expected):
    assert direction_acceptable(c, s) is expected


def test_direction_acceptable_range_and_errors():
    assert direction_acceptable(0.3, 1.0, cos_range=(0.2, 0.4))
    assert not direction_acceptable(0.9, 1.0, cos_range=(0.2, 0.4))
    with pytest.raises(InvalidInputError):
        direction_acceptable(0.9, 0.0)
    with pytest.raises(InvalidInputError):
        direction_acceptable(0.9, 1.0, cos_range=(0.8, 0.5))


def test_invalid_inputs():
    with pytest.raises(InvalidInputError):
        gravity_in_plane(2 * np.eye(3))
    with pytest.raises(InvalidInputError):
        r_perp_world(np.eye(3), float("nan"))
    with pytest.raises(InvalidInputError):
        omega_from_velocity([1.0, 0, 0], np.eye(3), 0.0, 0.0)
