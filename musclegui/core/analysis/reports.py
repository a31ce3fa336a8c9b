"""A run's reports: Times.csv (the thesis's phase times) and report.json (the figures of a run)."""

from __future__ import annotations

import csv
import errno
import json
import math
import os
from io import StringIO
from pathlib import Path

import numpy as np

from ..io.atomic import WriteBatch, atomic_write
from ..model import GROUPS, Decomposition, MuscleCase, Side


# --------------------------------------------------------------------------- results

def append_times_csv(path: str | Path, timings: dict[str, float]) -> Path:
    """Append one run's phase times to a Times.csv, as the thesis's program does.

    The file has a header line of phase names and one row per run of
    cumulative milliseconds. The header is written when the file is new, and
    again before the row when the last header in the file names other phases.

    The row goes in with one ``write`` to a file opened with ``O_APPEND``, so
    concurrent runs each add a whole row; ``O_NOFOLLOW`` refuses a symbolic
    link, which could point at an input. When the write fails (a full disk)
    the file is put back as it was: a file this call created is removed, so
    no 0-byte Times.csv is left behind.

    Parameters
    ----------
    path : str or Path
    timings : dict of str to float
        Phase name to cumulative milliseconds, in phase order.

    Returns
    -------
    Path

    Raises
    ------
    OSError
        Naming ``path``; ``errno.ELOOP`` for a symbolic link.
    """
    path = Path(path)
    header = [str(k) for k in timings]
    flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0)
    try:
        if path.is_symlink():
            raise OSError(errno.ELOOP, "is a symbolic link; it is never written through", str(path))
        last_header = None
        if path.exists():
            if not path.is_file():  # a FIFO would block the read for ever
                raise OSError(errno.EINVAL, "is not a regular file; rows are appended only to one", str(path))
            with open(path, newline="") as fh:
                for row in csv.reader(fh):
                    if row and not _numeric(row):
                        last_header = row
        text = StringIO()
        writer = csv.writer(text, lineterminator="\n")
        if last_header != header:
            writer.writerow(header)
        writer.writerow([f"{float(v):.3f}" for v in timings.values()])
        data = text.getvalue().encode()
        created = not os.path.lexists(path)
        fd = os.open(path, flags, 0o666)
        try:
            st = os.fstat(fd)
            if st.st_nlink > 1:
                # A hard link (cp -al, ln): the row would go into every linked file, a guide's included.
                raise OSError(errno.EMLINK, f"has {st.st_nlink} hard links; appending would write into the "
                              "other linked files too, so it is not appended to")
            start = st.st_size
            try:
                if os.write(fd, data) != len(data):
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
                os.fsync(fd)
            except OSError:
                if created:
                    os.unlink(path)
                else:
                    os.ftruncate(fd, start)
                raise
        finally:
            os.close(fd)
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
    return path


def _numeric(row: list[str]) -> bool:
    try:
        [float(x) for x in row]
    except ValueError:
        return False
    return True


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        return _jsonable(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


def _architecture_summary(d: Decomposition, case: MuscleCase) -> dict | None:
    """The architecture figures of the report (:mod:`musclegui.core.analysis.architecture`), None when they cannot be had."""
    from musclegui.core.analysis.architecture import architecture

    try:
        return architecture(d, case).summary()
    except (ValueError, IndexError):  # no attachment points on a side: no line of action
        return None


def report_dict(decomposition: Decomposition, case: MuscleCase) -> dict:
    """The content of :func:`write_report_json` as a plain, JSON-ready dict.

    Parameters
    ----------
    decomposition : Decomposition
    case : MuscleCase
        The case it was made from (for paths and area names).

    Returns
    -------
    dict
        Keys ``case``, ``counts``, ``areas``, ``splits``, ``exceeding_fibres``,
        ``normals_flipped``, ``parameters``, ``notices``, ``timings_ms``,
        ``space``, ``quality`` (:class:`~musclegui.core.checks.quality.Quality`
        as a dict, or None) and ``architecture``
        (:meth:`~musclegui.core.analysis.architecture.Architecture.summary`, or None). An area's ``number`` is its number within its
        side (0 for ab0/bb0), as in the fibres' ``start_area``/``end_area``;
        its ``index`` is its place in ``case.areas``.
    """
    d = decomposition
    areas = []
    for i, area in enumerate(case.areas):
        start = d.start_area_global if d.start_area_global is not None else d.start_area
        end = d.end_area_global if d.end_area_global is not None else d.end_area
        ends = start if area.side is Side.START else end
        areas.append({"index": i, "name": area.name or area.label, "side": area.side.name,
                      "number": area.index, "fibres": int(np.count_nonzero(np.asarray(ends) == i)),
                      "bone": area.bone_path, "outline": area.outline_path, "area": area.area_path})
    groups = np.asarray(d.group, dtype=int)
    notices, seen = [], set()
    for n in list(case.notices) + list(d.notices):
        if n not in seen:
            seen.add(n)
            notices.append(n.to_dict())
    exceeding = d.exceeding
    return _jsonable({
        "case": {"folder": case.folder, "muscle": case.muscle_path, "guides": case.guide_paths,
                 "space": case.space, "muscle_triangles": int(case.muscle.n_cells)},
        "counts": {
            "fibres": d.n_fibres,
            "per_group": {name: int(np.count_nonzero(groups == k)) for k, name in enumerate(GROUPS)},
            "per_area": {a["name"]: a["fibres"] for a in areas},
            "splits": len(d.splits),
            "exceeding_fibres": int(len(exceeding)),
            "shortening_rounds": int(d.shortening_rounds),
        },
        "areas": areas,
        "splits": [{"slice": s.slice, "gap": s.gap, "t0": s.t0, "t1": s.t1, "t_a": s.t_a, "t_b": s.t_b}
                   for s in d.splits],
        "exceeding_fibres": exceeding,
        "normals_flipped": bool(d.normals_flipped),
        "parameters": d.params.to_dict(),
        "notices": notices,
        "timings_ms": d.timings,
        "quality": d.quality.to_dict() if d.quality is not None else None,
        "architecture": _architecture_summary(d, case),
        "space": d.space or case.space or "LPS",
    })


def write_report_json(path: str | Path, decomposition: Decomposition, case: MuscleCase,
                      batch: WriteBatch | None = None) -> Path:
    """Write a JSON summary of a run.

    It holds the counts (fibres; per group, per area; splits; fibres whose
    bend exceeds the threshold), the splits, the parameters, every notice
    (the case's and the run's, without repeats, ``area-far`` and
    ``fibres-outside`` among them), the phase timings and the ``quality``
    figures.

    Parameters
    ----------
    path : str or Path
    decomposition : Decomposition
    case : MuscleCase
    batch : WriteBatch, optional
        Rename into place with the batch's other files (see :func:`atomic_write`).

    Returns
    -------
    Path
    """
    path = Path(path)
    text = json.dumps(report_dict(decomposition, case), indent=2)
    with atomic_write(path, batch) as tmp:
        tmp.write_text(text + "\n")
    return path


