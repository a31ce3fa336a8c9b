"""The case folder: its layout, loading a case and saving one.

The case folder layout is the thesis's (section 6.4)::

    m0.vtk            the muscle
    f0.vtk, f1.vtk..  guide fibres, in order across the surface
    ab#.vtk, ao#.vtk  bone and outline of START (origin) area #
    bb#.vtk, bo#.vtk  bone and outline of END (insertion) area #
    aa#.vtk, ba#.vtk  cut-out areas, used instead of cutting again

Any of these may also be ``.vtp``, ``.stl``, ``.ply`` or ``.obj``; ``.vtk``
wins when both exist. Guides and outlines may also be 3D Slicer markups,
``f#.mrk.json`` (a Curve) and ``ao#``/``bo#.mrk.json`` (a ClosedCurve), used
when no mesh-format file of that name exists.

Coordinates are LPS inside musclegui (:mod:`musclegui.core.coords`): an
untagged file is LPS, a ``SPACE=RAS`` file or a RAS markup is converted.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pyvista as pv
from vtkmodules.util.numpy_support import vtk_to_numpy

from ..cache import mesh_key
from ..checks.guides import drop_repeats
from ..errors import InputError, Notice
from ..mesh.repair import repair_mesh
from ..model import AttachmentArea, MuscleCase, Side
from . import coords, markups
from .atomic import atomic_write
from .case_settings import AREA_KEYS, CASE_FILE, read_case_file
from .guarded import read_head
from .mesh_files import MESH_EXTENSIONS, load_mesh, load_polyline, polyline_polydata, read_space, write_polydata


_SOURCE_RE = re.compile(rb"SOURCE=([0-9a-f]{16,64})")
#: Part of every cut area's content key: raise it when the cut's result changes for the same input,
#: so that caches written by an older cut are cut again.
CUT_VERSION = 2
_NUMBER = r"(0|[1-9][0-9]*)"
_LAYOUT_RE = re.compile(rf"^(?:m0|f{_NUMBER}|[ab][abo]{_NUMBER})$")
#: Layout names that may be a Slicer markups file instead (guides and outlines).
_MARKUPS_LAYOUT_RE = re.compile(rf"^(?:f{_NUMBER}|[ab]o{_NUMBER})$")
#: Extension of Slicer markups files; ranked after every mesh format.
MARKUPS_EXTENSION = ".mrk.json"



# --------------------------------------------------------------------------- case folders

def _layout_files(folder: Path) -> dict[str, Path]:
    """Stem -> path of the case-layout files in a folder, preferring ``.vtk``."""
    found: dict[str, Path] = {}
    rank = {ext: k for k, ext in enumerate(MESH_EXTENSIONS + (MARKUPS_EXTENSION,))}
    for entry in sorted(folder.iterdir()):
        ext, stem = _layout_key(entry)
        if ext in rank and entry.is_file():
            old = found.get(stem)
            if old is None or rank[ext] < rank[_layout_key(old)[0]]:
                found[stem] = entry
    return found


def _layout_key(path: Path) -> tuple[str | None, str]:
    """(extension, layout stem) of a case-layout file name, or (None, stem)."""
    if markups.is_markups_path(path):
        stem = markups.markups_stem(path)
        return (MARKUPS_EXTENSION if _MARKUPS_LAYOUT_RE.match(stem) else None), stem
    ext = path.suffix.lower()
    return (ext if ext in MESH_EXTENSIONS and _LAYOUT_RE.match(path.stem) else None), path.stem


def is_layout_name(path: str | Path) -> bool:
    """Whether a file name is one of the case layout's.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    bool
        True for ``m0``, ``f#``, ``ab#``, ``ao#``, ``aa#``, ``bb#``, ``bo#``,
        ``ba#`` with a mesh extension (``#`` without leading zeros), and for
        ``f#``, ``ao#``, ``bo#`` with ``.mrk.json``.
    """
    return _layout_key(Path(path))[0] is not None


def cut_source_key(area: AttachmentArea) -> str | None:
    """The content key of what an area's cut patch is made from: its bone, its outline and line settings.

    Written into a cached ``aa#``/``ba#.vtk``'s header (``SOURCE=``) and
    compared on loading, so that a cache cut from another outline or bone is
    never used, whatever the files' dates say (``cp -p``, ``rsync -t``). None
    for an area without both a bone and an outline (its patch is its own).
    """
    if area.bone is None or area.outline is None:
        return None
    import hashlib

    h = hashlib.sha256()
    h.update(f"cut {CUT_VERSION} line {area.line} width {area.band_width}".encode())
    h.update(np.ascontiguousarray(np.asarray(area.bone.points, dtype=np.float64)).tobytes())
    h.update(np.ascontiguousarray(faces_of_any(area.bone), dtype=np.int64).tobytes())
    h.update(np.ascontiguousarray(np.asarray(area.outline, dtype=np.float64)).tobytes())
    return h.hexdigest()[:32]


def faces_of_any(mesh: pv.PolyData) -> np.ndarray:
    """The mesh's polygon connectivity and offsets, as VTK stores them (a key's input, not a triangulation)."""
    polys = mesh.GetPolys()
    if polys is None:
        return np.empty(0, np.int64)
    return np.concatenate([vtk_to_numpy(polys.GetOffsetsArray()), vtk_to_numpy(polys.GetConnectivityArray())])


def read_source_key(path: str | Path) -> str | None:
    """The ``SOURCE=`` key in a legacy ``.vtk`` header (line 2), or None."""
    if Path(path).suffix.lower() != ".vtk":
        return None
    head = read_head(path, 512)
    if head is None:
        return None
    lines = head.split(b"\n")
    found = _SOURCE_RE.search(lines[1]) if len(lines) > 1 else None
    return found.group(1).decode() if found else None


def cut_area_header(area: AttachmentArea) -> str:
    """The legacy header of a cached cut area: what it was cut from, by content (:func:`cut_source_key`)."""
    key = cut_source_key(area)
    return "musclegui cut area" + (f" SOURCE={key}" if key else "")


def _clean_bone(mesh: pv.PolyData, what: str, path: Path, outline=None) -> tuple[pv.PolyData, list[Notice]]:
    # The cut runs along mesh edges, so unmerged STL copies must be merged; every shell but tiny
    # crumbs is kept, and so is any shell the outline lies on. Holes are the cut's business.
    return repair_mesh(mesh, what, path=path, kind="bone", anchor_points=outline)


class _Spaces:
    """Reads case files into LPS and remembers which were converted (the coordinate rule)."""

    def __init__(self):
        self.found: dict[Path, str] = {}
        self.units: list[str] = []   # what markups said of their units, when not mm

    def mesh(self, path: Path, mesh: pv.PolyData) -> pv.PolyData:
        space = read_space(path) or coords.LPS  # untagged is LPS, as Slicer assumes
        self.found[path] = space
        return coords.mesh_to_lps(mesh, space)

    def _markup(self, path: Path, outline: bool):
        found, line = markups.read_markup_curve(path, outline)
        self.found[path] = found.space
        note = markups.units_notice_text(found, path)
        if note is not None:
            self.units.append(note)
        return found.points, line

    def polyline(self, path: Path, ring: bool = False) -> np.ndarray:
        if markups.is_markups_path(path):
            return drop_repeats(self._markup(path, ring)[0], ring=ring)
        space = read_space(path) or coords.LPS
        self.found[path] = space
        return coords.points_to_lps(load_polyline(path, ring=ring), space)

    def outline(self, path: Path) -> tuple[np.ndarray, bool]:
        """An outline file's points, and whether it is a line (an open curve in a markups file)."""
        if markups.is_markups_path(path):
            points, line = self._markup(path, outline=True)
            return drop_repeats(points, ring=not line), line
        return self.polyline(path, ring=True), False

    def notices(self) -> list[Notice]:
        """One notice when the case mixes systems, naming what was converted."""
        units = [Notice("markup-units", text) for text in self.units]
        converted = sorted(p.name for p, s in self.found.items() if s == coords.RAS)
        if not converted or len(converted) == len(self.found):
            return units
        return units + [Notice("space-converted", f"the case mixes coordinate systems: converted RAS to LPS "
                                          f"(x and y negated): {', '.join(converted)}; the other files are LPS "
                                          f"(tagged, or untagged, which means LPS)")]


