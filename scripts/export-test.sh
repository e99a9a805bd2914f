#!/usr/bin/env bash
# The ROS 2 bag, CSV and JSON Lines exports of `fop replay --export`, read back by the Python
# ROS 2 readers: creates a venv with rosbags, mcap and mcap-ros2-support, then runs the
# fop-log test `export` (a real daemon and clients write a log, the replay exports it as
# `fop replay --export` does) with FOP_CHECK_PYTHON pointing at that venv, so the test also runs
# scripts/check_export.py (both readers must give the logged values). Exits non-zero on any
# failure.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${FOP_EXPORT_VENV:-${TMPDIR:-/tmp}/fop-export-venv}"
PY="${PYTHON:-python3}"

echo "== venv $VENV"
if [ ! -x "$VENV/bin/python" ]; then
    "$PY" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check \
    "rosbags==0.11.9" "mcap==1.6.0" "mcap-ros2-support==0.6.0" "lz4==4.4.5" "zstandard==0.26.0"

echo "== fop replay --export, checked by rosbags and mcap-ros2-support"
cd "$ROOT"
FOP_CHECK_PYTHON="$VENV/bin/python" cargo test --release -p fop-log --test export -- --nocapture
echo "export test passed"
