"""Score a JSON Lines file of grasp problems on a Ray cluster with fop.

    python examples/python/ray_jsonl.py IN.jsonl OUT.jsonl [--address ADDR]

Reads IN.jsonl (one problem per line, docs/problem-format.md; corpus lines
``{"problem": ..., "reference": ...}`` too) with Ray Data, solves each batch of lines with
``fop.solve_batch`` inside ``map_batches`` (on every core the task was given, GIL released),
and writes OUT.jsonl: one line per problem, in input order, with the fields of ``fop solve``
(``name``, ``line``, ``status``, ``outcome``, ``value``, ``lower_bound``, ``forces``,
``forces_global``, ``dual``, ``newton_steps``, ``solve_time_us``; ``error`` for problems that
could not be solved). Apart from ``solve_time_us`` the lines are the ones ``fop solve IN.jsonl``
prints with the same tolerances.

Without ``--address`` a local Ray instance is started (``--num-cpus`` CPUs, default all).
With ``--address`` (``auto``, or ``ray://HEAD:10001``, or ``HEAD:6379``) the script joins
that cluster: every node needs the ``fop`` package (``pip install ./crates/fop-py`` in the
nodes' image, or ``--runtime-env-pip PATH_OR_WHEEL``), and IN.jsonl must be readable by the
workers (a shared file system or ``s3://…``). OUT.jsonl is written by the driver.

Ray Data's own writers produce a directory of part files; to get one file in input order
the driver streams the ordered result (``preserve_order``) into OUT.jsonl.
"""

import argparse
import json
import sys
import time

import ray

import fop


def _error_line(line, message):
    """The ``fop solve`` result line of a problem that could not be read."""
    record = {
        "name": None, "line": line, "status": "error", "outcome": "error", "error": message,
        "objective": None, "value": None, "lower_bound": None, "forces": None,
        "forces_global": None, "dual": None, "newton_steps": None, "solve_time_us": None,
    }
    return json.dumps(record, ensure_ascii=False, separators=(",", ":"))


def score(batch, rel_tol, abs_tol, method, threads):
    """``map_batches`` function: rows ``id`` (0-based line index) and ``text`` (the line) in,
    rows ``json`` (the result line) out; blank lines give no row, as in ``fop solve``."""
    lines = []
    problems = []
    slots = []
    for index, text in zip(batch["id"], batch["text"]):
        if not text.strip():
            continue
        line = int(index) + 1
        try:
            problems.append(fop.Problem.from_json(text, line=line))
            slots.append((len(lines), line))
            lines.append(None)
        except fop.FormatError as e:
            lines.append(_error_line(line, str(e)))
    solutions = fop.solve_batch(problems, rel_tol=rel_tol, abs_tol=abs_tol, method=method,
                                threads=threads)
    for (k, line), p, s in zip(slots, problems, solutions):
        lines[k] = s.to_json(name=p.name, line=line)
    return {"json": lines}


def run(path_in, path_out, rel_tol=1e-3, abs_tol=None, method="auto", batch_size=4096,
        cpus_per_task=1, blocks=None):
    """Scores ``path_in`` into ``path_out`` on the connected Ray cluster; returns the number of
    result lines written."""
    ctx = ray.data.DataContext.get_current()
    ctx.execution_options.preserve_order = True
    text = ray.data.read_text(path_in, drop_empty_lines=False)
    n = text.count()
    if blocks is None:
        cpus = int(ray.cluster_resources().get("CPU", 1))
        blocks = max(1, min(-(-n // batch_size), 4 * cpus))
    # Line numbers: zip the lines with their 0-based index (row order is kept).
    rows = ray.data.range(n, override_num_blocks=blocks).zip(text)
    scored = rows.map_batches(
        score,
        batch_size=batch_size,
        batch_format="numpy",
        num_cpus=cpus_per_task,
        fn_kwargs={"rel_tol": rel_tol, "abs_tol": abs_tol, "method": method,
                   "threads": cpus_per_task},
    )
    written = 0
    with open(path_out, "w", encoding="utf-8") as out:
        for b in scored.iter_batches(batch_size=None, batch_format="numpy"):
            for line in b["json"]:
                out.write(line)
                out.write("\n")
                written += 1
    return written


def main(argv=None):
    ap = argparse.ArgumentParser(description="Score a JSON Lines file of grasp problems on Ray.")
    ap.add_argument("input", help="problems, JSON Lines")
    ap.add_argument("output", help="results, JSON Lines (the fields of `fop solve`)")
    ap.add_argument("--address", help="Ray cluster to join (default: start a local one)")
    ap.add_argument("--num-cpus", type=int, help="CPUs of the local instance (default all)")
    ap.add_argument("--rel-tol", type=float, default=1e-3)
    ap.add_argument("--abs-tol", type=float, default=None)
    ap.add_argument("--method", default="auto", choices=["auto", "primal-dual", "barrier"])
    ap.add_argument("--batch-size", type=int, default=4096, help="problems per solve_batch call")
    ap.add_argument("--cpus-per-task", type=int, default=1,
                    help="CPUs each map task reserves and solves with")
    ap.add_argument("--blocks", type=int, help="blocks to split the input into (default 4 per CPU)")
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
                cpus_per_task=args.cpus_per_task, blocks=args.blocks)
    finally:
        elapsed = time.perf_counter() - start
        ray.shutdown()
    print(f"scored {n} problems in {elapsed:.1f} s ({n / elapsed:.0f} per second)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
