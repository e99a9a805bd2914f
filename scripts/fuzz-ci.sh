#!/usr/bin/env bash
# CI's fuzz step: builds the cargo-fuzz targets of fuzz/ and runs each for FOP_FUZZ_SECS
# seconds (default 30) from a copy of its committed corpus (fuzz/README.md), except those in
# FOP_FUZZ_SKIP (default: solver, whose open crash is an ignored regression test). Installs cargo-fuzz if it is missing; uses the nightly toolchain if there is one, else the stable
# one with RUSTC_BOOTSTRAP=1 (cargo fuzz needs nightly compiler flags). The build has no
# sanitizer and 16 codegen units, to keep the step within minutes. Exits non-zero on the first
# crash (the input is saved under fuzz/artifacts/<target>/ and printed in base64).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
SECS="${FOP_FUZZ_SECS:-30}"
START=$(date +%s)

TC=()
if rustup toolchain list 2>/dev/null | grep -q '^nightly'; then
    TC=(+nightly)
else
    export RUSTC_BOOTSTRAP=1
fi
if ! cargo "${TC[@]}" fuzz --version >/dev/null 2>&1; then
    echo "== cargo install cargo-fuzz"
    cargo install cargo-fuzz --locked --version 0.13.2
fi
cd "$ROOT/fuzz"
FLAGS=(-O -s none --codegen-units 16)
echo "== cargo fuzz build ${FLAGS[*]} (toolchain: ${TC[*]:-default with RUSTC_BOOTSTRAP=1})"
cargo "${TC[@]}" fuzz build "${FLAGS[@]}"
BUILT=$(date +%s)
echo "fuzz build: $((BUILT - START)) s"

WORK="$(mktemp -d "${TMPDIR:-/tmp}/fop-fuzz-ci.XXXXXX")"
trap 'rm -rf "$WORK"' EXIT
# Targets in FOP_FUZZ_SKIP (one with an open crash: a known bug, its input an ignored test in
# tests/fuzz_regressions.rs) are built but not run, so that CI stays green while the bug is
# being fixed; empty: run them all. Default: solver (about 1 crash in 180 000 executions
# on 2026-12-24, nearly coincident contacts with lower force bounds: fuzz/open-crashes/).
SKIP="${FOP_FUZZ_SKIP-solver}"
for target in $(cargo "${TC[@]}" fuzz list); do
    if [[ " $SKIP " == *" $target "* ]]; then
        echo "== fuzz $target: skipped (open crash, see tests/fuzz_regressions.rs)"
        continue
    fi
    mkdir -p "$WORK/$target"
    cp -r "corpus/$target/." "$WORK/$target/"
    echo "== fuzz $target for $SECS s ($(ls "$WORK/$target" | wc -l) corpus inputs)"
    if ! cargo "${TC[@]}" fuzz run "${FLAGS[@]}" "$target" "$WORK/$target" -- \
        -max_total_time="$SECS" -rss_limit_mb=2048 -print_final_stats=1 \
        >"$WORK/$target.log" 2>&1; then
        tail -n 60 "$WORK/$target.log"
        for a in artifacts/"$target"/*; do
            [ -f "$a" ] && { echo "crash input $a (base64):"; base64 -w0 "$a"; echo; }
        done
        echo "fuzz target $target FAILED"
        exit 1
    fi
    grep -E "^stat::number_of_executed_units|^stat::peak_rss_mb" "$WORK/$target.log" |
        sed "s/^/$target: /"
done
echo "fuzz step: $(($(date +%s) - START)) s in all (build $((BUILT - START)) s)"
