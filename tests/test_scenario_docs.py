"""Every key the scenario parser accepts appears in docs/scenarios.md (issue 29, item 3)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "scenarios.md"


def _strings(node: ast.AST) -> set[str]:
    return {n.value for n in ast.walk(node) if isinstance(n, ast.Constant) and isinstance(n.value, str)}


def accepted_keys() -> dict[str, set[str]]:
    """Keys by where they come from: the set literals given to ``_check_keys`` and the key-set
    constants of scenario.py, the robot kinds and their keys, the registered constraint options."""
    tree = ast.parse((ROOT / "qpredund" / "scenario.py").read_text())
    found: dict[str, set[str]] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "_check_keys":
            for arg in node.args[2:3]:
                if isinstance(arg, (ast.Set, ast.BinOp)):
                    found.setdefault("scenario tables", set()).update(_strings(arg))
        if isinstance(node, ast.Assign) and any(
                isinstance(t, ast.Name) and t.id.endswith("_KEYS") for t in node.targets):
            found.setdefault("scenario constants", set()).update(_strings(node.value))
    from qpredund.limits.registry import scenario_option_names
    from qpredund.robots import _KEYS

    found["robot kinds"] = set(_KEYS)
    found["robot keys"] = {key for required, optional in _KEYS.values() for key in required | optional}
    found["constraints"] = set(scenario_option_names())
    from qpredund.robots.catalog import ARMS
    found["example-robot-data models"] = set(ARMS)
    from qpredund.result import Solver
    found["solvers"] = {s.value for s in Solver}
    return found


def test_every_accepted_key_is_documented():
    doc = DOC.read_text()
    missing = {where: sorted(k for k in keys if not re.search(rf"(?<![\w-]){re.escape(k)}(?![\w-])", doc))
               for where, keys in accepted_keys().items()}
    missing = {where: keys for where, keys in missing.items() if keys}
    assert not missing, f"keys the parser accepts that docs/scenarios.md does not name: {missing}"


def test_the_key_collector_sees_the_tables():
    keys = accepted_keys()
    assert {"waypoints", "q0", "q_nominal"} <= keys["scenario tables"]
    assert "example-robot-data" in keys["robot kinds"] and "collision" in keys["constraints"]
