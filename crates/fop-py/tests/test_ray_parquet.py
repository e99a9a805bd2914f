"""The columnar path: `fop gen` -> scripts/problems-to-parquet.py -> examples/python/ray_batch.py
on a local Ray cluster (2 CPUs) -> Parquet answers. Every answer equals `fop.solve_arrays`
called directly on the same arrays (status, and the bits of value, lower_bound, forces, dual,
newton_steps), rows come back in input order, every status is decided, and the statuses are
those of `fop solve` on the JSON Lines input, with overlapping certified brackets.

FOP_RAY_PROBLEMS sets the number of M = 5 problems (default 2000; CI runs 10 000); a fifth as
many M = 2 soft-contact problems (torsion) go through a second file."""

import json
import os
import subprocess
import sys

import numpy as np

from conftest import ROOT, need

SCRIPT = ROOT / "examples" / "python" / "ray_batch.py"
CONVERT = ROOT / "scripts" / "problems-to-parquet.py"
DECIDED = {"optimal", "infeasible", "practically_infeasible"}
INPUTS = ("positions", "normals", "mu", "wrench", "tangents", "torsion", "max_normal", "min_normal")


def column(table, name):
    """A fixed-shape tensor (or plain) column as one numpy array."""
    col = table[name]
    if hasattr(col.type, "shape"):
        return np.concatenate([c.to_numpy_ndarray() for c in col.chunks])
    return col.to_numpy(zero_copy_only=False)


