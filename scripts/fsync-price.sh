#!/usr/bin/env bash
# What fopd's fsync period costs (issue 26, BENCHMARKS.md): for --fsync-ms 0, 1000, 100 and
# 10, in ROUNDS interleaved rounds (default 2), starts `fopd run --fsync-ms N` on a fresh log
# directory, streams one `fopd client --count 5000 --rate-hz 1000` at it, stops it with
# SIGTERM and prints the client's round trip and the daemon's fsync and hand-over figures.
# Needs a release build (`cargo build --release -p fopd`) and python3.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
B="${FOPD_BIN:-$ROOT/target/release/fopd}"
ROUNDS="${ROUNDS:-2}"
for round in $(seq 1 "$ROUNDS"); do
    for ms in 0 1000 100 10; do
        svc="fsync-price-$$-$round-$ms"
        dir="$(mktemp -d "${TMPDIR:-/tmp}/fop-fsync-price.XXXXXX")"
        "$B" run --service "$svc" --log-dir "$dir" --fsync-ms "$ms" >"$dir/summary.json" 2>"$dir/err.log" &
        pid=$!
        sleep 1.5
        c="$("$B" client --service "$svc" --count 5000 --rate-hz 1000 | tail -1)"
        kill -TERM "$pid"
        wait "$pid"
        s="$(tail -1 "$dir/summary.json")"
        python3 - "$round" "$ms" "$c" "$s" <<'PY'
import json, sys
r, ms, c, s = sys.argv[1:]
c = json.loads(c); s = json.loads(s); l = s["log"]; f = l["fsync"]; t = c["round_trip_us"]
print(f"round {r} fsync_ms {ms:>5}: client ok {c['ok']} late {c['late']} "
      f"rtt p50 {t['p50']:.1f} p99 {t['p99']:.1f} p99.9 {t['p999']:.1f} max {t['max']:.1f} us | "
      f"fsyncs {f['fsyncs']} mean {f['mean_us']:.0f} max {f['max_us']:.0f} us | "
      f"sync_lag_max {l['sync_lag_max_us']:.0f} us synced_late {l['synced_late']} records {l['records']}")
PY
        rm -rf "$dir"
    done
done
