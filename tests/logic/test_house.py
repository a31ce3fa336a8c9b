"""The layout issue 22 asked for stays: a slim window, no re-export shims, no threads or timers of policy in Qt code."""

from __future__ import annotations

import ast
from pathlib import Path

WIDGETS = Path(__file__).resolve().parents[2] / "musclegui" / "widgets"


def test_the_main_window_is_a_composition_root_of_at_most_400_lines():
    lines = (WIDGETS / "main_window.py").read_text().count("\n")
    assert lines <= 400, f"widgets/main_window.py has {lines} lines: give the new part a module of its own"


def test_no_widget_module_only_re_exports_another():
    for path in WIDGETS.rglob("*.py"):
        if path.name == "__init__.py":
            continue
        tree = ast.parse(path.read_text())
        body = [n for n in tree.body if not (isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant))]
        assert not body or not all(isinstance(n, (ast.Import, ast.ImportFrom)) for n in body), \
            f"{path.relative_to(WIDGETS)} only re-exports: import from the module that defines the names"


def test_no_widget_module_starts_threads_of_its_own():
    # The engine and the jobs compute in the engine process; the only thread on the window's
    # side is the engine process's pipe reader (musclegui.logic.engine_process).
    for path in WIDGETS.rglob("*.py"):
        text = path.read_text()
        for word in ("QThread", "ThreadPoolExecutor", "threading.Thread"):
            assert word not in text, f"{path.relative_to(WIDGETS)} uses {word}"


def test_no_test_module_imports_another_test_module():
    # Shared helpers live in tests/helpers (issue 27): a test module importing another's internals
    # breaks when that module is renamed or its helper changes for its own tests.
    tests = Path(__file__).resolve().parents[1]
    for path in tests.rglob("test_*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                leaf = node.module.rsplit(".", 1)[-1]
                assert not leaf.startswith("test_"), \
                    f"{path.relative_to(tests)} imports {node.module}: move what it needs to tests/helpers"
