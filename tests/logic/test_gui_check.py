"""Set-up without the xcb libraries or Xvfb: the tests skip the GUI part and the app says what is missing."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# Pretend libxcb-cursor and Xvfb are not installed, as on a fresh machine, before anything looks.
PRETEND = ("import ctypes.util, shutil; _f = ctypes.util.find_library; _w = shutil.which\n"
           "ctypes.util.find_library = lambda n: None if n == 'xcb-cursor' else _f(n)\n"
           "shutil.which = lambda n, *a, **k: None if n == 'Xvfb' else _w(n, *a, **k)\n")


def _run(code: str, **env):
    e = dict(os.environ, PYTHONPATH=str(ROOT))
    e.pop("DISPLAY", None)
    e.pop("MUSCLEGUI_REQUIRE_GUI", None)
    e.update(env)
    return subprocess.run([sys.executable, "-c", PRETEND + code], capture_output=True, text=True, env=e,
                          cwd=ROOT, timeout=300)


def test_missing_packages_are_named():
    out = _run("from musclegui.gui_check import missing_packages; print(missing_packages(for_tests=True))")
    assert out.stdout.strip() == "['libxcb-cursor0', 'xvfb']", out.stderr


def test_the_app_says_what_is_missing_before_qt_aborts():
    out = _run("import sys; from musclegui.app import main; rc = main([]); "
               "print('qt' if 'PySide6.QtWidgets' in sys.modules else 'no qt'); sys.exit(rc)")
    assert out.returncode == 2, (out.stdout, out.stderr)
    assert "libxcb-cursor0" in out.stderr and "apt-get install" in out.stderr
    assert "Fatal" not in out.stderr and out.stdout.strip() == "no qt"


def test_make_test_runs_the_core_tests_and_skips_the_gui_tests_in_one_line():
    out = _run("import sys, pytest; sys.exit(pytest.main(['tests/widgets/test_window.py', "
               "'tests/logic/test_no_qt.py', '-q', '-p', 'no:cacheprovider', '-k', 'core']))")
    text = out.stdout + out.stderr
    assert out.returncode == 0, text
    assert "Fatal Python error" not in text
    lines = [l for l in text.splitlines() if "GUI tests" in l and "libxcb-cursor0" in l and "xvfb" in l]
    assert lines, text
    assert "1 passed" in text  # the Qt-free check ran; every GUI test was skipped


def test_ci_refuses_to_skip():
    out = _run("import sys, pytest; sys.exit(pytest.main(['tests/logic/test_no_qt.py', '-q', '-k', 'core', "
               "'-p', 'no:cacheprovider']))", MUSCLEGUI_REQUIRE_GUI="1")
    assert out.returncode != 0 and "MUSCLEGUI_REQUIRE_GUI" in out.stdout + out.stderr
