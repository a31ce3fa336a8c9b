"""What both methods do first: the units of the case, and the attachment areas with their points (stage 1)."""

from __future__ import annotations

import numpy as np

from musclegui.core.method.areas import cached_cut_out_area, sample_attachment_points
from musclegui.core.errors import InputError, Notice
from musclegui.core.mesh.geometry import MeshQuery
from musclegui.core.checks.validate import metres_scale
from musclegui.core.method.lines import is_line, line_attachment
from musclegui.core.model import MuscleCase
from musclegui.core.parameters import Parameters
from musclegui.core.progress import Progress

__all__ = ["units_scale", "prepare_areas"]

def units_scale(query: MeshQuery, params: Parameters, notices: list[Notice]) -> tuple[float, list[Notice]]:
    """1 for a muscle in mm, 1e-3 for one in metres, with the notices that say so (the list given is not changed)."""
    if metres_scale(query.diagonal) == 1.0:
        return 1.0, notices
    notices = [n for n in notices if n.code != "units-metres"]  # validation's note says less
    notices.append(Notice("units-metres", f"the muscle is only {query.diagonal:.3g} units across, so it is "
                          "taken to be in metres: the minimum depth is scaled from "
                          f"{params.min_depth} mm to {params.min_depth * 1e-3} m"))
    return 1e-3, notices


def _line_band(area, params: Parameters, scale: float, cache):
    """The band of a line attachment, and the ``outline-is-line`` notice's text when its shape decided it."""
    width = (area.band_width if area.band_width is not None else params.line_band_width) * scale
    try:
        return line_attachment(area.bone, area.outline, area.label, area.line, width,
                               "m" if scale != 1.0 else "mm", cache)
    except InputError as exc:
        raise InputError(f"{area.label}: {exc.message}", area.outline_path) from exc


def prepare_areas(case: MuscleCase, params: Parameters, scale: float, n_points: int, cache,
                  progress: Progress) -> tuple[list, list[np.ndarray], dict, list[Notice]]:
    """Stage 1: every area's patch (cut from its outline, a line's band, or the patch given) and its points.

    Parameters
    ----------
    case : MuscleCase
        The checked case.
    params : Parameters
    scale : float
        From :func:`units_scale`.
    n_points : int
        Attachment points to sample on each area.
    cache : RunCache
    progress : Progress
        The areas' share of the bar.

    Returns
    -------
    area_meshes : list of pyvista.PolyData
        Aligned with ``case.areas``.
    attachment_points : list of (n_points, 3) ndarray
    lines : dict of int to LineBand
        The areas attached along a line, by ``case.areas`` index.
    notices : list of Notice
    """
    area_rngs = [np.random.default_rng(s) for s in np.random.SeedSequence([params.seed, 1]).spawn(len(case.areas))]
    area_meshes, attachment_points, lines, notices = [], [], {}, []
    steps = progress.steps(len(case.areas))
    for k, area in enumerate(case.areas):
        steps[k](0.0)
        if is_line(area.outline, area.bone, area.line):
            # Before a patch given with it: a line's fibres need the line, and the application
            # hands its cut band in as the patch.
            band, note = _line_band(area, params, scale, cache)
            lines[k] = band
            mesh = band.mesh
            if note is not None:
                notices.append(Notice("outline-is-line", note, area=k))
        elif area.area is not None and area.area.n_cells > 0:
            mesh = area.area
        else:
            cut = cached_cut_out_area(area.bone, area.outline, area.label, cache)
            mesh = cut.mesh
            notices += [Notice(n.code, n.message, area=k) for n in cut.notices]
        area_meshes.append(mesh)
        try:
            attachment_points.append(sample_attachment_points(mesh, n_points, area_rngs[k], cache))
        except InputError as exc:
            raise InputError(f"{area.label}: {exc.message}", area.outline_path or area.area_path, area=k) from exc
    return area_meshes, attachment_points, lines, notices
