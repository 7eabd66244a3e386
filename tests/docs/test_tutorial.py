"""Every Python block of the tutorial runs, in order, in one namespace."""

import re
from pathlib import Path

import pytest

pytest.importorskip("jax", reason="the tutorial's DQN block needs JAX: pip install 'bellkit[deep]'")

TUTORIAL = Path(__file__).resolve().parents[2] / "docs" / "tutorial.md"


def test_tutorial_code_blocks_run():
    blocks = re.findall(r"```python\n(.*?)```", TUTORIAL.read_text(), flags=re.S)
    assert len(blocks) >= 10
    namespace: dict = {}
    for i, code in enumerate(blocks):
        try:
            exec(compile(code, f"{TUTORIAL.name} block {i + 1}", "exec"), namespace)
        except Exception as exc:
            raise AssertionError(f"tutorial block {i + 1} failed:\n{code}") from exc
