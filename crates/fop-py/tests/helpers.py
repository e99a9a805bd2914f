"""Independent checks of solutions, in numpy, and the reference corpora."""

import json

import numpy as np

from conftest import DATA

import fop


def corpus(name):
    """(problem, reference) for every line of tests/data/NAME."""
    out = []
    for k, line in enumerate((DATA / name).read_text().splitlines()):
        if line.strip():
            out.append((fop.Problem.from_json(line, line=k + 1), json.loads(line)["reference"]))
    return out


def objective_value(problem, sol):
    """The objective at the solution's local forces (torque included for soft contacts)."""
    norms = np.array([np.linalg.norm(sol.force(i)) for i in range(sol.num_contacts)])
    return {
        "max_force": norms.max(),
        "sum_force": norms.sum(),
        "sum_squares": (norms ** 2).sum(),
        "max_normal": sol.forces[:, 2].max(),
    }[problem.objective]


def check_forces(problem, sol, rel=1e-6):
    """Equilibrium, friction cones and normal bounds of a feasible solution, from the arrays
    the Python API returns; also that forces, torques and forces_global agree."""
    f_local = sol.forces
    tau = sol.torques
    g = sol.forces_global
    w = problem.wrench
    contacts = problem.contacts
    scale = max(1.0, float(np.abs(g).max()), float(np.abs(w).max()))
    res = w.copy()
    for c, gi in zip(contacts, g):
        res[:3] += gi[:3]
        res[3:] += np.cross(c.position, gi[:3]) + gi[3:]
    assert np.abs(res).max() <= rel * scale, f"equilibrium residual {res}"
    for i, c in enumerate(contacts):
        n = c.normal / np.linalg.norm(c.normal)
        fz, ft = f_local[i, 2], np.hypot(f_local[i, 0], f_local[i, 1])
        # Local and global views of the same force.
        assert abs(np.dot(g[i, :3], n) - fz) <= rel * scale
        assert abs(np.linalg.norm(g[i, :3]) - np.linalg.norm(f_local[i])) <= rel * scale
        np.testing.assert_allclose(g[i, 3:], tau[i] * n, atol=rel * scale)
        if c.is_soft:
            assert np.array_equal(sol.force(i), np.append(f_local[i], tau[i]))
            ft = np.sqrt(ft ** 2 + (c.mu * tau[i] / c.torsion) ** 2)
        else:
            assert tau[i] == 0.0 and len(sol.force(i)) == 3
        assert ft <= c.mu * fz + rel * scale, f"contact {i} outside its cone"
        if c.max_normal is not None:
            assert fz <= c.max_normal * (1 + rel) + rel
        if c.min_normal is not None:
            assert fz >= c.min_normal * (1 - rel) - rel


def check_certificate(problem, cert, rel=1e-9):
    """Farkas: y_i = A_iᵀv + (α_i − β_i)e_z in every dual cone K_i* and a positive drive
    vᵀw − Σα_i max_i + Σβ_i min_i, computed from the contacts alone."""
    v = cert.v
    alpha, beta = cert.upper_multipliers, cert.lower_multipliers
    drive = float(np.dot(v, problem.wrench))
    for i, c in enumerate(problem.contacts):
        n = c.normal / np.linalg.norm(c.normal)
        y = v[:3] + np.cross(v[3:], c.position)  # yᵀF = v_fᵀF + v_τᵀ(p × F)
        yn = float(np.dot(y, n)) + alpha[i] - beta[i]
        yt = y - np.dot(y, n) * n
        tang = float(np.linalg.norm(yt))
        if c.is_soft:
            tang = np.hypot(tang, c.torsion * float(np.dot(v[3:], n)) / c.mu)
        assert c.mu * tang <= yn + rel * (1 + abs(yn)), f"contact {i}: y outside the dual cone"
        if c.max_normal is not None:
            drive -= alpha[i] * c.max_normal
        if c.min_normal is not None:
            drive += beta[i] * c.min_normal
    assert drive > 0, f"drive {drive} not positive"
