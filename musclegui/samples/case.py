"""An in-memory sample case and how it is written as a case folder."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyvista as pv

from musclegui.core.io.mesh_files import write_polydata
from musclegui.core.method.volume import fibre_count

from .geometry import edge_report, polyline

#: Files the generator owns in a case folder (removed before rewriting, so a
#: rebuild with fewer guides or areas leaves nothing stale behind; cached
#: cut-outs aa#/ba# are derived from the old geometry and go too).
_OWNED = re.compile(r"^(m0|f\d+|a[abo]\d+|b[abo]\d+)\.vtk$|^sample\.json$")


def expected_fibres(n_guides: int, ss: int = 5, vs: int = 5) -> int:
    """Fibre count of the engine at the default SS = VS = 5 (:func:`musclegui.core.method.volume.fibre_count`)."""
    return fibre_count(n_guides, ss, vs)


@dataclass
class SampleArea:
    """One attachment area of a sample: a bone and an outline ring on it.

    Attributes
    ----------
    bone : pyvista.PolyData
        Closed bone surface.
    outline : (k, 3) ndarray
        Ordered ring on the bone (first point not repeated).
    note : str
        What the area is, in words.
    head : str or None
        Name of the muscle head the area belongs to (multi-headed samples).
    """

    bone: pv.PolyData
    outline: np.ndarray
    note: str = ""
    head: str | None = None


@dataclass
class SampleCase:
    """A generated sample muscle with everything a case folder holds.

    Attributes
    ----------
    name, description : str
    muscle : pyvista.PolyData
        Closed, manifold, outward-oriented triangle surface.
    guides : list of (m+1, 3) ndarray
        Guide fibres ordered across the top surface, each START to END.
    start, end : list of SampleArea
        START (origin) and END (insertion) areas.
    belly_plane : (origin, normal)
        A plane through the belly that every fibre crosses once; the normal
        points from START towards END.
    top_direction : (3,) array or None
        A direction the top surface faces everywhere under the guides (the
        outward normal at every guide vertex has a positive component along
        it). ``None`` when there is no single one.
    heads : dict of str to list of int
        Guide indices on each head at the START end (multi-headed samples).
    split_gaps : list of int
        Guide gaps ``g`` (between guide g and g+1) where a split is expected.
    extra : dict
        Further sample-specific metadata, written as is into ``sample.json``.
    """

    name: str
    description: str
    muscle: pv.PolyData
    guides: list[np.ndarray]
    start: list[SampleArea]
    end: list[SampleArea]
    belly_plane: tuple[np.ndarray, np.ndarray]
    top_direction: np.ndarray | None = None
    heads: dict[str, list[int]] = field(default_factory=dict)
    split_gaps: list[int] = field(default_factory=list)
    extra: dict = field(default_factory=dict)

    def metadata(self) -> dict:
        """The ``sample.json`` content."""
        rep = edge_report(self.muscle)
        n = len(self.guides)
        origin, normal = self.belly_plane
        normal = np.asarray(normal, dtype=float)
        normal = normal / np.linalg.norm(normal)
        areas = []
        for side, prefix, items in (("start", "a", self.start), ("end", "b", self.end)):
            for i, a in enumerate(items):
                areas.append({
                    "side": side, "index": i,
                    "bone": f"{prefix}b{i}.vtk", "outline": f"{prefix}o{i}.vtk",
                    "outline_points": int(len(a.outline)),
                    "bone_triangles": int(a.bone.n_cells),
                    "note": a.note, "head": a.head,
                })
        meta = {
            "name": self.name,
            "description": self.description,
            "units": "mm",
            "n_guides": n,
            "guide_vertices": int(len(self.guides[0])),
            "triangles": rep["triangles"],
            "muscle_points": int(self.muscle.n_points),
            "volume_mm3": round(rep["volume"], 3),
            "bounds": [round(float(b), 4) for b in self.muscle.bounds],
            "belly_plane": {"origin": [float(v) for v in origin], "normal": [float(v) for v in normal]},
            "top_direction": None if self.top_direction is None else [float(v) for v in self.top_direction],
            "guide_order": "stepping f0->f1 moves along outward_normal x fibre_direction",
            "n_start_areas": len(self.start),
            "n_end_areas": len(self.end),
            "areas": areas,
            "heads": self.heads,
            "split_gaps": self.split_gaps,
            "expected_fibres_default": expected_fibres(n),
            "expected_fibres_formula": "(SS*(n-1)+1)*(VS+1) + 2*(VS-1) at SS=VS=5",
            "generator": f"python -m musclegui.samples.generate OUTDIR --only {self.name}",
        }
        meta.update(self.extra)
        return meta


def write_case(folder: str | Path, case: SampleCase) -> Path:
    """Write a sample as a case folder (``m0.vtk``, ``f#.vtk``, ``ab#``/``ao#``, ``bb#``/``bo#``, ``sample.json``).

    Files of an earlier generation that the new one does not rewrite are
    removed first; other files in the folder (a README, a licence) are kept.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for p in folder.iterdir():
        if p.is_file() and _OWNED.match(p.name):
            p.unlink()
    write_polydata(folder / "m0.vtk", case.muscle)
    for i, g in enumerate(case.guides):
        write_polydata(folder / f"f{i}.vtk", polyline(g))
    for prefix, items in (("a", case.start), ("b", case.end)):
        for i, a in enumerate(items):
            write_polydata(folder / f"{prefix}b{i}.vtk", a.bone)
            write_polydata(folder / f"{prefix}o{i}.vtk", polyline(a.outline))
    meta = case.metadata()
    (folder / "sample.json").write_text(json.dumps(meta, indent=2) + "\n")
    return folder
