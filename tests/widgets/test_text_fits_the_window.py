"""Text the window shows fits it: the F1 help reads whole at the default size, and a long status hint is
cut at a whole word, with the full text in its tooltip."""

from __future__ import annotations

from PySide6.QtCore import Qt

from .conftest import settle
from tests.helpers.gui import activate_window as _activate


def test_the_help_reads_whole_at_the_default_size(window, qtbot):
    from PySide6.QtCore import QPoint
    from PySide6.QtTest import QTest
    from PySide6.QtWidgets import QLabel

    window.resize(1400, 900)
    _activate(window, qtbot)
    QTest.keyClick(window, Qt.Key_F1)
    qtbot.waitUntil(lambda: getattr(window, "help_box", None) is not None
                    and window.help_box.isVisible(), timeout=3000)
    box = window.help_box
    text = box.findChild(QLabel, "qt_msgbox_label")
    right = text.mapTo(box, QPoint(text.width(), 0)).x()
    assert right <= box.width(), (right, box.width())      # nothing clipped on the right
    icon = box.findChild(QLabel, "qt_msgboxex_icon_label")
    assert icon is None or icon.width() < 100
    assert box.width() <= window.width()
    assert "Line attachment (L" in text.text()
    box.close()


def test_a_long_status_hint_ends_on_a_whole_word(window, qtbot):
    hint = ("Editing Guide 0: drag points, Ctrl+click inserts, right-click or Delete removes, Enter finishes, "
            "Escape stops, and a few more words that do not fit anywhere at all in a status bar this wide")
    window.resize(1000, 700)
    window.tool_label.setText(hint)
    settle(window)
    shown = window.tool_label.shown()
    assert window.tool_label.text() == hint and window.tool_label.toolTip() == hint
    assert shown != hint and shown.endswith("…")
    assert hint.startswith(shown[:-2].rstrip(",;:")) and hint[len(shown[:-2].rstrip(",;:"))] in " ,;:"
    assert window.tool_label.fontMetrics().horizontalAdvance(shown) <= window.tool_label.contentsRect().width()
    window.tool_label.setText("Short.")
    assert window.tool_label.shown() == "Short." and window.tool_label.toolTip() == ""
