"""The README's Python example, run as it is, and the values its comments give.

Each top-level expression of the block is evaluated in order (as the interpreter would show
it) and kept, so the test checks what the comments claim: `solver.solve().warm_started` is
False on the first solve and True after the small `set_wrench` (the README's rule for when a
solve is warm).
"""

import ast
import re

from conftest import ROOT


def readme_python_block():
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Python"):]
    blocks = re.findall(r"^```python\n(.*?)^```", section, re.M | re.S)
    assert blocks, "no ```python block in the README's Python section"
    return blocks[0]


def run_block(source):
    """Executes `source`, returning (source text, value) of each top-level expression."""
    tree = ast.parse(source)
    namespace, values = {}, []
    for node in tree.body:
        if isinstance(node, ast.Expr):
            code = compile(ast.Expression(node.value), "<README>", "eval")
            values.append((ast.get_source_segment(source, node), eval(code, namespace)))
        else:
            exec(compile(ast.Module([node], []), "<README>", "exec"), namespace)
    return namespace, values


def test_the_readme_python_block_runs_and_says_what_it_shows():
    namespace, values = run_block(readme_python_block())
    warm = [v for src, v in values if src == "solver.solve().warm_started"]
    assert warm == [False, True], "first solve cold, the one after the small set_wrench warm"

    status, value, lower = next(v for src, v in values if src.startswith("sol.status,"))
    assert status == "optimal"
    assert lower <= value

    forces, torques, forces_global = next(v for src, v in values if src.startswith("sol.forces,"))
    m = len(namespace["pinch"].contacts)
    assert forces.shape == (m, 3) and torques.shape == (m,) and forces_global.shape == (m, 6)

    statuses, values_out, forces_out = next(v for src, v in values if src.startswith('out["status"]'))
    n = len(namespace["wrenches"])
    assert list(statuses) == ["optimal"] * n
    assert values_out.shape == (n,) and forces_out.shape == (n, m, 3)
    # The first grasp is the pinch itself: the same answer as fop.solve at the same tolerance.
    assert abs(values_out[0] - namespace["fop"].solve(namespace["pinch"]).value) <= 1e-12 * values_out[0]
