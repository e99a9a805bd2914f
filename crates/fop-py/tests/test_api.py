"""Values in and out: construction, shape and dtype errors (never padded or truncated),
setup and format errors naming the field, the JSON form, pickling, soft-contact forces."""

import json
import math
import pickle

import numpy as np
import pytest

import fop
from helpers import check_forces

PINCH = [
    fop.Contact([0.04, 0.01, 0.0], [-1, 0, 0], 0.5),
    fop.Contact([-0.04, 0.01, 0.0], [1, 0, 0], 0.5),
    fop.Contact([0.0, -0.04, 0.0], [0, 1, 0], 0.5),
]
GRAVITY = [0, 0, -4.905, 0, 0, 0]


def test_a_pinch_is_solved_and_certified():
    p = fop.Problem(PINCH, GRAVITY)
    s = fop.solve(p, rel_tol=1e-6)
    assert s.status == "optimal" and s.feasible and s.error is None
    assert s.lower_bound <= s.value <= s.lower_bound * (1 + 1e-6) + 1e-9
    assert s.forces.shape == (3, 3) and s.forces.dtype == np.float64
    assert s.torques.shape == (3,) and (s.torques == 0).all()
    assert s.forces_global.shape == (3, 6) and s.dual.shape == (6,)
    assert s.newton_steps > 0 and s.solve_time_us > 0 and s.objective == "max_force"
    assert s.certificate is None
    check_forces(p, s)
    assert math.isclose(np.linalg.norm(s.forces, axis=1).max(), s.value, rel_tol=1e-9)


@pytest.mark.parametrize("bad", [[0, 0, -9.81], [0.0] * 8, [], [[0] * 6]])
def test_a_wrench_of_the_wrong_length_is_rejected(bad):
    with pytest.raises(ValueError, match=r"wrench: expected 6 real numbers"):
        fop.Problem(PINCH, bad)
    with pytest.raises(ValueError, match=r"wrench"):
        fop.Solver(fop.Problem(PINCH, GRAVITY)).set_wrench(bad)


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"position": [0, 0]}, r"position: expected 3 real numbers \(shape \(3,\)\), got 2"),
        ({"position": np.zeros(4)}, r"position: .* got an array of shape \[4\]"),
        ({"normal": np.zeros((3, 1))}, r"normal: .* shape \[3, 1\]"),
        ({"normal": np.array([1, 0, 0], dtype=complex)}, r"normal: .* dtype complex128"),
        ({"normal": np.array([True, False, False])}, r"normal: .* dtype bool"),
        ({"normal": "abc"}, r"normal: .* got a str"),
        ({"normal": [1, "x", 0]}, r"normal\[1\]: expected a real number, got str"),
        ({"mu": "0.5"}, r"mu: expected a real number"),
        ({"mu": True}, r"mu: expected a real number, got a bool"),
        ({"tangent": [1, 0]}, r"tangent: expected 3"),
        ({"torsion": [0.01]}, r"torsion: expected a real number"),
    ],
)
def test_contact_shapes_and_dtypes_are_checked(kw, match):
    args = {"position": [0, 0, 0], "normal": [0, 0, 1], "mu": 0.5, **kw}
    with pytest.raises(ValueError, match=match):
        fop.Contact(**args)


def test_numpy_inputs_of_any_real_dtype_are_accepted():
    c = fop.Contact(np.array([1, 2, 3], dtype=np.int32), np.array([0, 0, 1], dtype=np.float32), np.float64(0.5))
    assert c.position.tolist() == [1.0, 2.0, 3.0] and c.position.dtype == np.float64
    assert c.mu == 0.5 and not c.is_soft and c.dim == 3


def test_a_problem_needs_contacts():
    with pytest.raises(TypeError, match=r"contacts\[1\]: expected a fop.Contact, got dict"):
        fop.Problem([PINCH[0], {"position": [0, 0, 0]}], GRAVITY)
    with pytest.raises(ValueError, match="objective: unknown objective"):
        fop.Problem(PINCH, GRAVITY, objective="min_force")


