"""Screen places for the guides' index labels, so that labels of guides starting close together do not overlap.

Pure numpy, no VTK or Qt: the viewer projects the labels' anchors and
applies the offsets before each frame whose camera or labels changed.
"""

from __future__ import annotations

import numpy as np

#: Offsets (pixels, x right and y up) a label may take from its anchor, in order of preference:
#: above the start marker (which would cover it), then to the right and higher up. Left and below
#: come last or not at all: the labels are depth-tested, and the START bone is usually just behind
#: the start and the muscle below it.
CANDIDATES = np.array([(0, 14), (18, 14), (0, 38), (18, 38), (36, 14), (36, 38), (0, 62), (18, 62),
                       (36, 62), (-18, 14), (-18, 38)], dtype=float)
#: A one-digit label at font size 18 with its background, in pixels.
LABEL_SIZE = (16.0, 24.0)
#: The start markers the labels must not cover either (a sphere of about this many pixels).
MARKER_SIZE = 12.0


def place_labels(anchors: np.ndarray, ahead: np.ndarray | None = None, size=LABEL_SIZE,
                 candidates: np.ndarray = CANDIDATES, marker: float = MARKER_SIZE) -> np.ndarray:
    """An offset for each label such that no two labels' boxes overlap, when the candidates allow it.

    Labels are placed in order (the first guide first); each takes the first
    candidate offset whose box overlaps no label placed before it and no
    other guide's start marker (one at every anchor); when every candidate
    covers a marker, the first that overlaps no label; when every one
    overlaps a label too, the first candidate.

    Parameters
    ----------
    anchors : (N, 2) array
        Display positions of the labels' anchors (pixels).
    ahead : (N,) array, optional
        +1 where the guide runs to the right on screen from its start, -1 where it runs
        left: "right" in the candidates means "along the guide", away from the START
        bone, which would hide the label (default: +1).
    size : (2,) float
        Width and height of a label's box.
    candidates : (C, 2) array
        Offsets to choose from, in order of preference.

    Returns
    -------
    (N, 2) ndarray
        The chosen offsets.
    """
    anchors = np.asarray(anchors, dtype=float).reshape(-1, 2)
    w, h = size
    out = np.empty_like(anchors)
    placed = np.empty((0, 2))
    ahead = np.ones(len(anchors)) if ahead is None else np.where(np.asarray(ahead, float) < 0, -1.0, 1.0)
    for k, a in enumerate(anchors):
        mine = candidates * np.array([ahead[k], 1.0])
        boxes = a + mine                                                  # (C, 2) centres
        others = np.delete(anchors, k, axis=0)                            # its own marker is below it
        m = np.abs(boxes[:, None, :] - others[None, :, :])                # (C, N-1, 2) to the markers
        covers = ((m[..., 0] < (w + marker) / 2) & (m[..., 1] < (h + marker) / 2)).any(axis=1)
        overlaps = np.zeros(len(boxes), dtype=bool)
        if len(placed):
            d = np.abs(boxes[:, None, :] - placed[None, :, :])            # (C, P, 2)
            overlaps = ((d[..., 0] < w) & (d[..., 1] < h)).any(axis=1)
        # A label over another guide's marker still reads; two labels over each other do not.
        free = np.flatnonzero(~(covers | overlaps))
        if not len(free):
            free = np.flatnonzero(~overlaps)
        choice = int(free[0]) if len(free) else 0
        out[k] = mine[choice]
        placed = np.vstack([placed, boxes[choice]])
    return out
