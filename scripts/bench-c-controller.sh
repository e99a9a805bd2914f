#!/usr/bin/env bash
# Round trips of the C++ controller (examples/cpp/controller.cpp, through the installed
# libfop) against the Rust one (examples/controller.rs, fopd::Client), side by side: one
# `fopd run --mode event` daemon, ROUNDS rounds of SECONDS each per client, alternating in
# ABBA order so that a drift in the machine's load falls on both. Prints each run and the
# medians over the rounds (BENCHMARKS.md).
#
#   scripts/bench-c-controller.sh [ROUNDS] [SECONDS]      # default 10 rounds of 5 s
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
rounds="${1:-10}"
seconds="${2:-5}"
work="$(mktemp -d "${TMPDIR:-/tmp}/fop-c-bench.XXXXXX")"
pid=""
cleanup() {
  [ -n "$pid" ] && kill "$pid" 2>/dev/null && wait "$pid" 2>/dev/null
  rm -rf "$work"
}
trap cleanup EXIT

cargo build --release --locked --quiet -p fopd --bins
cargo build --release --locked --quiet -p fop-examples --example controller
scripts/install-c.sh --prefix "$work/prefix" >/dev/null
cmake -S examples/cpp -B "$work/cpp" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$work/prefix" >/dev/null
cmake --build "$work/cpp" --target controller >/dev/null
target="$(cargo metadata --format-version 1 --no-deps \
  | python3 -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])')/release"

svc="fop-c-bench-$$"
"$target/fopd" run --service "$svc" --mode event --no-log >"$work/fopd.log" 2>&1 &
pid=$!
sleep 2
run() {
  case "$1" in
    rust) "$target/examples/controller" --service "$svc" --seconds "$seconds" ;;
    cpp) "$work/cpp/controller" --service "$svc" --seconds "$seconds" ;;
  esac 2>/dev/null | grep -E "cycles in|round trip" | tr '\n' ' '
  echo
}
for r in $(seq 1 "$rounds"); do
  if [ $((r % 2)) -eq 1 ]; then order="rust cpp"; else order="cpp rust"; fi
  for who in $order; do
    echo "round $r $who: $(run "$who")" | tee -a "$work/runs.txt"
  done
done
python3 - "$work/runs.txt" <<'PY'
import re, statistics, sys
runs = {"rust": [], "cpp": []}
for line in open(sys.argv[1]):
    m = re.match(r"round \d+ (\w+): (.*)", line)
    if not m:
        continue
    d = dict(re.findall(r"(p50|p90|p99|mean) ([0-9.]+)", m.group(2)))
    a = re.search(r"(\d+) answers", m.group(2))
    d = {k: float(v) for k, v in d.items()}
    d["answers"] = float(a.group(1))
    runs[m.group(1)].append(d)
print(f"{'median over rounds':<22}{'answers':>10}{'p50 us':>10}{'p90 us':>10}{'p99 us':>10}{'mean us':>10}")
med = {}
for who in ("rust", "cpp"):
    med[who] = {k: statistics.median(r[k] for r in runs[who]) for k in ("answers", "p50", "p90", "p99", "mean")}
    m = med[who]
    print(f"{who:<22}{m['answers']:>10.0f}{m['p50']:>10.2f}{m['p90']:>10.2f}{m['p99']:>10.2f}{m['mean']:>10.2f}")
print("cpp / rust" + "".join(f"{med['cpp'][k] / med['rust'][k]:>10.3f}" for k in ("answers", "p50", "p90", "p99", "mean")).rjust(62))
PY
uptime
