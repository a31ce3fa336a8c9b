"""The control-point table's text: CSV out and in, in RAS or LPS, and the items' measures (no window)."""

from __future__ import annotations

import numpy as np
import pytest

from musclegui.core.errors import InputError
from musclegui.logic.point_text import MAX_PASTED, measures, parse_points, points_csv

POINTS = np.array([[1.0, 2.0, 3.0], [4.5, -6.25, 7.0], [10.0, 0.0, -1.0]])


@pytest.mark.parametrize("space", ["RAS", "LPS"])
def test_copied_points_paste_back_as_they_were(space):
    text = points_csv(POINTS, ["origin", "mid", ""], space)
    assert text.splitlines()[0] == f"label,x ({space}),y ({space}),z ({space})"
    back, labels = parse_points(text, space)
    np.testing.assert_allclose(back, POINTS, atol=5e-4)
    assert labels == ["origin", "mid", ""]


def test_ras_text_is_lps_with_x_and_y_turned():
    line = points_csv(POINTS[:1], ["a"], "RAS").splitlines()[1]
    assert line == "a,-1.000,-2.000,3.000"
    back, _ = parse_points("-1 -2 3", "RAS")
    np.testing.assert_allclose(back, POINTS[:1])


def test_spreadsheet_and_slicer_text_read():
    # Tabs, semicolons with decimal commas, spaces; a header and blank lines skipped.
    text = "label\tx\ty\tz\nA\t1\t2\t3\n\n"
    assert parse_points(text, "LPS")[1] == ["A"]
    pts, _ = parse_points("1,5;2,25;3\n4;5;6", "LPS")
    np.testing.assert_allclose(pts, [[1.5, 2.25, 3], [4, 5, 6]])
    pts, labels = parse_points("7 8 9\n10 11 12", "LPS")
    assert labels == ["", ""] and pts.shape == (2, 3)


@pytest.mark.parametrize("text, word", [("1 2 3\nfoo bar", "line 2"), ("", "no point"), ("x,y,z", "no point"),
                                        ("1 2 inf", "no point"), ("1 2 nan\n", "no point")])
def test_what_is_not_a_point_is_refused_naming_the_line(text, word):
    with pytest.raises(InputError, match=word):
        parse_points(text, "LPS")


def test_a_flood_of_points_is_refused():
    with pytest.raises(InputError, match="more than"):
        parse_points("1 2 3\n" * (MAX_PASTED + 1), "LPS")


def test_measures_of_a_guide_a_ring_and_a_cut_area():
    import pyvista as pv

    assert measures(np.array([[0, 0, 0], [3, 4, 0], [3, 4, 12]], float), ring=False) == "length 17.0 mm"
    square = np.array([[0, 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 0]], float)
    assert measures(square, ring=True) == "perimeter 40.0 mm, area 100.0 mm²"
    patch = pv.Plane(center=(5, 5, 0), i_size=10, j_size=10, i_resolution=4, j_resolution=4).triangulate()
    patch.points[:, 2] = 0.1 * np.asarray(patch.points)[:, 0] ** 2   # a curved patch: more than its plane
    assert float(measures(square, ring=True, area=patch).split("area ")[1].split()[0]) > 100.0
