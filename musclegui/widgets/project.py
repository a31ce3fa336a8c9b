"""Projects: a case folder plus ``project.json`` (parameters, names, colours), and autosave (no Qt).

A project folder is a plain case folder (so ``musclegui-decompose`` runs on
it) with one extra file. Opening a folder without ``project.json`` (e.g. one
the thesis's program used) simply gives default names and colours.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

from musclegui.core.parameters import Parameters

from .scene import Scene

PROJECT_FILE = "project.json"
FORMAT = "musclegui-project"
VERSION = 1


def write_text_atomic(path: Path, text: str) -> Path:
    """Write text to a temporary file beside ``path``, then rename it over ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}-", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def project_dict(scene: Scene, params: Parameters, extra: dict | None = None) -> dict:
    """What ``project.json`` holds: parameters and each item's name and style, in case-file order."""
    muscle = scene.muscle
    areas = []
    for o in scene.outlines:
        entry = o.style()
        entry.update({"side": o.side.value, "bone": o.bone.name if o.bone is not None else None})
        areas.append(entry)
    data = {
        "format": FORMAT,
        "version": VERSION,
        "saved": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "parameters": params.to_dict(),
        "muscle": muscle.style() if muscle is not None else None,
        "bones": [b.style() for b in scene.bones],
        "guides": [g.style() for g in scene.guides if len(g.points)],
        "areas": areas,
    }
    if extra:
        data.update(extra)
    return data


def save_project(scene: Scene, params: Parameters, folder: str | Path, extra: dict | None = None) -> list[Path]:
    """Write the scene as a case folder plus ``project.json``; returns the files written."""
    from musclegui.core.io import save_case

    folder = Path(folder)
    case = scene.to_case()
    # .mrk.json beside the .vtk guides and outlines, so that a 3D Slicer user can round-trip them (issue 11)
    written = list(save_case(case, folder, overwrite=True, markups_too=True))
    written.append(write_text_atomic(folder / PROJECT_FILE,
                                     json.dumps(project_dict(scene, params, extra), indent=2)))
    return written


def read_project_file(folder: str | Path) -> dict | None:
    """The parsed ``project.json`` of a folder, or None when there is none.

    Raises
    ------
    musclegui.core.errors.InputError
        If the file exists but cannot be understood.
    """
    from musclegui.core.errors import InputError

    path = Path(folder) / PROJECT_FILE
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read the project file ({exc})", path) from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise InputError("not a musclegui project file", path)
    return data


def apply_project(scene: Scene, data: dict) -> Parameters:
    """Apply names and styles of ``project.json`` to a freshly loaded scene; returns its parameters."""

    def style(item, entry):
        if not isinstance(entry, dict):
            return
        if entry.get("name"):
            scene.rename(item, str(entry["name"]))
        scene.set_style(item, colour=entry.get("colour"), opacity=entry.get("opacity"),
                        visible=entry.get("visible"))

    if scene.muscle is not None:
        style(scene.muscle, data.get("muscle"))
    for item, entry in zip(scene.bones, data.get("bones") or []):
        style(item, entry)
    for item, entry in zip(scene.guides, data.get("guides") or []):
        style(item, entry)
    # Areas are listed START first then END in the case files; match them by side and order.
    by_side: dict[str, list] = {}
    for entry in data.get("areas") or []:
        by_side.setdefault(entry.get("side"), []).append(entry)
    counters: dict[str, int] = {}
    for item in scene.outlines:
        side = item.side.value
        k = counters.get(side, 0)
        counters[side] = k + 1
        entries = by_side.get(side, [])
        if k < len(entries):
            style(item, entries[k])
    try:
        return Parameters.from_dict(data.get("parameters") or {})
    except (TypeError, ValueError):
        return Parameters()


# ------------------------------------------------------------------ autosave
def autosave_dir(base: str | Path) -> Path:
    return Path(base) / "autosave"


def write_autosave(base: str | Path, scene: Scene, params: Parameters, source: str | None) -> Path:
    """Save the scene into the autosave folder, with a marker naming this process."""
    folder = autosave_dir(base)
    save_project(scene, params, folder, extra={"autosave": {"pid": os.getpid(), "source": source,
                                                            "time": time.time()}})
    return folder


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def find_crash_autosave(base: str | Path) -> dict | None:
    """The autosave left by a process that is no longer running, or None.

    Returns the ``autosave`` entry of its project file plus ``folder``.
    """
    folder = autosave_dir(base)
    try:
        data = read_project_file(folder)
    except Exception:  # noqa: BLE001 - a broken autosave is just not offered
        return None
    if not data or "autosave" not in data:
        return None
    info = dict(data["autosave"])
    pid = int(info.get("pid", -1))
    if pid == os.getpid() or (pid > 0 and _alive(pid)):
        return None
    info["folder"] = folder
    return info


def discard_autosave(base: str | Path) -> None:
    """Remove the autosave (on a clean exit or once the user declined it)."""
    folder = autosave_dir(base)
    if not folder.is_dir():
        return
    for p in folder.iterdir():
        if p.is_file():
            p.unlink()
    try:
        folder.rmdir()
    except OSError:
        pass
