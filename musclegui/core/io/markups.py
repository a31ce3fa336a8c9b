"""3D Slicer Markups JSON (``.mrk.json``): guides and outlines in and out.

Slicer 5 writes one JSON object ``{"@schema": ..., "markups": [...]}`` whose
markups each have a ``type`` (``Curve`` for a guide, ``ClosedCurve`` for an
outline), a ``coordinateSystem`` (``LPS``, the default, or ``RAS``; older
Slicer wrote ``0`` for RAS and ``1`` for LPS), ``coordinateUnits`` (``"mm"``,
or another display unit, or a coded entry such as
``["mm", "UCUM", "millimeter"]``), ``controlPoints`` in order (each with a
``position`` and a ``positionStatus``: ``defined``, ``preview``,
``undefined`` or ``missing``), and a ``display`` block and ``measurements``
that musclegui does not need. Positions are millimetres whatever
``coordinateUnits`` says: Slicer writes the display unit there and keeps the
values in mm, and its reader does not scale them; neither does this one (the
units are kept on each :class:`Markup`, and the case loader says when they
are not mm). The schema is Slicer's
``Modules/Loadable/Markups/Resources/Schema/markups-schema-v1.0.3.json``.

Written by hand with :mod:`json`: no permissively licensed library reads
this format outside Slicer (slicerio's reader needs Slicer's conventions
re-implemented anyway and adds a dependency for twenty lines).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .coords import LPS, SPACES, points_to_lps
from ..errors import InputError
from .guarded import finite_number, read_json

#: The schema URL Slicer 5 writes (the newest version this module was checked against).
SCHEMA = ("https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/"
          "Schema/markups-schema-v1.0.3.json#")
#: Markup types that are an ordered open polyline: a guide.
OPEN_TYPES = ("Curve", "Line")
#: Markup types that are a ring: an outline.
RING_TYPES = ("ClosedCurve",)
#: Control points with one of these statuses have no position yet (Slicer skips them too).
_UNPLACED = ("undefined", "missing", "preview")
#: Most control points one markups file may hold. A guide or an outline needs tens to hundreds; the
#: parsed JSON costs a few hundred bytes a point, so the file's 16 MB cap alone would allow a
#: million points and hundreds of MB (issue 24).
MAX_MARKUP_POINTS = 100_000
#: Slicer's older numeric coordinate systems (vtkMRMLStorageNode: 0 is RAS, 1 is LPS).
_NUMBERED_SPACES = {"0": "RAS", "1": "LPS"}


@dataclass(frozen=True)
class Markup:
    """One markup of a ``.mrk.json`` file, in LPS millimetres.

    Attributes
    ----------
    type : str
        Slicer's type name (``"Curve"``, ``"ClosedCurve"``, ...).
    name : str
        The markup's name ("" when the file has none).
    points : (k, 3) ndarray
        Placed control points in file order, converted to LPS millimetres.
    space : str
        The ``coordinateSystem`` the file stored them in (``"LPS"`` or ``"RAS"``).
    index : int
        Position of the markup in the file's ``markups`` list.
    units : str
        The ``coordinateUnits`` code the file gave ("mm" when it gave none);
        the positions are mm whatever it says (see the module's description).
    """

    type: str
    name: str
    points: np.ndarray
    space: str
    index: int
    units: str = "mm"


def is_markups_path(path: str | Path) -> bool:
    """Whether a file name ends in ``.mrk.json`` (any case)."""
    return Path(path).name.lower().endswith(".mrk.json")


def markups_stem(path: str | Path) -> str:
    """``"f0"`` for ``f0.mrk.json`` (Path.stem would give ``"f0.mrk"``)."""
    name = Path(path).name
    return name[: -len(".mrk.json")] if is_markups_path(name) else Path(name).stem


def _units(value, path: Path, where: str) -> str:
    """The unit code of ``coordinateUnits``: a string, or a coded entry [code, scheme, meaning] in UCUM."""
    if value is None:
        return "mm"
    if isinstance(value, list):
        if not value or not isinstance(value[0], str):
            raise InputError(f"{where}: coordinateUnits {value!r:.60} is not a unit code", path)
        if len(value) > 1 and value[1] != "UCUM":
            # As Slicer's reader: only UCUM codes are understood.
            raise InputError(f"{where}: coordinateUnits {value!r:.60} is not in UCUM, the only coding scheme "
                             "Slicer reads", path)
        return value[0]
    if not isinstance(value, str):
        raise InputError(f"{where}: coordinateUnits {value!r:.60} is not a unit code", path)
    return value


def _space(value, path: Path, where: str) -> str:
    if value in SPACES:
        return value
    numbered = _NUMBERED_SPACES.get(str(value)) if isinstance(value, (str, int)) and not isinstance(value, bool) \
        else None
    if numbered is None:
        raise InputError(f"{where}: coordinateSystem {value!r:.40} is neither LPS nor RAS (nor Slicer's older "
                         "0 for RAS, 1 for LPS)", path)
    return numbered


def units_notice_text(markup: Markup, path) -> str | None:
    """What to tell a user whose markup says other units than mm (None when it says mm)."""
    if markup.units in ("mm", ""):
        return None
    return (f"{Path(path).name}: coordinateUnits {markup.units!r} taken as mm, as 3D Slicer does (it writes "
            "the display unit there and keeps the positions in mm)")


def _count_objects(path: Path):
    """A check of the raw file: at most :data:`MAX_MARKUP_POINTS` JSON objects, counted before parsing."""
    def check(raw: bytes) -> None:
        # Every control point is an object, so "{" bounds their number from above (a brace inside a
        # name counts too, which only matters near the cap).
        n = raw.count(b"{")
        if n > MAX_MARKUP_POINTS:
            raise InputError(f"the markups file holds {n:,} JSON objects, more than the {MAX_MARKUP_POINTS:,} "
                             "control points musclegui reads from one file (a guide or an outline needs "
                             "hundreds at most); not read", path)
    return check


def _points(markup: dict, path: Path, where: str) -> np.ndarray:
    points = markup.get("controlPoints", [])
    if not isinstance(points, list):
        raise InputError(f"{where}: controlPoints is not a list", path)
    placed = []
    for k, cp in enumerate(points):
        if not isinstance(cp, dict):
            raise InputError(f"{where}: control point {k + 1} is not an object", path)
        status = cp.get("positionStatus", "defined")
        if status in _UNPLACED:
            continue
        if status != "defined":
            raise InputError(f"{where}: control point {k + 1} has an unknown positionStatus {status!r}", path)
        pos = cp.get("position")
        if not isinstance(pos, list) or len(pos) != 3 or not all(finite_number(v) for v in pos):
            raise InputError(f"{where}: control point {k + 1} ({cp.get('label', '')!s}) has no valid "
                             f"position (expected three finite numbers, got {pos!r})", path)
        placed.append(pos)
    return np.asarray(placed, dtype=float).reshape(-1, 3)


def read_markups(path: str | Path) -> list[Markup]:
    """Every markup of a ``.mrk.json`` file, points in LPS millimetres.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    list of Markup
        In file order; control points that are not placed (``positionStatus``
        undefined, missing or preview) are left out.

    Raises
    ------
    InputError
        Naming the file: unreadable, not JSON, more than
        :data:`MAX_MARKUP_POINTS` control points, no ``markups`` list, an
        unknown coordinate system or unit, or a control point without three
        finite coordinates.
    """
    path = Path(path)
    try:
        doc = read_json(path, "the markups file", before_parsing=_count_objects(path))
    except FileNotFoundError:
        raise InputError("markups file not found", path) from None
    if not isinstance(doc, dict) or not isinstance(doc.get("markups"), list):
        raise InputError("not a Slicer markups file: it has no \"markups\" list", path)
    out = []
    for i, markup in enumerate(doc["markups"]):
        where = f"markup {i + 1}"
        if not isinstance(markup, dict):
            raise InputError(f"{where} is not an object", path)
        name = str(markup.get("name", ""))
        if name:
            where += f" ({name})"
        space = _space(markup.get("coordinateSystem", LPS), path, where)
        units = _units(markup.get("coordinateUnits"), path, where)
        points = points_to_lps(_points(markup, path, where), space)
        out.append(Markup(type=str(markup.get("type", "")), name=name, points=points, space=space, index=i,
                          units=units))
    return out


def read_markup_polyline(path: str | Path, ring: bool = False) -> tuple[np.ndarray, str]:
    """The one guide (``Curve``) or outline (``ClosedCurve``) of a case file.

    Parameters
    ----------
    path : str or Path
        ``f#.mrk.json`` (guide) or ``ao#``/``bo#.mrk.json`` (outline).
    ring : bool
        Read an outline.

    Returns
    -------
    points : (k, 3) ndarray
        LPS millimetres, in control-point order.
    space : str
        The coordinate system the file stored (``"LPS"`` or ``"RAS"``).

    Raises
    ------
    InputError
        Naming the file when it holds no markup of the right type, or more
        than one, or too few placed points.
    """
    found = _one_polyline(read_markups(path), ring, path)
    return found.points, found.space


def read_markup_curve(path: str | Path, outline: bool) -> tuple[Markup, bool]:
    """The one guide (``outline`` False) or outline of a case file, as its :class:`Markup`, and whether it is a line.

    An outline file may hold one open ``Curve`` instead of a ring: a line
    attachment (the second value True). Errors as :func:`read_markup_polyline`.
    """
    markups = read_markups(path)
    line = False
    if outline:
        types = {m.type for m in markups}
        line = bool(types & set(OPEN_TYPES)) and not types & set(RING_TYPES)
    return _one_polyline(markups, outline and not line, path), line


def read_markup_outline(path: str | Path) -> tuple[np.ndarray, str, bool]:
    """An outline file's one ring (``ClosedCurve``), or its one open ``Curve``: a line attachment.

    The file is read once; its errors are :func:`read_markup_polyline`'s.

    Returns
    -------
    points : (k, 3) ndarray
    space : str
    line : bool
        The file holds an open curve and no closed one.
    """
    found, line = read_markup_curve(path, outline=True)
    return found.points, found.space, line


def _one_polyline(markups: list, ring: bool, path) -> Markup:
    """The one markup of the wanted kind among ``markups`` (see :func:`read_markup_polyline`)."""
    path = Path(path)
    wanted = RING_TYPES if ring else OPEN_TYPES
    what = "outline (ClosedCurve)" if ring else "guide (Curve)"
    found = [m for m in markups if m.type in wanted]
    if not found:
        types = ", ".join(sorted({m.type or "no type" for m in markups})) or "no markups"
        raise InputError(f"holds no {what} markup (found: {types})", path)
    if len(found) > 1:
        names = ", ".join(m.name or f"markup {m.index + 1}" for m in found)
        raise InputError(f"holds {len(found)} {what} markups ({names}); a case file holds one "
                         f"(import the file in the GUI to take them all)", path)
    points = found[0].points
    need = 3 if ring else 2
    if len(points) < need:
        raise InputError(f"the {what} markup has {len(points)} placed control points; it needs at least {need}",
                         path)
    return found[0]


def _control_points(points: np.ndarray, name: str) -> list[dict]:
    return [{"id": str(k + 1), "label": f"{name}-{k + 1}", "description": "", "associatedNodeID": "",
             "position": [float(v) for v in p], "orientation": [-1.0, -0.0, -0.0, -0.0, -1.0, -0.0, 0.0, 0.0, 1.0],
             "selected": True, "locked": False, "visibility": True, "positionStatus": "defined"}
            for k, p in enumerate(points)]


def markup_dict(points, type: str, name: str, space: str = LPS) -> dict:
    """One markup as Slicer 5 writes it, ``points`` stored as given and labelled ``space``."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    return {
        "type": type, "coordinateSystem": space, "coordinateUnits": "mm", "locked": False,
        "fixedNumberOfControlPoints": False, "labelFormat": "%N-%d", "lastUsedControlPointNumber": len(points),
        "controlPoints": _control_points(points, name), "measurements": [],
        "display": {"visibility": True, "opacity": 1.0, "color": [0.4, 1.0, 1.0],
                    "selectedColor": [1.0, 0.5, 0.5], "propertiesLabelVisibility": True,
                    "pointLabelsVisibility": False, "textScale": 3.0, "glyphType": "Sphere3D",
                    "glyphScale": 1.0, "glyphSize": 5.0, "useGlyphScale": True, "sliceProjection": False,
                    "lineThickness": 0.2, "snapMode": "toVisibleSurface"},
        "name": name,
    }


def markups_text(markups: list[dict]) -> str:
    """The text of a ``.mrk.json`` file holding these markup dicts (see :func:`markup_dict`)."""
    return json.dumps({"@schema": SCHEMA, "markups": markups}, indent=4) + "\n"


def write_markups(path: str | Path, markups: list[dict], batch=None) -> Path:
    """Write markup dicts (see :func:`markup_dict`) as one ``.mrk.json``, atomically.

    Parameters
    ----------
    path : str or Path
    markups : list of dict
    batch : musclegui.core.io.atomic.WriteBatch, optional
        Rename into place with the batch's other files.

    Returns
    -------
    Path
    """
    from .atomic import atomic_write

    path = Path(path)
    with atomic_write(path, batch) as tmp:
        Path(tmp).write_text(markups_text(markups), encoding="utf-8")
    return path
