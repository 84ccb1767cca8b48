"""Fit the friction of an object from a trial log, then plan with the estimate.

The trial log shipped with jaxpivot as ``trials`` (``jaxpivot/data/trials.csv``, installed with
the package: ``jaxpivot.resources.trial_log_file("trials")``) holds 40 swings of exp2's object
(theta0, omega0, d, g_p, alpha and the camera's final angle theta_f, in SI units and radians;
see ``jaxpivot.fit.trials`` for the columns). It stands in for a real log: it was made by
``jaxpivot.fit.synthetic.simulate_trials`` (seed 7) from an object whose mu is 1.3x and
sigma_k 0.8x the scene's nominal values, with 1 deg of camera noise. This script fits the
viscous and Coulomb coefficients (mu, sigma_k) by nonlinear least squares, prints them with
their standard errors, and plans exp2 with the fitted object instead of the scene's nominal
one.

    python examples/fit_and_plan.py            # fit, then plan exp2
    python examples/fit_and_plan.py --quick    # the same (the log is small already)
"""

from __future__ import annotations

import argparse

import numpy as np

import jaxpivot as jp
from jaxpivot.resources import trial_log_file

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--quick", action="store_true", help="accepted for symmetry with the others")
ap.add_argument("--log", default=str(trial_log_file("trials")))
args = ap.parse_args()
jp.enable_compilation_cache()  # optional: compiled kernels kept for the next run

# What is known of the object (geometry, mass, d0) and a starting guess for the friction: the
# nominal coefficients of the scene's object.
scene = jp.load_scene("exp2")
known = scene.object.params
trials = jp.load_trials(args.log, known)
fit = jp.fit_friction(trials, known, fit=("mu", "sigma_k"))
print(fit.summary())
fitted = fit.params
for name in ("mu", "sigma_k"):
    print(f"{name}: nominal {getattr(known, name):.5g}, fitted {getattr(fitted, name):.5g}")

plan = jp.plan_task(scene, params=fitted)
p = plan.pivot
print(f"exp2 with the fitted object: {plan.strategy}, d = {p.d * 1e3:.1f} mm, "
      f"predicted theta_f = {np.rad2deg(p.theta_f):+.2f} deg (wanted {np.rad2deg(p.theta_d):.0f})")