def test_setup_error_names_contact_and_field():
    bad = [PINCH[0], fop.Contact([0, 0, 0], [0, 0, 0], 0.5), PINCH[2]]
    with pytest.raises(fop.SetupError) as e:
        fop.solve(fop.Problem(bad, GRAVITY))
    assert isinstance(e.value, ValueError)
    assert (e.value.contact, e.value.field) == (1, "normal")
    assert str(e.value) == "contacts[1].normal: must not be zero"
    with pytest.raises(fop.SetupError) as e:
        fop.solve(fop.Problem([fop.Contact([0, 0, 0], [0, 0, 1], -1.0)], GRAVITY))
    assert (e.value.contact, e.value.field, e.value.reason) == (0, "mu", "must be positive")
    with pytest.raises(fop.SetupError) as e:
        fop.solve(fop.Problem([], GRAVITY))
    assert (e.value.contact, e.value.field) == (None, "contacts")
    with pytest.raises(fop.SetupError, match="rel_tol") as e:
        fop.solve(fop.Problem(PINCH, GRAVITY), rel_tol=2.0)
    assert e.value.field == "settings"
    with pytest.raises(ValueError, match="method: unknown method"):
        fop.solve(fop.Problem(PINCH, GRAVITY), method="simplex")


def test_json_round_trip_and_format_errors():
    p = fop.Problem(PINCH, GRAVITY, objective="sum_force", name="pinch",
                    wrench_box=fop.WrenchBox.around(GRAVITY, 0.25))
    q = fop.Problem.from_json(p.to_json())
    assert q == p and q.name == "pinch" and q.objective == "sum_force"
    assert q.wrench_box == p.wrench_box
    doc = json.loads(p.to_json())
    assert doc["contacts"][0] == {"position": [0.04, 0.01, 0.0], "normal": [-1.0, 0.0, 0.0], "mu": 0.5}
    # Pretty-printed documents and corpus lines are read too.
    assert fop.Problem.from_json(json.dumps(doc, indent=2)) == p
    assert fop.Problem.from_json(json.dumps({"problem": doc, "reference": {}})) == p
    doc["contacts"][2]["mu"] = -1
    with pytest.raises(fop.FormatError) as e:
        fop.Problem.from_json(json.dumps(doc), line=7)
    assert isinstance(e.value, ValueError)
    assert (e.value.line, e.value.contact, e.value.field) == (7, 2, "contacts[2].mu")
    assert str(e.value) == "line 7: contacts[2].mu: must be positive, got -1"
    with pytest.raises(fop.FormatError, match=r"wrench: must have 6 numbers, got 3"):
        fop.Problem.from_json('{"contacts": [{"position": [0,0,0], "normal": [0,0,1], "mu": 1}], "wrench": [0,0,1]}')
    with pytest.raises(fop.FormatError, match=r"line 3: contacts: invalid JSON"):
        fop.Problem.from_json('{"contacts": ', line=3)
    with pytest.raises(ValueError, match="expected one problem document, got 2"):
        fop.Problem.from_json(p.to_json() + "\n" + p.to_json())


def test_values_are_immutable_and_pickle():
    p = fop.Problem(PINCH, GRAVITY)
    w = p.wrench
    w[2] = 100.0
    assert p.wrench[2] == -4.905  # attributes are copies
    with pytest.raises(AttributeError):
        p.wrench = GRAVITY
    assert pickle.loads(pickle.dumps(p)) == p
    c = fop.Contact([0, 0, 0], [0, 0, 1], 0.5, tangent=[1, 0, 0], torsion=0.01, max_normal=10, min_normal=1)
    assert pickle.loads(pickle.dumps(c)) == c
    b = fop.WrenchBox([-1] * 6, [1] * 6)
    assert pickle.loads(pickle.dumps(b)) == b
    q = p.with_wrench([0, 0, -1, 0, 0, 0])
    assert q.wrench[2] == -1 and p.wrench[2] == -4.905 and q.contacts == p.contacts
    assert p.with_objective("max_normal").objective == "max_normal"
    assert len(p) == p.num_contacts == 3


