"""solve_batch and solve_arrays: the single solves' statuses with certified brackets that hold
theirs (the batch runs one problem per SIMD lane; solve_arrays and solve_batch agree bit for
bit); every contact model through the arrays; per-problem
setup errors reported without stopping the batch; shape and dtype errors; the GIL is
released."""

import threading
import time

import numpy as np
import pytest

import fop
from helpers import corpus


def random_grasps(n, m, seed=0):
    """N grasps of M point contacts on a sphere of radius 5 cm, normals inward."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, m, 3))
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    positions = 0.05 * d
    normals = -d
    mu = rng.uniform(0.3, 1.0, size=(n, m))
    wrenches = np.concatenate([rng.normal(0, 5, size=(n, 3)), rng.normal(0, 0.1, size=(n, 3))], axis=1)
    return positions, normals, mu, wrenches


def problems_of(positions, normals, mu, wrenches, objective="max_force"):
    n, m, _ = positions.shape
    return [
        fop.Problem([fop.Contact(positions[i, j], normals[i, j], mu[i, j]) for j in range(m)],
                    wrenches[i], objective=objective)
        for i in range(n)
    ]


def identical(a, b):
    assert a.status == b.status
    assert a.value == b.value or (np.isnan(a.value) and np.isnan(b.value))
    assert a.lower_bound == b.lower_bound or (np.isnan(a.lower_bound) and np.isnan(b.lower_bound))
    assert a.newton_steps == b.newton_steps
    np.testing.assert_array_equal(a.forces, b.forces)
    np.testing.assert_array_equal(a.torques, b.torques)
    np.testing.assert_array_equal(a.forces_global, b.forces_global)
    np.testing.assert_array_equal(a.dual, b.dual)


def same_answer(b, s):
    """b answers s's problem as the one-problem path did: the same status, and where both
    are certified optimal, brackets that hold each other's F* (each holds F*)."""
    assert b.status == s.status
    if s.status == "optimal":
        slack = 1e-12 * max(1.0, abs(s.value))
        assert b.lower_bound <= s.value + slack and s.lower_bound <= b.value + slack


def test_batch_agrees_with_single_on_the_corpora():
    problems = [p for name in ("grasp-point.jsonl", "grasp-soft.jsonl", "objectives-bounds.jsonl")
                for p, _ in corpus(name)]
    first = fop.solve_batch(problems, rel_tol=1e-6, threads=1)
    for threads in (None, 1, 2):
        batch = fop.solve_batch(problems, rel_tol=1e-6, threads=threads)
        assert len(batch) == len(problems)
        for p, b, f in zip(problems, batch, first):
            same_answer(b, fop.solve(p, rel_tol=1e-6))
            identical(b, f)  # an answer does not depend on the number of threads
            assert b.solve_time_us > 0
    assert fop.solve_batch([]) == []


def test_batch_reports_setup_errors_and_goes_on():
    good = fop.Problem([fop.Contact([0.05, 0, 0], [-1, 0, 0], 0.5), fop.Contact([-0.05, 0, 0], [1, 0, 0], 0.5)],
                       [0, 0, -1, 0, 0, 0])
    bad = fop.Problem([fop.Contact([0, 0, 0], [0, 0, 1], 0.5), fop.Contact([0, 0, 0], [0, 0, 0], 0.5)],
                      [0, 0, -1, 0, 0, 0])
    out = fop.solve_batch([good, bad, good])
    assert [s.status for s in out] == [fop.solve(good).status, "error", fop.solve(good).status]
    assert out[1].error == "contacts[1].normal: must not be zero"
    assert np.isnan(out[1].value) and out[1].forces.shape == (2, 3) and np.isnan(out[1].forces).all()
    assert '"error":"setup: contacts[1].normal: must not be zero"' in out[1].to_json(line=2)
    with pytest.raises(TypeError, match=r"problems\[1\]: expected a fop.Problem"):
        fop.solve_batch([good, "x"])
    with pytest.raises(ValueError, match="threads"):
        fop.solve_batch([good], threads=0)


