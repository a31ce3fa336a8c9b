"""Damaged copies of a clean sample muscle, as real exports break them (issue 7.1, 8.11).

Each function takes a clean :class:`~musclegui.samples.case.SampleCase` (the
box of :mod:`musclegui.samples.box` by default in :func:`hostile_cases`) and
returns a new one whose muscle carries one kind of damage; guides and areas
are copies of the clean case's. Nothing is written to disk: tests build the
cases in memory or write them with :func:`~musclegui.samples.case.write_case`
into a temporary folder.

The damage sits on the muscle's underside (the face away from
``top_direction``), away from the guides and at distinct places, and
``extra["damage"]`` records what was done (counts and where), so that a test
can compare the repair's notices with it.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Callable

import numpy as np
import pyvista as pv

from musclegui.core.mesh.meshdata import face_normals, faces_of, triangle_areas
from musclegui.core.mesh.planefit import principal_axes

from .case import SampleCase
from .geometry import make_polydata

#: Where along the underside (fraction of the muscle's longest horizontal extent) each damage goes.
SITES = {"fin": 0.30, "repeated": 0.42, "hole1": 0.54, "hole6": 0.66, "stray": 0.78, "missing": 0.5}


def _top(case: SampleCase) -> np.ndarray:
    top = np.array([0.0, 0.0, 1.0]) if case.top_direction is None else np.asarray(case.top_direction, float)
    return top / np.linalg.norm(top)


def _site(case: SampleCase, fraction: float, axis_too: bool = False):
    """The underside triangle nearest the given fraction along the muscle's long axis (and that axis)."""
    points = np.asarray(case.muscle.points, dtype=float)
    tri = faces_of(case.muscle)
    top = _top(case)
    centres = points[tri].mean(axis=1)
    down = face_normals(points, tri) @ top < -0.9
    if not down.any():
        raise ValueError(f"{case.name}: the muscle has no triangle facing away from its top direction")
    # The longest extent across the top direction.
    flat = centres[down] - np.outer(centres[down] @ top, top)
    axis = principal_axes(flat)[1][0]
    s = flat @ axis
    target = s.min() + fraction * (s.max() - s.min())
    middle = np.linalg.norm(flat - flat.mean(axis=0) - np.outer(s - s.mean(), axis), axis=1)
    t = int(np.flatnonzero(down)[np.argmin(np.abs(s - target) + 1e-3 * middle)])
    return (t, axis) if axis_too else t


def _with(case: SampleCase, points: np.ndarray, tri: np.ndarray, name: str, description: str,
          damage: dict) -> SampleCase:
    extra = dict(case.extra)
    extra["damage"] = dict(extra.get("damage", {}), **damage)
    return replace(case, name=f"{case.name}_{name}", description=f"{case.description} Damaged: {description}",
                   muscle=make_polydata(points, tri), guides=[np.array(g, dtype=float) for g in case.guides],
                   start=[replace(a, outline=np.array(a.outline)) for a in case.start],
                   end=[replace(a, outline=np.array(a.outline)) for a in case.end], extra=extra)


def _arrays(case: SampleCase) -> tuple[np.ndarray, np.ndarray]:
    return np.array(case.muscle.points, dtype=float), faces_of(case.muscle).copy()


def with_fin(case: SampleCase, height: float = 3.0) -> SampleCase:
    """A fin: a flap of two triangles, each with a copy wound the other way, standing on one edge.

    The edge it stands on is then shared by four triangles, and the flap has
    no boundary edge, as the fins of real exports.
    """
    points, tri = _arrays(case)
    t = _site(case, SITES["fin"])
    a, b = tri[t, 0], tri[t, 1]
    normal = face_normals(points, tri[t:t + 1])[0]
    d, e = len(points), len(points) + 1
    points = np.concatenate([points, [points[a] + height * normal, points[b] + height * normal]])
    flap = np.array([[a, b, e], [a, e, d]])
    tri = np.concatenate([tri, flap, flap[:, ::-1]])
    return _with(case, points, tri, "fin", f"a {height:g} mm fin of 2 coincident triangle pairs",
                 {"fin_pairs": 2, "fin_at": points[[a, b]].mean(axis=0).tolist()})


def with_repeated(case: SampleCase, count: int = 8) -> SampleCase:
    """``count`` triangles stored twice (half of the copies with their vertices rotated)."""
    points, tri = _arrays(case)
    t = _site(case, SITES["repeated"])
    near = np.argsort(np.linalg.norm(points[tri].mean(axis=1) - points[tri[t]].mean(axis=0), axis=1))[:count]
    copies = tri[near].copy()
    copies[::2] = np.roll(copies[::2], 1, axis=1)  # same winding, other starting vertex
    return _with(case, points, np.concatenate([tri, copies]), "repeated", f"{count} repeated triangles",
                 {"repeated": count})


def _fan_vertex(points: np.ndarray, tri: np.ndarray, t: int, valence: int) -> int:
    """The vertex nearest triangle ``t`` with exactly ``valence`` triangles around it, all facing alike."""
    counts = np.bincount(tri.ravel(), minlength=len(points))
    normal = face_normals(points, tri)
    ok = np.flatnonzero(counts == valence)
    # Closest candidates first; the first whose fan is flat (one face of the muscle) wins.
    order = ok[np.argsort(np.linalg.norm(points[ok] - points[tri[t]].mean(axis=0), axis=1))]
    for v in order[:64]:
        if np.all(normal[np.any(tri == v, axis=1)] @ normal[t] > 0.999):
            return int(v)
    raise ValueError(f"no vertex with {valence} triangles on a flat part near triangle {t}")


