"""Projects: a case folder plus ``project.json`` (parameters, names, colours) and the last result (no Qt).

A project folder is a plain case folder (so ``musclegui-decompose`` runs on
it) with one extra file and a ``results/`` folder (the fibres as
``fibres.vtp`` with their cell data, the run's ``report.json``, and the
intermediate products the viewer draws, top grid, slice normals, thickness,
splits and attachment points, in ``intermediates.npz``).
Opening a folder without ``project.json`` (e.g. one the thesis's program
used) simply gives default names and colours.
"""

from __future__ import annotations

import dataclasses
import json
import zipfile
import time
from pathlib import Path

import numpy as np

from musclegui.core.angles import to_radians
from musclegui.core.parameters import Parameters

from .project_schema import FORMAT
from .scene import Scene

PROJECT_FILE = "project.json"
RESULTS_DIR = "results"
FIBRES_FILE = "fibres.vtp"
REPORT_FILE = "report.json"
INTERMEDIATES_FILE = "intermediates.npz"
VERSION = 1


def write_text_atomic(path: Path, text: str) -> Path:
    """Write text through :func:`musclegui.core.io.atomic.atomic_write` (the package's one atomic writer)."""
    from musclegui.core.io.atomic import atomic_write

    with atomic_write(path) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")
    return Path(path)


def _points_entry(item) -> dict:
    """Per-point labels and flags, only when some differ from the defaults (keeps the file short)."""
    entry = {}
    if any(item.point_labels):
        entry["point_labels"] = list(item.point_labels)
    if item.point_locked.any():
        entry["point_locked"] = [int(i) for i in np.flatnonzero(item.point_locked)]
    if not item.point_visible.all():
        entry["point_hidden"] = [int(i) for i in np.flatnonzero(~item.point_visible)]
    return entry


def project_dict(scene: Scene, params: Parameters, extra: dict | None = None) -> dict:
    """What ``project.json`` holds: parameters and each item's name and style, in case-file order."""
    muscle = scene.muscle
    areas = []
    for o in scene.outlines:
        if not (o.closed and len(o.points) >= 3) and o.area is None:
            continue  # not written to the case folder either (see Scene.to_case)
        entry = o.style()
        entry.update({"side": o.side.value, "bone": o.bone.name if o.bone is not None else None})
        entry.update(_points_entry(o))
        areas.append(entry)
    data = {
        "format": FORMAT,
        "version": VERSION,
        "saved": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "parameters": params.to_dict(),
        "muscle": muscle.style() if muscle is not None else None,
        "bones": [b.style() for b in scene.bones],
        "guides": [dict(g.style(), **_points_entry(g)) for g in scene.guides if len(g.points)],
        "areas": areas,
    }
    if extra:
        data.update(extra)
    return data


@dataclasses.dataclass(frozen=True)
class ProjectSnapshot:
    """Everything a save writes, copied on the GUI thread so that a worker can write it.

    Attributes
    ----------
    case : MuscleCase
        Copies of the scene's meshes and points (:meth:`Scene.to_case`).
    data : dict
        The content of ``project.json``.
    result : Decomposition or None
        The last result (never changed once made, so shared, not copied).
    """

    case: object
    data: dict
    result: object = None


def snapshot(scene: Scene, params: Parameters, extra: dict | None = None) -> ProjectSnapshot:
    """Take what a save needs from the scene (call on the thread that owns the scene)."""
    from musclegui.core.analysis.reports import _jsonable  # numpy numbers in a notice's fibres, as report.json does

    data = project_dict(scene, params, extra)
    res = scene.result
    dec = res.decomposition if res is not None else None
    if dec is not None:
        data["result"] = {"fibres": f"{RESULTS_DIR}/{FIBRES_FILE}", "report": f"{RESULTS_DIR}/{REPORT_FILE}",
                          "intermediates": f"{RESULTS_DIR}/{INTERMEDIATES_FILE}",
                          "stale": bool(res.stale), "n_fibres": int(dec.n_fibres),
                          # The run's own notices (report.json mixes in the case's): the Warnings list
                          # and the view's trust marks come back with the fibres.
                          "notices": [_jsonable(n.to_dict()) for n in dec.notices]}
        if dec.quality is not None:
            # The trust figures too: the Quality list shows what it showed after the run.
            data["result"]["quality"] = dec.quality.to_dict()
    return ProjectSnapshot(_own_copies(scene.to_case()), data, dec)


