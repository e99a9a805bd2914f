#!/usr/bin/env python3
"""Helpers of scripts/qocogen-bench.sh and scripts/bench-baselines.sh (standard library only).

    bench.py check RESULTS.tsv [--label TEXT] [--report-only]
        The QOCOGEN driver's check results (name, status, iterations, objective, reference):
        prints how many lines are solved to the reference and exits 1 if any objective
        differs from its reference by more than 1e-5 relative (unless --report-only).
    bench.py lines CORPUS OUT REPS
        Writes the M = 5 optimal lines of CORPUS to OUT, REPS times, forward in even
        repetitions and backward in odd ones (the input of `fop solve`).
    bench.py fop-summary FOP_OUTPUT CORPUS WALL_SECONDS
        Summarises `fop solve` result lines as one JSON line: per-line solve_time_us
        statistics, mean newton_steps, lines solved to the reference, wall time per line.
    bench.py table ROUNDS.jsonl
        The side-by-side table of scripts/bench-baselines.sh from its per-round summaries.
"""

import json
import math
import statistics
import sys

M = 5
REF_TOL = 1e-5  # "solved to the reference": relative error at most this


def rel_err(value, ref):
    if value is None or not math.isfinite(value):
        return math.inf
    return abs(value - ref) / abs(ref)


def m5_lines(corpus):
    """(NAME:LINE, the line, reference value) of every M = 5 optimal line of CORPUS (names
    repeat in the corpus; the line number makes them unique, as in gen.py)."""
    out = []
    with open(corpus) as f:
        for number, raw in enumerate(f, start=1):
            if not raw.strip():
                continue
            d = json.loads(raw)
            p, ref = d["problem"], d.get("reference", {})
            if len(p["contacts"]) == M and ref.get("status") == "optimal":
                out.append((f"{p.get('name') or 'line'}:{number}", raw.rstrip("\n"),
                            ref["value"]))
    return out


def rep_order(count, rep):
    """The order of the lines in repetition `rep` of the `lines` output."""
    return range(count) if rep % 2 == 0 else range(count - 1, -1, -1)


def check(args):
    label = "QOCOGEN"
    if "--label" in args:
        label = args[args.index("--label") + 1]
    rows = []
    with open(args[0]) as f:
        for line in f:
            name, status, iters, obj, ref = line.rstrip("\n").split("\t")
            rows.append((name, status, int(iters), float(obj), float(ref)))
    errs = [rel_err(obj, ref) for _, _, _, obj, ref in rows]
    bad = [(r, e) for r, e in zip(rows, errs) if not e <= REF_TOL]
    n = len(rows)
    status_ok = sum(r[1] == "solved" for r in rows)
    within6 = sum(e <= 1e-6 for e in errs)
    iters = statistics.mean(r[2] for r in rows)
    print(f"{label}: status solved {status_ok}/{n}; within {REF_TOL:g} of the reference "
          f"{n - len(bad)}/{n} (within 1e-6: {within6}); max relative error {max(errs):.2e}; "
          f"mean iterations {iters:.2f}")
    for (name, status, it, obj, ref), e in bad:
        print(f"  {name}: {status} after {it} iterations, {obj!r} vs reference {ref!r} "
              f"(relative error {e:.2e})")
    if bad and "--report-only" not in args:
        print(f"{label}: {len(bad)} answers disagree with the reference beyond {REF_TOL:g}",
              file=sys.stderr)
        sys.exit(1)


def lines(args):
    corpus, out, reps = args[0], args[1], int(args[2])
    ls = m5_lines(corpus)
    with open(out, "w") as f:
        for r in range(reps):
            for k in rep_order(len(ls), r):
                f.write(ls[k][1] + "\n")


