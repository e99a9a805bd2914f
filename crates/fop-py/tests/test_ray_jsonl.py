"""examples/python/ray_jsonl.py on a local Ray cluster (2 CPUs): its output equals `fop solve`
on the same file, line for line (apart from solve_time_us), bad lines included.

FOP_RAY_PROBLEMS sets the number of generated problems (default 2000; CI runs 10 000)."""

import json
import os
import subprocess
import sys

from conftest import ROOT, need

SCRIPT = ROOT / "examples" / "python" / "ray_jsonl.py"


def records(path):
    out = []
    for line in path.read_text().splitlines():
        r = json.loads(line)
        r.pop("solve_time_us")
        out.append(r)
    return out


def test_ray_jsonl_matches_fop_solve(fop_bin, tmp_path):
    try:
        import ray  # noqa: F401
    except ImportError:
        need(False, "ray (pip install 'ray[data]')")
    n = int(os.environ.get("FOP_RAY_PROBLEMS", "2000"))
    gen = tmp_path / "gen.jsonl"
    subprocess.run([str(fop_bin), "gen", "--count", str(n), "--seed", "12", "-o", str(gen)], check=True)
    lines = gen.read_text().splitlines()
    good = json.loads(lines[0])
    setup = dict(good, contacts=[dict(good["contacts"][0], position=[1e16, 0, 0])] + good["contacts"][1:])
    bad_mu = dict(good, contacts=[dict(good["contacts"][0], mu=-1)])
    # A blank line, a syntax error, a format error and a setup error among the problems.
    lines[3:3] = ["", '{"contacts": [', json.dumps(bad_mu), json.dumps(setup), "   "]
    problems = tmp_path / "in.jsonl"
    problems.write_text("\n".join(lines) + "\n")
    ref = subprocess.run([str(fop_bin), "solve", str(problems)], capture_output=True, text=True)
    assert ref.returncode == 2, ref.stderr  # the bad lines are input errors
    (tmp_path / "ref.jsonl").write_text(ref.stdout)
    out = tmp_path / "out.jsonl"
    run = subprocess.run(
        [sys.executable, str(SCRIPT), str(problems), str(out), "--num-cpus", "2", "--batch-size", "1024"],
        capture_output=True, text=True, timeout=1200,
    )
    assert run.returncode == 0, run.stderr[-4000:]
    got, want = records(out), records(tmp_path / "ref.jsonl")
    assert len(got) == len(want) == n + 3
    for g, w in zip(got, want):
        assert g == w
    assert [r["status"] for r in got[3:6]] == ["error"] * 3
    assert got[5]["error"].startswith("setup: contacts[0].position: magnitude above 1e15")
    assert sum(r["status"] == "optimal" for r in got) > n // 2
