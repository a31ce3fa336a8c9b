"""Data passed between the stages: the case going in, the decomposition coming out."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pyvista as pv

from .angles import to_degrees
from .errors import Notice
from .parameters import Parameters

if TYPE_CHECKING:  # quality.py imports this module
    from musclegui.core.checks.quality import Quality


class Side(str, Enum):
    """Which end of the muscle an attachment area belongs to."""

    START = "start"  # origin; files ab#/ao#/aa#
    END = "end"      # insertion; files bb#/bo#/ba#

    @property
    def prefix(self) -> str:
        return "a" if self is Side.START else "b"


#: Group codes of the output fibres (``Decomposition.group``).
GROUPS = ("top", "inner", "bottom", "left", "right")
TOP, INNER, BOTTOM, LEFT, RIGHT = range(5)


@dataclass
class AttachmentArea:
    """One attachment area: an outline on a bone, or an already cut patch.

    Attributes
    ----------
    side : Side
        START (origin) or END (insertion).
    index : int
        Number of the area within its side (the ``#`` of ``ab#.vtk``).
    bone : pyvista.PolyData or None
        The bone surface the outline lies on.
    outline : (k, 3) ndarray or None
        Ordered ring of points on the bone (implicitly closed).
    area : pyvista.PolyData or None
        The cut-out patch. When given, it is used instead of cutting again.
    name : str
        Display name.
    bone_path, outline_path, area_path : Path or None
        Files the pieces were read from.
    share : float or None
        Share of its side's fibres this area should take (``case.json``);
        None takes a share in proportion to the area's surface (see
        :mod:`musclegui.core.method.shares`). Shares of a side need not add up to 1:
        they are normalised.
    line : bool or None
        The outline is a line along the bone (linea aspera, a crest), not a
        ring: True (an open Slicer Curve, or ``"line": true`` in
        ``case.json``), False (a ring, whatever its shape), or None to decide
        from its shape (:func:`musclegui.core.method.lines.looks_like_line`).
    band_width : float or None
        Width (mm) of the band a line attachment covers on the bone; None
        takes ``Parameters.line_band_width``.
    """

    side: Side
    index: int
    bone: pv.PolyData | None = None
    outline: np.ndarray | None = None
    area: pv.PolyData | None = None
    name: str = ""
    bone_path: Path | None = None
    outline_path: Path | None = None
    area_path: Path | None = None
    share: float | None = None
    line: bool | None = None
    band_width: float | None = None

    @property
    def label(self) -> str:
        """Short identifier used in messages, e.g. ``"START area 0 (ao0.vtk)"``."""
        src = self.outline_path or self.area_path or self.bone_path
        suffix = f" ({src.name})" if src is not None else ""
        return f"{self.side.name} area {self.index}{suffix}"


@dataclass
class MuscleCase:
    """Everything a decomposition needs.

    Attributes
    ----------
    muscle : pyvista.PolyData
        Closed, manifold triangle surface of the muscle.
    guides : list of (k_i, 3) ndarray
        Guide fibres in order across the top surface, each from START to END.
    areas : list of AttachmentArea
        All attachment areas of both sides.
    folder : Path or None
        Case folder it was loaded from.
    space : str or None
        Coordinate-system tag (``SPACE=`` in a legacy .vtk header) of the inputs.
    muscle_path : Path or None
    guide_paths : list of Path
    notices : list of Notice
        What loading repaired or doubted.
    line_of_action : (2, 3) ndarray or None
        The muscle's line of action, origin to insertion (``case.json``), for
        the architecture figures; None takes the attachment centroids' line.
    repaired : frozenset of tuple
        Content keys (:func:`musclegui.core.cache.mesh_key`) of muscle
        surfaces that are already what the muscle's repair makes of them:
        :func:`~musclegui.core.io.case_folder.load_case` adds the muscle it
        repaired, and :func:`~musclegui.core.checks.validate.check_case` does
        not repair a muscle with such a key again (the repair gives its input
        back unchanged then). A key, not a flag: a muscle edited in place
        since has another key and is repaired as any other.
    """

    muscle: pv.PolyData
    guides: list[np.ndarray]
    areas: list[AttachmentArea] = field(default_factory=list)
    folder: Path | None = None
    space: str | None = None
    muscle_path: Path | None = None
    guide_paths: list[Path] = field(default_factory=list)
    notices: list[Notice] = field(default_factory=list)
    line_of_action: np.ndarray | None = None
    repaired: frozenset = field(default_factory=frozenset)

    def areas_on(self, side: Side) -> list[int]:
        """Indices into :attr:`areas` of the areas on one side."""
        return [i for i, a in enumerate(self.areas) if a.side is side]


@dataclass(frozen=True)
class Split:
    """A split between two heads found on one fibre slice.

    Attributes
    ----------
    slice : int
        Fibre-slice index j.
    gap : int
        Guide gap g: the split lies between guide g and guide g+1.
    t0, t1 : float
        Cross-spline parameters of guides g and g+1 on that slice.
    t_a, t_b : float
        Parameters of the split's edges on the guide-g and guide-(g+1) sides.
    edge_a, edge_b : (3,) ndarray
        The split's edges: the points of the cross-spline at t_a and t_b.
    """

    slice: int
    gap: int
    t0: float
    t1: float
    t_a: float
    t_b: float
    edge_a: np.ndarray = field(default_factory=lambda: np.full(3, np.nan), compare=False)
    edge_b: np.ndarray = field(default_factory=lambda: np.full(3, np.nan), compare=False)


@dataclass
class Decomposition:
    """The result of :func:`musclegui.core.decompose`.

    Per-fibre arrays all have one entry per fibre, in the order of :attr:`fibres`.

    Attributes
    ----------
    fibres : list of (k, 3) ndarray
        Output polylines, each running START to END, attachment points included.
    layer : (F,) int ndarray
        Layer index 0 (top) ... VS (bottom); side fibres carry the layer of their depth.
    depth : (F,) float ndarray
        Depth fraction l in [0, 1] (0 top, 1 bottom).
    group : (F,) int ndarray
        Index into :data:`GROUPS`: top, inner, bottom, left, right.
    column : (F,) int ndarray
        Index of the top-grid fibre the fibre was built from (-1 for side fibres).
    start_area, end_area : (F,) int ndarray
        Number, within its side, of the area each end is attached to: the
        area's :attr:`AttachmentArea.index`, the ``#`` of ``ab#``/``ao#``
        (START) or ``bb#``/``bo#`` (END). "START area 0" is ab0/ao0 and
        "END area 0" is bb0/bo0, as in the Data tree, the legends and the
        exported cell data.
    start_angle, end_angle : (F,) float ndarray
        Bend angle (radians) at each end after the last round.
    start_exceeds, end_exceeds : (F,) bool ndarray
        Whether that bend is over ``params.pennation_threshold``.
    top_grid : (N, m+1, 3) ndarray
        Top-surface fibres (after split handling).
    slice_normals : (m+1, 3) ndarray
        Normal shared by each fibre slice, pointing into the muscle.
    thickness : (N, m+1) ndarray
        Depth sampled below each top-grid vertex.
    splits : list of Split
    start_area_global, end_area_global : (F,) int ndarray
        The same areas as indices into ``case.areas`` (and into
        :attr:`attachment_points` and :attr:`area_meshes`).
    attachment_points : list of (P, 3) ndarray
        Points sampled on each area, aligned with ``case.areas``.
    area_meshes : list of pyvista.PolyData
        The cut (or cached) patch of each area, aligned with ``case.areas``.
    shortening_rounds : int
        Bend-check rounds that shortened fibres.
    normals_flipped : bool
        Whether the direction test (or force) flipped the normals.
    timings : dict of str to float
        Phase name to cumulative milliseconds since the start.
    notices : list of Notice
    params : Parameters
    space : str or None
        Coordinate-system tag to write with the fibres.
    checked_case : MuscleCase or None
        The checked and repaired copy of the input that the fibres were built
        from (repaired muscle, guides without repeats, snapped outlines); the
        caller's case is left as it was.
    quality : Quality or None
        The figures a user checks before trusting the result
        (:mod:`musclegui.core.checks.quality`); None when it was not computed.
    in_muscle : list of (k,) bool ndarray or None
        Per fibre point: True on the fascicle (the part inside the muscle),
        False on a tendon run (from where the fibre leaves the muscle for
        good to its point on the bone; :mod:`musclegui.core.method.tendon`). None
        for a result made without tendon runs.
    fascicle_length, tendon_length : (F,) ndarray or None
        Length of each fibre's fascicle and of its tendon runs (both ends).
    tendon_ends : (F, 2) bool ndarray or None
        Ends (START, END) that were given a straight tendon run because
        their attachment point lies beyond the muscle; the other ends'
        ``in_muscle`` marks only say where the thesis's run leaves the muscle.
    area_shares : dict or None
        Per area (``case.areas`` index): the share of its side's fibres asked
        for, or None where the side was matched freely (the thesis's way).
    line_areas : tuple of int
        Indices into ``case.areas`` of the areas attached along a line.
    """

    fibres: list[np.ndarray]
    layer: np.ndarray
    depth: np.ndarray
    group: np.ndarray
    column: np.ndarray
    start_area: np.ndarray
    end_area: np.ndarray
    start_angle: np.ndarray
    end_angle: np.ndarray
    start_exceeds: np.ndarray
    end_exceeds: np.ndarray
    top_grid: np.ndarray
    slice_normals: np.ndarray
    thickness: np.ndarray
    splits: list[Split]
    attachment_points: list[np.ndarray]
    area_meshes: list[pv.PolyData]
    shortening_rounds: int
    normals_flipped: bool
    timings: dict[str, float]
    notices: list[Notice]
    params: Parameters
    space: str | None = None
    checked_case: MuscleCase | None = None
    start_area_global: np.ndarray | None = None
    end_area_global: np.ndarray | None = None
    quality: "Quality | None" = None
    in_muscle: list[np.ndarray] | None = None
    fascicle_length: np.ndarray | None = None
    tendon_length: np.ndarray | None = None
    tendon_ends: np.ndarray | None = None
    area_shares: dict | None = None
    line_areas: tuple[int, ...] = ()

    @property
    def n_fibres(self) -> int:
        return len(self.fibres)

    @property
    def exceeding(self) -> np.ndarray:
        """Indices of fibres whose bend at either end is over the threshold."""
        return np.flatnonzero(self.start_exceeds | self.end_exceeds)

    def to_polydata(self) -> pv.PolyData:
        """All fibres as one PolyData of polylines with per-fibre cell data.

        Cell arrays: ``layer``, ``depth``, ``group``, ``column``, ``start_area``,
        ``end_area`` (the area's number within its side: 0 for ab0/bb0),
        ``start_angle``, ``end_angle`` (degrees), ``exceeds``
        (0/1) and ``fibre`` (index); with tendon runs also
        ``fascicle_length`` and ``tendon_length``, and the point array
        ``in_muscle`` (1 on the fascicle, 0 on a tendon run).
        """
        if not self.fibres:
            return pv.PolyData()
        points = np.concatenate(self.fibres).astype(float)
        sizes = np.fromiter((len(f) for f in self.fibres), dtype=np.int64, count=len(self.fibres))
        offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        # VTK's legacy cell layout: [n, i0, i1, ..., n, i0, ...]
        cells = np.empty(sizes.sum() + len(sizes), dtype=np.int64)
        starts = offsets + np.arange(len(sizes))
        cells[starts] = sizes
        mask = np.ones(len(cells), dtype=bool)
        mask[starts] = False
        cells[mask] = np.arange(sizes.sum())
        poly = pv.PolyData(points, lines=cells)
        poly.cell_data["fibre"] = np.arange(len(sizes), dtype=np.int32)
        poly.cell_data["layer"] = self.layer.astype(np.int32)
        poly.cell_data["depth"] = self.depth.astype(float)
        poly.cell_data["group"] = self.group.astype(np.int32)
        poly.cell_data["column"] = self.column.astype(np.int32)
        poly.cell_data["start_area"] = self.start_area.astype(np.int32)
        poly.cell_data["end_area"] = self.end_area.astype(np.int32)
        poly.cell_data["start_angle"] = to_degrees(self.start_angle)
        poly.cell_data["end_angle"] = to_degrees(self.end_angle)
        poly.cell_data["exceeds"] = (self.start_exceeds | self.end_exceeds).astype(np.int32)
        if self.in_muscle is not None and len(self.in_muscle) == len(self.fibres):
            poly.point_data["in_muscle"] = np.concatenate(self.in_muscle).astype(np.uint8)
        if self.fascicle_length is not None and len(self.fascicle_length) == len(self.fibres):
            poly.cell_data["fascicle_length"] = np.asarray(self.fascicle_length, dtype=float)
            poly.cell_data["tendon_length"] = np.asarray(self.tendon_length, dtype=float)
        return poly