def quantiles(t):
    t = sorted(t)
    n = len(t)
    return t[n // 2], sum(t) / n, t[n // 10], t[(9 * n) // 10]


def fop_summary(args):
    out, corpus, wall = args[0], args[1], float(args[2])
    sel = m5_lines(corpus)
    refs = {n: v for n, _, v in sel}
    times, steps, first = [], [], {}
    with open(out) as f:
        results = [json.loads(line) for line in f]
    if not results or len(results) % len(sel):
        raise SystemExit("fop-summary: the fop output is not whole repetitions of the lines")
    # Input line i (1-based) of the `lines` output is selected line rep_order(...)[j].
    for r in results:
        rep, j = divmod(r["line"] - 1, len(sel))
        name = sel[rep_order(len(sel), rep)[j]][0]
        if not name.startswith(f"{r['name']}:"):
            raise SystemExit(f"fop-summary: input line {r['line']} is not {name}")
        times.append(r["solve_time_us"])
        steps.append(r["newton_steps"])
        first.setdefault(name, r)
    errs = {n: rel_err(r.get("value"), refs[n]) for n, r in first.items()}
    solved = sum(first[n]["status"] == "optimal" and errs[n] <= REF_TOL for n in refs)
    for n in refs:
        if not (first[n]["status"] == "optimal" and errs[n] <= REF_TOL):
            print(f"fop: {n}: {first[n]['status']}, value {first[n].get('value')} vs "
                  f"reference {refs[n]!r}", file=sys.stderr)
    median, mean, p10, p90 = quantiles(times)
    print(json.dumps({
        "solver": "fop", "problems": len(refs), "samples": len(times),
        "median_us": round(median, 4), "mean_us": round(mean, 4), "p10_us": round(p10, 4),
        "p90_us": round(p90, 4), "mean_iters": round(statistics.mean(steps), 3),
        "solved": solved, "max_rel_err": float(f"{max(errs.values()):.3e}"),
        "wall_us_per_line": round(wall * 1e6 / len(times), 3),
    }))


ROWS = [
    ("fop", "fop", "`fop solve --threads 1 --rel-tol 1e-6`: per-line `solve_time_us` "
     "(Solver::load + solve_cold)"),
    ("clarabel update_b", "clarabel/update_b", "clarabel 0.11: `update_b` + `solve`, one "
     "solver per line (set up beforehand)"),
    ("clarabel update_A+b", "clarabel/update_ab", "clarabel 0.11: `update_A` + `update_b` + "
     "`solve`, one solver for all lines"),
    ("QOCOGEN", "qocogen", "qocogen-generated C: `update_A` + `update_b` + `update_G` + "
     "`qoco_custom_solve`, one workspace"),
]


def key(s):
    return s["solver"] + ("/" + s["mode"] if "mode" in s else "")


def table(args):
    by = {}
    with open(args[0]) as f:
        for line in f:
            s = json.loads(line)
            by.setdefault(key(s), []).append(s)
    rounds = max(len(v) for v in by.values())
    print(f"Median µs per solve: the median over {rounds} rounds of each round's median over "
          "all its solves (51 lines × the repetitions of a round); 'range' is the smallest "
          "and largest round median.\n")
    print("| contender | what one timed solve is | median µs / solve | range over rounds | "
          "mean iterations | solved to reference (≤ 1e-5) | max rel. error |")
    print("|---|---|---:|---:|---:|---:|---:|")
    med = {}
    for label, k, what in ROWS:
        if k not in by:
            continue
        v = by[k]
        meds = [s["median_us"] for s in v]
        med[k] = statistics.median(meds)
        solved = min(s.get("solved", s.get("status_solved", 0)) for s in v)
        err = max(s.get("max_rel_err", math.nan) for s in v)
        print(f"| {label} | {what} | {med[k]:.2f} | {min(meds):.2f}–{max(meds):.2f} | "
              f"{v[0]['mean_iters']:.2f} | {solved}/{v[0]['problems']} | {err:.1e} |")
    if "fop" in by and "wall_us_per_line" in by["fop"][0]:
        walls = [s["wall_us_per_line"] for s in by["fop"]]
        print(f"\nfop wall time per line (whole `fop solve` process: start-up, JSON parse, "
              f"solve, output, divided by the lines): median {statistics.median(walls):.2f} µs.")
    print("\n| ratio | of the medians | median of the per-round ratios |")
    print("|---|---:|---:|")
    for label, k, _ in ROWS[1:]:
        if k not in by or "fop" not in by:
            continue
        per_round = [o["median_us"] / f["median_us"] for o, f in zip(by[k], by["fop"])]
        print(f"| {label} / fop | {med[k] / med['fop']:.2f}× | "
              f"{statistics.median(per_round):.2f}× |")
    if "qocogen" in by and "clarabel/update_b" in by:
        print(f"| QOCOGEN / clarabel update_b | "
              f"{med['qocogen'] / med['clarabel/update_b']:.2f}× | |")


def main():
    if len(sys.argv) < 2:
        raise SystemExit(__doc__)
    cmd, args = sys.argv[1], sys.argv[2:]
    {"check": check, "lines": lines, "fop-summary": fop_summary, "table": table}.get(
        cmd, lambda _: sys.exit(__doc__))(args)


if __name__ == "__main__":
    main()
