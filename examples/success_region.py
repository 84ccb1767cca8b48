"""Where does a new object land? A success-region study over finger distance and omega0.

The object: a 20 cm plastic bar of 40 g (not the paper's 17 cm, 24 g one). For one stop (the
in-plane gravity and alpha of the paper's exp2, g_p = 9.7 m/s^2, alpha = -169 deg, the object
held at 24 deg) sweep the finger distance d and the initial angular velocity omega0, and map
where the swing comes to rest within 3 deg of 0 deg. Writes ``success_region.png`` (the map)
and prints the share of the grid that succeeds and the band of omega0 that works at a few d.

    python examples/success_region.py            # 200 x 400 swings
    python examples/success_region.py --quick    # 20 x 40 (what the test suite runs)
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import jaxpivot as jp

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--quick", action="store_true", help="a small grid")
ap.add_argument("--out", default="success_region.png", help="the figure's file")
args = ap.parse_args()
jp.enable_compilation_cache()  # optional: compiled kernels kept for the next run

# A bar of 20 cm x 2 cm, 40 g, held 1 cm from its end; the same thickness between the fingers
# (d0) and the same friction as the paper's object. SI units throughout.
length, width, mass = 0.20, 0.02, 0.040
r = length / 2 - 0.01                          # m, pivot (finger contact) to the centre of mass
inertia = mass * (length**2 + width**2) / 12   # kg m^2 about the centre of mass
obj = jp.ObjectParams.paper().replace(inertia=inertia, mass=mass, r=r)

n_d, n_w = (20, 40) if args.quick else (200, 400)
d = np.linspace(0.0160, obj.d0 - 2e-4, n_d)        # m, up to just inside d0 (no grip beyond)
omega0 = np.linspace(-21.0, 0.0, n_w)               # rad/s, swinging toward smaller angles
res = jp.sweep(obj, {"d": d, "omega0": omega0},
               {"theta0": np.deg2rad(24.0), "g_p": 9.7, "alpha": np.deg2rad(-169.0)},
               theta_d=0.0, delta=np.deg2rad(3.0))  # fmt: skip

ok = np.asarray(res.success)                       # (n_d, n_w) bool
print(f"{ok.mean() * 100:.1f} % of the (d, omega0) grid lands within 3 deg of 0 deg")
for i in np.linspace(0, n_d - 1, min(n_d, 5)).astype(int):
    w = omega0[ok[i]]
    band = f"omega0 in [{w.min():+.2f}, {w.max():+.2f}] rad/s" if w.size else "none"
    print(f"  d = {d[i] * 1e3:.2f} mm: {band}")
res.figure().savefig(Path(args.out), dpi=100)
print(f"wrote {args.out}")
