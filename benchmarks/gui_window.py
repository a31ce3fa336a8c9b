"""The real window as the GUI benchmarks open it: throw-away settings, no autosave, no close question."""

from __future__ import annotations

import gc
import sys
import tempfile
from pathlib import Path


def open_window(prefix: str = "mg-bench-"):
    """(QApplication, MainWindow) at 1200 x 800, shown, start-up's objects frozen as the launcher does; the settings live in a new temporary folder."""
    from PySide6.QtCore import QSettings
    from PySide6.QtWidgets import QApplication

    from musclegui.widgets.main_window import MainWindow

    app = QApplication.instance() or QApplication(sys.argv[:1])
    tmp = Path(tempfile.mkdtemp(prefix=prefix))
    w = MainWindow(settings=QSettings(str(tmp / "s.ini"), QSettings.IniFormat), autosave_base=False)
    w.confirm_close = False
    w.resize(1200, 800)
    w.show()
    gc.freeze()  # as the launcher does once the window is shown (musclegui.collector)
    return app, w