def with_holes(case: SampleCase) -> SampleCase:
    """Two holes: one triangle missing, and the six triangles around one vertex missing."""
    points, tri = _arrays(case)
    one = _site(case, SITES["hole1"])
    six = _site(case, SITES["hole6"])
    v = _fan_vertex(points, tri, six, 6)
    fan = np.flatnonzero(np.any(tri == v, axis=1))
    drop = np.zeros(len(tri), dtype=bool)
    drop[fan] = True
    drop[one] = True
    area = triangle_areas(points, tri)
    return _with(case, points, tri[~drop], "holes", "a 1-triangle hole and a 6-triangle hole",
                 {"holes": [3, 6], "hole_areas": [float(area[one]), float(area[fan].sum())],
                  "hole_at": [points[tri[one]].mean(axis=0).tolist(), points[v].tolist()]})


def with_stray_shell(case: SampleCase, radius: float = 1.0, gap: float = 5.0) -> SampleCase:
    """A tiny closed shell (an icosphere of ``radius``) ``gap`` mm below the underside."""
    points, tri = _arrays(case)
    t = _site(case, SITES["stray"])
    centre = points[tri[t]].mean(axis=0) - (gap + radius) * _top(case)
    crumb = pv.Icosphere(radius=radius, center=centre, nsub=1)
    crumb_tri = faces_of(crumb) + len(points)
    return _with(case, np.concatenate([points, np.asarray(crumb.points, float)]), np.concatenate([tri, crumb_tri]),
                 "stray", f"a stray {radius:g} mm shell {gap:g} mm below the muscle",
                 {"stray_triangles": int(crumb.n_cells), "stray_at": centre.tolist()})


def wound_inward(case: SampleCase) -> SampleCase:
    """Every triangle wound the other way (normals pointing in)."""
    points, tri = _arrays(case)
    return _with(case, points, tri[:, ::-1], "inward", "every triangle wound inward", {"inward": True})


def with_everything(case: SampleCase) -> SampleCase:
    """A fin, repeated triangles, both holes and a stray shell, all wound inward."""
    damaged = case
    for damage in (with_holes, with_fin, with_repeated, with_stray_shell, wound_inward):
        damaged = damage(damaged)
    return replace(damaged, name=f"{case.name}_everything",
                   description=f"{case.description} Damaged: a fin, repeated triangles, a 1- and a 6-triangle "
                               "hole and a stray shell, all wound inward")


def two_shells(case: SampleCase, offset: float = 60.0) -> SampleCase:
    """The muscle and an identical copy ``offset`` mm higher; the guides stay on the lower one."""
    points, tri = _arrays(case)
    copy = points + offset * _top(case)
    # The copy comes first, so that a repair that ignored the guides (equal areas: the first
    # shell wins a tie) would keep the wrong one.
    return _with(case, np.concatenate([copy, points]), np.concatenate([tri, tri + len(points)]), "two_shells",
                 f"an identical copy of the muscle {offset:g} mm higher",
                 {"copy_offset": (offset * _top(case)).tolist(), "copy_centre": copy.mean(axis=0).tolist()})


def missing_surface(case: SampleCase, fraction: float = 0.15) -> SampleCase:
    """One hole: the triangles around one point of the underside, ``fraction`` of the area, are missing."""
    points, tri = _arrays(case)
    t, axis = _site(case, SITES["missing"], axis_too=True)
    centres = points[tri].mean(axis=1)
    area = triangle_areas(points, tri)
    # Three times as long along the muscle as across, so that the patch stays on the underside
    # and its sides and leaves one hole, not a band around the muscle with a rim at each end.
    offset = centres - centres[t]
    along = offset @ axis
    order = np.argsort(np.linalg.norm(offset - np.outer(along, axis), axis=1) ** 2 + (along / 3) ** 2,
                       kind="stable")
    n = int(np.searchsorted(np.cumsum(area[order]), fraction * area.sum())) + 1
    drop = np.zeros(len(tri), dtype=bool)
    drop[order[:n]] = True
    return _with(case, points, tri[~drop], "missing", f"{100 * fraction:g}% of its surface missing",
                 {"missing_fraction": float(area[drop].sum() / area.sum()), "missing_at": centres[t].tolist()})


#: Name -> damage, in the order of the issue's list.
HOSTILE: dict[str, Callable[[SampleCase], SampleCase]] = {
    "fin": with_fin,
    "repeated": with_repeated,
    "holes": with_holes,
    "stray": with_stray_shell,
    "inward": wound_inward,
    "everything": with_everything,
    "two_shells": two_shells,
    "missing": missing_surface,
}


def hostile_cases(base: SampleCase | None = None) -> dict[str, SampleCase]:
    """Every damaged copy of ``base`` (the default box sample when None), by name."""
    if base is None:
        from .box import make_box_case
        base = make_box_case()
    return {name: damage(base) for name, damage in HOSTILE.items()}


def main(argv: list[str] | None = None) -> int:
    """Write every damaged box as a case folder: ``python -m musclegui.samples.hostile_muscles OUTDIR``."""
    import argparse
    from pathlib import Path

    from .case import write_case

    parser = argparse.ArgumentParser(prog="python -m musclegui.samples.hostile_muscles",
                                     description="Write damaged copies of the box sample, one folder each.")
    parser.add_argument("outdir", type=Path)
    args = parser.parse_args(argv)
    for name, case in hostile_cases().items():
        print(f"{name:10s} -> {write_case(args.outdir / name, case)}  ({case.description.split('Damaged: ')[-1]})")
    return 0


__all__ = ["HOSTILE", "hostile_cases", "with_fin", "with_repeated", "with_holes", "with_stray_shell",
           "wound_inward", "with_everything", "two_shells", "missing_surface", "main"]


if __name__ == "__main__":
    import sys

    sys.exit(main())
