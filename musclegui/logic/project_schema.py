"""What a ``project.json`` may hold, checked field by field before any of it is used (issue 24, part 2).

:func:`checked_project` takes the parsed file (``core.guarded.read_json`` has capped its size and
depth) and gives back the parts that are right, and one line for each part that is not, naming
the field: ``bones[1].colour: must be three numbers from 0 to 1, got 5``. A damaged part is
dropped alone (an item keeps its file's name and the default style; unknown parameters fall back to
the thesis's defaults), so a hand-edited file still opens with everything else it says. A file
that is not a musclegui project at all is refused.
"""

from __future__ import annotations


from musclegui.core.errors import InputError
from musclegui.core.io.guarded import finite_number
from musclegui.core.parameters import ParameterError, Parameters

__all__ = ["checked_project", "MAX_ITEMS", "MAX_POINTS", "MAX_TEXT"]

#: The ``format`` tag of every musclegui ``project.json``.
FORMAT = "musclegui-project"
#: More items (bones, guides, areas) than any case has; beyond it the list is cut, with a note.
MAX_ITEMS = 10_000
#: More per-point entries than any guide or outline has.
MAX_POINTS = 1_000_000
#: Longest name or label kept.
MAX_TEXT = 500
_SIDES = ("start", "end")


def _style(entry, where: str, problems: list[str]) -> dict | None:
    """The valid part of an item's name and style (None when the entry is not an object)."""
    if entry is None:
        return None
    if not isinstance(entry, dict):
        problems.append(f"{where}: must be an object, got {type(entry).__name__}")
        return None
    out = {}
    name = entry.get("name")
    if name is not None:
        if isinstance(name, str) and name.strip():
            out["name"] = name[:MAX_TEXT]
        else:
            problems.append(f"{where}.name: must be a non-empty text, got {name!r:.40}")
    colour = entry.get("colour")
    if colour is not None:
        if isinstance(colour, list) and len(colour) == 3 and all(finite_number(c) and 0 <= c <= 1 for c in colour):
            out["colour"] = [float(c) for c in colour]
        else:
            problems.append(f"{where}.colour: must be three numbers from 0 to 1, got {colour!r:.40}")
    opacity = entry.get("opacity")
    if opacity is not None:
        if finite_number(opacity) and 0 <= opacity <= 1:
            out["opacity"] = float(opacity)
        else:
            problems.append(f"{where}.opacity: must be a number from 0 to 1, got {opacity!r:.40}")
    visible = entry.get("visible")
    if visible is not None:
        if isinstance(visible, bool):
            out["visible"] = visible
        else:
            problems.append(f"{where}.visible: must be true or false, got {visible!r:.40}")
    return out


def _points(entry: dict, where: str, problems: list[str], out: dict) -> None:
    labels = entry.get("point_labels")
    if labels is not None:
        if isinstance(labels, list) and len(labels) <= MAX_POINTS and all(isinstance(v, str) for v in labels):
            out["point_labels"] = [v[:MAX_TEXT] for v in labels]
        else:
            problems.append(f"{where}.point_labels: must be a list of texts, got {str(labels)[:40]!r}")
    for key in ("point_locked", "point_hidden"):
        value = entry.get(key)
        if value is None:
            continue
        if isinstance(value, list) and len(value) <= MAX_POINTS and all(
                isinstance(i, int) and not isinstance(i, bool) and 0 <= i < MAX_POINTS for i in value):
            out[key] = list(value)
        else:
            problems.append(f"{where}.{key}: must be a list of point numbers (0, 1, ...), got {str(value)[:40]!r}")


def _items(data: dict, key: str, problems: list[str]) -> list:
    value = data.get(key)
    if value is None:
        return []
    if not isinstance(value, list):
        problems.append(f"{key}: must be a list, got {type(value).__name__}")
        return []
    if len(value) > MAX_ITEMS:
        problems.append(f"{key}: {len(value):,} entries; the first {MAX_ITEMS:,} are used")
        value = value[:MAX_ITEMS]
    return value