def load_case(folder: str | Path, strict: bool = True, muscle: tuple[Path, pv.PolyData] | None = None) -> MuscleCase:
    """Read a case folder (the thesis's layout, see the module docstring).

    The muscle, its bones and cut areas are repaired on the way in by
    :func:`musclegui.core.mesh.repair.repair_mesh` (the muscle keeps the shell its
    guides lie on and has its small holes filled; a bone keeps every shell
    but tiny crumbs); each repair is a notice in ``case.notices``.

    Parameters
    ----------
    folder : str or Path
    strict : bool
        Reject a muscle with a hole too large to fill. ``False`` loads it
        with a notice instead, e.g. for a GUI that offers to fill the holes;
        :func:`musclegui.core.checks.validate.check_case` still rejects it.
    muscle : (Path, pyvista.PolyData), optional
        The muscle from elsewhere (a segment of a label map, in LPS), with
        the file it came from: it is used instead of ``m0.vtk``, which need
        not exist, and repaired like it.

    Returns
    -------
    MuscleCase
        In LPS (``space`` is ``"LPS"``): files tagged ``SPACE=RAS`` and RAS
        markups are converted, untagged files are LPS; a case that mixes
        systems gets a ``space-converted`` notice naming the converted files.
        With file paths and ``notices``. Guides are read from ``f0``, ``f1``, ... up to the first
        missing number. Areas are named like ``"START 0"``.

    Raises
    ------
    InputError
        Naming the file at fault: a missing folder or muscle, a file that
        cannot be read, an open or empty muscle, an outline with neither a
        bone nor a cut area.
    """
    folder = Path(folder)
    if not folder.exists():
        raise InputError("case folder not found", folder)
    if not folder.is_dir():
        raise InputError("not a folder (a case is a folder holding m0.vtk, f0.vtk, ...)", folder)
    files = _layout_files(folder)
    notices: list[Notice] = []
    settings, line_of_action = read_case_file(folder)  # checked before anything is read: a bad one fails fast

    spaces = _Spaces()
    if muscle is not None:
        muscle_path, raw = Path(muscle[0]), muscle[1]
    else:
        muscle_path = files.get("m0")
        if muscle_path is None:
            raise InputError("muscle file not found (the case folder must hold m0.vtk)", folder / "m0.vtk")
        raw = spaces.mesh(muscle_path, load_mesh(muscle_path))

    guides, guide_paths = [], []
    n = 0
    while f"f{n}" in files:
        guide_paths.append(files[f"f{n}"])
        guides.append(spaces.polyline(files[f"f{n}"]))
        n += 1
    later = sorted(int(s[1:]) for s in files if s.startswith("f") and int(s[1:]) > n)
    if later:
        names = ", ".join(files[f"f{k}"].name for k in later)
        notices.append(Notice("guides-gap", f"f{n}.vtk is missing, so the guides after it were ignored: {names}"))
    # Repaired once the guides are read: they say which shell is the muscle (issue 8.11).
    muscle, found = repair_mesh(raw, "muscle", path=muscle_path, kind="muscle", anchor_points=guides, strict=strict)
    notices[:0] = found

    areas: list[AttachmentArea] = []
    for side in (Side.START, Side.END):
        p = side.prefix
        numbers = sorted({int(s[2:]) for s in files if s[:1] == p and s[1:2] in "abo" and len(s) > 2})
        for k in numbers:
            bone_path, outline_path, area_path = (files.get(f"{p}{kind}{k}") for kind in "boa")
            area = AttachmentArea(side=side, index=k, name=f"{side.name} {k}", bone_path=bone_path,
                                  outline_path=outline_path, area_path=area_path)
            if outline_path is not None and bone_path is None and area_path is None:
                raise InputError(f"this outline of {side.name} area {k} has no bone file "
                                 f"{p}b{k}.vtk (and no cut area {p}a{k}.vtk)", outline_path)
            if outline_path is not None:
                area.outline, line = spaces.outline(outline_path)
                if line:
                    area.line = True  # an open Slicer Curve as an outline: a bony line, a crest
            for key, value in settings.pop((p, k), {}).items():
                setattr(area, key, value)
            if bone_path is not None:
                area.bone, found = _clean_bone(spaces.mesh(bone_path, load_mesh(bone_path)),
                                               f"bone of {side.name} area {k}", bone_path, area.outline)
                notices += found
            if area_path is not None:
                kept = read_source_key(area_path)
                now = cut_source_key(area)
                if kept is not None and now is not None and kept != now:
                    # Cut from another outline or bone (or by an older cut): its dates may say anything.
                    area.area_path = None
                    notices.append(Notice("area-cache-stale",
                                          f"{area_path.name} was cut from another outline or bone than "
                                          f"{', '.join(q.name for q in (outline_path, bone_path) if q)} hold now "
                                          "(its content key differs): the area is cut again"))
                else:
                    area.area, found = _clean_bone(spaces.mesh(area_path, load_mesh(area_path)),
                                                   f"cut area of {side.name} area {k}", area_path)
                    notices += found
                    newer = [q for q in (bone_path, outline_path)
                             if q is not None and q.stat().st_mtime > area_path.stat().st_mtime]
                    if newer and kept is None:
                        notices.append(Notice("area-cache-stale",
                                              f"{area_path.name} is older than {', '.join(q.name for q in newer)} "
                                              f"but is used instead of cutting again; delete it to cut anew"))
            areas.append(area)
    for (p, k) in sorted(settings):
        notices.append(Notice("case-settings-unused", f"{CASE_FILE}: {p}o{k} names no area of this case "
                                                      "(no such outline, bone or cut area): its settings are unused"))
    notices += spaces.notices()
    if line_of_action is not None:   # in m0.vtk's frame
        line_of_action = coords.points_to_lps(line_of_action, spaces.found.get(muscle_path))
    # A strict repair's result is what check_case's repair would make of it again: it is not repaired twice.
    # (A lenient load may keep an open muscle, which the check must still refuse.)
    repaired = frozenset({mesh_key(muscle)}) if strict else frozenset()
    return MuscleCase(muscle=muscle, guides=guides, areas=areas, folder=folder, space=coords.LPS,
                      muscle_path=muscle_path, guide_paths=guide_paths, notices=notices,
                      line_of_action=line_of_action, repaired=repaired)





