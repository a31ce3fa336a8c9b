"""What the programs' start-up imports: a set list of heavy libraries, counted in a fresh interpreter.

Issue 25: the command line starts its reading child before the engine's imports, and the window
shows before anything it needs only for a run. Counted from ``sys.modules`` after the import,
so deterministic: no timing.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("numpy", "scipy", "pyvista", "vtkmodules", "vtk", "PySide6", "pyvistaqt", "matplotlib", "meshio",
         "nrrd", "dask", "distributed", "hypothesis")


def loaded(module: str) -> set[str]:
    """The heavy top-level packages that ``import module`` loads in a fresh interpreter."""
    code = (f"import sys, json, {module}\n"
            f"print(json.dumps(sorted({{m.split('.')[0] for m in sys.modules}} & set({HEAVY!r}))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120,
                         env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert out.returncode == 0, out.stderr[-2000:]
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


@pytest.mark.parametrize("module, allowed", [
    ("musclegui.core", set()),                        # the public names load when first used
    ("musclegui.core.errors", set()),
    ("musclegui.core.io", set()),
    ("musclegui.core.io.safe_read", {"numpy"}),       # the reading child starts before VTK and scipy
    ("musclegui.cli.run", set()),                     # the command line imports the engine after the child
    ("musclegui.batch.cli", {"numpy"}),              # the parameters; Dask and the engine come with the run
    ("musclegui.widgets.splash", {"PySide6"}),        # on screen before numpy, VTK and pyvista are imported
])
def test_start_up_loads_only_its_list_of_heavy_libraries(module, allowed):
    extra = loaded(module) - allowed
    assert not extra, f"import {module} loads {sorted(extra)}"


def test_the_window_module_loads_no_scipy():
    # The engine runs in its own process; the window needs VTK, pyvista and Qt to show, and scipy
    # only once a case is opened (the repair) or a run's tools are used.
    got = loaded("musclegui.widgets.main_window")
    assert "scipy" not in got, "the window imports scipy before it shows"
    assert {"PySide6", "pyvista", "vtkmodules"} <= got   # the check sees what it should


def test_the_count_sees_a_heavy_import():
    assert "scipy" in loaded("musclegui.core.method.pipeline")


def test_the_command_line_imports_the_engine_with_the_cyclic_collector_held(tmp_path):
    # A collection during the imports walks every object made so far, to find almost no garbage
    # (musclegui.collector). Any collection after numpy came in (the first heavy import) and
    # before the block froze the imported objects is one the command line should not have run.
    case = tmp_path / "box"
    shutil.copytree(ROOT / "resources" / "samples" / "box", case)
    code = f"""
import gc, os, sys
def seen(phase, info):
    if phase == "start" and "numpy" in sys.modules and gc.get_freeze_count() == 0:
        os.write(2, b"collected while importing\\n")
gc.callbacks.append(seen)
sys.argv = ["musclegui-decompose", {str(case)!r}, "-q", "-o", {str(tmp_path / "out.vtk")!r}]
from musclegui._start import decompose
sys.exit(decompose())
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120,
                         env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert out.returncode == 0, out.stderr[-2000:]
    assert "collected while importing" not in out.stderr
    assert (tmp_path / "out.vtk").stat().st_size > 0   # and the run after the block went on as ever