def _parameters(value, problems: list[str]) -> dict:
    if value is None:
        return {}
    if not isinstance(value, dict):
        problems.append(f"parameters: must be an object, got {type(value).__name__}")
        return {}
    good = dict(value)
    # One bad field drops that field only: its default is used, the others are kept.
    for _ in range(len(good) + 1):
        try:
            Parameters.from_dict(good)
            return good
        except ParameterError as exc:
            name = getattr(exc, "parameter", None)
            if name not in good:
                break
            problems.append(f"parameters.{name}: {exc.message} (its default is used)")
            good.pop(name)
        except (TypeError, ValueError) as exc:
            problems.append(f"parameters: {exc} (the defaults are used)")
            return {}
    problems.append("parameters: cannot be read (the defaults are used)")
    return {}


def checked_project(data, path) -> tuple[dict, list[str]]:
    """The valid parts of a parsed ``project.json``, and one line per part that was dropped.

    Parameters
    ----------
    data : object
        What ``read_json`` gave.
    path : Path
        The file, for the refusal's message.

    Returns
    -------
    data : dict
        ``format``, ``version``, ``parameters``, ``muscle``, ``bones``, ``guides``, ``areas`` (each entry
        a dict or None, lists aligned with the file's), ``saved``, ``autosave`` and ``result`` (objects,
        or absent), each holding only fields of the right type and range. Other keys are left out.
    problems : list of str
        ``"field: what is wrong"``, for the log.

    Raises
    ------
    InputError
        When the file is not a musclegui project (no ``"format": "musclegui-project"``).
    """
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise InputError("not a musclegui project file", path)
    problems: list[str] = []
    out: dict = {"format": FORMAT}
    version = data.get("version")
    if version is not None and not (isinstance(version, int) and not isinstance(version, bool)):
        problems.append(f"version: must be a whole number, got {version!r:.40}")
    elif version is not None:
        out["version"] = version
    out["parameters"] = _parameters(data.get("parameters"), problems)
    out["muscle"] = _style(data.get("muscle"), "muscle", problems)
    out["bones"] = [_style(e, f"bones[{k}]", problems) for k, e in enumerate(_items(data, "bones", problems))]
    guides = []
    for k, e in enumerate(_items(data, "guides", problems)):
        entry = _style(e, f"guides[{k}]", problems)
        if entry is not None:
            _points(e, f"guides[{k}]", problems, entry)
        guides.append(entry)
    out["guides"] = guides
    areas = []
    for k, e in enumerate(_items(data, "areas", problems)):
        entry = _style(e, f"areas[{k}]", problems)
        if entry is not None:
            side = e.get("side")
            if side in _SIDES:
                entry["side"] = side
            else:
                problems.append(f"areas[{k}].side: must be \"start\" or \"end\", got {side!r:.40} (the entry is "
                                "not used)")
                entry = None
        if entry is not None:
            _points(e, f"areas[{k}]", problems, entry)
        areas.append(entry)
    out["areas"] = areas
    saved = data.get("saved")
    if isinstance(saved, str):
        out["saved"] = saved[:MAX_TEXT]
    autosave = data.get("autosave")
    if autosave is not None:
        # An autosave's own record (its source folder, time, title): objects of plain values only.
        if isinstance(autosave, dict) and all(isinstance(k, str) and (v is None or isinstance(v, (str, int, float, bool)))
                                              for k, v in autosave.items()):
            out["autosave"] = dict(autosave)
        else:
            problems.append("autosave: must be an object of plain values")
    result = data.get("result")
    if result is not None:
        if isinstance(result, dict):
            out["result"] = result       # its files and figures are checked where they are read
        else:
            problems.append(f"result: must be an object, got {type(result).__name__} (no saved result)")
    return out, problems
