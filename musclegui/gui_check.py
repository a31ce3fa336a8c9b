"""Can Qt's window system start here? Checked before Qt is imported (no Qt in this module).

On Linux, Qt's xcb platform plugin aborts the whole process (``Fatal Python
error: Aborted``) when one of its system libraries is missing, and VTK's
window needs a display (Xvfb for the tests). This module finds that out
beforehand with the dynamic loader's index (``ctypes.util.find_library``,
which reads ``ldconfig -p``) and ``shutil.which``, so that ``make test``
can skip the GUI tests and ``musclegui`` can say what to install, in one
line, instead of dying.

``python -m musclegui.gui_check [--tests]`` prints that line and exits 1
when something is missing.
"""

from __future__ import annotations

import ctypes.util
import os
import shutil
import sys

#: Libraries Qt's xcb plugin and VTK's OpenGL window load, with the Debian/Ubuntu package of each.
LIBRARIES = (
    ("xcb", "libxcb1"),
    ("xcb-cursor", "libxcb-cursor0"),
    ("xkbcommon-x11", "libxkbcommon-x11-0"),
    ("xcb-icccm", "libxcb-icccm4"),
    ("xcb-keysyms", "libxcb-keysyms1"),
    ("xcb-image", "libxcb-image0"),
    ("xcb-render-util", "libxcb-render-util0"),
    ("xcb-xinerama", "libxcb-xinerama0"),
    ("xcb-shape", "libxcb-shape0"),
    ("EGL", "libegl1"),
    ("GL", "libgl1"),
)


def _uses_xcb() -> bool:
    if not sys.platform.startswith("linux"):
        return False  # Windows and macOS bring their own platform plugins
    platform = os.environ.get("QT_QPA_PLATFORM", "")
    return platform in ("", "xcb") or platform.startswith("xcb:")


def missing_packages(for_tests: bool = False) -> list[str]:
    """The system packages that must be installed before Qt can open a window here.

    Parameters
    ----------
    for_tests : bool
        The GUI tests start their own X server (pytest-xvfb) when there is
        no display, so Xvfb is needed then; the application needs a display.
    """
    if not _uses_xcb():
        return []
    missing = [package for lib, package in LIBRARIES if ctypes.util.find_library(lib) is None]
    if for_tests and not os.environ.get("DISPLAY") and shutil.which("Xvfb") is None:
        missing.append("xvfb")
    return missing


def no_display() -> bool:
    """Linux without an X or Wayland display: the window cannot open."""
    return _uses_xcb() and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY")


def message(missing: list[str], what: str = "the musclegui window") -> str:
    """One line saying what is missing and how to install it."""
    return (f"{what} cannot start: missing system packages {', '.join(missing)} "
            f"(install them with: sudo apt-get install {' '.join(missing)})")


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    tests = "--tests" in args
    missing = missing_packages(for_tests=tests)
    if missing:
        print("musclegui: " + message(missing, "the GUI tests" if tests else "the musclegui window"),
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
