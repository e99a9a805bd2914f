#!/usr/bin/env bash
# fop beside its two baselines on the 51 M = 5 max-force lines of tests/data/grasp-point.jsonl
# (5 contacts, optimal reference), in one run (issue 18):
#
# - fop: `target/release/fop solve --threads 1 --rel-tol 1e-6` on the lines repeated REPS
#   times (alternately forward and backward); the figure is each line's `solve_time_us`
#   (Solver::load + solve_cold, no JSON), its iterations `newton_steps`;
# - clarabel 0.11 (examples/measure/clarabel_m5.rs): `update_b` + solve on a solver per line,
#   and `update_A` + `update_b` + solve on one solver for all lines, REPS rounds each;
# - QOCOGEN (scripts/qocogen/): update_A/b/G + qoco_custom_solve, REPS rounds.
#
# ROUNDS rounds; round r runs the three in the order fop, clarabel, QOCOGEN when r is odd
# and backward when it is even, so that a drift in the machine's load falls on all of them.
# Every contender's answers are checked against the references (relative error ≤ 1e-5).
# Prints each round's summaries, then a table of the medians over the rounds and the ratios,
# with the machine and its load average.
#
#   scripts/bench-baselines.sh [--rounds ROUNDS] [--reps REPS] [--bisect-iters K] [--keep]
#
# Defaults: 7 rounds, 200 repetitions per contender and round, QOCOGEN bisect_iters 10
# (abstol 1e-9, reltol 1e-6). Needs the Rust toolchain, python3 (venv, pip) and gcc.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

rounds=7
reps=200
bisect=10
keep=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --rounds) rounds=$2; shift 2 ;;
    --reps) reps=$2; shift 2 ;;
    --bisect-iters) bisect=$2; shift 2 ;;
    --keep) keep=1; shift ;;
    *) sed -n '2,22p' "$0" >&2; exit 2 ;;
  esac
done
qoco_settings=(--bisect-iters "$bisect" --abstol 1e-9 --reltol 1e-6)

work="$(mktemp -d "${TMPDIR:-/tmp}/fop-baselines.XXXXXX")"
cleanup() { if [[ $keep == 0 ]]; then rm -rf "$work"; else echo "kept: $work" >&2; fi; }
trap cleanup EXIT

machine() {
  echo "- CPU: $(lscpu | sed -n 's/^Model name: *//p' | head -n 1), $(nproc) cores" \
    "($(lscpu | sed -n 's/^Thread(s) per core: *//p') thread(s) per core), $(uname -sr)"
}
load() { cut -d' ' -f1-3 /proc/loadavg; }

echo "## fop vs clarabel vs QOCOGEN, M = 5 max-force lines of tests/data/grasp-point.jsonl"
echo
machine
echo "- load average at the start: $(load)"
echo "- git $(git rev-parse --short HEAD 2>/dev/null || echo '?'), $(rustc --version)"
echo

echo "building fop and examples/measure/clarabel_m5.rs (cargo build --release) ..." >&2
nice -n 10 cargo build --release --quiet -p fop-cli -p fop-workspace --example clarabel_m5
target="$(cargo metadata --format-version 1 --no-deps |
  python3 -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])')/release"
echo "building the QOCOGEN baseline ..." >&2
scripts/qocogen/build.sh "$work/qocogen" "${qoco_settings[@]}" >&2
echo "- QOCOGEN: $(tr '\n' ' ' < "$work/qocogen/versions.txt")"
echo "- QOCOGEN settings: ${qoco_settings[*]} (the rest qocogen's defaults, no Ruiz)"
echo

corpus=tests/data/grasp-point.jsonl
python3 scripts/qocogen/bench.py lines "$corpus" "$work/fop-input.jsonl" "$reps"
summaries="$work/rounds.jsonl"
: > "$summaries"

run() {
  case "$1" in
    fop)
      local t0 t1 rc=0
      t0=$(date +%s%N)
      "$target/fop" solve --threads 1 --rel-tol 1e-6 "$work/fop-input.jsonl" \
        > "$work/fop-out.jsonl" 2> "$work/fop-err.log" || rc=$?
      t1=$(date +%s%N)
      if [[ $rc -gt 1 ]]; then cat "$work/fop-err.log" >&2; exit 1; fi
      python3 scripts/qocogen/bench.py fop-summary "$work/fop-out.jsonl" "$corpus" \
        "$(( (t1 - t0) / 1000 ))e-6"
      ;;
    clarabel) "$target/examples/clarabel_m5" --rounds "$reps" --mode both ;;
    qocogen)
      "$work/qocogen/driver" "$work/qocogen/problems.txt" --rounds "$reps" "${qoco_settings[@]}"
      ;;
  esac
}

order=(fop clarabel qocogen)
for r in $(seq 1 "$rounds"); do
  if (( r % 2 == 1 )); then seq_=("${order[@]}"); else seq_=(qocogen clarabel fop); fi
  echo "round $r ($(load)): ${seq_[*]}" >&2
  for c in "${seq_[@]}"; do
    run "$c" | tee -a "$summaries" >&2
  done
done

echo "### Medians over $rounds rounds ($reps repetitions of the 51 lines per contender and round)"
echo
python3 scripts/qocogen/bench.py table "$summaries"
echo
echo "- load average at the end: $(load)"
