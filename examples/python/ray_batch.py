"""Score grasp problems stored as Parquet columns on a Ray cluster with fop.solve_arrays.

    python examples/python/ray_batch.py IN OUT [--address ADDR] [--num-cpus N]

IN is a Parquet file or a directory of them (local, or ``s3://…`` for a cluster) with the
columns of docs/columnar.md: ``positions``, ``normals`` (M, 3), ``mu`` (M), ``wrench`` (6),
optionally ``tangents`` (M, 3), ``torsion``, ``max_normal``, ``min_normal`` (M, NaN = none)
and ``objective`` (string; default ``max_force``). ``scripts/problems-to-parquet.py`` makes
such a file from ``fop gen`` output or any JSON Lines problems.

Ray Data reads it (``read_parquet``), hands each batch to :func:`score` as numpy arrays
(``map_batches`` with ``batch_format="numpy"``: a fixed-shape tensor column arrives as one
dense (rows, M, 3) array), which solves the whole batch with one ``fop.solve_arrays`` call
per objective (no Python object per problem, the GIL released), and writes OUT, a directory
of Parquet part files (``write_parquet``), in input order, with the answer columns
``status``, ``value``, ``lower_bound``, ``forces``, ``dual``, ``newton_steps`` and ``error``,
after every input column that is not a solver input (``line``, ``name``, your own keys).

Without ``--address`` a local Ray instance is started (``--num-cpus`` CPUs, default all).
With ``--address`` (``auto``, ``ray://HEAD:10001`` or ``HEAD:6379``) the script joins that
cluster: every node needs the ``fop`` package (the nodes' image, or ``--runtime-env-pip
PATH_OR_WHEEL``), and IN and OUT must be reachable by the workers (a shared file system or
``s3://…``).
"""

import argparse
import os
import sys
import time

import numpy as np
import pyarrow as pa
import pyarrow.dataset
import ray

import fop

#: Solver inputs with their per-row shape (M = the contact count): (name, shape, required).
INPUT_COLUMNS = (
    ("positions", ("M", 3), True),
    ("normals", ("M", 3), True),
    ("mu", ("M",), True),
    ("wrench", (6,), True),
    ("tangents", ("M", 3), False),
    ("torsion", ("M",), False),
    ("max_normal", ("M",), False),
    ("min_normal", ("M",), False),
)
#: Every input column the answer does not carry over.
INPUT_NAMES = frozenset([c[0] for c in INPUT_COLUMNS] + ["objective"])
#: The columns :func:`score` adds, in order.
ANSWER_COLUMNS = ("status", "value", "lower_bound", "forces", "dual", "newton_steps", "error")


def _dense(x):
    """A float64 ndarray from a numeric array, or from an object array of per-row arrays
    (how Ray Data hands over list columns that are not fixed-shape tensors)."""
    if isinstance(x, np.ndarray) and x.dtype == object:
        return np.stack([_dense(e) for e in x]) if len(x) else np.empty((0,))
    return np.asarray(x, dtype=np.float64)


def _input(batch, name, shape, n, m):
    """Column ``name`` of the batch as a float64 array of shape (n, *shape), or ValueError."""
    want = (n,) + tuple(m if d == "M" else d for d in shape)
    text = "(rows, " + ", ".join(str(d) for d in shape) + ")"
    a = batch[name]
    if a.dtype == object:
        try:
            a = _dense(a)
        except (TypeError, ValueError) as e:
            raise ValueError(f"{name}: expected real numbers of shape {text} in every row "
                             f"(one M per dataset): {e}") from None
    if a.dtype.kind not in "fiu":
        raise ValueError(f"{name}: expected real numbers of shape {text}, got dtype {a.dtype}")
    if a.shape != want:
        raise ValueError(f"{name}: expected shape {text} with M = {m} (from positions), "
                         f"got {a.shape[1:]} per row")
    return a


def _arrow(a):
    """An Arrow array of a numpy column: a fixed-shape tensor for more than one dimension."""
    if a.ndim > 1:
        return pa.FixedShapeTensorArray.from_numpy_ndarray(np.ascontiguousarray(a))
    return pa.array(a)


