"""The Log and warnings panel: a long trust notice is read whole, wrapped to the panel's width."""

from __future__ import annotations

from musclegui.widgets.panels.log import LogPanel


def test_a_long_warning_wraps_to_the_panel_instead_of_running_off_to_the_side(qtbot):
    panel = LogPanel()
    qtbot.addWidget(panel)
    panel.resize(600, 300)
    long = "22 pair(s) of fibres start or end on one point: " + ", ".join(f"{i} & {i + 1}" for i in range(0, 80, 2))
    panel.set_warnings("result", [(long, ("notice", None)), ("Fibre 7 bends 90° (threshold 80°)", ("fibre", 7))])
    panel.setCurrentWidget(panel.warnings)
    panel.show()
    qtbot.waitExposed(panel)
    lst = panel.warnings
    tall, short = (lst.visualItemRect(lst.item(k)) for k in range(2))
    assert tall.height() >= 3 * short.height()               # several lines for the long one
    assert tall.right() <= lst.viewport().width()            # within the panel's width
    assert not lst.horizontalScrollBar().isVisible()
    assert panel.tabText(panel.indexOf(lst)) == "Warnings (2)"