def test_soft_contacts_keep_their_torque():
    # A soft pinch: two opposed soft fingers hold a torque about their common normal.
    soft = [
        fop.Contact([0.03, 0, 0], [-1, 0, 0], 0.8, torsion=0.01),
        fop.Contact([-0.03, 0, 0], [1, 0, 0], 0.8, torsion=0.01),
    ]
    p = fop.Problem(soft, [0, 0, -2.0, 0.05, 0, 0])
    s = fop.solve(p, rel_tol=1e-6)
    assert s.status == "optimal"
    assert s.forces.shape == (2, 3) and s.torques.shape == (2,)
    assert np.abs(s.torques).sum() > 1e-3  # the x torque is held by τ about the normals
    for i in range(2):
        assert s.force(i).shape == (4,) and s.force(i)[3] == s.torques[i]
    assert s.force(-1).shape == (4,)
    with pytest.raises(IndexError):
        s.force(2)
    check_forces(p, s)


def test_infeasible_answer_has_nan_forces_and_a_certificate():
    # One contact pushing up cannot hold a sideways load.
    p = fop.Problem([fop.Contact([0, 0, 0], [0, 0, 1], 0.1)], [5.0, 0, 0, 0, 0, 0])
    s = fop.solve(p)
    assert s.status == "infeasible" and not s.feasible
    assert s.value == math.inf
    assert np.isnan(s.forces).all() and np.isnan(s.forces_global).all() and np.isnan(s.torques).all()
    cert = s.certificate
    assert cert is not None and cert.v.shape == (6,)
    assert math.isclose(np.linalg.norm(cert.v), 1.0, rel_tol=1e-12)
    assert float(np.dot(cert.v, p.wrench)) > 0
    rec = json.loads(s.to_json(name="x", line=1))
    assert rec["status"] == "infeasible" and rec["forces"] is None and rec["value"] is None


def test_to_json_is_the_fop_solve_record():
    p = fop.Problem(PINCH, GRAVITY, name="pinch")
    s = fop.solve(p)
    rec = json.loads(s.to_json(name=p.name, line=4))
    assert list(rec) == ["name", "line", "status", "outcome", "objective", "value",
                         "lower_bound", "forces", "forces_global", "dual", "newton_steps",
                         "solve_time_us"]
    assert rec["name"] == "pinch" and rec["line"] == 4 and rec["value"] == s.value
    np.testing.assert_array_equal(np.array(rec["forces"]), s.forces)
    np.testing.assert_array_equal(np.array(rec["forces_global"]), s.forces_global)


def test_force_closure():
    three = PINCH + [fop.Contact([0, 0, -0.03], [0, 0, 1], 0.5)]
    closed, g = fop.force_closure(fop.Problem(three, GRAVITY))
    assert closed and 0 < g < math.inf
    closed_c, g_c = fop.force_closure(fop.Problem(three, GRAVITY), origin="centroid")
    closed_p, g_p = fop.force_closure(fop.Problem(three, GRAVITY), origin=[0, 0, 0])
    assert closed_c and closed_p and g_p == g
    assert fop.force_closure(fop.Problem(three, GRAVITY), wrenches="simplex")[0]
    one = fop.Problem([fop.Contact([0, 0, 0], [0, 0, 1], 0.5)], GRAVITY)
    assert fop.force_closure(one) == (False, math.inf)
    with pytest.raises(ValueError, match="origin"):
        fop.force_closure(one, origin="nowhere")
    with pytest.raises(ValueError, match="origin: expected 3"):
        fop.force_closure(one, origin=[0, 0])


