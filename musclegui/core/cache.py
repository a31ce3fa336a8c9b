"""One explicit cache for the engine's reusable work, and the content keys it is keyed by.

The GUI's live mode re-runs the decomposition after every edit, mostly on the
same muscle and bones. Four kinds of work are worth keeping between runs:

``locator``
    The muscle's :class:`~musclegui.core.mesh.geometry.MeshQuery` (cell locator and
    triangle arrays).
``check``
    What :func:`~musclegui.core.checks.validate.check_case` found (and repaired) on a
    muscle or an attachment area.
``cut``
    Areas cut out of bones (:func:`~musclegui.core.method.areas.cached_cut_out_area`).
``map``
    The stratified triangle maps that attachment points are drawn from.

An :class:`EngineCache` is an object its owner creates, passes to
:func:`~musclegui.core.decompose` and can :meth:`~EngineCache.clear`; nothing
is cached at module level. Every key is built from the *content* of the
arrays (a SHA-1 of their bytes), never from object identity or VTK's
modification time: an in-place edit through ``np.asarray(mesh.points)`` does
not bump the modification time, and a new object with the same content may
reuse a freed object's ``id``. See docs/decisions.md ("Caching and inputs").
"""

from __future__ import annotations

import hashlib
import threading
import weakref
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any, Callable, Mapping, TypeVar

import numpy as np
import pyvista as pv
from vtkmodules.util.numpy_support import vtk_to_numpy

T = TypeVar("T")

#: Stores and how many entries each keeps (least recently used dropped first).
#: Locators and checks of large meshes are big; cut patches and maps are small.
DEFAULT_SIZES: Mapping[str, int] = {"locator": 8, "check": 64, "cut": 32, "map": 64, "field": 2}


#: Mesh objects whose key :meth:`EngineCache.mesh_key` remembers (with a copy of their arrays).
KNOWN_MESHES = 16


def _digest(*arrays: np.ndarray) -> str:
    # SHA-1 over the raw bytes: ~1.4 GB/s here with the CPU's SHA extensions,
    # faster than blake2b (0.9 GB/s) and md5 (0.7 GB/s), and it releases the
    # GIL, so the GUI thread keeps running while the worker hashes
    # (benchmarks/cache_keys.py). Not for security: only to tell contents apart.
    h = hashlib.sha1(usedforsecurity=False)
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape};".encode())
        h.update(a.reshape(-1).view(np.uint8))
    return h.hexdigest()


def array_key(array) -> tuple:
    """A key equal for two arrays exactly when their dtype, shape and bytes are equal.

    Parameters
    ----------
    array : array_like or None

    Returns
    -------
    tuple
    """
    if array is None:
        return ("none",)
    a = np.asarray(array)
    return ("array", a.shape, _digest(a))


def _cell_arrays(cells) -> list[np.ndarray]:
    if cells is None or cells.GetNumberOfCells() == 0:
        return [np.empty(0, dtype=np.int64)]
    return [vtk_to_numpy(cells.GetOffsetsArray()), vtk_to_numpy(cells.GetConnectivityArray())]


def mesh_arrays(mesh: pv.PolyData) -> list[np.ndarray]:
    """What :func:`mesh_key` hashes: the points, then offsets and connectivity of each cell kind.

    Zero-copy views of VTK's arrays; an empty kind is one empty array.
    """
    points = mesh.GetPoints()
    pts = vtk_to_numpy(points.GetData()) if points is not None else np.empty((0, 3))
    arrays = [pts]
    for get in (mesh.GetPolys, mesh.GetStrips, mesh.GetLines, mesh.GetVerts):
        arrays += _cell_arrays(get())
    return arrays


def same_bytes(first: list[np.ndarray], second: list[np.ndarray]) -> bool:
    """Whether two lists of arrays hold the same dtypes, shapes and bytes, one by one.

    Bit for bit, as :func:`mesh_key`'s hash tells contents apart (``-0.0``
    is not ``0.0``, a NaN equals the same NaN), at ~14x the hash's speed.
    """
    if len(first) != len(second):
        return False
    for a, b in zip(first, second):
        if a.dtype != b.dtype or a.shape != b.shape:
            return False
        if not a.size:
            continue
        bits = f"u{a.itemsize}" if a.itemsize in (1, 2, 4, 8) else "u1"
        a, b = np.ascontiguousarray(a).reshape(-1).view(bits), np.ascontiguousarray(b).reshape(-1).view(bits)
        if not np.array_equal(a, b):
            return False
    return True


