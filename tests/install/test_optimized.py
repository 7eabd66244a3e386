"""``python -O`` strips ``assert``: no check of a user's input may be one.

The source holds asserts only to narrow an Optional for the type checker (``assert x is not None``,
after code that guarantees it); every validation raises. A subprocess under ``-O`` then shows the
checks still refuse bad input.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[2] / "src" / "bellkit"


def _is_narrowing(test: ast.expr) -> bool:
    """``x is not None`` (of a name or attribute), alone or joined by ``and``."""
    if isinstance(test, ast.BoolOp) and isinstance(test.op, ast.And):
        return all(_is_narrowing(v) for v in test.values)
    return (
        isinstance(test, ast.Compare)
        and isinstance(test.left, (ast.Name, ast.Attribute))
        and len(test.ops) == 1
        and isinstance(test.ops[0], ast.IsNot)
        and isinstance(test.comparators[0], ast.Constant)
        and test.comparators[0].value is None
    )


def test_every_assert_in_the_source_only_narrows_a_type():
    found = []
    for path in sorted(SRC.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Assert) and not _is_narrowing(node.test):
                found.append(f"{path.relative_to(SRC)}:{node.lineno}: assert {ast.unparse(node.test)}")
    assert not found, "asserts that check something (gone under python -O): raise instead\n" + "\n".join(
        found
    )


SCRIPT = r"""
import numpy as np
import bellkit as bk
from bellkit.specs import check_count, check_number

def refused(fn, *args, **kwargs):
    try:
        fn(*args, **kwargs)
    except ValueError as exc:
        return str(exc)
    raise SystemExit(f"not refused under -O: {fn.__name__}{args}{kwargs}")

T = np.full((2, 1, 2), 0.4)  # rows sum to 0.8
print(refused(bk.FiniteMDP, T, np.zeros((2, 1)), 0.9))
print(refused(bk.FiniteMDP, np.full((2, 1, 2), 0.5), np.zeros((2, 1)), 1.5))
print(refused(bk.value_iteration, bk.examples.robot_line(), tol=-1.0))
print(refused(check_count, "steps", 0))
print(refused(check_number, "epsilon", float("nan"), low=0.0, high=1.0))
print(refused(bk.q_learning, bk.examples.robot_line(), steps=10, alpha=2.5))
print(refused(bk.examples.robot_line, slip=1.5))
assert False, "asserts are stripped: this line must not stop the script"
print("ok")
"""


def test_checks_refuse_bad_input_under_python_O():
    out = subprocess.run([sys.executable, "-O", "-c", SCRIPT], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    assert lines[-1] == "ok" and len(lines) == 8, out.stdout
