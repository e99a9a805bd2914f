#!/usr/bin/env bash
# The QOCOGEN baseline (issue 18): generates with qocogen (pip, into a venv under $TMPDIR)
# the C solver for the M = 5 max-force FOP sparsity, compiles it with a small driver at
# -O3 -march=native, checks its answers on the 51 M = 5 optimal lines of
# tests/data/grasp-point.jsonl against the references (fails if any differs by more than
# 1e-5 relative), shows which bisect_iters QOCOGEN needs, and times update (A, b, G: the new
# contact matrices, wrench and μ) + solve per problem. See scripts/qocogen/README.md.
#
#   scripts/qocogen-bench.sh [--rounds R] [--bisect-iters K] [--abstol A] [--reltol R] [--keep]
#
# Defaults: 200 rounds over the 51 lines (alternating forward and backward), bisect_iters 10,
# abstol 1e-9, reltol 1e-6 (fop's abs_tol default and --rel-tol 1e-6). --keep leaves the
# generated solver and the results in the printed directory.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

rounds=200
keep=0
settings=(--bisect-iters 10 --abstol 1e-9 --reltol 1e-6)
set_setting() {
  local i
  for i in "${!settings[@]}"; do
    if [[ ${settings[$i]} == "$1" ]]; then settings[i + 1]=$2; fi
  done
}
while [[ $# -gt 0 ]]; do
  case "$1" in
    --rounds) rounds=$2; shift 2 ;;
    --bisect-iters | --abstol | --reltol) set_setting "$1" "$2"; shift 2 ;;
    --keep) keep=1; shift ;;
    *) sed -n '2,13p' "$0" >&2; exit 2 ;;
  esac
done

work="$(mktemp -d "${TMPDIR:-/tmp}/fop-qocogen.XXXXXX")"
cleanup() { if [[ $keep == 0 ]]; then rm -rf "$work"; else echo "kept: $work" >&2; fi; }
trap cleanup EXIT

echo "## QOCOGEN baseline: M = 5 max-force lines of tests/data/grasp-point.jsonl"
echo
echo "machine: $(lscpu | sed -n 's/^Model name: *//p' | head -n 1), $(nproc) cores;" \
  "load average $(cut -d' ' -f1-3 /proc/loadavg) (start); $(uname -sr); git $(git rev-parse --short HEAD 2>/dev/null || echo '?')"

scripts/qocogen/build.sh "$work" "${settings[@]}"
echo "versions: $(tr '\n' ' ' < "$work/versions.txt")"
echo "settings: ${settings[*]} (all others qocogen's defaults; no Ruiz equilibration generated)"
echo
echo "bisect_iters needed (check pass, same abstol/reltol):"
for k in 5 6 7 8 10 12 15; do
  sweep=("${settings[@]}")
  sweep[1]=$k
  "$work/driver" "$work/problems.txt" --check-only --results "$work/sweep-$k.tsv" \
    "${sweep[@]}" > /dev/null
  python3 scripts/qocogen/bench.py check "$work/sweep-$k.tsv" --label "  bisect_iters $k" \
    --report-only
done
echo
"$work/driver" "$work/problems.txt" --rounds "$rounds" "${settings[@]}" | tee "$work/timing.json"
python3 - "$work/timing.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
print(f"\nQOCOGEN update + solve: median {s['median_us']:.2f} µs per solve (mean "
      f"{s['mean_us']:.2f}, p10 {s['p10_us']:.2f}, p90 {s['p90_us']:.2f}) over {s['samples']} "
      f"solves ({s['rounds']} rounds x {s['problems']} lines); mean iterations "
      f"{s['mean_iters']:.2f}; status solved {s['status_solved']}/{s['problems']}")
PY
echo "load average $(cut -d' ' -f1-3 /proc/loadavg) (end)"