def bits(a):
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def problems(fop_bin, tmp_path, n):
    """JSON Lines of n M = 5 point-contact grasps, some with normal-force bounds, one
    with a setup error, and n/5 M = 2 soft-contact grasps (parallel_jaw), interleaved."""
    def gen(hand, count, seed):
        out = tmp_path / f"{hand}.jsonl"
        subprocess.run([str(fop_bin), "gen", "--hand", hand, "--count", str(count),
                        "--seed", str(seed), "-o", str(out)], check=True)
        return [json.loads(line) for line in out.read_text().splitlines()]

    palm = gen("four_finger_palm", n, 24)
    for k, p in enumerate(palm):
        if k % 5 == 1:  # an actuator limit and a minimum grip on some contacts
            p["contacts"][0]["max_normal"] = 20.0
            p["contacts"][2]["min_normal"] = 0.5
        if k % 5 == 3:  # at most 0.5 N per finger against a load of about 20 N: infeasible
            for c in p["contacts"]:
                c["max_normal"] = 0.5
    palm[7]["contacts"][0]["position"] = [1e16, 0, 0]  # rejected by the solver's setup: line 10
    jaw = gen("parallel_jaw", n // 5, 25)
    lines = []
    for k, p in enumerate(palm):
        lines.append(json.dumps(p))
        if k % 5 == 4:
            lines.append(json.dumps(jaw[k // 5]))
            lines.append("")  # blank lines count as lines but give no problem
    path = tmp_path / "in.jsonl"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_ray_batch_parquet_matches_solve_arrays(fop_bin, tmp_path):
    try:
        import pyarrow.parquet as pq
        import ray  # noqa: F401
    except ImportError:
        need(False, "ray and pyarrow (pip install 'ray[data]' pyarrow)")
    import fop

    n = int(os.environ.get("FOP_RAY_PROBLEMS", "2000"))
    jsonl = problems(fop_bin, tmp_path, n)
    ref = subprocess.run([str(fop_bin), "solve", str(jsonl)], capture_output=True, text=True)
    assert ref.returncode == 1, ref.stderr  # the one problem with a setup error
    by_line = {r["line"]: r for r in map(json.loads, ref.stdout.splitlines())}

    parquet = tmp_path / "in.parquet"
    conv = subprocess.run([sys.executable, str(CONVERT), str(jsonl), str(parquet), "--split-by-m"],
                          capture_output=True, text=True)
    assert conv.returncode == 0, conv.stderr
    files = {5: tmp_path / "in-m5.parquet", 2: tmp_path / "in-m2.parquet"}
    assert sorted(tmp_path.glob("in-m*.parquet")) == sorted(files.values())

    for m, path in files.items():
        src = pq.read_table(path)
        rows = src.num_rows
        assert rows == (n if m == 5 else n // 5)
        assert set(src.column_names) == (
            {"line", "name", "objective", "positions", "normals", "mu", "wrench", "tangents"}
            | ({"max_normal", "min_normal"} if m == 5 else {"torsion"}))
        out_dir = tmp_path / f"out-m{m}"
        run = subprocess.run(
            [sys.executable, str(SCRIPT), str(path), str(out_dir), "--num-cpus", "2",
             "--batch-size", "1024"],
            capture_output=True, text=True, timeout=1200,
        )
        assert run.returncode == 0, run.stderr[-4000:]
        got = pq.read_table(out_dir)
        assert got.column_names == ["line", "name", "status", "value", "lower_bound", "forces",
                                    "dual", "newton_steps", "error"]
        lines = column(got, "line")
        np.testing.assert_array_equal(lines, column(src, "line"))  # input order
        assert column(got, "name").tolist() == column(src, "name").tolist()

        args = {k: column(src, k) for k in INPUTS if k in src.column_names}
        want = fop.solve_arrays(args.pop("positions"), args.pop("normals"), args.pop("mu"),
                                args.pop("wrench"), threads=2, **args)
        status = column(got, "status")
        assert status.tolist() == want["status"].tolist()
        for k in ("value", "lower_bound", "forces", "dual"):
            np.testing.assert_array_equal(bits(column(got, k)), bits(want[k]), err_msg=k)
        assert column(got, "forces").shape == (rows, m, 4 if m == 2 else 3)
        np.testing.assert_array_equal(column(got, "newton_steps"), want["newton_steps"])
        assert str(got.schema.field("newton_steps").type) == "uint32"
        error = column(got, "error")
        assert [(i, e) for i, e in enumerate(error) if e is not None] == want["errors"]

        # Decided statuses; the one bad problem (line 10, in the M = 5 file) is an error.
        bad = np.flatnonzero(status == "error")
        assert [int(lines[i]) for i in bad] == ([10] if m == 5 else [])
        if m == 5:
            assert error[bad[0]].startswith("contacts[0].position: magnitude above 1e15"), error[bad[0]]
        assert set(status[status != "error"]) <= DECIDED
        assert (status == "optimal").sum() > rows // 4  # parallel_jaw: about 40 %
        if m == 5:  # every fifth problem, from the 0.5 N limits
            infeasible = np.isin(status, ["infeasible", "practically_infeasible"])
            assert np.count_nonzero(infeasible) >= n // 5

        # The same statuses as `fop solve` and overlapping certified brackets.
        value, lower = column(got, "value"), column(got, "lower_bound")
        for i, line in enumerate(lines):
            r = by_line[int(line)]
            assert r["status"] == status[i], (line, r, status[i])
            if status[i] == "optimal":
                assert max(r["lower_bound"], lower[i]) <= min(r["value"], value[i]) * (1 + 1e-12), line


def test_problems_to_parquet_rejects_mixed_m_and_bad_lines(fop_bin, tmp_path):
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        need(False, "pyarrow")
    lines = []
    for hand in ("three_finger_palm", "parallel_jaw"):  # M = 4, M = 2
        gen = tmp_path / f"{hand}.jsonl"
        subprocess.run([str(fop_bin), "gen", "--count", "2", "--seed", "1", "--hand", hand,
                        "-o", str(gen)], check=True)
        lines += gen.read_text().splitlines()

    def convert(text, *extra):
        src = tmp_path / "x.jsonl"
        src.write_text(text)
        return subprocess.run([sys.executable, str(CONVERT), str(src), str(tmp_path / "x.parquet"),
                               *extra], capture_output=True, text=True)

    r = convert("\n".join(lines) + "\n")
    assert r.returncode == 1 and "M = 2, 4" in r.stderr and "--split-by-m" in r.stderr, r.stderr
    r = convert("\n".join(lines) + "\n", "--split-by-m")
    assert r.returncode == 0, r.stderr
    import pyarrow.parquet as pq
    for m in (2, 4):
        t = pq.read_table(tmp_path / f"x-m{m}.parquet")
        assert t["positions"].type.shape == [m, 3]
        assert column(t, "line").tolist() == ([3, 4] if m == 2 else [1, 2])
        assert ("torsion" in t.column_names) == (m == 2)
    bad = json.loads(lines[0])
    bad["contacts"][1]["maxnormal"] = 3.0
    r = convert(lines[0] + "\n\n" + json.dumps(bad) + "\n")
    assert r.returncode == 1 and "line 3" in r.stderr and "maxnormal" in r.stderr, r.stderr
    no_tangent = json.loads(lines[0])
    del no_tangent["contacts"][2]["tangent"]
    r = convert(lines[0] + "\n" + json.dumps(no_tangent) + "\n")
    assert r.returncode == 1 and "line 2: contacts[2].tangent: missing" in r.stderr, r.stderr
