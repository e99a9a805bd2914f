#!/usr/bin/env python3
"""Generate the QOCOGEN baseline solver and its problem data from a fop corpus file.

    gen.py CORPUS OUTDIR

Selects the corpus lines whose problem has 5 contacts and whose reference status is
"optimal" (all max_force, point contacts: anything else stops the script), writes each as
the SOCP QOCO solves,

    minimise  c'x  subject to  A x = b,  G x + s = h,  s in C,

with x = (f_1, ..., f_5, sigma) (n = 16; f_i the local force (f_x, f_y, f_z)),
A = [A_1 ... A_5 0] (6 x 16), A_i = [R_i; [p_i]x R_i], b = -w (torques about the origin),
and C = 5 friction cones Q3 on (mu_i f_z,i, f_x,i, f_y,i) followed by 5 magnitude cones Q4 on
(sigma, f_i) (G = -(the selections), h = 0; m = 35), c = e_sigma. Then

- OUTDIR/qoco_custom/ : the solver qocogen.generate_solver generates for that sparsity
  (template data: the first selected problem);
- OUTDIR/problems.txt : every selected problem's A, b and G values in the CSC order of the
  generated solver's update_A / update_b / update_G, for scripts/qocogen/driver.c;
- OUTDIR/reference.tsv: name and reference value per selected line.

A problem's name here is NAME:LINE, its name and its line number in CORPUS.

The contact frame follows fop's problem format: z = n/|n|; x = the tangent projected
orthogonal to n and normalised (without a tangent: the coordinate axis least aligned with n,
made orthogonal, the first such axis on a tie); y = z x x. Nothing here calls fop.
"""

import json
import math
import sys

import numpy as np
from scipy import sparse

M = 5
N = 3 * M + 1  # variables: 5 forces and sigma
P_ROWS = 6  # equality rows
SIGMA = 3 * M


def unit(v):
    n = math.sqrt(sum(x * x for x in v))
    if not n > 0.0:
        raise SystemExit("zero vector in a contact frame")
    return [x / n for x in v]


def cross(a, b):
    return [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]


def frame(normal, tangent):
    """Columns (x, y, z) of the contact frame, as fop builds it from the problem format."""
    z = unit(normal)
    if tangent is None:
        k = min(range(3), key=lambda a: abs(z[a]))  # first minimum, as Rust's min_by
        t = [1.0 if a == k else 0.0 for a in range(3)]
    else:
        t = list(tangent)
    d = sum(t[a] * z[a] for a in range(3))
    x = unit([t[a] - d * z[a] for a in range(3)])
    y = cross(z, x)
    return [x, y, z]


def a_values(problem):
    """A (6 x 16) values in CSC order: column 3i+k holds [R_i e_k; p_i x R_i e_k]."""
    vals = []
    for c in problem["contacts"]:
        r = frame(c["normal"], c.get("tangent"))
        for axis in r:
            vals.extend(axis)
            vals.extend(cross(c["position"], axis))
    return vals  # column sigma is empty


def a_pattern():
    indptr = [6 * j for j in range(3 * M + 1)] + [6 * 3 * M]
    indices = [i for _ in range(3 * M) for i in range(6)]
    return indptr, indices


def g_triplets(problem):
    """(row, col, value) of G: friction cones on rows 0..14, magnitude cones on 15..34."""
    t = []
    for i, c in enumerate(problem["contacts"]):
        o, r = 3 * i, 3 * i
        t += [(r, o + 2, -c["mu"]), (r + 1, o, -1.0), (r + 2, o + 1, -1.0)]
        r = 3 * M + 4 * i
        t += [(r, SIGMA, -1.0), (r + 1, o, -1.0), (r + 2, o + 1, -1.0), (r + 3, o + 2, -1.0)]
    return t


def g_csc(problem):
    """G's CSC arrays (indptr, indices, data), entries sorted by (column, row)."""
    t = sorted(g_triplets(problem), key=lambda e: (e[1], e[0]))
    indptr = [0] * (N + 1)
    for _, col, _ in t:
        indptr[col + 1] += 1
    for j in range(N):
        indptr[j + 1] += indptr[j]
    return indptr, [e[0] for e in t], [e[2] for e in t]


def check_supported(name, problem):
    if problem.get("objective", "max_force") != "max_force":
        raise SystemExit(f"{name}: objective {problem.get('objective')}, not max_force")
    for c in problem["contacts"]:
        extra = set(c) - {"position", "normal", "tangent", "mu"}
        if extra:
            raise SystemExit(f"{name}: contact fields {sorted(extra)} are not modelled here")


def main():
    if len(sys.argv) != 3:
        raise SystemExit(__doc__)
    corpus, out = sys.argv[1], sys.argv[2]
    lines = []
    with open(corpus) as f:
        for number, raw in enumerate(f, start=1):
            if not raw.strip():
                continue
            d = json.loads(raw)
            p, ref = d["problem"], d.get("reference", {})
            if len(p["contacts"]) == M and ref.get("status") == "optimal":
                # Names repeat in the corpus: the corpus line number makes them unique.
                name = f"{p.get('name') or 'line'}:{number}"
                check_supported(name, p)
                lines.append((name, p, ref["value"]))
    if not lines:
        raise SystemExit(f"{corpus}: no M = {M} optimal lines")

    a_ptr, a_idx = a_pattern()
    g_ptr, g_idx, _ = g_csc(lines[0][1])
    m = 7 * M
    q = [3] * M + [4] * M

    def a_matrix(p):
        return sparse.csc_matrix(
            (np.array(a_values(p)), np.array(a_idx), np.array(a_ptr)), shape=(P_ROWS, N)
        )

    def g_matrix(p):
        ptr, idx, data = g_csc(p)
        assert ptr == g_ptr and idx == g_idx, "G pattern differs between problems"
        return sparse.csc_matrix((np.array(data), np.array(idx), np.array(ptr)), shape=(m, N))

    # The generator: qocogen.generate_solver(n, m, p, P, c, A, b, G, h, l, nsoc, q,
    # output_dir, name, generate_ruiz) (qocogen 0.1.9, qocogen/interface.py). Template data:
    # the first problem (qocogen replaces exact zeros of A and G by 1e-16 so that the
    # structural pattern, and so the generated LDL', is the full one).
    import qocogen

    name0, p0, _ = lines[0]
    c = np.zeros(N)
    c[SIGMA] = 1.0
    b0 = -np.array(p0["wrench"], dtype=float)
    qocogen.generate_solver(
        N, m, P_ROWS, None, c, a_matrix(p0), b0, g_matrix(p0), np.zeros(m),
        0, 2 * M, q, out, "qoco_custom",
    )

    annz, gnnz = len(a_idx), len(g_idx)
    with open(f"{out}/problems.txt", "w") as f:
        f.write(f"fop-qocogen-problems 1\n{len(lines)} {annz} {P_ROWS} {gnnz}\n")
        for name, p, ref in lines:
            av = a_values(p)
            _, _, gv = g_csc(p)
            b = [-x for x in p["wrench"]]
            f.write(f"{name} {ref!r}\n")
            for vals in (av, b, gv):
                f.write(" ".join(repr(float(v)) for v in vals) + "\n")
    with open(f"{out}/reference.tsv", "w") as f:
        for name, _, ref in lines:
            f.write(f"{name}\t{ref!r}\n")
    print(f"gen.py: {len(lines)} problems (M = {M}), n = {N}, m = {m}, p = {P_ROWS}, "
          f"A nnz = {annz}, G nnz = {gnnz}, cones {q}", file=sys.stderr)


if __name__ == "__main__":
    main()
