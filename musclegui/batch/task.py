"""The work one Dask task does: decompose one case folder with one parameter set, or skip it.

:func:`run_job` runs on a worker. It reads the case folder itself, writes
the fibres and a small JSON sidecar beside them, and returns a plain dict
(a summary row), never raising for a bad case: one case's failure is a
failed row, and the other cases go on.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import socket
import time
import warnings
from dataclasses import asdict, is_dataclass
from pathlib import Path

import numpy as np

from ..allocator import keep_freed_memory
from .jobs import Job, same_parameters

#: Sidecar next to each output: ``output.vtk`` -> ``output.batch.json``.
SIDECAR_SUFFIX = ".batch.json"
NO_SUGGEST = "suggested guides are not available in this version"


def sidecar_path(output: str | Path) -> Path:
    output = Path(output)
    return output.with_name(output.stem + SIDECAR_SUFFIX)


def input_files(folder: str | Path) -> list[Path]:
    """The case-layout files of a folder (what :func:`~musclegui.core.io.case_folder.load_case` reads)."""
    from ..core.io.case_folder import _layout_files  # the one definition of the layout; not repeated here

    folder = Path(folder)
    if not folder.is_dir():
        return []
    return sorted(_layout_files(folder).values())


def inputs_hash(files: list[Path]) -> str:
    """SHA-256 over the files' names and contents: an edit that keeps the mtime still counts."""
    from ..core.io.guarded import regular_file

    digest = hashlib.sha256()
    for path in files:
        digest.update(path.name.encode() + b"\0")
        regular_file(path, "an input file")  # a FIFO among the inputs would block the hash for ever
        with open(path, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                digest.update(block)
        digest.update(b"\0")
    return digest.hexdigest()


def _auto_guides(job: Job, files: list[Path]) -> int | None:
    # --auto-guides matters only to a case without f0: for the others it must not make a stored run stale.
    return job.auto_guides if not any(p.stem == "f0" for p in files) else None


def up_to_date(job: Job, files: list[Path]) -> dict | None:
    """The sidecar's content when the job's output is current, else None.

    Current means: the output and its sidecar exist, the output is newer
    than every input file, the sidecar names the same parameters (and the
    same ``auto_guides``) and the same hash of the inputs.
    """
    output, side = Path(job.output), sidecar_path(job.output)
    if not files or not output.is_file() or not side.is_file():
        return None
    from ..core.errors import InputError
    from ..core.io.guarded import read_json

    try:
        stored = read_json(side, "the output's sidecar")
        newest = max(p.stat().st_mtime for p in files)
        if output.stat().st_mtime < newest:
            return None
    except (OSError, InputError):
        return None
    if not isinstance(stored, dict) or not isinstance(stored.get("parameters"), dict):
        return None
    if not same_parameters(stored["parameters"], job.params) or stored.get("auto_guides") != _auto_guides(job, files):
        return None
    if stored.get("inputs_sha256") != inputs_hash(files):
        return None
    return stored


def _plain(value):
    """A JSON- and CSV-ready scalar: numpy scalars to Python, NaN/inf to None."""
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if value is None or isinstance(value, (int, str)):
        return value
    return str(value)


def flatten_quality(quality) -> dict:
    """Columns from a ``Decomposition.quality``: a dataclass, a dict, or None.

    Nested mappings become ``outer.inner`` (``ends_in_ring.START``); short
    sequences ``name.0``, ``name.1``; longer numeric arrays are summarised as
    ``name.min``/``name.median``/``name.max``. Works with whatever the
    quality object holds, so new figures appear as new columns.
    """
    if quality is None:
        return {}
    if hasattr(quality, "to_dict"):
        quality = quality.to_dict()
    elif is_dataclass(quality) and not isinstance(quality, type):
        quality = asdict(quality)
    if not isinstance(quality, dict):
        return {"quality": _plain(quality)}
    out: dict = {}

    def walk(prefix, value):
        if is_dataclass(value) and not isinstance(value, type):
            value = asdict(value)
        if isinstance(value, dict):
            for k, v in value.items():
                walk(f"{prefix}.{k}" if prefix else str(k), v)
        elif isinstance(value, (list, tuple, np.ndarray)):
            arr = np.asarray(value)
            if arr.size <= 4 or arr.dtype.kind not in "biuf":
                for i, v in enumerate(value):
                    walk(f"{prefix}.{i}", v)
            elif arr.size:
                out[f"{prefix}.min"], out[f"{prefix}.median"], out[f"{prefix}.max"] = (
                    _plain(arr.min()), _plain(np.median(arr)), _plain(arr.max()))
        else:
            out[prefix] = _plain(value)

    walk("", quality)
    return out


def describe_error(exc: BaseException) -> str:
    """One line for a failed case, as the CLI words it: the engine's own message, no traceback."""
    from ..core.errors import CancelledError, InputError

    if isinstance(exc, MemoryError):
        text = "out of memory; lower IS, SS or VS"
    elif isinstance(exc, OSError) and exc.filename:
        text = f"{exc.filename}: {exc.strerror or exc}"
    elif isinstance(exc, (InputError, ValueError, OSError, CancelledError)):
        text = str(exc)
    else:
        # Not bad input but a fault of ours: the type helps a bug report.
        text = f"internal error ({type(exc).__name__}): {exc}"
    return " ".join(text.split()) or type(exc).__name__


def make_row(job: Job, status: str, *, error: str = "", fibres=None, seconds=None, quality=None,
         notices=()) -> dict:
    return {"case": job.case, "output": job.output, "swept": dict(job.swept), "parameters": dict(job.params),
            "status": status, "error": error, "fibres": fibres, "seconds": seconds,
            "quality": dict(quality or {}), "notices": list(notices),
            "worker": f"{socket.gethostname()}:{os.getpid()}"}


def _with_suggested_guides(case, count: int):
    try:
        from ..core.method.suggest import suggest_guides
    except ImportError:
        from ..core.errors import InputError

        raise InputError(NO_SUGGEST) from None
    from dataclasses import replace

    guides = [np.asarray(g, dtype=float) for g in suggest_guides(case, count=count, segments=10)]
    return replace(case, guides=guides)


#: The default time limit of a case: this many times its estimated run, and at least MIN_TIMEOUT seconds.
TIMEOUT_FACTOR, MIN_TIMEOUT = 20.0, 120.0


def case_timeout(job: Job, params, n_guides: int, n_vertices: int) -> float | None:
    """Seconds the case's decomposition may take: ``job.timeout``, else from the size estimate; None: no limit."""
    if job.timeout is not None:
        return None if job.timeout <= 0 else float(job.timeout)
    from ..core.checks.budget import estimate

    return max(MIN_TIMEOUT, TIMEOUT_FACTOR * estimate(params, n_guides, n_vertices).seconds)


def _decompose(job: Job, files: list[Path]) -> dict:
    from ..cli.checks import check_writable
    from ..core.cache import EngineCache
    from ..core.errors import CancelledError
    from ..core.io.atomic import WriteBatch, atomic_write, finish_interrupted_commits, remove_stale_temps
    from ..core.io.case_folder import load_case
    from ..core.io.mesh_files import write_fibres
    from ..core.parameters import Parameters
    from ..core.method.pipeline import decompose

    params = Parameters.from_dict(job.params)
    output = Path(job.output)
    case = load_case(job.case)
    if not case.guides and _auto_guides(job, files):
        case = _with_suggested_guides(case, job.auto_guides)
    # Checked before the run, as the CLI does: a read-only or linked output costs seconds, not the run.
    check_writable(output, "")
    check_writable(sidecar_path(output), "")
    if output.parent.exists():
        finish_interrupted_commits(output.parent)
        remove_stale_temps(output.parent, (output.stem, sidecar_path(output).stem))
    digest = inputs_hash(files)
    limit = case_timeout(job, params, len(case.guides), max((len(g) for g in case.guides), default=0))
    started = time.perf_counter()
    # A case that never finishes must not hold the batch: the engine polls this within 0.3 s.
    over = (lambda: time.perf_counter() - started > limit) if limit is not None else None
    try:
        result = decompose(case, params, cache=EngineCache(), cancel=over)
    except CancelledError:
        return make_row(job, "failed", error=f"timed out after {limit:.0f} s (--case-timeout); nothing was written",
                        seconds=time.perf_counter() - started)
    seconds = time.perf_counter() - started
    quality = flatten_quality(getattr(result, "quality", None))
    notices = [" ".join(str(n).split()) for n in list(case.notices) + list(result.notices)]
    side = {"parameters": job.params, "auto_guides": _auto_guides(job, files), "inputs_sha256": digest,
            "inputs": [p.name for p in files], "fibres": result.n_fibres, "seconds": round(seconds, 4),
            "quality": quality, "swept": job.swept}
    # The fibres and the sidecar are renamed into place together, the sidecar
    # last, and the old sidecar goes first: a run killed anywhere in between
    # leaves no sidecar (an old one beside the new fibres said "up to date"
    # for the old parameters), so the case is redone.
    with WriteBatch() as batch:
        write_fibres(result, output, space=case.space or "LPS", batch=batch)
        with atomic_write(sidecar_path(output), batch=batch) as tmp:
            tmp.write_text(json.dumps(side, indent=1) + "\n")
        sidecar_path(output).unlink(missing_ok=True)
    return make_row(job, "done", fibres=result.n_fibres, seconds=seconds, quality=quality, notices=notices)


def run_job(job: Job) -> dict:
    """Run one job on a worker; never raises for a bad case.

    Returns
    -------
    dict
        A summary row: ``case``, ``output``, ``swept``, ``parameters``,
        ``status`` (``"done"``, ``"skipped"`` or ``"failed"``), ``error``
        (one line), ``fibres``, ``seconds`` (the decomposition's own time),
        ``quality`` (flat dict) and ``notices``.
    """
    # A worker process runs case after case: see musclegui.allocator (a second call changes nothing).
    keep_freed_memory()
    try:
        with warnings.catch_warnings():
            # numpy's overflow warnings on a damaged file's garbage say nothing a user can act on.
            warnings.simplefilter("ignore", RuntimeWarning)
            files = input_files(job.case)
            if not job.force:
                stored = up_to_date(job, files)
                if stored is not None:
                    return make_row(job, "skipped", fibres=stored.get("fibres"), seconds=stored.get("seconds"),
                                quality=stored.get("quality"))
            return _decompose(job, files)
    except Exception as exc:  # noqa: BLE001 - isolation: every failure of one case is that case's row
        return make_row(job, "failed", error=describe_error(exc))