def solve_columns(batch, rel_tol=1e-3, abs_tol=None, method="auto", threads=None):
    """Solves a batch (dict of numpy columns) and returns the answer columns as numpy arrays
    (``error`` an object array, None where there is none). One ``fop.solve_arrays`` call per
    objective in the batch; rows keep their order."""
    if "positions" not in batch:
        raise ValueError(f"positions: missing column (columns: {sorted(batch)})")
    n = len(batch["positions"])
    # M is the positions' second dimension; every other column must agree with it.
    first = _dense(batch["positions"][:1])
    if first.ndim != 3 or first.shape[2:] != (3,):
        raise ValueError(f"positions: expected shape (rows, M, 3), got {first.shape[1:]} per row")
    m = first.shape[1]
    args = {}
    for name, shape, required in INPUT_COLUMNS:
        if name in batch:
            args[name] = _input(batch, name, shape, n, m)
        elif required:
            raise ValueError(f"{name}: missing column (columns: {sorted(batch)})")
        else:
            args[name] = None
    objectives = batch.get("objective")
    if objectives is None:
        groups = [("max_force", slice(None))]
    else:
        names, inverse = np.unique(np.asarray(objectives, dtype=str), return_inverse=True)
        groups = [(names[0], slice(None))] if len(names) == 1 else [
            (o, np.flatnonzero(inverse == k)) for k, o in enumerate(names)]
    out = None
    for objective, rows in groups:
        # The optional arrays go in only when their column exists.
        part = {k: v[rows] for k, v in args.items() if v is not None}
        got = fop.solve_arrays(
            part.pop("positions"), part.pop("normals"), part.pop("mu"), part.pop("wrench"),
            objective=str(objective), rel_tol=rel_tol, abs_tol=abs_tol, method=method,
            threads=threads, **part,
        )
        error = np.full(len(got["value"]), None, dtype=object)
        for i, message in got["errors"]:
            error[i] = message
        got = {k: got[k] for k in ANSWER_COLUMNS if k != "error"} | {"error": error}
        if isinstance(rows, slice):
            out = got
            continue
        if out is None:
            out = {k: np.empty((n,) + v.shape[1:], dtype=v.dtype) for k, v in got.items()}
        for k, v in got.items():
            out[k][rows] = v
    return out


def score(batch, rel_tol, abs_tol, method, threads):
    """``map_batches`` function: numpy columns in, an Arrow table out (the carried-over
    columns, then the answer columns; ``forces`` and ``dual`` as fixed-shape tensors)."""
    answers = solve_columns(batch, rel_tol=rel_tol, abs_tol=abs_tol, method=method,
                            threads=threads)
    columns = {k: _arrow(np.asarray(v)) for k, v in batch.items() if k not in INPUT_NAMES}
    for k in ANSWER_COLUMNS:
        a = answers[k]
        columns[k] = pa.array(a, type=pa.string()) if k in ("status", "error") else _arrow(a)
    return pa.table(columns)


def run(path_in, path_out, rel_tol=1e-3, abs_tol=None, method="auto", batch_size=8192,
        cpus_per_task=1):
    """Scores ``path_in`` into the directory ``path_out`` on the connected Ray cluster;
    returns the number of answers written."""
    if "://" not in path_out and os.path.isdir(path_out) and os.listdir(path_out):
        raise SystemExit(f"ray_batch: {path_out} exists and is not empty; "
                         "write_parquet would add part files to it")
    # Part files numbered in input order.
    ray.data.DataContext.get_current().execution_options.preserve_order = True
    problems = ray.data.read_parquet(path_in)
    # A Parquet file is one read task, and the batch function runs in that task (operator
    # fusion): blocks of at most batch_size rows spread one file's batches over the CPUs.
    problems = problems.repartition(target_num_rows_per_block=batch_size)
    scored = problems.map_batches(
        score,
        batch_size=batch_size,
        batch_format="numpy",
        num_cpus=cpus_per_task,
        fn_kwargs={"rel_tol": rel_tol, "abs_tol": abs_tol, "method": method,
                   "threads": cpus_per_task},
    )
    scored.write_parquet(path_out)
    # The rows written, from the part files' metadata (counting the input first would run
    # the read an extra time).
    return pyarrow.dataset.dataset(path_out, format="parquet").count_rows()


def main(argv=None):
    ap = argparse.ArgumentParser(description="Score Parquet grasp problems on Ray with solve_arrays.")
    ap.add_argument("input", help="problems: a Parquet file or directory (docs/columnar.md)")
    ap.add_argument("output", help="answers: a directory of Parquet part files (new or empty)")
    ap.add_argument("--address", help="Ray cluster to join (default: start a local one)")
    ap.add_argument("--num-cpus", type=int, help="CPUs of the local instance (default all)")
    ap.add_argument("--rel-tol", type=float, default=1e-3)
    ap.add_argument("--abs-tol", type=float, default=None)
    ap.add_argument("--method", default="auto", choices=["auto", "primal-dual", "barrier"])
    ap.add_argument("--batch-size", type=int, default=8192,
                    help="problems per map_batches call (one solve_arrays call each)")
    ap.add_argument("--cpus-per-task", type=int, default=1,
                    help="CPUs each map task reserves and solve_arrays solves with")
    ap.add_argument("--runtime-env-pip", help="pip requirement installing fop on the workers")
    args = ap.parse_args(argv)

    runtime_env = {"pip": [args.runtime_env_pip]} if args.runtime_env_pip else None
    if args.address:
        ray.init(address=args.address, runtime_env=runtime_env, log_to_driver=False)
    else:
        ray.init(num_cpus=args.num_cpus, runtime_env=runtime_env, log_to_driver=False,
                 include_dashboard=False)
    start = time.perf_counter()
    try:
        n = run(args.input, args.output, rel_tol=args.rel_tol, abs_tol=args.abs_tol,
                method=args.method, batch_size=args.batch_size,
                cpus_per_task=args.cpus_per_task)
    finally:
        elapsed = time.perf_counter() - start
        ray.shutdown()
    print(f"scored {n} problems in {elapsed:.1f} s ({n / elapsed:.0f} per second)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
