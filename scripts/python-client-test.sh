#!/usr/bin/env bash
# Round trip of the Python client (fop.daemon from crates/fop-py, run by
# examples/python/fopd_client.py; iceoryx2 from PyPI) against the fopd daemon, in both server
# modes. Creates a venv (or reuses FOPD_PY_VENV), installs the fop package with its daemon
# extra, builds and starts the daemon, runs the client with --check, stops the daemon with
# SIGTERM, checks that the MCAP log was finished. Exits non-zero on any failure.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"
VENV="${FOPD_PY_VENV:-${TMPDIR:-/tmp}/fopd-py-venv}"
PY="${PYTHON:-python3}"

echo "== venv $VENV"
if [ ! -x "$VENV/bin/python" ]; then
    "$PY" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check --progress-bar off "$ROOT/crates/fop-py[daemon]"

echo "== building fopd"
(cd "$ROOT" && cargo build --quiet --release -p fopd --bin fopd)
BIN="$TARGET/release/fopd"

WORK="$(mktemp -d)"
PID=""
cleanup() {
    if [ -n "$PID" ] && kill -0 "$PID" 2>/dev/null; then
        kill -KILL "$PID" 2>/dev/null || true
        wait "$PID" 2>/dev/null || true
    fi
    rm -rf "$WORK"
}
trap cleanup EXIT

for MODE in event busy; do
    SERVICE="fopd-pytest/$$-$MODE-$(date +%s%N)"
    LOGDIR="$WORK/logs-$MODE"
    echo "== daemon ($MODE mode) on $SERVICE"
    "$BIN" run --service "$SERVICE" --mode "$MODE" --log-dir "$LOGDIR" >"$WORK/summary-$MODE.json" 2>"$WORK/daemon-$MODE.err" &
    PID=$!
    echo "== python client"
    if ! "$VENV/bin/python" "$ROOT/examples/python/fopd_client.py" --service "$SERVICE" --check; then
        echo "python client check FAILED ($MODE mode)" >&2
        cat "$WORK/daemon-$MODE.err" >&2
        exit 1
    fi
    kill -TERM "$PID"
    if ! wait "$PID"; then
        echo "daemon did not exit cleanly on SIGTERM ($MODE mode)" >&2
        cat "$WORK/daemon-$MODE.err" >&2
        exit 1
    fi
    PID=""
    # 1 register + 50 solves + 1 rejected register + 1 unregister (close).
    if ! grep -q '"requests":53' "$WORK/summary-$MODE.json"; then
        echo "unexpected daemon summary: $(cat "$WORK/summary-$MODE.json")" >&2
        exit 1
    fi
    if ! grep -q '"dropped":0' "$WORK/summary-$MODE.json"; then
        echo "the logger dropped records: $(cat "$WORK/summary-$MODE.json")" >&2
        exit 1
    fi
    ls "$LOGDIR"/*.mcap >/dev/null
    echo "== $MODE mode ok: $(cat "$WORK/summary-$MODE.json")"
done
echo "python client test passed"
