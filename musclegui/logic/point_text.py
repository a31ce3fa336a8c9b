"""A guide's or outline's points as text, and their measures: what the control-point table copies, pastes and shows.

Qt-free, so that the table's logic is tested without a window. Points are LPS
inside musclegui (:mod:`musclegui.core.io.coords`); the text is in the system
the table shows (RAS, as 3D Slicer shows it, or LPS).
"""

from __future__ import annotations

import csv
import io
import math
import re

import numpy as np

from musclegui.core.io.coords import points_from_lps, points_to_lps
from musclegui.core.errors import InputError
from musclegui.core.mesh.polyline import arc_length

__all__ = ["points_csv", "parse_points", "measures", "MAX_PASTED"]

#: Most points one paste may bring (a guide or an outline has tens; a million-line clipboard is a mistake).
MAX_PASTED = 10_000
_NUMBER = re.compile(r"^[+-]?(\d+([.,]\d*)?|[.,]\d+)([eE][+-]?\d+)?$")


def points_csv(points: np.ndarray, labels, space: str) -> str:
    """``label,x,y,z`` lines with a header, coordinates in ``space`` (``"RAS"`` or ``"LPS"``), three decimals.

    Parameters
    ----------
    points : (k, 3) array
        In LPS.
    labels : sequence of str
    space : str

    Returns
    -------
    str
    """
    shown = points_from_lps(points, space)
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["label", f"x ({space})", f"y ({space})", f"z ({space})"])
    for label, p in zip(labels, shown):
        writer.writerow([label] + [f"{float(v):.3f}" for v in p])
    return out.getvalue()


def _number(text: str) -> float | None:
    text = text.strip()
    if not _NUMBER.match(text):
        return None
    value = float(text.replace(",", "."))
    return value if math.isfinite(value) else None


def parse_points(text: str, space: str) -> tuple[np.ndarray, list[str]]:
    """Points from pasted text: one per line, ``x y z`` or ``label x y z``, in ``space``.

    Commas, semicolons, tabs or spaces separate the fields (a decimal comma
    is read when the fields are separated otherwise); a header line and
    blank lines are skipped. Spreadsheets, Slicer's CSV and this table's own
    copy all read.

    Returns
    -------
    points : (k, 3) ndarray
        In LPS.
    labels : list of str
        The first field of lines that have four or more, else "".

    Raises
    ------
    InputError
        A line that is neither a header nor a point (naming its number and
        text), no point at all, or more than :data:`MAX_PASTED`.
    """
    points, labels = [], []
    lines = str(text).splitlines()
    for n, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        sep = "\t" if "\t" in line else (";" if ";" in line else ("," if line.count(",") >= 2 else None))
        fields = [f.strip().strip('"') for f in (line.split(sep) if sep else line.split())]
        fields = [f for f in fields if f != ""]
        numbers = [_number(f) for f in fields]
        # The last three numeric fields are the point; a non-numeric first field is its label.
        tail = numbers[-3:]
        if len(fields) >= 3 and all(v is not None for v in tail):
            head = fields[:-3]
            points.append(tail)
            labels.append(head[0] if head else "")
        elif not points and any(v is None for v in numbers):
            continue  # a header
        else:
            raise InputError(f"line {n} is not a point (x y z, or a label and x y z): {line.strip()[:60]!r}")
        if len(points) > MAX_PASTED:
            raise InputError(f"more than {MAX_PASTED:,} points pasted; a guide or an outline needs far fewer")
    if not points:
        raise InputError("the pasted text holds no point (x y z, or a label and x y z, one per line)")
    return points_to_lps(np.asarray(points, dtype=float), space), labels


def measures(points: np.ndarray, ring: bool, area=None) -> str:
    """A guide's length, or an outline's perimeter and area, in words (mm).

    Parameters
    ----------
    points : (k, 3) array
    ring : bool
        An outline's closed ring (its perimeter closes it).
    area : pyvista.PolyData, optional
        The outline's cut patch: its surface is the area shown; without one,
        the ring's area in its best-fit plane.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(pts) < 2:
        return ""
    if not ring:
        return f"length {arc_length(pts)[-1]:.1f} mm"
    closed = np.vstack([pts, pts[:1]])
    perimeter = float(arc_length(closed)[-1])
    if area is not None and getattr(area, "n_cells", 0):
        surface = float(area.area)
    elif len(pts) >= 3:
        from musclegui.core.mesh.rings import view_coords

        uv = view_coords(pts)
        surface = 0.5 * abs(float(uv[:, 0] @ np.roll(uv[:, 1], -1) - uv[:, 1] @ np.roll(uv[:, 0], -1)))
    else:
        surface = 0.0
    return f"perimeter {perimeter:.1f} mm, area {surface:.1f} mm²"
