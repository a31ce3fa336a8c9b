"""``case.json``: what a case folder says about its areas beyond their files.

::

    {
      "areas": {
        "ao0": {"share": 0.8},
        "ao1": {"share": 0.2},
        "bo0": {"line": true, "band_width": 3.0}
      },
      "line_of_action": [[0.0, 10.0, 7.5], [92.0, 10.0, 7.5]]
    }

Keys name an area by its outline's stem (``ao#`` for START area #, ``bo#``
for END area #). ``share`` is the share of its side's fibres the area is to
take (:mod:`musclegui.core.method.shares`), ``line`` says whether the outline is a
line attachment (true) or a ring (false; by default its shape decides,
:mod:`musclegui.core.method.lines`), ``band_width`` the width of a line's band in mm.
``line_of_action`` (optional) is the muscle's line of action, from a point
at its origin to one at its insertion (the tendons' axis), in the frame of
``m0.vtk``: the architecture figures measure pennation against it. Without
it they take the line between the START and END attachment centroids, which
for a muscle whose areas are its aponeuroses runs along the fascicles.

The file is checked before anything of it is used: it must be a regular
file of at most :data:`MAX_BYTES`, valid JSON no deeper than
:data:`MAX_DEPTH`, and every value of the right type and range; each
problem is an :class:`~musclegui.core.errors.InputError` naming the file
and the field.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from ..errors import InputError
from .guarded import read_json

__all__ = ["CASE_FILE", "read_case_file", "read_case_settings", "AREA_KEYS"]

CASE_FILE = "case.json"
#: Largest case.json read (it holds a few numbers per area).
MAX_BYTES = 1 << 20
#: Deepest nesting accepted (the format needs 3).
MAX_DEPTH = 8
#: What an area's entry may hold.
AREA_KEYS = ("share", "line", "band_width")
_AREA_RE = re.compile(r"^([ab])o(0|[1-9][0-9]*)$")


def _number(value, path: Path, where: str, positive: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where} must be a number, got {value!r:.40}", path)
    try:
        value = float(value)
    except OverflowError:
        raise InputError(f"{where} is too large", path) from None
    if not math.isfinite(value) or value < 0 or (positive and value == 0):
        raise InputError(f"{where} must be a finite number {'above' if positive else 'of at least'} 0, "
                         f"got {value!r}", path)
    return value


def read_case_settings(folder: str | Path) -> dict[tuple[str, int], dict]:
    """The per-area settings of a case folder's ``case.json`` ({} when it has none); see :func:`read_case_file`."""
    return read_case_file(folder)[0]


def read_case_file(folder: str | Path) -> tuple[dict[tuple[str, int], dict], np.ndarray | None]:
    """A case folder's ``case.json``, read once: the per-area settings ({} when it has none) and the line of action.

    Parameters
    ----------
    folder : str or Path

    Returns
    -------
    areas : dict of (side prefix, area number) to dict
        ``("a", 0)`` for START area 0, ``("b", 1)`` for END area 1; each
        value holds only the keys given, checked: ``share`` (float >= 0),
        ``line`` (bool), ``band_width`` (float > 0).
    line_of_action : (2, 3) ndarray or None
        The ``line_of_action`` (in ``m0.vtk``'s frame), None when the file gives none.

    Raises
    ------
    InputError
        Naming ``case.json`` and the field at fault: not a regular file, too
        large, not JSON, nested too deeply, an unknown area or key, a value
        of the wrong type or range, a line that is not two distinct finite points.
    """
    path = Path(folder) / CASE_FILE
    try:
        doc = read_json(path, "the case settings", max_bytes=MAX_BYTES, max_depth=MAX_DEPTH)
    except FileNotFoundError:
        return {}, None
    if not isinstance(doc, dict):
        raise InputError("the case settings must be a JSON object with an \"areas\" object", path)
    unknown = sorted(set(doc) - {"areas", "line_of_action"})
    if unknown:
        raise InputError(f"unknown key(s) {', '.join(map(repr, unknown))}; case.json holds \"areas\" and "
                         "\"line_of_action\"", path)
    line = _line(doc["line_of_action"], path) if "line_of_action" in doc else None
    areas = doc.get("areas", {})
    if not isinstance(areas, dict):
        raise InputError(f"\"areas\" must be an object of outline names (ao0, bo1, ...), got {type(areas).__name__}",
                         path)
    out: dict[tuple[str, int], dict] = {}
    for name, entry in areas.items():
        m = _AREA_RE.match(str(name))
        if m is None:
            raise InputError(f"areas: {name!r:.40} is not an outline name (ao# for a START area, bo# for an END area)",
                             path)
        where = f"areas.{name}"
        if not isinstance(entry, dict):
            raise InputError(f"{where} must be an object, got {type(entry).__name__}", path)
        bad = sorted(set(entry) - set(AREA_KEYS))
        if bad:
            raise InputError(f"{where}: unknown key(s) {', '.join(map(repr, bad))}; an area may set "
                             f"{', '.join(AREA_KEYS)}", path)
        settings = {}
        if "share" in entry:
            settings["share"] = _number(entry["share"], path, f"{where}.share", positive=False)
        if "line" in entry:
            if not isinstance(entry["line"], bool):
                raise InputError(f"{where}.line must be true or false, got {entry['line']!r:.40}", path)
            settings["line"] = entry["line"]
        if "band_width" in entry:
            settings["band_width"] = _number(entry["band_width"], path, f"{where}.band_width", positive=True)
        out[(m.group(1), int(m.group(2)))] = settings
    return out, line


def _line(value, path: Path) -> np.ndarray:
    where = "line_of_action"
    if not isinstance(value, list) or len(value) != 2 or not all(isinstance(p, list) and len(p) == 3 for p in value):
        raise InputError(f"{where} must be two points [[x, y, z], [x, y, z]] (origin, insertion), got {value!r:.60}",
                         path)
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for p in value for v in p):
        raise InputError(f"{where} must hold numbers only, got {value!r:.60}", path)
    line = np.array(value, dtype=float)
    if not np.isfinite(line).all():
        raise InputError(f"{where} must hold finite numbers, got {value!r:.60}", path)
    if not np.linalg.norm(line[1] - line[0]) > 0:
        raise InputError(f"{where}: its two points are the same, so it has no direction", path)
    return line
