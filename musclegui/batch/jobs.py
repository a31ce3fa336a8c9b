"""What a batch runs: one :class:`Job` per case folder and parameter set, and the sweep grid."""

from __future__ import annotations

import itertools
import math
import os
from dataclasses import dataclass, fields
from pathlib import Path

from ..core.parameters import ParameterError, Parameters

#: The thesis's short names, accepted by ``--sweep`` and used in sweep folder names.
ALIASES = {"IS": "interpolation_subdivision", "SS": "surface_subdivision", "VS": "volume_subdivision",
           "PT": "pennation_threshold"}
_SHORT = {v: k for k, v in ALIASES.items()}
#: File name of a case's fibres; a sweep's go to ``CASE/sweep/<label>/OUTPUT_NAME``.
OUTPUT_NAME = "output.vtk"
SWEEP_FOLDER = "sweep"


@dataclass(frozen=True)
class Job:
    """One decomposition of a batch, small enough to send to a worker.

    Only paths and plain values travel: the worker reads the case folder
    itself, so no mesh is pickled through the scheduler.

    Attributes
    ----------
    case : str
        The case folder (as every worker sees it: a shared filesystem).
    params : dict
        ``Parameters.to_dict()`` of the run.
    output : str
        The fibre file to write.
    swept : dict
        The swept parameters' values (short names), empty without a sweep.
    force : bool
        Run even when the output is up to date.
    auto_guides : int or None
        Suggest this many guides for a case that has none.
    timeout : float or None
        Seconds the decomposition may take before the case is failed as timed out; None: the
        default of :func:`musclegui.batch.task.case_timeout` (from the size estimate), 0: no limit.
    """

    case: str
    params: dict
    output: str
    swept: dict
    force: bool = False
    auto_guides: int | None = None
    timeout: float | None = None

    @property
    def label(self) -> str:
        """``case`` or ``case [SS5_VS10]``, for messages."""
        tag = sweep_label(self.swept)
        return f"{self.case} [{tag}]" if tag else self.case


def field_name(key: str) -> str:
    """The Parameters field a ``--sweep`` key names (``SS`` or ``surface_subdivision``).

    Raises
    ------
    ParameterError
        For a name that is no parameter.
    """
    name = ALIASES.get(key.upper(), key)
    if name not in {f.name for f in fields(Parameters)}:
        known = ", ".join([*ALIASES, *(f.name for f in fields(Parameters) if f.name not in _SHORT)])
        raise ParameterError(key, f"is not a parameter; use one of {known}")
    return name


def _value(text: str):
    text = text.strip()
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text.lower(), text)


def parse_sweep(items: list[str]) -> dict[str, list]:
    """``["SS=5,10", "VS=5"]`` -> ``{"SS": [5, 10], "VS": [5]}`` (keys as the user wrote them, upper-cased aliases).

    Raises
    ------
    ValueError
        For an item without ``=`` or values, or a key given twice.
    """
    grid: dict[str, list] = {}
    for item in items:
        key, sep, values = item.partition("=")
        key = key.strip()
        if not sep or not key or not values.strip():
            raise ValueError(f"--sweep takes NAME=V1,V2,... such as SS=5,10,20; got {item!r}")
        short = key.upper() if key.upper() in ALIASES else key
        name = field_name(short)
        if any(field_name(k) == name for k in grid):
            raise ValueError(f"--sweep names {key} twice")
        parts = [p for p in values.split(",")]
        if not all(p.strip() for p in parts):
            raise ValueError(f"--sweep {item}: an empty value (two commas in a row?)")
        grid[short] = [_value(p) for p in parts]
    return grid


def sweep_label(swept: dict) -> str:
    """Folder name of one grid point: ``SS5_VS10`` (``PT0.785`` for reals)."""
    def text(v):
        return f"{v:g}" if isinstance(v, float) else str(v)
    return "_".join(f"{k}{text(v)}" for k, v in swept.items())


def grid_points(base: Parameters, grid: dict[str, list]) -> list[tuple[dict, Parameters]]:
    """Every combination of the sweep, in order, each as (swept values, validated Parameters).

    Raises
    ------
    ParameterError
        When a value is out of range (named by its parameter).
    """
    if not grid:
        return [({}, base)]
    keys = list(grid)
    points = []
    for combo in itertools.product(*(grid[k] for k in keys)):
        swept = dict(zip(keys, combo))
        points.append((swept, base.replace(**{field_name(k): v for k, v in swept.items()})))
    return points


def make_jobs(cases, base: Parameters, grid: dict[str, list] | None = None, force: bool = False,
              auto_guides: int | None = None, timeout: float | None = None) -> list[Job]:
    """One job per case and grid point; a sweep's outputs go to ``CASE/sweep/<label>/output.vtk``.

    Case paths are made absolute (a remote worker's working folder is not
    ours; symbolic links are kept, since a shared filesystem may be reached
    through one) and a folder named twice is run once: two tasks must never
    write the same output.
    """
    jobs = []
    points = grid_points(base, grid or {})
    for case in dict.fromkeys(os.path.abspath(c) for c in cases):
        folder = Path(case)
        for swept, params in points:
            out = folder / SWEEP_FOLDER / sweep_label(swept) / OUTPUT_NAME if swept else folder / OUTPUT_NAME
            jobs.append(Job(case=str(folder), params=params.to_dict(), output=str(out), swept=swept,
                            force=force, auto_guides=auto_guides, timeout=timeout))
    return jobs


def parameters_from_json(data) -> Parameters:
    """Parameters from a ``--params`` file's content: the fields, or a report's ``{"parameters": {...}}``.

    Unlike :meth:`Parameters.from_dict`, an unknown name is refused: in a
    file typed by hand it is a typo that would otherwise be ignored silently.
    """
    if isinstance(data, dict) and isinstance(data.get("parameters"), dict):
        data = data["parameters"]
    if not isinstance(data, dict):
        raise ParameterError("parameters", f"must be a JSON object of names to values, got {type(data).__name__}")
    known = {f.name for f in fields(Parameters)}
    unknown = sorted(k for k in data if k not in known)
    if unknown:
        raise ParameterError(unknown[0], f"is not a parameter; the file may hold {', '.join(sorted(known))}")
    values = dict(data)
    if isinstance(values.get("split_gaps"), list):
        values["split_gaps"] = tuple(values["split_gaps"])
    return Parameters(**values)


def same_parameters(a: dict, b: dict) -> bool:
    """Whether two ``to_dict()``s (one maybe read back from JSON) describe the same run."""
    def norm(d):
        out = {}
        for k, v in d.items():
            if isinstance(v, (list, tuple)):
                v = [*v]
            if isinstance(v, float) and not math.isfinite(v):
                v = str(v)
            out[k] = v
        return out
    return norm(a) == norm(b)
