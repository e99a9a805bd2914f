"""The Python benchmark of BENCHMARKS.md ("Issue 12"): fop from Python against the Rust API on
the same problems, and cvxpy + clarabel from Python on the same grasps.

    fop gen --count 20000 --seed 3 -o /tmp/grasps.jsonl
    cargo build --release -p fop-py --example batch_bench
    python crates/fop-py/bench/bench.py /tmp/grasps.jsonl --rust target/release/examples/batch_bench

Each round runs the Rust program (``batch_bench``: ``BatchSolver::solve_with`` and
``Solver::new`` + ``solve`` per problem) and then the same measurements from Python, so the
two sides alternate on a noisy machine; the report gives each round's ratio and the median.

- throughput: ``fop.solve_arrays`` (all cores) in problems/s vs the Rust batch;
- overhead: ``fop.solve`` per problem (one thread) minus the Rust ``Solver::new`` + ``solve``;
- cvxpy + clarabel (``--cvxpy N`` problems): the same FOP (max_force) as a cvxpy problem,
  built and solved per grasp, and as one parametrised (DPP) problem re-solved per grasp.
"""

import argparse
import json
import statistics
import subprocess
import sys
import time

import numpy as np

import fop


def load(path):
    problems = [fop.Problem.from_json(line) for line in open(path) if line.strip()]
    m = problems[0].num_contacts
    assert all(p.num_contacts == m for p in problems), "solve_arrays needs one M"
    assert all(not c.is_soft for p in problems for c in p.contacts), "point contacts only"
    pos = np.array([[c.position for c in p.contacts] for p in problems])
    nor = np.array([[c.normal for c in p.contacts] for p in problems])
    with_tangents = all(c.tangent is not None for p in problems for c in p.contacts)
    tan = np.array([[c.tangent for c in p.contacts] for p in problems]) if with_tangents else None
    mu = np.array([[c.mu for c in p.contacts] for p in problems])
    w = np.array([p.wrench for p in problems])
    return problems, (pos, nor, mu, w, tan)


def python_round(problems, arrays, repeats, rel_tol):
    pos, nor, mu, w, tan = arrays
    n = len(problems)
    rates = []
    for _ in range(repeats):
        t = time.perf_counter()
        out = fop.solve_arrays(pos, nor, mu, w, tangents=tan, rel_tol=rel_tol)
        rates.append(n / (time.perf_counter() - t))
    batch_rates = []
    for _ in range(repeats):
        t = time.perf_counter()
        fop.solve_batch(problems, rel_tol=rel_tol)
        batch_rates.append(n / (time.perf_counter() - t))
    means = []
    for _ in range(repeats):
        solve = fop.solve
        t = time.perf_counter()
        for p in problems:
            solve(p, rel_tol=rel_tol)
        means.append((time.perf_counter() - t) * 1e6 / n)
    return {
        "arrays_per_s": statistics.median(rates),
        "batch_per_s": statistics.median(batch_rates),
        "single_us": statistics.median(means),
        "sum_value": float(np.nansum(np.where(np.isfinite(out["value"]), out["value"], 0.0))),
    }


def rust_round(binary, path, repeats, rel_tol):
    run = subprocess.run([binary, path, str(repeats), str(rel_tol)], capture_output=True,
                         text=True, check=True)
    lines = [json.loads(x) for x in run.stdout.splitlines()]
    batch = next(x for x in lines if x["bench"] == "batch")
    single = next(x for x in lines if x["bench"] == "single")
    return {"batch_per_s": batch["median_per_s"], "single_us": single["median_us"],
            "sum_value": batch["sum_value"]}


def cvxpy_fop(m):
    """The max_force FOP of m point contacts as a parametrised cvxpy problem (global-frame
    forces F_i: ‖(I − n nᵀ)F_i‖ ≤ μ nᵀF_i, Σ F_i + w_f = 0, Σ p_i × F_i + w_τ = 0)."""
    import cvxpy as cp

    F = cp.Variable((m, 3))
    t = cp.Variable()
    proj = [cp.Parameter((3, 3)) for _ in range(m)]  # I − n nᵀ
    mun = [cp.Parameter(3) for _ in range(m)]  # μ n
    skew = [cp.Parameter((3, 3)) for _ in range(m)]  # p×
    wf, wt = cp.Parameter(3), cp.Parameter(3)
    cons = [sum(F[i] for i in range(m)) + wf == 0,
            sum(skew[i] @ F[i] for i in range(m)) + wt == 0]
    for i in range(m):
        cons += [cp.norm(proj[i] @ F[i]) <= mun[i] @ F[i], cp.norm(F[i]) <= t]
    prob = cp.Problem(cp.Minimize(t), cons)

    def set_params(p):
        for i, c in enumerate(p.contacts):
            n = c.normal / np.linalg.norm(c.normal)
            proj[i].value = np.eye(3) - np.outer(n, n)
            mun[i].value = c.mu * n
            x, y, z = c.position
            skew[i].value = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
        wf.value = p.wrench[:3]
        wt.value = p.wrench[3:]

    return prob, set_params


