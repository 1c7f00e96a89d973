"""The two modules that once did everything stay decomposed (issue 17): in the mission (``namo_bt/mission.py``)
and the push executor (``skills/push_executor.py``) no function runs over 60 lines and no class over 250."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LIMITS = {ast.FunctionDef: 60, ast.AsyncFunctionDef: 60, ast.ClassDef: 250}


@pytest.mark.parametrize("module", ["namo_bt/mission.py", "skills/push_executor.py"])
def test_no_function_or_class_outgrows_its_limit(module):
    tree = ast.parse((ROOT / module).read_text())
    too_long = [f"{node.name}: {node.end_lineno - node.lineno + 1} lines (limit {LIMITS[type(node)]})"
                for node in ast.walk(tree) if type(node) in LIMITS
                and node.end_lineno - node.lineno + 1 > LIMITS[type(node)]]
    assert not too_long, too_long
