"""The public swing's lane buckets: batches of many sizes, compiled per bucket or per shape.

    .venv/bin/python benchmarks/swing_buckets.py             # 2 runs of each variant
    .venv/bin/python benchmarks/swing_buckets.py --runs 1

``swing`` / ``rest_angle`` compile one program per input signature. The library runs a
concrete batch in its lane bucket (``jaxpivot.pivot.batching.to_lanes``: a single case in the
0-d program, batches up to 4096 lanes in powers of two from 256, larger ones in whole chunks
of 2048; theta0's padding NaN; under 512 lanes one program, where packing changes nothing).
The baseline, in the same run, is the code before the buckets: the swing kernel called on the
inputs as they come, each shape's first run in its plain loop and the later ones packed.

Each variant runs, in one fresh process with the persistent compilation cache off, a user's
session: ``SIZES`` batches of random paper-object swings, each size called twice (its plain
and its packed program). Reported: the session's wall time, the programs compiled, and the
warm median of ``--repeats`` calls at 1000, 10k and 100k lanes (the padding's cost). The two
variants' rest angles must agree to 1e-12 rad.
"""

from __future__ import annotations

import argparse
import json
import statistics

from _coldstart_common import env_for, run_python

SIZES = (1, 3, 10, 40, 100, 150, 300, 700, 1000, 1500, 3000, 5000, 10_000)

CODE = """
import json, statistics, sys, time
import numpy as np, jax
import jaxpivot as jp
from jaxpivot.pivot import dynamics as D
from jaxpivot.pivot.integrator_options import integrator_options

exact, sizes, repeats = sys.argv[1] == "exact", json.loads(sys.argv[2]), int(sys.argv[3])
if exact:  # before the buckets every batch size had its plain and its packed program
    D.PACK_FROM = 0
P = jp.ObjectParams.paper()
OPTS = {**integrator_options(1e-6, 1e-8, 4000, float("inf")), "trace": False}

def cases(n, seed):
    rng = np.random.default_rng(seed)
    return (rng.uniform(-1, 1, n), rng.uniform(-21, 21, n), rng.uniform(0.0171, 0.0187, n),
            rng.uniform(0, 9.81, n), rng.uniform(-np.pi, np.pi, n))

def run(args):
    if not exact:
        return D.swing(P, *args).theta_f
    with jax.enable_x64(True):  # the code before the buckets: the kernel on the shapes given
        return D._swing_kernel(P, D._prepare(P, *args, strict=False), OPTS).theta_f

t = time.perf_counter()
theta = {}
for n in sizes:
    for _ in range(2):
        theta[n] = np.asarray(run(cases(n, n))).ravel().tolist()
session = time.perf_counter() - t
warm = {}
for n in (1000, 10_000, 100_000):
    args = cases(n, 1)
    jax.block_until_ready(run(args)); jax.block_until_ready(run(args))
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(run(args))
        ts.append(time.perf_counter() - t0)
    warm[n] = statistics.median(ts)
print(json.dumps({"session": session, "programs": D._swing_jit._cache_size(), "warm": warm,
                  "theta": theta}))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=2, help="fresh processes per variant")
    ap.add_argument("--repeats", type=int, default=15, help="warm calls per batch size")
    a = ap.parse_args()
    env = env_for(None)
    got = {"exact": [], "bucketed": []}
    for _ in range(a.runs):  # the variants alternate, each in a fresh process
        for name in got:
            _, _, out = run_python(["-c", CODE, name, json.dumps(SIZES), str(a.repeats)], env)
            got[name].append(json.loads(out.strip().splitlines()[-1]))
    worst = max(abs(x - y) for b, e in zip(got["bucketed"], got["exact"], strict=True)
                for n in b["theta"] for x, y in zip(b["theta"][n], e["theta"][n], strict=True)
                if x == x)  # fmt: skip
    print(f"sizes {list(SIZES)}, each twice; cache off; {a.runs} run(s) per variant, medians\n")
    print("| variant | session s | programs | warm 1k ms | warm 10k ms | warm 100k ms |")
    print("|---|---:|---:|---:|---:|---:|")
    med = {}
    for name, runs in got.items():
        med[name] = [statistics.median(r["session"] for r in runs),
                     statistics.median(r["programs"] for r in runs),
                     *(statistics.median(r["warm"][k] for r in runs) * 1e3
                       for k in ("1000", "10000", "100000"))]  # fmt: skip
        m = med[name]
        print(f"| {name} | {m[0]:.1f} | {m[1]:.0f} | {m[2]:.2f} | {m[3]:.2f} | {m[4]:.1f} |")
    r = [b / e for b, e in zip(med["bucketed"], med["exact"], strict=True)]
    print(f"| bucketed / exact | {r[0]:.2f} | {r[1]:.2f} | {r[2]:.2f} | {r[3]:.2f} | {r[4]:.2f} |")
    print(f"\nlargest |theta_f difference| between the variants: {worst:.2e} rad")
    if worst > 1e-12:
        raise SystemExit("the variants' rest angles differ")


if __name__ == "__main__":
    main()