def mesh_key(mesh: pv.PolyData | None) -> tuple:
    """A key equal for two surfaces exactly when their points and cells are equal.

    Points, polygons, strips, lines and vertices are hashed (zero-copy views of
    VTK's arrays). Point and cell data are not: no cached work reads them.
    Every cache of per-mesh work (locators, checks, cut areas, attachment-point
    maps, the GUI's worker copies) is keyed by this, so an edit in place gives a
    new key whether or not VTK noticed it.

    Parameters
    ----------
    mesh : pyvista.PolyData or None

    Returns
    -------
    tuple
    """
    if mesh is None:
        return ("none",)
    return ("mesh", mesh.n_points, mesh.n_cells, _digest(*mesh_arrays(mesh)))


def case_key(case, params) -> tuple:
    """A key equal for two engine inputs exactly when :func:`~musclegui.core.decompose` gets the same.

    Every mesh, guide, outline and area of the case, its names, paths and
    notices (they appear in messages), and every parameter are in it, so a
    result kept under this key is the result of any input with the same key
    (the engine is deterministic for a given seed). The GUI's live mode uses
    it to show a result computed while a point was dragged only if the point
    was released exactly where that run had it.

    Parameters
    ----------
    case : MuscleCase
    params : Parameters

    Returns
    -------
    tuple
    """
    def path(p):
        return None if p is None else str(p)

    areas = tuple((a.side.name, a.index, a.name, mesh_key(a.bone), array_key(a.outline), mesh_key(a.area),
                   path(a.bone_path), path(a.outline_path), path(a.area_path)) for a in case.areas)
    return ("case", mesh_key(case.muscle), tuple(array_key(g) for g in case.guides), areas,
            path(case.folder), case.space, path(case.muscle_path), tuple(path(p) for p in case.guide_paths),
            tuple(repr(n) for n in case.notices), repr(params))


@dataclass(frozen=True)
class StoreStats:
    """Counts of one store of an :class:`EngineCache`.

    Attributes
    ----------
    hits, misses : int
        Look-ups since the cache was made (``clear()`` does not reset them).
    size, capacity : int
        Entries held now, and the most it holds.
    """

    hits: int
    misses: int
    size: int
    capacity: int


