"""How big a run will be, before it starts: fibres, points, memory and time.

:func:`estimate` is a pure function of the parameters and the case's size;
:func:`check` compares it with the memory this process can still get and
refuses, with one line naming the parameter, what cannot fit. Without it a
large VS, SS or IS runs for minutes and then dies of a MemoryError or a
segfault inside numpy or VTK.

The cost model follows the code, term by term, with constants calibrated on
measured runs of ``resources/samples/box`` (5 guides of 11 vertices; see
docs/decisions.md, "cli"). It is meant to be right within a factor of two,
which is enough to tell "fits" from "needs a petabyte".
"""

from __future__ import annotations

import math

import os
from dataclasses import dataclass
from pathlib import Path

from musclegui.core.parameters import ParameterError, Parameters

#: Resident memory of the process after importing numpy, VTK and the engine
#: (not part of the estimate: it is already in use when the check runs).
BASE_BYTES = 280 * 2**20
#: Bytes per output point: float64 coordinates of the smoothed fibres, the
#: spline batch they were evaluated from and the PolyData written (measured
#: 60 B on a 24-million-point run).
BYTES_PER_POINT = 64
#: Bytes per fibre vertex in the volume and attachment stages (layers,
#: offsets, arc lengths, candidate lists of the matching).
BYTES_PER_VERTEX = 400
#: The volume stage compares every edge-column fibre of every layer with
#: every side fibre at the belly slices: a (VS+1, 4, 2(VS-1), B, 3) float64
#: array and two temporaries of the same size (numpy's norm).
CROWDING_COPIES = 3
#: Seconds per fibre and top-grid column: the attachment matching's pricing
#: passes grow with both (SS=1000: 24,014 fibres, 4,001 columns, 93 s on a
#: shared 2-core machine; VS adds fibres whose auction settles much faster).
SECONDS_PER_FIBRE_COLUMN = 1.0e-6
#: Seconds per element of the volume stage's crowding comparison, redraw
#: rounds included (VS=1000: 48 million elements, about 30 s).
SECONDS_PER_CROWDING = 6e-7
#: Seconds per output point (smoothing and writing; 24 million points, 6.8 s).
SECONDS_PER_POINT = 2.2e-7
#: Only this fraction of the available memory is planned for: the estimate
#: is rough and the allocator, VTK and the GUI need room of their own.
USABLE_FRACTION = 0.8
#: Above this estimated duration a run is announced once.
SLOW_SECONDS = 60.0

#: How the command line calls the three subdivisions.
SHORT_NAMES = {"interpolation_subdivision": "IS", "surface_subdivision": "SS", "volume_subdivision": "VS"}


@dataclass(frozen=True)
class Estimate:
    """The predicted size of a run.

    Attributes
    ----------
    fibres : int
        Output fibres.
    points : int
        Points of all output fibres together.
    bytes : float
        Peak memory the run adds to the process, in bytes.
    seconds : float
        Rough duration on a shared 2-core machine.
    """

    fibres: int
    points: int
    bytes: float
    seconds: float


def estimate(params: Parameters, n_guides: int, n_vertices: int) -> Estimate:
    """Predict the fibre and point counts, the memory and the time of a run.

    Parameters
    ----------
    params : Parameters
    n_guides : int
        Guide fibres in the case.
    n_vertices : int
        Vertices of the longest guide (every guide is resampled to it, at
        least 5).

    Returns
    -------
    Estimate

    Notes
    -----
    Python integers throughout: IS = 10**20 must give a huge number, not an
    overflowed int64.
    """
    ss, vs, is_ = params.surface_subdivision, params.volume_subdivision, params.interpolation_subdivision
    n = max(int(n_guides), 1)
    m = max(int(n_vertices), 5)
    columns = ss * (n - 1) + 1
    fibres = columns * (vs + 1) + 2 * (vs - 1)
    # Each fibre gets at most 4 attachment vertices around its m, then IS-1
    # new points inside every segment.
    per_fibre = (m + 3) * is_ + 1 if is_ > 1 else m + 4
    points = fibres * per_fibre
    belly = m // 2 + 1
    crowding = (vs + 1) * 4 * 2 * max(vs - 1, 0) * belly if params.offset_fibers and vs > 1 else 0
    memory = (_float(points) * BYTES_PER_POINT + _float(fibres) * m * BYTES_PER_VERTEX
              + CROWDING_COPIES * 3 * 8 * _float(crowding))
    seconds = (SECONDS_PER_FIBRE_COLUMN * _float(fibres) * _float(columns) + SECONDS_PER_CROWDING * _float(crowding)
               + SECONDS_PER_POINT * _float(points))
    return Estimate(fibres=fibres, points=points, bytes=memory, seconds=seconds)