def cvxpy_bench(problems, count, rel_tol):
    import cvxpy as cp

    sub = problems[:count]
    m = sub[0].num_contacts
    ref = fop.solve_batch(sub, rel_tol=1e-8)
    opts = {"solver": cp.CLARABEL}
    # Built and solved per grasp.
    t = time.perf_counter()
    for p in sub:
        prob, set_params = cvxpy_fop(m)
        set_params(p)
        prob.solve(**opts)
    build_us = (time.perf_counter() - t) * 1e6 / len(sub)
    # One parametrised problem, re-solved per grasp (cvxpy's fast path).
    prob, set_params = cvxpy_fop(m)
    set_params(sub[0])
    prob.solve(**opts)  # compiles once
    values, statuses, solver_us = [], [], []
    t = time.perf_counter()
    for p in sub:
        set_params(p)
        prob.solve(**opts)
        values.append(prob.value)
        statuses.append(prob.status)
        solver_us.append(prob.solver_stats.solve_time * 1e6)
    dpp_us = (time.perf_counter() - t) * 1e6 / len(sub)
    agree = worst = 0
    for s, v, r in zip(statuses, values, ref):
        if r.status == "optimal" and s == "optimal":
            agree += 1
            worst = max(worst, abs(v - r.value) / r.value)
        elif r.status in ("infeasible", "practically_infeasible") and s.startswith("infeasible"):
            agree += 1
    fop_times = []
    for _ in range(3):
        t = time.perf_counter()
        for p in sub:
            fop.solve(p, rel_tol=rel_tol)
        fop_times.append((time.perf_counter() - t) * 1e6 / len(sub))
    fop_us = statistics.median(fop_times)
    return {"problems": len(sub), "build_solve_us": build_us, "dpp_resolve_us": dpp_us,
            "clarabel_solve_us": statistics.median(solver_us), "fop_solve_us": fop_us,
            "status_agree": agree, "worst_rel_value_diff_vs_fop_1e-8": worst}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("problems")
    ap.add_argument("--rust", required=True, help="path of the batch_bench example binary")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--rel-tol", type=float, default=1e-3)
    ap.add_argument("--cvxpy", type=int, default=500, help="problems for cvxpy (0: skip)")
    args = ap.parse_args()

    problems, arrays = load(args.problems)
    print(f"{len(problems)} problems, M = {problems[0].num_contacts}, rel_tol {args.rel_tol}, "
          f"fop {fop.__version__}, numpy {np.__version__}", flush=True)
    python_round(problems[:500], tuple(None if a is None else a[:500] for a in arrays), 1,
                 args.rel_tol)  # warm-up
    ratios, overheads = [], []
    for r in range(args.rounds):
        rust = rust_round(args.rust, args.problems, args.repeats, args.rel_tol)
        py = python_round(problems, arrays, args.repeats, args.rel_tol)
        assert abs(rust["sum_value"] - py["sum_value"]) <= 1e-9 * abs(rust["sum_value"]), (rust, py)
        ratio = py["arrays_per_s"] / rust["batch_per_s"]
        overhead = py["single_us"] - rust["single_us"]
        ratios.append(ratio)
        overheads.append(overhead)
        print(f"round {r + 1}: rust batch {rust['batch_per_s']:.0f}/s, solve_arrays "
              f"{py['arrays_per_s']:.0f}/s ({ratio:.3f}), solve_batch {py['batch_per_s']:.0f}/s "
              f"({py['batch_per_s'] / rust['batch_per_s']:.3f}); rust single "
              f"{rust['single_us']:.2f} us, fop.solve {py['single_us']:.2f} us "
              f"(+{overhead:.2f} us)", flush=True)
    print(f"median: solve_arrays / Rust batch = {statistics.median(ratios):.3f} "
          f"(min {min(ratios):.3f}); fop.solve overhead = {statistics.median(overheads):.2f} us "
          f"(max {max(overheads):.2f})")
    if args.cvxpy:
        c = cvxpy_bench(problems, args.cvxpy, args.rel_tol)
        print("cvxpy + clarabel:", json.dumps(c))
    return 0


if __name__ == "__main__":
    sys.exit(main())
