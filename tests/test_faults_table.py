"""docs/faults.md stays current: every test it names exists."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_test_the_faults_table_names_exists():
    text = (ROOT / "docs" / "faults.md").read_text()
    named = re.findall(r"`(tests/[\w/]+\.py)::(\w+)`", text)
    rows = [line for line in text.splitlines() if line.startswith("| ") and "`tests/" in line]
    assert len(named) >= len(rows) >= 25  # one test per row at least
    missing = []
    for path, name in named:
        file = ROOT / path
        tests = {n.name for n in ast.walk(ast.parse(file.read_text())) if
                 isinstance(n, ast.FunctionDef)} if file.is_file() else set()
        if name not in tests:
            missing.append(f"{path}::{name}")
    assert not missing, missing