@pytest.mark.parametrize("objective", ["max_force", "sum_squares"])
def test_solve_arrays_equals_solve_batch(objective):
    positions, normals, mu, wrenches = random_grasps(500, 4, seed=1)
    normals[7, 2] = 0.0  # a setup error in the middle
    out = fop.solve_arrays(positions, normals, mu, wrenches, objective=objective, rel_tol=1e-6)
    batch = fop.solve_batch(problems_of(positions, normals, mu, wrenches, objective), rel_tol=1e-6)
    assert out["status"].shape == (500,) and out["forces"].shape == (500, 4, 3)
    assert out["dual"].shape == (500, 6) and out["newton_steps"].dtype == np.uint32
    assert out["errors"] == [(7, "contacts[2].normal: must not be zero")]
    assert set(out["status"]) >= {"optimal", "infeasible", "error"}
    for i, s in enumerate(batch):
        assert out["status"][i] == s.status
        assert fop.STATUS_NAMES[out["code"][i]] == s.status
        np.testing.assert_array_equal(out["value"][i], s.value)
        np.testing.assert_array_equal(out["lower_bound"][i], s.lower_bound)
        np.testing.assert_array_equal(out["forces"][i], s.forces)
        np.testing.assert_array_equal(out["dual"][i], s.dual)
        assert out["newton_steps"][i] == s.newton_steps


@pytest.mark.parametrize("objective", ["max_force", "sum_force"])
def test_solve_arrays_takes_every_contact_model(objective):
    positions, normals, mu, wrenches = random_grasps(300, 4, seed=3)
    rng = np.random.default_rng(4)
    torsion = rng.uniform(0.005, 0.02, size=(300, 4))
    torsion[::3, 1] = np.nan  # mixed point and soft contacts in every third grasp
    max_normal = np.full((300, 4), np.nan)
    max_normal[::2, 0] = 20.0
    min_normal = np.full((300, 4), np.nan)
    min_normal[1::4, 2] = 0.5
    out = fop.solve_arrays(positions, normals, mu, wrenches, objective=objective, rel_tol=1e-6,
                           torsion=torsion, max_normal=max_normal, min_normal=min_normal)
    assert out["forces"].shape == (300, 4, 4) and out["errors"] == []
    problems = []
    for i in range(300):
        contacts = []
        for j in range(4):
            opt = lambda a: None if np.isnan(a[i, j]) else float(a[i, j])
            contacts.append(fop.Contact(positions[i, j], normals[i, j], mu[i, j], torsion=opt(torsion),
                                        max_normal=opt(max_normal), min_normal=opt(min_normal)))
        problems.append(fop.Problem(contacts, wrenches[i], objective=objective))
    batch = fop.solve_batch(problems, rel_tol=1e-6)
    assert len({s.status for s in batch}) >= 2
    for i, s in enumerate(batch):
        assert out["status"][i] == s.status
        np.testing.assert_array_equal(out["value"][i], s.value)
        np.testing.assert_array_equal(out["lower_bound"][i], s.lower_bound)
        if s.status == "optimal":
            np.testing.assert_array_equal(out["forces"][i, :, :3], s.forces)
            np.testing.assert_array_equal(out["forces"][i, :, 3], s.torques)
        same_answer(s, fop.solve(problems[i], rel_tol=1e-6))
    with pytest.raises(ValueError, match=r"torsion: expected shape \(300, 4\)"):
        fop.solve_arrays(positions, normals, mu, wrenches, torsion=torsion[:, :3])


def test_solve_arrays_scalar_mu_and_tangents():
    positions, normals, mu, wrenches = random_grasps(50, 3, seed=2)
    a = fop.solve_arrays(positions, normals, 0.5, wrenches)
    b = fop.solve_arrays(positions, normals, np.full((50, 3), 0.5), wrenches)
    np.testing.assert_array_equal(a["value"], b["value"])
    # Tangents change the local frames, not the optimum.
    t = np.cross(normals, [0.0, 0.0, 1.0])
    t[np.linalg.norm(t, axis=2) < 1e-6] = [1.0, 0.0, 0.0]
    c = fop.solve_arrays(positions, normals, 0.5, wrenches, tangents=t)
    ok = a["status"] == "optimal"
    np.testing.assert_allclose(c["value"][ok], a["value"][ok], rtol=2e-3)
    np.testing.assert_allclose(np.linalg.norm(c["forces"][ok], axis=2).max(axis=1), c["value"][ok], rtol=1e-9)


