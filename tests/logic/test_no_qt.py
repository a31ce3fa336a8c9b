"""musclegui.core and the logic layer must import no Qt (checked in a fresh interpreter)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("module", ["musclegui.core", "musclegui.logic", "musclegui.logic.session",
                                    "musclegui.logic.project", "musclegui.logic.autosave", "musclegui.logic.live",
                                    "musclegui.logic.engine_process", "musclegui.logic.problems", "musclegui.cli.run"])
def test_module_imports_no_qt(module):
    code = (f"import sys, {module}\n"
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('PySide6', 'PyQt5', 'PyQt6', 'PySide2', 'shiboken6', 'pyvistaqt', 'qtpy'))\n"
            "print(','.join(bad))")
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"{module} imports Qt: {out.stdout.strip()}"


def test_the_engine_and_the_command_line_load_vtk_by_module_not_whole():
    # `import vtk` loads every VTK library, rendering included (~0.35 s of a command-line run, issue 25).
    code = ("import sys, musclegui.cli.run, musclegui.core.method.pipeline, musclegui.core.io\n"
            "print(sorted(m for m in sys.modules if m == 'vtk' or m.startswith('vtkmodules.vtkRendering')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                         env=dict(os.environ, PYTHONPATH=str(ROOT)), timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", f"loaded: {out.stdout.strip()}"