def _own_copies(case):
    """The case with meshes of its own: ``to_case`` shares its copies with a running decomposition,
    and VTK objects must not be used from two threads at once (the writer and the run's locators)."""
    areas = [dataclasses.replace(a, bone=a.bone.copy() if a.bone is not None else None,
                                 area=a.area.copy() if a.area is not None else None) for a in case.areas]
    return dataclasses.replace(case, muscle=case.muscle.copy(), areas=areas)


def write_snapshot(snap: ProjectSnapshot, folder: str | Path) -> list[Path]:
    """Write a snapshot as a project folder (safe on a worker thread); returns the files written."""
    from musclegui.core.analysis.reports import report_dict
    from musclegui.core.io.mesh_files import write_fibres
    from musclegui.core.io.case_folder import save_case

    folder = Path(folder)
    # .mrk.json beside the .vtk guides and outlines, so a 3D Slicer user can round-trip them (issue 11)
    written = list(save_case(snap.case, folder, overwrite=True, markups_too=True))
    results = folder / RESULTS_DIR
    if snap.result is not None:
        written.append(write_fibres(snap.result, results / FIBRES_FILE))
        # report_dict + our atomic writer (not write_report_json) so the report gets the same mode
        # as the other files (io's writer leaves mkstemp's 0600).
        written.append(write_text_atomic(results / REPORT_FILE,
                                         json.dumps(report_dict(snap.result, snap.case), indent=2) + "\n"))
        written.append(write_intermediates(snap.result, results / INTERMEDIATES_FILE))
    else:
        for name in (FIBRES_FILE, REPORT_FILE, INTERMEDIATES_FILE):
            # A result saved earlier no longer belongs to this project.
            (results / name).unlink(missing_ok=True)
    written.append(write_text_atomic(folder / PROJECT_FILE, json.dumps(snap.data, indent=2)))
    return written


def save_project(scene: Scene, params: Parameters, folder: str | Path, extra: dict | None = None) -> list[Path]:
    """Write the scene as a case folder plus ``project.json`` and the result; returns the files written."""
    return write_snapshot(snapshot(scene, params, extra), folder)


def inside_project(folder: str | Path, name, what: str) -> Path:
    """The file a project names, checked to lie inside the project's folder and to be a regular file.

    Raises
    ------
    musclegui.core.errors.InputError
        For a name that is not a relative path inside the folder (``../x``,
        ``/proc/self/environ``, a link out of it) or not a regular file (a FIFO
        would block the open).
    """
    from musclegui.core.errors import InputError
    from musclegui.core.io.guarded import regular_file

    root = Path(folder).resolve()
    if not isinstance(name, str) or not name or Path(name).is_absolute():
        raise InputError(f"{what}: {name!r:.80} is not a file name inside the project's folder", Path(folder))
    path = (root / name).resolve()
    if root not in path.parents:
        raise InputError(f"{what}: {name!r:.80} leads out of the project's folder; it is not opened", Path(folder))
    try:
        regular_file(path, what)
    except FileNotFoundError:
        raise InputError(f"{what}: {name!r:.80} is missing from the project's folder", Path(folder)) from None
    except InputError:
        raise InputError(f"{what}: {name!r:.80} is not a regular file; it is not opened", Path(folder)) from None
    return path


