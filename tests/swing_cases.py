"""Random pivot swings for the hinge tests (tests/test_replay.py, tests/test_replay_tail.py)
and the swing's batch tests (tests/test_swing_buckets.py, tests/test_cold_start.py)."""

from __future__ import annotations

import math

import numpy as np


def random_swings(n: int, seed: int, *, weak_every: int, omega_max: float):
    """``n`` random swings (theta0 rad, omega0 rad/s, d m, g_p m/s², alpha rad), each (n,);
    every ``weak_every``-th (the last of each group) grips very weakly under strong gravity,
    so that it creeps before it settles; omega0 uniform in ±``omega_max``."""
    rng = np.random.default_rng(seed)
    weak = np.arange(n) % weak_every == weak_every - 1
    theta0 = rng.uniform(-1.0, 1.0, n)
    omega0 = rng.uniform(-omega_max, omega_max, n)
    d = np.where(weak, rng.uniform(0.01887, 0.01889, n), rng.uniform(0.0165, 0.0187, n))
    g_p = np.where(weak, rng.uniform(8.0, 9.81, n), rng.uniform(0.0, 9.81, n))
    return theta0, omega0, d, g_p, rng.uniform(-math.pi, math.pi, n)