@pytest.mark.parametrize(
    "change, match",
    [
        ({"positions": np.zeros((4, 3))}, r"positions: expected shape \(N, M, 3\), got shape \(4, 3\)"),
        ({"positions": np.zeros((4, 3, 2))}, r"positions: expected shape \(N, M, 3\), got shape \(4, 3, 2\)"),
        ({"normals": np.zeros((4, 2, 3))}, r"normals: expected shape \(4, 3, 3\), got shape \(4, 2, 3\)"),
        ({"mu": np.zeros((4, 2))}, r"mu: expected shape \(4, 3\) or a number, got shape \(4, 2\)"),
        ({"mu": "0.5"}, r"mu: expected a real number or shape \(4, 3\), got dtype <U3"),
        ({"wrenches": np.zeros((4, 3))}, r"wrenches: expected shape \(4, 6\), got shape \(4, 3\)"),
        ({"wrenches": np.zeros((4, 8))}, r"wrenches: expected shape \(4, 6\), got shape \(4, 8\)"),
        ({"wrenches": np.zeros((3, 6))}, r"wrenches: expected shape \(4, 6\), got shape \(3, 6\)"),
        ({"wrenches": np.zeros((4, 6), dtype=complex)}, r"wrenches: .* got dtype complex128"),
        ({"positions": np.zeros((4, 3, 3), dtype=object)}, r"positions: .* got dtype object"),
        ({"tangents": np.zeros((4, 3))}, r"tangents: expected shape \(4, 3, 3\)"),
        ({"positions": np.zeros((4, 0, 3)), "normals": np.zeros((4, 0, 3)), "mu": 0.5},
         r"at least one contact"),
    ],
)
def test_solve_arrays_rejects_wrong_shapes_and_dtypes(change, match):
    positions, normals, mu, wrenches = random_grasps(4, 3)
    args = {"positions": positions, "normals": normals, "mu": mu, "wrenches": wrenches, **change}
    with pytest.raises(ValueError, match=match):
        fop.solve_arrays(**args)


def test_solve_arrays_accepts_lists_and_other_real_dtypes():
    positions, normals, mu, wrenches = random_grasps(3, 3, seed=4)
    a = fop.solve_arrays(positions.tolist(), normals.astype(np.float32), mu, wrenches.tolist())
    b = fop.solve_arrays(positions, normals.astype(np.float32).astype(np.float64), mu, wrenches)
    np.testing.assert_array_equal(a["value"], b["value"])
    empty = fop.solve_arrays(np.zeros((0, 2, 3)), np.zeros((0, 2, 3)), 0.5, np.zeros((0, 6)))
    assert empty["status"].shape == (0,) and empty["forces"].shape == (0, 2, 3)


def test_batches_release_the_gil():
    positions, normals, mu, wrenches = random_grasps(20000, 5, seed=3)
    done = threading.Event()
    ticks = 0

    def work():
        fop.solve_arrays(positions, normals, mu, wrenches, threads=1)
        done.set()

    t = threading.Thread(target=work)
    start = time.perf_counter()
    t.start()
    while not done.is_set():
        ticks += 1
        time.sleep(0.001)
    t.join()
    elapsed = time.perf_counter() - start
    # With the GIL held the loop above could not run until the batch ended.
    assert elapsed > 0.05 and ticks > 0.2 * elapsed / 0.001, (ticks, elapsed)


def interrupt_after(seconds):
    """Sends SIGINT to this process from another thread after `seconds`."""
    import os
    import signal
    t = threading.Timer(seconds, lambda: os.kill(os.getpid(), signal.SIGINT))
    t.start()
    return t


def interrupted_count(e, n):
    """How many problems the KeyboardInterrupt says were done before it."""
    import re
    m = re.search(r"interrupted after (\d+) of (\d+) problems", str(e.value))
    assert m, f"the interrupt does not say how far the batch got: {e.value!r}"
    assert int(m.group(2)) == n
    return int(m.group(1))


def test_ctrl_c_interrupts_long_batches():
    """Issue 19 failure 5: Ctrl-C arrived only when a batch ended (9.7 s late for
    solve_batch over 4e5 problems, 23 s for solve_arrays over 1e6). Now each batch checks
    for signals between chunks: the KeyboardInterrupt comes out of the call itself, long
    before the batch could have finished, and the batch solver works again afterwards."""
    hand = [fop.Contact([0.05, 0, 0], [-1, 0, 0], 0.5), fop.Contact([-0.05, 0, 0], [1, 0, 0], 0.5),
            fop.Contact([0, 0.05, 0], [0, -1, 0], 0.5), fop.Contact([0, -0.05, 0], [0, 1, 0], 0.5)]
    p = fop.Problem(hand, [0, 0, -9.81, 0, 0, 0])
    n = 300_000
    timer = interrupt_after(0.3)
    with pytest.raises(KeyboardInterrupt) as e:
        fop.solve_batch([p] * n)
    timer.join()
    done = interrupted_count(e, n)
    assert done < n
    again = fop.solve_batch([p] * 50)
    assert [s.status for s in again] == ["optimal"] * 50

    n = 500_000
    positions, normals, mu, wrenches = random_grasps(n, 4, seed=3)
    timer = interrupt_after(0.3)
    with pytest.raises(KeyboardInterrupt) as e:
        fop.solve_arrays(positions, normals, mu, wrenches)
    timer.join()
    assert interrupted_count(e, n) < n
    out = fop.solve_arrays(positions[:20], normals[:20], mu[:20], wrenches[:20])
    assert out["status"].shape == (20,)
