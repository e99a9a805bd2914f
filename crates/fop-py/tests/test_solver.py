"""fop.Solver: warm starts along wrench and contact changes, as fop::Solver in Rust; every
answer agrees with a cold fop.solve of the same problem."""

import math

import numpy as np
import pytest

import fop

HAND = [
    fop.Contact([0.05, 0.0, 0.0], [-1, 0, 0], 0.5),
    fop.Contact([-0.05, 0.0, 0.0], [1, 0, 0], 0.5),
    fop.Contact([0.0, 0.05, 0.0], [0, -1, 0], 0.5),
    fop.Contact([0.0, -0.05, 0.0], [0, 1, 0], 0.5),
]


def same_optimum(a, b):
    """Two certified brackets of the same optimum overlap."""
    assert a.status == b.status == "optimal"
    assert a.lower_bound <= b.value * (1 + 1e-9) and b.lower_bound <= a.value * (1 + 1e-9)


def trajectory(k):
    s = 0.05 * k
    return [0.3 * math.sin(s), 0.2 * math.cos(s), -9.81, 0.0, 0.0, 0.002 * math.sin(s)]


def test_warm_starts_follow_a_wrench_trajectory():
    problem = fop.Problem(HAND, trajectory(0))
    solver = fop.Solver(problem)  # rel_tol 1e-3 (at 1e-6 these warm starts are abandoned)
    first = solver.solve()
    assert first.status == "optimal" and not first.warm_started
    warm_steps = cold_steps = warm = 0
    for k in range(1, 40):
        solver.set_wrench(trajectory(k))
        np.testing.assert_array_equal(solver.wrench, trajectory(k))
        s = solver.solve()
        cold = fop.solve(problem.with_wrench(trajectory(k)))
        same_optimum(s, cold)
        warm += s.warm_started
        warm_steps += s.newton_steps
        cold_steps += cold.newton_steps
    assert warm >= 30, warm
    # Warm (barrier) starts take about as many steps as cold primal-dual solves here.
    assert warm_steps <= 1.5 * cold_steps, (warm_steps, cold_steps)


def test_warm_start_off_and_reset():
    solver = fop.Solver(fop.Problem(HAND, trajectory(0)), warm_start=False)
    solver.solve()
    solver.set_wrench(trajectory(1))
    assert not solver.solve().warm_started
    solver = fop.Solver(fop.Problem(HAND, trajectory(0)))
    solver.solve()
    solver.set_wrench(trajectory(1))
    solver.reset_warm_start()
    assert not solver.solve().warm_started
    solver.set_wrench(trajectory(2))
    assert solver.solve().warm_started
    assert not solver.solve_cold().warm_started


def test_contact_changes_agree_with_fresh_solves():
    problem = fop.Problem(HAND, trajectory(0))
    solver = fop.Solver(problem, rel_tol=1e-6)
    solver.solve()
    contacts = list(HAND)
    for k in range(1, 10):
        moved = fop.Contact([0.05, 0.001 * k, 0.0], [-1, 0.01 * k, 0], 0.5)
        contacts[0] = moved
        solver.set_contact(0, moved)
        solver.set_mu(-1, 0.5 + 0.01 * k)
        contacts[-1] = fop.Contact(HAND[-1].position, HAND[-1].normal, 0.5 + 0.01 * k)
        same_optimum(solver.solve(), fop.solve(fop.Problem(contacts, trajectory(0)), rel_tol=1e-6))


def test_solver_errors():
    solver = fop.Solver(fop.Problem(HAND, trajectory(0)))
    with pytest.raises(IndexError):
        solver.set_contact(4, HAND[0])
    with pytest.raises(TypeError):
        solver.set_contact(0, [0, 0, 0])
    with pytest.raises(fop.SetupError) as e:
        solver.set_contact(1, fop.Contact([0, 0, 0], [1, 0, 0], 0.5, torsion=0.01))
    assert (e.value.contact, e.value.field) == (1, "torsion")
    with pytest.raises(fop.SetupError) as e:
        solver.set_contact(2, fop.Contact([0, 0, 0], [0, 0, 0], 0.5))
    assert (e.value.contact, e.value.field) == (2, "normal")
    with pytest.raises(fop.SetupError) as e:
        solver.set_wrench([math.nan, 0, 0, 0, 0, 0])
    assert e.value.field == "wrench"
    with pytest.raises(fop.SetupError):
        solver.set_mu(0, 0.0)
    with pytest.raises(fop.SetupError):
        solver.set_tolerances(0.9)
    with pytest.raises(fop.SetupError):
        fop.Solver(fop.Problem([], trajectory(0)))
    # The solver still works after rejected changes.
    assert solver.solve().status == "optimal"
    assert solver.num_contacts == 4 and solver.rank == 6 and solver.objective == "max_force"


def test_targets_stop_early():
    solver = fop.Solver(fop.Problem(HAND, trajectory(0)), rel_tol=1e-8)
    best = solver.solve_cold()
    solver.set_targets(upper=best.value * 2)
    s = solver.solve_cold()
    assert s.status == "upper_target_met" and s.feasible and s.value < best.value * 2
    solver.set_targets(lower=best.value / 2)
    assert solver.solve_cold().status == "lower_target_exceeded"
    solver.set_targets()
    assert solver.solve_cold().status == "optimal"


def test_a_solver_shared_by_threads_takes_turns():
    """Issue 19 failure 8: a Solver used from two threads raised "Already borrowed". Now the
    calls take turns: every one of them succeeds, and each answer is a certified optimum of
    one of the wrenches the threads set."""
    import threading
    solver = fop.Solver(fop.Problem(HAND, [0, 0, -9.81, 0, 0, 0]))
    errors = []
    answers = []

    def work(k):
        try:
            for i in range(300):
                solver.set_wrench([0.01 * (i % 5), 0.001 * k, -9.81, 0, 0, 0])
                s = solver.solve()
                answers.append((s.status, s.lower_bound <= s.value))
                assert solver.num_contacts == 4 and solver.wrench.shape == (6,)
        except Exception as e:  # noqa: BLE001 - the test reports any failure
            errors.append(repr(e))

    threads = [threading.Thread(target=work, args=(k,)) for k in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert len(answers) == 1800 and all(a == ("optimal", True) for a in answers)
