"""The cost of ``fop.solve_arrays(..., gradients=True)`` against the plain call (BENCHMARKS.md,
"Issue 28"): the same N random grasps of M point contacts, both calls in each round, the
order alternating between rounds so neither side always runs on a warmer machine.

    python crates/fop-py/bench/gradients_bench.py --n 100000 --m 5 --rounds 5

Prints each round's times and ratio, and the median ratio.
"""

import argparse
import statistics
import time

import numpy as np

import fop


def random_grasps(n, m, seed):
    """N grasps of M point contacts on a sphere of radius 5 cm, normals inward, random
    wrenches (as in the Python tests): a mix of optimal and infeasible grasps."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, m, 3))
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    mu = rng.uniform(0.3, 1.0, size=(n, m))
    w = np.concatenate([rng.normal(0, 5, size=(n, 3)), rng.normal(0, 0.1, size=(n, 3))], axis=1)
    return 0.05 * d, -d, mu, w


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--m", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--rel-tol", type=float, default=1e-6)
    ap.add_argument("--objective", default="max_force")
    ap.add_argument("--seed", type=int, default=28)
    args = ap.parse_args()
    pos, nor, mu, w = random_grasps(args.n, args.m, args.seed)

    def run(gradients):
        t = time.perf_counter()
        out = fop.solve_arrays(pos, nor, mu, w, objective=args.objective, rel_tol=args.rel_tol, gradients=gradients)
        return time.perf_counter() - t, out

    run(True)  # warm-up (threads, caches)
    ratios = []
    for r in range(args.rounds):
        order = [False, True] if r % 2 == 0 else [True, False]
        times = {}
        for g in order:
            times[g], out = run(g)
        ratios.append(times[True] / times[False])
        print(f"round {r}: plain {times[False]:.3f} s, gradients {times[True]:.3f} s, ratio {ratios[-1]:.3f}")
    opt = (out["status"] == "optimal").sum()
    print(f"N = {args.n}, M = {args.m}, {args.objective}, rel_tol {args.rel_tol}: {opt} optimal; "
          f"median ratio {statistics.median(ratios):.3f} over {args.rounds} rounds")


if __name__ == "__main__":
    main()