def test_worst_case_needs_a_box():
    with pytest.raises(ValueError, match="no wrench_box"):
        fop.worst_case(fop.Problem(PINCH, GRAVITY))
    with pytest.raises(ValueError, match="upper: expected 6"):
        fop.WrenchBox([0] * 6, [0] * 5)
    w = fop.worst_case(fop.Problem(PINCH, GRAVITY), fop.WrenchBox.around(GRAVITY, 0.25))
    assert w.status == "optimal" and w.lower_bound <= w.value and w.fops >= 1
    assert w.value >= fop.solve(fop.Problem(PINCH, GRAVITY)).lower_bound


def test_type_stubs_cover_the_module():
    """Every name and attribute of fop._fop is in _fop.pyi, and the stubs name nothing else."""
    import ast
    import pathlib

    from fop import _fop

    tree = ast.parse((pathlib.Path(fop.__file__).parent / "_fop.pyi").read_text())
    stubbed = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            stubbed[node.name] = {
                n.name if isinstance(n, ast.FunctionDef) else n.target.id
                for n in node.body if isinstance(n, (ast.FunctionDef, ast.AnnAssign))
            }
        elif isinstance(node, ast.FunctionDef):
            stubbed[node.name] = None
        elif isinstance(node, ast.AnnAssign):
            stubbed[node.target.id] = None
    module = {n for n in dir(_fop) if not n.startswith("__") or n == "__version__"}
    assert module == set(stubbed), module ^ set(stubbed)
    for name, members in stubbed.items():
        obj = getattr(_fop, name)
        if members is None or issubclass(obj, Exception):
            continue
        public = {m for m in dir(obj) if not m.startswith("_")} | ({"__len__"} & set(dir(obj)))
        declared = {m for m in members if not m.startswith("__") or m == "__len__"}
        assert public - {"__len__"} <= declared | {"__len__"}, (name, public - declared)
        assert declared <= public | {"__init__"}, (name, declared - public)


def test_force_closure_names_a_bad_origin():
    """Issue 19 failure 8: origin=[nan, 0, 0] was reported as a bad `wrench`."""
    three = PINCH + [fop.Contact([0, 0, -0.03], [0, 0, 1], 0.5)]
    for origin in ([math.nan, 0, 0], [0, math.inf, 0]):
        with pytest.raises(fop.SetupError) as e:
            fop.force_closure(fop.Problem(three, GRAVITY), origin=origin)
        assert e.value.field == "origin" and e.value.contact is None, e.value
        assert "origin: must be finite" in str(e.value)


def test_tolerances_are_bounded_as_in_the_library():
    """Issue 19 failure 3: abs_tol=1e300 said optimal with 14.5 against 4.906."""
    p = fop.Problem(PINCH, GRAVITY)
    for abs_tol in (1e300, 1.0, 2e-3, 0.0, -1.0, math.nan):
        with pytest.raises(fop.SetupError) as e:
            fop.solve(p, abs_tol=abs_tol)
        assert e.value.field == "settings" and "abs_tol must lie in (0, 1e-3]" in str(e.value)
        with pytest.raises(fop.SetupError):
            fop.solve_batch([p], abs_tol=abs_tol)
    s = fop.solve(p, abs_tol=1e-3)
    assert s.status == "optimal" and s.value - s.lower_bound <= max(1e-3, 1e-3 * s.lower_bound)


def test_status_and_outcome_match_fop_solve(fop_bin):
    """Issue 19 failure 8: the CLI, Python and the daemon client name statuses alike."""
    import subprocess
    problems = [fop.Problem(PINCH, GRAVITY),
                fop.Problem(PINCH[:2], [0, 0, 0, 0.5, 0, 0])]
    text = "".join(p.to_json() + "\n" for p in problems)
    out = subprocess.run([str(fop_bin), "solve", "-"], input=text, capture_output=True,
                         text=True, check=False).stdout
    cli = [json.loads(line) for line in out.splitlines()]
    for p, rec in zip(problems, cli):
        s = fop.solve(p)
        assert (rec["status"], rec["outcome"]) == (s.status, s.outcome), (rec, s)
        assert json.loads(s.to_json())["status"] == s.status
    assert cli[1]["outcome"] == "infeasible"
