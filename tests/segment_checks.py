"""A timed segment checked against the arm's limits, for the re-pivot tests: one copy of the
dense check (test_repivot, test_repivot_turn)."""

from __future__ import annotations

import numpy as np


def rest_to_rest_within_limits(robot, segment, dt: float) -> np.ndarray:
    """Assert that ``segment``'s trajectory is feasible, starts and ends at rest and keeps the
    velocity, acceleration and motor-torque (RNEA) limits (1 % slack) at samples ``dt`` s
    apart; returns the sampled joints (m, n) for the caller's collision checks."""
    tr = segment.trajectory
    assert tr.feasible and not tr.final_velocity_nonzero
    t = np.linspace(0.0, tr.duration, int(tr.duration / dt) + 2)
    q, qd, qdd = tr.sample(t)
    assert np.allclose(qd[0], 0.0, atol=1e-9) and np.allclose(qd[-1], 0.0, atol=1e-9)
    assert np.all(np.abs(qd) <= robot.velocity_limits * 1.01)
    assert np.all(np.abs(qdd) <= robot.acceleration_limits * 1.01)
    tau = np.array([robot.motor_torque(*x) for x in zip(q, qd, qdd, strict=True)])
    assert np.all(np.abs(tau) <= robot.effort_limits * 1.01)
    return q