def _proc_kib(path: str, key: str) -> int | None:
    try:
        for line in Path(path).read_text().splitlines():
            if line.startswith(key + ":"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def _cgroup_room() -> int | None:
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        used = int(Path("/sys/fs/cgroup/memory.current").read_text().strip())
    except (OSError, ValueError):
        return None
    return None if limit == "max" else int(limit) - used


def available_memory() -> int:
    """Bytes this process can still allocate: the least of free memory, its cgroup and RLIMIT_AS.

    Returns
    -------
    int
        ``MemAvailable`` from /proc/meminfo (else ``os.sysconf``), lowered by
        the cgroup's ``memory.max`` and the address-space limit minus what is
        mapped already.
    """
    room = _proc_kib("/proc/meminfo", "MemAvailable")
    if room is None:
        try:
            room = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            room = 2**62
    limits = [room]
    group = _cgroup_room()
    if group is not None:
        limits.append(group)
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
        if soft != resource.RLIM_INFINITY:
            mapped = _proc_kib("/proc/self/status", "VmSize") or 0
            limits.append(soft - mapped)
    except (ImportError, OSError, ValueError):
        pass
    return max(min(limits), 0)


def _float(n: int) -> float:
    """``n`` as a float, infinite beyond the largest float (a subdivision of hundreds of digits)."""
    try:
        return float(n)
    except OverflowError:
        return math.inf


def _size(n: float) -> str:
    for unit, scale in (("PB", 2**50), ("TB", 2**40), ("GB", 2**30), ("MB", 2**20)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n / 2**10:.3g} kB"


def _count(n: int) -> str:
    if n < 10**15:
        return f"{n:,}"
    return f"{float(n):.3g}" if math.isfinite(_float(n)) else f"~1e+{math.floor(math.log10(n))}"


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 2 * 3600:
        return f"{seconds / 60:.0f} minutes"
    if seconds < 2 * 86400:
        return f"{seconds / 3600:.0f} hours"
    return f"{seconds / 86400:.3g} days"


def culprit(params: Parameters, n_guides: int, n_vertices: int) -> str:
    """The subdivision whose value makes the run biggest.

    Each of IS, SS and VS is put back to its default (if above it) in turn;
    the one whose reset shrinks the memory estimate most is named.
    """
    defaults = Parameters()
    best, best_bytes = "surface_subdivision", None
    for name in SHORT_NAMES:
        value = getattr(params, name)
        if value <= getattr(defaults, name):
            continue
        trial = estimate(params.replace(**{name: getattr(defaults, name)}), n_guides, n_vertices).bytes
        if best_bytes is None or trial < best_bytes:
            best, best_bytes = name, trial
    return best


def check(params: Parameters, n_guides: int, n_vertices: int, available: int | None = None) -> Estimate:
    """Refuse a run that cannot fit in memory; return its estimate otherwise.

    Parameters
    ----------
    params : Parameters
    n_guides, n_vertices : int
        See :func:`estimate`.
    available : int, optional
        Bytes available; by default :func:`available_memory`.

    Returns
    -------
    Estimate
        Its ``seconds`` tells whether to warn (:data:`SLOW_SECONDS`).

    Raises
    ------
    ParameterError
        One line naming the parameter, its value and the estimate.
    """
    est = estimate(params, n_guides, n_vertices)
    room = available_memory() if available is None else available
    if est.bytes > USABLE_FRACTION * room:
        name = culprit(params, n_guides, n_vertices)
        value = getattr(params, name)
        shown = value if value < 10**30 else _count(value)
        need = f"about {_size(est.bytes)}" if math.isfinite(est.bytes) else "more than 1e+308 bytes"
        raise ParameterError(
            name, f"({SHORT_NAMES[name]}) = {shown} is too large: {_count(est.fibres)} fibres of "
                  f"{_count(est.points)} points need {need} of memory, and {_size(room)} is available")
    return est


def slow_message(params: Parameters, est: Estimate) -> str:
    """The one-line announcement of a run longer than :data:`SLOW_SECONDS`."""
    ss, vs, is_ = params.surface_subdivision, params.volume_subdivision, params.interpolation_subdivision
    return (f"IS SS VS = {is_} {ss} {vs} make {_count(est.fibres)} fibres of {_count(est.points)} points; "
            f"this run may take about {_duration(est.seconds)} (Ctrl-C stops it)")
