#!/usr/bin/env bash
# Builds the QOCOGEN baseline into DIR: a Python venv with qocogen (under $TMPDIR, reused),
# the solver qocogen generates for the M = 5 max-force FOP sparsity (DIR/qoco_custom, never
# committed), the problem data of the 51 M = 5 optimal lines of tests/data/grasp-point.jsonl
# (DIR/problems.txt), and the timing driver compiled with -O3 -march=native (DIR/driver).
# Then checks the driver's answers against the references: DIR/check.tsv, exit 1 if any
# differs by more than 1e-5 relative.
#
#   scripts/qocogen/build.sh DIR [--bisect-iters K] [--abstol A] [--reltol R]
#
# Needs python3 (with venv and pip) and gcc. QOCOGEN_VERSION (default 0.1.9) picks the
# qocogen release; QOCOGEN_VENV the venv (default $TMPDIR/fop-qocogen-venv-VERSION).
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/../.." && pwd)
[[ $# -ge 1 ]] || { echo "usage: $0 DIR [--bisect-iters K] [--abstol A] [--reltol R]" >&2; exit 2; }
dir=$1
shift
settings=("$@")

mkdir -p "$dir"
version=${QOCOGEN_VERSION:-0.1.9}
tmp=${TMPDIR:-/tmp}
venv=${QOCOGEN_VENV:-$tmp/fop-qocogen-venv-$version}
cc=${CC:-gcc}

if [[ ! -x $venv/bin/python ]] || ! "$venv/bin/python" -c "import qocogen" 2>/dev/null; then
  echo "qocogen: creating $venv and installing qocogen==$version" >&2
  python3 -m venv "$venv"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check "qocogen==$version"
fi
installed=$("$venv/bin/python" -m pip show qocogen 2>/dev/null | sed -n 's/^Version: //p')
if [[ $installed != "$version" ]]; then
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check "qocogen==$version"
fi
"$venv/bin/python" -m pip freeze --disable-pip-version-check 2>/dev/null |
  grep -Ei '^(qocogen|qdldl|numpy|scipy)==' | tr '\n' ' ' > "$dir/versions.txt" || true
echo >> "$dir/versions.txt"

"$venv/bin/python" "$here/gen.py" "$root/tests/data/grasp-point.jsonl" "$dir" > "$dir/gen.log"
src=$dir/qoco_custom
"$cc" --version | head -n 1 >> "$dir/versions.txt"
# The generated sources warn (unused parameters, a static table in a header): kept in a log.
"$cc" -O3 -march=native -I "$src" -o "$dir/driver" "$here/driver.c" \
  "$src/qoco_custom.c" "$src/cone.c" "$src/utils.c" "$src/ldl.c" "$src/kkt.c" -lm \
  2> "$dir/cc.log"

"$dir/driver" "$dir/problems.txt" --check-only --results "$dir/check.tsv" "${settings[@]}" \
  > "$dir/check.json"
python3 "$here/bench.py" check "$dir/check.tsv"