def save_case(case: MuscleCase, folder: str | Path, overwrite: bool = False,
              markups_too: bool = False) -> list[Path]:
    """Write a case in the folder layout, so that :func:`load_case` reads it back.

    Guides are written as one polyline each and outlines as one polyline
    through the ring's points (the first point is not repeated). Cut areas
    (``aa#``/``ba#``) are written for areas that have a patch.

    Parameters
    ----------
    case : MuscleCase
    folder : str or Path
        Created if missing.
    overwrite : bool
        Replace existing files. Other case-layout files already in the folder
        (say ``f7.vtk`` when the case now has 5 guides) are then deleted, so
        the folder holds exactly this case. Without it, nothing is written
        when any case-layout file is already there.
    markups_too : bool
        Also write each guide as ``f#.mrk.json`` (a Slicer Curve) and each
        outline as ``ao#``/``bo#.mrk.json`` (a ClosedCurve) beside the
        ``.vtk`` files, in the case's coordinate system, so that a 3D Slicer
        user can open and edit them (the ``.vtk`` files win on loading).

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    InputError
        A layout file exists and ``overwrite`` is False (naming it), or two
        areas of one side share a number.
    """
    folder = Path(folder)
    space = case.space or "LPS"
    plan: list[tuple] = [(folder / "m0.vtk", case.muscle)]
    plan += [(folder / f"f{i}.vtk", polyline_polydata(g)) for i, g in enumerate(case.guides)]
    seen = set()
    for area in case.areas:
        key = (area.side, area.index)
        if key in seen:
            raise InputError(f"two {area.side.name} areas share the number {area.index}", folder)
        seen.add(key)
        p, k = area.side.prefix, area.index
        if area.bone is not None:
            plan.append((folder / f"{p}b{k}.vtk", area.bone))
        if area.outline is not None:
            plan.append((folder / f"{p}o{k}.vtk", polyline_polydata(area.outline)))
        if area.area is not None:
            plan.append((folder / f"{p}a{k}.vtk", area.area, cut_area_header(area)))
    existing = _layout_files(folder) if folder.is_dir() else {}
    if existing and not overwrite:
        first = sorted(existing.values())[0]
        raise InputError("a case file already exists here; pass overwrite=True to replace the case", first)
    marks: list[tuple[Path, dict]] = []
    if markups_too:
        marks += [(folder / f"f{i}{MARKUPS_EXTENSION}", markups.markup_dict(g, "Curve", f"f{i}", space))
                  for i, g in enumerate(case.guides)]
        marks += [(folder / f"{a.side.prefix}o{a.index}{MARKUPS_EXTENSION}",
                   markups.markup_dict(a.outline, "Curve" if a.line else "ClosedCurve",
                                       f"{a.side.prefix}o{a.index}", space))
                  for a in case.areas if a.outline is not None]
    written = [write_polydata(target, poly, space=space, header=rest[0] if rest else "musclegui")
               for target, poly, *rest in plan]
    written += [markups.write_markups(target, [mark]) for target, mark in marks]
    settings = case_settings_dict(case, space)
    settings_path = folder / CASE_FILE
    if settings:
        with atomic_write(settings_path) as tmp:
            tmp.write_text(json.dumps(settings, indent=2) + "\n", encoding="utf-8")
        written.append(settings_path)
    elif existing and settings_path.is_file():
        settings_path.unlink()  # the case no longer sets anything: a stale file would be read
    targets = {t.resolve() for t in written}
    # Every layout file, not only those that win on loading: a stale f7.mrk.json behind no f7.vtk would be read.
    for stale in (sorted(folder.iterdir()) if existing else []):
        if _layout_key(stale)[0] is not None and stale.is_file() and stale.resolve() not in targets:
            stale.unlink()
    return written


def case_settings_dict(case: MuscleCase, space: str = coords.LPS) -> dict:
    """The ``case.json`` content that keeps the areas' shares and line settings and the line of action.

    ``space`` is the frame the muscle is written in (the line of action is
    given in it); {} when the case sets nothing.
    """
    areas = {}
    for a in case.areas:
        entry = {key: getattr(a, key) for key in AREA_KEYS if getattr(a, key) is not None}
        if entry:
            areas[f"{a.side.prefix}o{a.index}"] = entry
    out = {"areas": areas} if areas else {}
    if case.line_of_action is not None:
        line = coords.points_from_lps(np.asarray(case.line_of_action, dtype=float), space)
        out["line_of_action"] = [[float(v) for v in p] for p in line]
    return out



