"""The reference corpora of tests/data through the Python API: every status agrees with the
reference, optimal answers bracket it within the requested gap with forces that hold the
object (checked here in numpy), infeasible answers carry a certificate that an independent
check accepts; force closure and worst case over their corpora."""

import math

import numpy as np
import pytest

import fop
from helpers import check_certificate, check_forces, corpus, objective_value

REF_SLACK = 1e-7  # references were computed at 1e-10 by other solvers
UNCERTIFIED = ("iteration_limit", "numerical_trouble")


@pytest.mark.parametrize("rel_tol", [1e-2, 1e-6])
@pytest.mark.parametrize(
    "name", ["grasp-point.jsonl", "grasp-soft.jsonl", "many-contacts.jsonl", "objectives-bounds.jsonl"]
)
def test_corpus_agrees_with_references(name, rel_tol):
    cases = corpus(name)
    assert cases
    uncertified = 0
    counts = {}
    for problem, ref in cases:
        sol = fop.solve(problem, rel_tol=rel_tol)
        counts[sol.status] = counts.get(sol.status, 0) + 1
        tag = f"{name} {problem.name}"
        if ref["status"] == "optimal":
            r = ref["value"]
            assert sol.lower_bound <= r * (1 + REF_SLACK) + 1e-9, tag
            assert sol.value >= r * (1 - REF_SLACK) - 1e-9, tag
            if sol.status in UNCERTIFIED:
                uncertified += 1
                continue
            assert sol.status == "optimal", tag
            assert sol.feasible
            gap = sol.value - sol.lower_bound
            assert gap <= (rel_tol * sol.lower_bound + 1e-9) * (1 + 1e-9), tag
            check_forces(problem, sol)
            assert math.isclose(objective_value(problem, sol), sol.value, rel_tol=1e-6, abs_tol=1e-9), tag
        else:
            assert sol.status in ("infeasible", "practically_infeasible"), f"{tag}: {sol.status}"
            assert not sol.feasible and np.isnan(sol.forces).all()
            if sol.status == "infeasible":
                cert = sol.certificate
                assert cert is not None, tag
                np.testing.assert_array_equal(cert.v, sol.dual)
                check_certificate(problem, cert)
            else:
                assert sol.certificate is None
                assert sol.lower_bound > 1e8 * np.linalg.norm(problem.wrench), tag
    allowed = 0 if rel_tol >= 1e-3 else len(cases) * 3 // 100
    assert uncertified <= allowed, (uncertified, counts)
    assert counts.get("optimal", 0) > 0


def test_closure_corpus():
    rel = 1e-3
    for problem, ref in corpus("closure.jsonl"):
        closed, measure = fop.force_closure(problem, rel_tol=rel)
        assert closed == ref["force_closure"], problem.name
        if closed:
            g = ref["closure_measure"]
            assert g <= measure * (1 + 1e-9), problem.name
            assert measure <= g * (1 + 2 * rel), problem.name
        else:
            assert measure == math.inf


def test_worst_case_corpus():
    rel = 1e-3
    for problem, ref in corpus("wrench-box.jsonl"):
        box = problem.wrench_box
        assert box is not None
        for kw in ({}, {"warm_start": False, "short_circuit": False}):
            w = fop.worst_case(problem, rel_tol=rel, **kw)
            r = ref["worst_case"]
            assert w.status == "optimal", problem.name
            assert w.lower_bound <= r * (1 + 1e-9) and r <= w.value * (1 + 1e-9), problem.name
            assert w.value <= r * (1 + 2 * rel)
            b = w.vertex_index
            corner = np.where([(b >> k) & 1 for k in range(6)], box.upper, box.lower)
            expected = (box.lower + box.upper) / 2 if b == fop.CENTRE else corner
            np.testing.assert_array_equal(w.vertex, expected)
        # The same box passed explicitly, as a WrenchBox and as a pair.
        a = fop.worst_case(problem, box, rel_tol=rel)
        b = fop.worst_case(problem, (box.lower, box.upper), rel_tol=rel)
        assert a.value == b.value == fop.worst_case(problem, rel_tol=rel).value
