"""Pennate samples whose attachment areas are aponeuroses, with the fascicles' angle and length built in.

For the harmonic method (:mod:`musclegui.core.method.harmonic.field`). Each muscle is a
prism over a polygon in the x-z plane, ``WIDTH`` deep along y, and its
areas are patches given as they are (``aa#.vtk``, ``ba#.vtk``): no bone,
no outline, no guides.

- **unipennate**: a parallelogram. Its bottom face (the deep aponeurosis,
  START) and its top face (the superficial aponeurosis, END) lie
  ``THICKNESS`` apart and are offset by ``THICKNESS / tan(ANGLE)`` along x;
  the two other faces slant at ``ANGLE`` to them.
- **bipennate_sheet**: the unipennate mirrored about its top face, which
  becomes an internal sheet (the central aponeurosis, END, ``ba0.vtk``)
  that fascicles reach from the top and the bottom faces (START, ``aa0``
  and ``aa1``): a chevron.

A uniform flow along the slanted faces puts an even flux in through the
START face and takes it out through the END face and crosses no other face,
and it has no divergence: it is the harmonic field with flux boundaries,
exactly. So every fascicle is a straight line at ``ANGLE`` to its
aponeuroses and to the line of action (along x, ``case.json``), and is
``THICKNESS / sin(ANGLE)`` long. The DTI benchmark's synthetic tracts
(``benchmarks/architecture.py``) are those lines.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyvista as pv

from ..core.angles import to_radians
from ..core.mesh.meshdata import signed_volume, surface_arrays

__all__ = ["ANGLE_DEG", "THICKNESS", "APONEUROSIS_LENGTH", "WIDTH", "PatchCase", "make_unipennate_case",
           "make_bipennate_sheet_case", "fascicle_direction"]

#: The fascicles' built angle to their aponeuroses and to the line of action.
ANGLE_DEG = 25.0
#: Distance between the aponeuroses (mm).
THICKNESS = 15.0
#: Length of each aponeurosis along x (mm).
APONEUROSIS_LENGTH = 60.0
#: Depth of the prism along y (mm).
WIDTH = 20.0
#: Grid of the faces: about this many mm between vertices.
SPACING = 2.0


@dataclass
class PatchCase:
    """A sample case whose areas are patches given as they are.

    Attributes
    ----------
    name, description : str
    muscle : pyvista.PolyData
        Closed, outward triangle surface.
    start, end : list of pyvista.PolyData
        The START and END patches (``aa#.vtk``, ``ba#.vtk``).
    line_of_action : (2, 3) ndarray
    built : dict
        What the construction fixes: ``pennation_deg``, ``fascicle_length`` and the fascicles' ``directions``.
    """

    name: str
    description: str
    muscle: pv.PolyData
    start: list[pv.PolyData]
    end: list[pv.PolyData]
    line_of_action: np.ndarray
    built: dict = field(default_factory=dict)

    def check(self) -> None:
        """Raise RuntimeError when the muscle is not closed and outward, or a patch is off its face."""
        edges = self.muscle.extract_feature_edges(boundary_edges=True, non_manifold_edges=True,
                                                  feature_edges=False, manifold_edges=False)
        if edges.n_cells:
            raise RuntimeError(f"{self.name}: the muscle has {edges.n_cells} open or non-manifold edges")
        if not signed_volume(*surface_arrays(self.muscle)) > 0:
            raise RuntimeError(f"{self.name}: the muscle is wound inwards")

    def write(self, folder: str | Path) -> Path:
        """Write ``m0.vtk``, ``aa#.vtk``, ``ba#.vtk``, ``case.json`` and ``sample.json`` into ``folder``."""
        from ..core.io.mesh_files import write_polydata

        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        write_polydata(folder / "m0.vtk", self.muscle)
        for prefix, patches in (("a", self.start), ("b", self.end)):
            for i, patch in enumerate(patches):
                write_polydata(folder / f"{prefix}a{i}.vtk", patch)
        (folder / "case.json").write_text(json.dumps(
            {"line_of_action": [[float(v) for v in p] for p in self.line_of_action]}, indent=2) + "\n")
        meta = {"name": self.name, "description": self.description, "units": "mm",
                "triangles": int(self.muscle.n_cells), "n_guides": 0,
                "n_start_areas": len(self.start), "n_end_areas": len(self.end),
                "method": "harmonic",
                "generator": f"python -m musclegui.samples.generate OUTDIR --only {self.name}",
                **{k: v for k, v in self.built.items() if k != "directions"},
                "fascicle_directions": [[round(float(v), 6) for v in d] for d in self.built["directions"]]}
        (folder / "sample.json").write_text(json.dumps(meta, indent=2) + "\n")
        return folder


def _prism(polygon: np.ndarray, width: float, spacing: float) -> pv.PolyData:
    """A closed triangle surface: the polygon (x, z; counter-clockwise seen from +y... either way) extruded along y."""
    poly = np.asarray(polygon, dtype=float)
    outline = np.column_stack([poly[:, 0], np.zeros(len(poly)), poly[:, 1]])
    face = pv.PolyData(outline, faces=np.concatenate([[len(poly)], np.arange(len(poly))]))
    solid = face.extrude((0.0, width, 0.0), capping=True).triangulate().clean()
    # Subdivide until no edge is longer than about ``spacing`` (each pass halves them).
    pts, faces = surface_arrays(solid)
    longest = np.linalg.norm(pts[faces] - pts[np.roll(faces, 1, axis=1)], axis=2).max()
    passes = int(np.ceil(np.log2(max(longest / spacing, 1.0))))
    solid = solid.subdivide(passes, "linear").clean() if passes else solid
    # The extrusion winds its caps and sides each its own way: one consistent, outward winding.
    solid = solid.compute_normals(cell_normals=True, point_normals=False, consistent_normals=True,
                                  auto_orient_normals=True, split_vertices=False)
    return pv.PolyData(solid.points, solid.faces)


def _patch(x0: float, x1: float, z: float, width: float, spacing: float) -> pv.PolyData:
    """A flat patch over x in [x0, x1], y in [0, width] at height z, facing +z."""
    return pv.Plane(center=((x0 + x1) / 2, width / 2, z), direction=(0.0, 0.0, 1.0), i_size=x1 - x0,
                    j_size=width, i_resolution=max(1, int(round((x1 - x0) / spacing))),
                    j_resolution=max(1, int(round(width / spacing)))).triangulate()


def fascicle_direction(angle_deg: float = ANGLE_DEG, up: bool = True) -> np.ndarray:
    """Unit direction of the built fascicles: along +x at ``angle_deg``, rising (``up``) or falling."""
    a = to_radians(angle_deg)
    return np.array([np.cos(a), 0.0, np.sin(a) if up else -np.sin(a)])


def make_unipennate_case(angle_deg: float = ANGLE_DEG, thickness: float = THICKNESS,
                         length: float = APONEUROSIS_LENGTH, width: float = WIDTH,
                         spacing: float = SPACING) -> PatchCase:
    """The unipennate parallelogram (see the module's description)."""
    shift = thickness / np.tan(to_radians(angle_deg))
    muscle = _prism([(0.0, 0.0), (length, 0.0), (length + shift, thickness), (shift, thickness)], width, spacing)
    deep = _patch(0.0, length, 0.0, width, spacing)
    superficial = _patch(shift, shift + length, thickness, width, spacing)
    mid = thickness / 2
    return PatchCase(
        "unipennate",
        f"Unipennate parallelogram, {length:g} mm aponeuroses {thickness:g} mm apart and {width:g} mm deep: "
        f"fascicles from the deep aponeurosis (aa0, bottom) to the superficial one (ba0, top), straight, at "
        f"{angle_deg:g} deg to both and to the line of action (x), {thickness / np.sin(to_radians(angle_deg)):.2f} "
        "mm long. For the harmonic method: no guides.",
        muscle, [deep], [superficial], np.array([[0.0, width / 2, mid], [length + shift, width / 2, mid]]),
        {"pennation_deg": float(angle_deg), "fascicle_length": float(thickness / np.sin(to_radians(angle_deg))),
         "directions": [fascicle_direction(angle_deg)]})


def make_bipennate_sheet_case(angle_deg: float = ANGLE_DEG, thickness: float = THICKNESS,
                              length: float = APONEUROSIS_LENGTH, width: float = WIDTH,
                              spacing: float = SPACING) -> PatchCase:
    """The bipennate chevron with its internal sheet (see the module's description)."""
    shift = thickness / np.tan(to_radians(angle_deg))
    t = thickness
    muscle = _prism([(0.0, 0.0), (length, 0.0), (length + shift, t), (length, 2 * t), (0.0, 2 * t), (shift, t)],
                    width, spacing)
    bottom = _patch(0.0, length, 0.0, width, spacing)
    top = _patch(0.0, length, 2 * t, width, spacing)
    sheet = _patch(shift, shift + length, t, width, spacing)
    return PatchCase(
        "bipennate_sheet",
        f"Bipennate chevron: two unipennate halves ({length:g} mm aponeuroses {t:g} mm apart, {width:g} mm deep) "
        f"mirrored about a central sheet (ba0, inside the muscle) that fascicles from the bottom (aa0) and top "
        f"(aa1) faces reach at {angle_deg:g} deg from both sides, {t / np.sin(to_radians(angle_deg)):.2f} mm long. "
        "For the harmonic method: no guides.",
        muscle, [bottom, top], [sheet], np.array([[0.0, width / 2, t], [length + shift, width / 2, t]]),
        {"pennation_deg": float(angle_deg), "fascicle_length": float(t / np.sin(to_radians(angle_deg))),
         "directions": [fascicle_direction(angle_deg, up=True), fascicle_direction(angle_deg, up=False)]})


def synthetic_tracts(count: int = 200, angle_deg: float = ANGLE_DEG, thickness: float = THICKNESS,
                     length: float = APONEUROSIS_LENGTH, width: float = WIDTH, noise_deg: float = 0.0,
                     step: float = 1.0, seed: int = 0) -> list[np.ndarray]:
    """"DTI tracts" of the unipennate sample: its built fascicles, as tractography would give them.

    Each tract starts at a random point of the deep aponeurosis and runs along
    the built direction, tilted by a random angle of standard deviation
    ``noise_deg`` (0: the exact lines), in points ``step`` apart, until it
    reaches the superficial aponeurosis; as real tracts do, it may stop a
    little short or run a little past (a fifth of a step each way at random).
    """
    rng = np.random.default_rng(seed)
    out = []
    base = fascicle_direction(angle_deg)
    for _ in range(count):
        start = np.array([rng.uniform(0.0, length), rng.uniform(0.1 * width, 0.9 * width), 0.0])
        d = base.copy()
        if noise_deg > 0:
            tilt = to_radians(rng.normal(0.0, noise_deg, 2))
            d = d + np.array([0.0, tilt[0], 0.0]) + np.cross(d, [0.0, 1.0, 0.0]) * tilt[1]
            d /= np.linalg.norm(d)
        run = thickness / max(d[2], 1e-6) * (1.0 + rng.uniform(-0.2, 0.2) * step / thickness)
        out.append(start + np.arange(0.0, run, step)[:, None] * d)
    return [t for t in out if len(t) >= 2]