def load_result(folder: str | Path, data: dict, params: Parameters, space: str | None = None):
    """The result saved with a project, as a Decomposition, or None when none was saved.

    The fibres and their per-fibre values come from ``fibres.vtp``; the
    intermediate products (top grid, slice normals, thickness, splits,
    attachment points) from ``intermediates.npz`` and the run's notices from
    ``project.json``, so the view and the Splits and Warnings lists look as
    after the run. A project saved before these were kept loads without them.

    Raises
    ------
    musclegui.core.errors.InputError
        If the project names a result file that cannot be read.
    """
    from musclegui.core.errors import InputError, Notice
    from musclegui.core.model import Decomposition

    entry = data.get("result")
    if not isinstance(entry, dict) or not entry.get("fibres"):
        return None, False
    path = inside_project(folder, entry["fibres"], "the saved fibres")
    from musclegui.core.io.mesh_files import read_polydata
    from musclegui.core.mesh.polyline import polylines_of

    poly = read_polydata(path, "saved fibres file")  # the guarded reader: VTK in its child, cells checked
    need = ("layer", "depth", "group", "column", "start_area", "end_area", "start_angle", "end_angle")
    missing = [k for k in need if k not in poly.cell_data]
    if missing or poly.n_cells == 0:
        raise InputError("the saved fibres lack " + (", ".join(missing) if missing else "lines"), path)
    fibres = polylines_of(poly)
    cd = {k: np.asarray(poly.cell_data[k]) for k in need}
    inter = read_intermediates(inside_project(folder, entry["intermediates"], "the saved intermediate products")) \
        if entry.get("intermediates") else {}
    notices = [Notice.from_dict(n) for n in entry.get("notices", []) if isinstance(n, dict)]
    quality = None
    if isinstance(entry.get("quality"), dict):
        from musclegui.core.checks.quality import Quality

        try:
            quality = Quality.from_dict(entry["quality"])
        except ValueError:
            quality = None  # a hand-edited figure: the fibres are still good, the figures come with a new run
    start_angle, end_angle = to_radians(cd["start_angle"]), to_radians(cd["end_angle"])
    known = dict(
        fibres=fibres, layer=cd["layer"].astype(int), depth=cd["depth"].astype(float),
        group=cd["group"].astype(int), column=cd["column"].astype(int),
        start_area=cd["start_area"].astype(int), end_area=cd["end_area"].astype(int),
        start_angle=start_angle, end_angle=end_angle,
        start_exceeds=start_angle > params.pennation_threshold, end_exceeds=end_angle > params.pennation_threshold,
        top_grid=np.empty((0, 0, 3)), slice_normals=np.empty((0, 3)), thickness=np.empty((0, 0)),
        splits=[], attachment_points=[], area_meshes=[], shortening_rounds=0, normals_flipped=False,
        timings={}, notices=notices, params=params, space=space, quality=quality)
    known.update(inter)
    kwargs = {}
    for f in dataclasses.fields(Decomposition):
        if f.name in known:
            kwargs[f.name] = known[f.name]
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            kwargs[f.name] = None  # a field added after this reader was written: not saved
    return Decomposition(**kwargs), bool(entry.get("stale", False))


#: Columns of the splits table in ``intermediates.npz``: the Split fields, edges as x, y, z.
_SPLIT_COLUMNS = ("slice", "gap", "t0", "t1", "t_a", "t_b")


def write_intermediates(dec, path: Path) -> Path:
    """Write the intermediate products the viewer draws as one ``.npz`` (plain arrays, no pickles)."""
    from musclegui.core.io.atomic import atomic_write

    splits = np.array([[getattr(s, c) for c in _SPLIT_COLUMNS] + list(np.asarray(s.edge_a, float))
                       + list(np.asarray(s.edge_b, float)) for s in dec.splits], float).reshape(-1, 12)
    pts = [np.asarray(p, float).reshape(-1, 3) for p in dec.attachment_points]
    with atomic_write(path) as tmp:
        # A file object: given a name, np.savez would append ".npz" to the temporary one.
        with open(tmp, "wb") as fh:
            np.savez(fh, top_grid=np.asarray(dec.top_grid, float), slice_normals=np.asarray(dec.slice_normals, float),
                     thickness=np.asarray(dec.thickness, float), splits=splits,
                     attachment_points=np.concatenate(pts) if pts else np.empty((0, 3)),
                     attachment_counts=np.array([len(p) for p in pts], int),
                     shortening_rounds=np.array(int(dec.shortening_rounds)),
                     normals_flipped=np.array(bool(dec.normals_flipped)))
    return Path(path)


