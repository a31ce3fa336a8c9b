"""Skip the GUI tests, with one line saying why, where Qt's window system cannot start.

Without the xcb libraries (or Xvfb when there is no display) the first GUI
test would abort the whole run (``Fatal Python error: Aborted``). CI
installs them (.ci/run) and sets MUSCLEGUI_REQUIRE_GUI=1, so there a missing
package fails the run instead of skipping.
"""

from __future__ import annotations

import os
from pathlib import Path

# VTK's SMP thread pool, used by a worker's decomposition and the GUI thread's
# render at once, was seen to hang the window under load; the GUI (app.py) and
# the tests run VTK's parallel loops sequentially.
os.environ.setdefault("VTK_SMP_BACKEND_IN_USE", "Sequential")

from musclegui.gui_check import message, missing_packages

_MISSING = missing_packages(for_tests=True)
_GUI_DIRS = ("widgets",)


def pytest_configure(config):
    if _MISSING and os.environ.get("MUSCLEGUI_REQUIRE_GUI"):
        raise RuntimeError("MUSCLEGUI_REQUIRE_GUI is set but " + message(_MISSING, "the GUI tests"))


def pytest_ignore_collect(collection_path: Path, config):
    if _MISSING and collection_path.name in _GUI_DIRS and collection_path.parent == Path(__file__).parent:
        return True
    return None


def pytest_collection_modifyitems(config, items):
    """GUI test files named on the command line are collected anyway: skip them before any fixture runs."""
    if not _MISSING:
        return
    import pytest

    gui = Path(__file__).parent / "widgets"
    mark = pytest.mark.skip(reason="GUI tests need " + ", ".join(_MISSING))
    for item in items:
        if gui in Path(str(item.fspath)).parents:
            item.add_marker(mark)


def pytest_report_header(config):
    if _MISSING:
        return "GUI tests SKIPPED: " + message(_MISSING, "the GUI tests")
    return None


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    if _MISSING:
        terminalreporter.write_line("GUI tests (tests/widgets) SKIPPED: " + message(_MISSING, "the GUI tests"),
                                    yellow=True)
