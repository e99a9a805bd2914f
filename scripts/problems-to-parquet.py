#!/usr/bin/env python3
"""Turn JSON Lines grasp problems (`fop gen` output, docs/problem-format.md) into the Parquet
columns that examples/python/ray_batch.py and `fop.solve_arrays` read (docs/columnar.md).

    python scripts/problems-to-parquet.py IN.jsonl OUT.parquet [--split-by-m]

One file holds one contact count M: its array columns have one fixed shape ((M, 3), (M),
(6)), so that Ray Data hands them to a batch function as dense (rows, M, 3) arrays. Input
with several M is an error unless --split-by-m is given, which writes one file per M,
OUT-m<M>.parquet (OUT without its .parquet suffix), rows of each in input order.

Every line is checked against the problem format by `fop.Problem.from_json` first, so a bad
line stops the conversion with an error naming its line and field; blank lines are skipped
(line numbers still count them). Corpus lines ``{"problem": ..., "reference": ...}`` give
their problem. ``wrench_box`` is not a column (`fop solve` does not use it either).

Columns written: ``line`` (int64, 1-based input line), ``name`` (string, null without one),
``objective`` (string), ``positions``, ``normals`` ((M, 3) float64), ``mu`` ((M) float64),
``wrench`` ((6) float64), and, only if some contact has them, ``tangents`` ((M, 3); every
contact must then have one), ``torsion``, ``max_normal``, ``min_normal`` ((M) float64, NaN
where a contact has none). Array columns are Arrow's fixed-shape tensor type
(``arrow.fixed_shape_tensor``, row-major).
"""

import argparse
import json
import math
import pathlib
import sys

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

import fop

#: Optional per-contact numbers: NaN in the column where a contact has none.
OPTIONAL_SCALARS = ("torsion", "max_normal", "min_normal")


class ConversionError(Exception):
    """Input that cannot become columns; the message names the line and the field."""


def _tensor(values, shape):
    """A fixed-shape tensor column of float64 from a flat list of numbers."""
    a = np.asarray(values, dtype=np.float64).reshape((-1,) + shape)
    return pa.FixedShapeTensorArray.from_numpy_ndarray(a)


class Group:
    """The problems of one M, gathered as flat lists until written."""

    def __init__(self, m):
        self.m = m
        self.lines, self.names, self.objectives = [], [], []
        self.positions, self.normals, self.mu, self.wrench = [], [], [], []
        self.tangents = []
        self.with_tangent = None  # True/False once the first problem fixes it; its line
        self.first_line = None
        self.optional = {k: [] for k in OPTIONAL_SCALARS}
        self.has_optional = {k: False for k in OPTIONAL_SCALARS}

    def add(self, line, problem):
        contacts = problem["contacts"]
        tangents = [c.get("tangent") is not None for c in contacts]
        if self.with_tangent is None:
            self.with_tangent, self.first_line = tangents[0], line
        for i, has in enumerate(tangents):
            if has != self.with_tangent:
                raise ConversionError(
                    f"line {line}: contacts[{i}].tangent: "
                    f"{'given' if has else 'missing'}, but line {self.first_line} "
                    f"{'gives' if self.with_tangent else 'omits'} tangents: the tangents column "
                    "needs one for every contact of every problem of an M, or none")
        self.lines.append(line)
        self.names.append(problem.get("name"))
        self.objectives.append(problem.get("objective", "max_force"))
        for c in contacts:
            self.positions.extend(c["position"])
            self.normals.extend(c["normal"])
            self.mu.append(c["mu"])
            if self.with_tangent:
                self.tangents.extend(c["tangent"])
            for k in OPTIONAL_SCALARS:
                v = c.get(k)
                if v is None:
                    self.optional[k].append(math.nan)
                else:
                    self.optional[k].append(v)
                    self.has_optional[k] = True
        self.wrench.extend(problem["wrench"])

    def table(self):
        m = self.m
        cols = {
            "line": pa.array(self.lines, type=pa.int64()),
            "name": pa.array(self.names, type=pa.string()),
            "objective": pa.array(self.objectives, type=pa.string()),
            "positions": _tensor(self.positions, (m, 3)),
            "normals": _tensor(self.normals, (m, 3)),
            "mu": _tensor(self.mu, (m,)),
            "wrench": _tensor(self.wrench, (6,)),
        }
        if self.with_tangent:
            cols["tangents"] = _tensor(self.tangents, (m, 3))
        for k in OPTIONAL_SCALARS:
            if self.has_optional[k]:
                cols[k] = _tensor(self.optional[k], (m,))
        return pa.table(cols)


def read_groups(path):
    """The problems of ``path`` grouped by M (dict M -> Group, in order of first appearance)."""
    groups = {}
    with open(path, encoding="utf-8") as f:
        for line, text in enumerate(f, start=1):
            if not text.strip():
                continue
            try:
                doc = json.loads(text)
            except json.JSONDecodeError as e:
                raise ConversionError(f"line {line}: not JSON: {e}") from None
            if isinstance(doc, dict) and "problem" in doc and "contacts" not in doc:
                doc = doc["problem"]
                text = json.dumps(doc)
            try:
                # The format's own checks: fields, lengths, unknown names, finite numbers.
                fop.Problem.from_json(text, line=line)
            except fop.FormatError as e:
                raise ConversionError(str(e)) from None
            m = len(doc["contacts"])
            if m not in groups:
                groups[m] = Group(m)
            groups[m].add(line, doc)
    return groups


def output_paths(out, ms, split):
    """Where each M's file goes: OUT itself for one M, OUT-m<M>.parquet with --split-by-m."""
    out = pathlib.Path(out)
    if not split:
        if len(ms) > 1:
            raise ConversionError(
                f"the problems have {len(ms)} contact counts (M = {', '.join(map(str, ms))}); "
                "one file holds one M: pass --split-by-m for one file per M")
        return {ms[0]: out}
    stem = out.name[: -len(".parquet")] if out.name.endswith(".parquet") else out.name
    return {m: out.with_name(f"{stem}-m{m}.parquet") for m in ms}


def convert(path_in, path_out, split=False, row_group_size=65536):
    """Writes the Parquet file(s); returns a list of (path, M, rows)."""
    groups = read_groups(path_in)
    if not groups:
        raise ConversionError(f"{path_in}: no problems")
    paths = output_paths(path_out, sorted(groups), split)
    written = []
    for m, g in groups.items():
        pq.write_table(g.table(), paths[m], row_group_size=row_group_size)
        written.append((paths[m], m, len(g.lines)))
    return written


def main(argv=None):
    ap = argparse.ArgumentParser(description="JSON Lines grasp problems -> Parquet columns.")
    ap.add_argument("input", help="problems, JSON Lines (docs/problem-format.md)")
    ap.add_argument("output", help="the Parquet file to write")
    ap.add_argument("--split-by-m", action="store_true",
                    help="write one file per contact count M, OUTPUT-m<M>.parquet")
    ap.add_argument("--row-group-size", type=int, default=65536,
                    help="rows per Parquet row group (default 65536)")
    args = ap.parse_args(argv)
    try:
        written = convert(args.input, args.output, split=args.split_by_m,
                          row_group_size=args.row_group_size)
    except ConversionError as e:
        print(f"problems-to-parquet: {args.input}: {e}", file=sys.stderr)
        return 1
    for path, m, rows in written:
        print(f"{path}: {rows} problems, M = {m}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