def read_intermediates(path: Path) -> dict:
    """The Decomposition fields :func:`write_intermediates` saved, checked for shape.

    Raises
    ------
    musclegui.core.errors.InputError
        If the file is missing, damaged or its arrays do not fit together.
    """
    from musclegui.core.errors import InputError
    from musclegui.core.model import Split

    from musclegui.core.io.guarded import open_npz

    try:
        with open_npz(path, "the saved intermediate products") as z:
            a = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise InputError("the saved intermediate products are missing", path) from None
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise InputError(f"cannot read the saved intermediate products ({exc})", path) from None
    need = ("top_grid", "slice_normals", "thickness", "splits", "attachment_points", "attachment_counts")
    missing = [k for k in need if k not in a]
    if missing:
        raise InputError("the saved intermediate products lack " + ", ".join(missing), path)
    grid, normals, thick, splits = a["top_grid"], a["slice_normals"], a["thickness"], a["splits"]
    counts = a["attachment_counts"].astype(int)
    fits = (grid.ndim == 3 and grid.shape[-1] == 3 and normals.shape == (grid.shape[1], 3)
            and thick.shape == grid.shape[:2] and splits.ndim == 2 and splits.shape[1] == 12
            and counts.sum() == len(a["attachment_points"]) and (counts >= 0).all())
    if not fits:
        raise InputError(f"the saved intermediate products do not fit together (top grid {grid.shape}, "
                         f"normals {normals.shape}, thickness {thick.shape}, splits {splits.shape})", path)
    out = dict(top_grid=grid, slice_normals=normals, thickness=thick,
               splits=[Split(int(r[0]), int(r[1]), *map(float, r[2:6]), edge_a=r[6:9].copy(), edge_b=r[9:12].copy())
                       for r in splits],
               attachment_points=np.split(a["attachment_points"], np.cumsum(counts)[:-1]) if len(counts) else [])
    if "shortening_rounds" in a:
        out["shortening_rounds"] = int(a["shortening_rounds"])
    if "normals_flipped" in a:
        out["normals_flipped"] = bool(a["normals_flipped"])
    return out


def read_project(folder: str | Path) -> tuple[dict | None, list[str]]:
    """The checked ``project.json`` of a folder (None when there is none), and what of it was dropped.

    The file is read through the guard (regular file, size and depth caps) and checked field by
    field (:func:`~musclegui.logic.project_schema.checked_project`): a damaged part is dropped alone
    and named in the second value, as ``"project.json: bones[1].colour: ..."``.

    Raises
    ------
    musclegui.core.errors.InputError
        If the file exists but is not a musclegui project, or cannot be read at all.
    """
    from musclegui.core.io.guarded import read_json

    from .project_schema import checked_project

    path = Path(folder) / PROJECT_FILE
    try:
        data = read_json(path, "the project file")
    except FileNotFoundError:
        return None, []
    data, problems = checked_project(data, path)
    return data, [f"{PROJECT_FILE}: {p}" for p in problems]


def read_project_file(folder: str | Path) -> dict | None:
    """The checked ``project.json`` of a folder, or None when there is none (see :func:`read_project`)."""
    return read_project(folder)[0]


def apply_project(scene: Scene, data: dict) -> Parameters:
    """Apply names and styles of a checked ``project.json`` (:func:`read_project`) to a freshly loaded scene.

    Returns its parameters.
    """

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
        _apply_points(scene, item, entry)
    # Areas are listed START first then END in the case files; match them by side and order.
    by_side: dict[str, list] = {}
    for entry in data.get("areas") or []:
        if isinstance(entry, dict):    # read_project dropped a damaged one to None
            by_side.setdefault(entry.get("side"), []).append(entry)
    counters: dict[str, int] = {}
    for item in scene.outlines:
        side = item.side.value
        k = counters.get(side, 0)
        counters[side] = k + 1
        entries = by_side.get(side, [])
        if k < len(entries):
            style(item, entries[k])
            _apply_points(scene, item, entries[k])
    try:
        return Parameters.from_dict(data.get("parameters") or {})
    except (TypeError, ValueError):
        return Parameters()




def _apply_points(scene: Scene, item, entry) -> None:
    if not isinstance(entry, dict):
        return
    n = len(item.points)
    labels = entry.get("point_labels")
    labels = [str(v) for v in labels][:n] + [""] * max(0, n - len(labels)) if isinstance(labels, list) else None
    locked = np.zeros(n, bool)
    visible = np.ones(n, bool)
    for key, arr, value in (("point_locked", locked, True), ("point_hidden", visible, False)):
        idx = [i for i in entry.get(key) or [] if isinstance(i, int) and 0 <= i < n]
        arr[idx] = value
    scene.set_point_attributes(item, labels=labels, locked=locked, visible=visible)