class EngineCache:
    """Bounded least-recently-used stores of the engine's reusable work, safe across threads.

    Create one per owner (the GUI's window, a script) and pass it to
    :func:`~musclegui.core.decompose`; ``decompose(..., cache=None)`` uses a
    fresh private cache for that run only.

    Values are computed outside the lock, so two threads asking for the same
    missing entry may both compute it (the first to finish is kept); a run
    never waits for another run's work. Cached values are never handed to
    callers to edit: the functions that use the cache return copies of what
    a caller could change.

    Parameters
    ----------
    sizes : mapping of str to int, optional
        Capacity per store; the stores are those of :data:`DEFAULT_SIZES`.

    Examples
    --------
    >>> from musclegui.core import decompose, load_case
    >>> from musclegui.core.cache import EngineCache
    >>> cache = EngineCache()
    >>> case = load_case("resources/samples/box")
    >>> first = decompose(case, cache=cache)
    >>> again = decompose(case, cache=cache)           # reuses the locator, checks, cuts
    >>> cache.stats()["locator"].hits >= 1
    True
    >>> cache.clear()
    >>> len(cache)
    0
    """

    def __init__(self, sizes: Mapping[str, int] | None = None):
        capacity = dict(DEFAULT_SIZES)
        if sizes is not None:
            unknown = set(sizes) - set(capacity)
            if unknown:
                raise ValueError(f"unknown cache store(s) {sorted(unknown)}; the stores are {sorted(capacity)}")
            capacity.update(sizes)
        for kind, n in capacity.items():
            if int(n) < 1:
                raise ValueError(f"the {kind!r} store must hold at least 1 entry, got {n!r}")
        self._capacity = {k: int(n) for k, n in capacity.items()}
        self._stores: dict[str, OrderedDict] = {k: OrderedDict() for k in self._capacity}
        self._hits = dict.fromkeys(self._capacity, 0)
        self._misses = dict.fromkeys(self._capacity, 0)
        self._lock = threading.Lock()
        self._known: OrderedDict[int, tuple] = OrderedDict()   # id(mesh) -> (weak ref, arrays, key)

    def _store(self, kind: str) -> OrderedDict:
        try:
            return self._stores[kind]
        except KeyError:
            raise ValueError(f"unknown cache store {kind!r}; the stores are {sorted(self._stores)}") from None

    def get(self, kind: str, key: tuple, make: Callable[[], T]) -> T:
        """The value stored under ``key``, made by ``make()`` and stored on a miss.

        An exception from ``make`` propagates and nothing is stored.
        """
        store = self._store(kind)
        with self._lock:
            if key in store:
                store.move_to_end(key)
                self._hits[kind] += 1
                return store[key]
            self._misses[kind] += 1
        value = make()
        self.put(kind, key, value)
        return value

    def put(self, kind: str, key: tuple, value: Any) -> None:
        """Store ``value`` under ``key``, dropping the least recently used entries beyond capacity."""
        store = self._store(kind)
        with self._lock:
            store[key] = value
            store.move_to_end(key)
            while len(store) > self._capacity[kind]:
                store.popitem(last=False)

    def clear(self, kind: str | None = None) -> None:
        """Drop every entry (of one store, or of all, with the keys of the meshes last seen)."""
        with self._lock:
            for k in ([kind] if kind is not None else list(self._stores)):
                self._store(k).clear()
            if kind is None:
                self._known.clear()

    def stats(self) -> dict[str, StoreStats]:
        """Hits, misses, size and capacity of every store."""
        with self._lock:
            return {k: StoreStats(self._hits[k], self._misses[k], len(s), self._capacity[k])
                    for k, s in self._stores.items()}

    def __len__(self) -> int:
        with self._lock:
            return sum(len(s) for s in self._stores.values())

    def __repr__(self) -> str:
        parts = ", ".join(f"{k}={s.size}/{s.capacity}" for k, s in self.stats().items())
        return f"EngineCache({parts})"

    def mesh_key(self, mesh: pv.PolyData | None) -> tuple:
        """:func:`mesh_key`, without hashing a mesh object whose bytes are those it had last time.

        The GUI hands every run the same copy of an unchanged muscle and
        bones; hashing the muscle again was a measurable part of a live re-run
        (``benchmarks/cache_keys.py``). The key of each of
        the last :data:`KNOWN_MESHES` mesh objects is kept with a copy of its
        arrays: the same object with the same bytes (:func:`same_bytes`, a
        comparison, ~14x quicker than the hash) has the same key, and an
        object edited in place since is hashed again. The object itself is
        referenced weakly, so a mesh that is gone is never mistaken for a new
        one that took its id.
        """
        if mesh is None:
            return mesh_key(None)
        arrays = mesh_arrays(mesh)
        with self._lock:
            known = self._known.get(id(mesh))
        if known is not None and known[0]() is mesh and same_bytes(arrays, known[1]):
            return known[2]
        key = ("mesh", mesh.n_points, mesh.n_cells, _digest(*arrays))
        kept = (weakref.ref(mesh), [np.array(a, copy=True) for a in arrays], key)
        with self._lock:
            self._known[id(mesh)] = kept
            self._known.move_to_end(id(mesh))
            while len(self._known) > KNOWN_MESHES:
                self._known.popitem(last=False)
        return key


class RunCache:
    """One engine run's handle on an :class:`EngineCache`: its stores, and each input mesh hashed once.

    A run asks for the key of the same bone several times (its check, its
    cut, every area on it), and a live re-run would hash it each time
    (``benchmarks/cache_keys.py``). During one run the meshes
    it was given do not change (the engine changes nothing it is given, and
    the GUI hands its worker private copies), so the key of a mesh object is
    remembered for the run. The objects are held, so that their ids cannot
    be reused by another mesh while the run lasts. Across runs the run's
    first ask goes to :meth:`EngineCache.mesh_key`, which compares the
    mesh's bytes with those it had: a mesh edited in place between runs gets
    its new key.

    Parameters
    ----------
    cache : EngineCache
        The stores the run reads and fills.
    """

    def __init__(self, cache: EngineCache):
        self.cache = cache
        self._keys: dict[int, tuple] = {}     # id(mesh) -> (mesh, key)

    def get(self, kind: str, key: tuple, make: Callable[[], T]) -> T:
        """:meth:`EngineCache.get` of the run's cache."""
        return self.cache.get(kind, key, make)

    def put(self, kind: str, key: tuple, value: Any) -> None:
        """:meth:`EngineCache.put` of the run's cache."""
        self.cache.put(kind, key, value)

    def mesh_key(self, mesh: pv.PolyData | None) -> tuple:
        """:func:`mesh_key` of ``mesh``, asked of the cache at the run's first call for that object."""
        if mesh is None:
            return mesh_key(None)
        kept = self._keys.get(id(mesh))
        if kept is None:
            kept = self._keys[id(mesh)] = (mesh, self.cache.mesh_key(mesh))
        return kept[1]
