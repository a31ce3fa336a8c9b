"""One numbering of attachment areas everywhere: the side plus the number within it (issue 9, defect 2)."""

from __future__ import annotations

import numpy as np

from musclegui.core.analysis.reports import report_dict
from musclegui.core.model import Side

from tests.helpers.samples import run


def test_end_area_0_is_numbered_0_in_the_result_and_the_exported_cells():
    case, _, result = run("two_head")
    # two_head: ab0 and ab1 on the START side, bb0 on the END side (third in case.areas).
    assert [(a.side, a.index) for a in case.areas] == [(Side.START, 0), (Side.START, 1), (Side.END, 0)]
    assert set(result.end_area.tolist()) == {0}
    assert set(result.end_area_global.tolist()) == {2}
    assert set(result.start_area.tolist()) == {0, 1}
    for number, index in ((result.start_area, result.start_area_global), (result.end_area, result.end_area_global)):
        assert np.array_equal(number, [case.areas[i].index for i in index])
    cells = result.to_polydata().cell_data
    assert set(np.unique(cells["end_area"]).tolist()) == {0}
    assert set(np.unique(cells["start_area"]).tolist()) == {0, 1}
    # Each head's fibres end on the START area of that head: the number and the area agree.
    for i in (0, 1):
        mine = result.start_area == i
        assert np.all(result.start_area_global[mine] == i)


def test_the_report_counts_fibres_per_area_by_the_same_areas():
    case, _, result = run("two_head")
    areas = report_dict(result, case)["areas"]
    assert [(a["side"], a["number"]) for a in areas] == [("START", 0), ("START", 1), ("END", 0)]
    assert areas[2]["fibres"] == result.n_fibres
    assert areas[0]["fibres"] + areas[1]["fibres"] == result.n_fibres
    assert areas[0]["fibres"] == int(np.count_nonzero(result.start_area == 0))
