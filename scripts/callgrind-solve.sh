#!/usr/bin/env bash
# Instructions per cold solve, counted by callgrind (exact and repeatable, unlike time on a
# shared machine): `fop solve --threads 1` over the M = 5 optimal lines of a corpus, repeated
# 10 and 20 times. The difference of the two runs, divided by the extra lines, is the cost of
# one problem line end to end (parse, load, solve, write), free of start-up; the inclusive
# cost of `Solver::solve` gives the solve alone.
#
#   scripts/callgrind-solve.sh [corpus] [rel_tol] [contacts] [extra fop solve args…]
#
# Defaults: tests/data/grasp-point.jsonl, 1e-6, 5. Needs valgrind (runs the AVX2 path: it
# does not emulate AVX-512) and python3. Measures the `profiling` build (the release code with
# debug info, so callgrind names every function: target/profiling/fop); set FOP_BIN to
# measure another build of `fop`.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
corpus=${1:-tests/data/grasp-point.jsonl}
rel=${2:-1e-6}
m=${3:-5}
shift $(( $# < 3 ? $# : 3 ))
target_dir=$(cargo metadata --format-version 1 --no-deps \
    | sed -n 's/.*"target_directory":"\([^"]*\)".*/\1/p')
fop=${FOP_BIN:-$target_dir/profiling/fop}
if [ -z "${FOP_BIN:-}" ]; then
    cargo build --profile profiling -q -p fop-cli
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
python3 - "$corpus" "$m" "$work" <<'PY'
import json, sys
corpus, m, work = sys.argv[1], int(sys.argv[2]), sys.argv[3]
sel = []
for line in open(corpus):
    if not line.strip():
        continue
    d = json.loads(line)
    if len(d["problem"]["contacts"]) == m and d.get("reference", {}).get("status") == "optimal":
        sel.append(line.strip())
for k in (10, 20):
    with open(f"{work}/x{k}.jsonl", "w") as f:
        f.write("\n".join(sel * k) + "\n")
print(len(sel), file=open(f"{work}/n", "w"))
PY
n=$(cat "$work/n")
total() { callgrind_annotate "$1" 2>/dev/null | awk '/PROGRAM TOTALS/ {gsub(",", "", $1); print $1}'; }
solve() {
    callgrind_annotate --inclusive=yes "$1" 2>/dev/null \
        | awk '/fop::solver::Solver::solve_inner/ && !done {gsub(",", "", $1); print $1; done = 1}'
}
for k in 10 20; do
    valgrind --tool=callgrind --callgrind-out-file="$work/cg$k" "$fop" solve --threads 1 \
        --rel-tol "$rel" "$@" "$work/x$k.jsonl" > "$work/out$k" 2>/dev/null
done
t10=$(total "$work/cg10"); t20=$(total "$work/cg20")
s10=$(solve "$work/cg10"); s20=$(solve "$work/cg20")
python3 - "$n" "$t10" "$t20" "$s10" "$s20" <<'PY'
import sys
n, t10, t20, s10, s20 = (int(x) for x in sys.argv[1:])
print(f"{n} lines × 10 more: end to end {(t20 - t10) / (10 * n) / 1e3:.1f} k instructions per line, "
      f"solve {(s20 - s10) / (10 * n) / 1e3:.1f} k per solve")
PY
if [ -n "${CALLGRIND_KEEP:-}" ]; then
    cp "$work/cg20" "$CALLGRIND_KEEP"
fi
