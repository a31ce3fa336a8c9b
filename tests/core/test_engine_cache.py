"""The engine does not change its input, and its one explicit cache never serves a stale result."""

from __future__ import annotations

import copy
import threading

import numpy as np
import pytest
import pyvista as pv

from musclegui.core import EngineCache, Parameters, decompose
from musclegui.core.cache import array_key, mesh_key
from musclegui.core.mesh.geometry import mesh_query
from musclegui.core.checks.validate import face_array

from .conftest import box_muscle_case


def _soup(mesh: pv.PolyData) -> pv.PolyData:
    """Every corner repeated once per triangle, as STL exports are."""
    faces = face_array(mesh)
    return pv.PolyData(np.asarray(mesh.points)[faces.ravel()],
                       faces=np.column_stack([np.full(len(faces), 3), np.arange(faces.size).reshape(-1, 3)]).ravel())


def _needs_repair():
    """A box case with duplicate points, reversed guides, an outline off its bone and repeated guide points."""
    case = box_muscle_case(level=12)
    case.muscle = _soup(case.muscle)
    case.guides = [g[::-1].copy() for g in case.guides]
    case.guides[1] = np.repeat(case.guides[1], 2, axis=0)
    case.areas[0].outline = case.areas[0].outline + [-0.3, 0.0, 0.0]  # inside the START plate, 0.3 off its face
    return case


def _snapshot(case):
    """Every object of the case by identity, and a copy of every array in it."""
    def mesh(m):
        return None if m is None else (np.array(m.points, copy=True), np.array(m.faces, copy=True), m.n_cells)

    return {
        "ids": [id(case.muscle), id(case.guides), *map(id, case.guides), id(case.areas), *map(id, case.areas),
                *(id(a.bone) for a in case.areas), *(id(a.outline) for a in case.areas), id(case.notices)],
        "muscle": mesh(case.muscle),
        "guides": [np.array(g, copy=True) for g in case.guides],
        "bones": [mesh(a.bone) for a in case.areas],
        "outlines": [np.array(a.outline, copy=True) for a in case.areas],
        "patches": [mesh(a.area) for a in case.areas],
        "notices": list(case.notices),
    }


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.shape == b.shape and np.array_equal(a, b)
    if isinstance(a, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return a == b


def _fibres_equal(a, b) -> bool:
    return len(a.fibres) == len(b.fibres) and all(np.array_equal(x, y) for x, y in zip(a.fibres, b.fibres))


def test_decompose_leaves_a_case_that_needs_repair_unchanged():
    case = _needs_repair()
    before = _snapshot(case)
    result = decompose(case, Parameters(seed=3), cache=EngineCache())
    assert _same(_snapshot(case), before)

    codes = {n.code for n in result.notices}
    assert {"surface-merged", "guides-reversed", "guide-repeats", "outline-snapped"} <= codes
    # The repairs are in the copy the result keeps.
    fixed = result.checked_case
    assert fixed is not case and fixed.muscle is not case.muscle
    assert fixed.muscle.n_points < case.muscle.n_points and len(fixed.guides[1]) == len(case.guides[1]) // 2
    assert np.allclose(fixed.areas[0].outline[:, 0], 0.0)  # snapped onto the plate's face
    assert fixed.areas[1].outline is case.areas[1].outline  # what needed no repair is shared, not copied
    # A second run from the same cache changes nothing either, and gives the same fibres.
    again = decompose(case, Parameters(seed=3), cache=EngineCache())
    assert _same(_snapshot(case), before) and _fibres_equal(result, again)


def test_check_case_leaves_its_input_unchanged():
    from musclegui.core.checks.validate import check_case

    case = _needs_repair()
    before = _snapshot(case)
    cache = EngineCache()
    for _ in range(2):  # afresh, then from the cache
        checked = check_case(case, cache)
        assert _same(_snapshot(case), before)
        assert checked.case is not case and checked.case.guides is not case.guides


def test_an_in_place_edit_of_the_muscle_is_never_served_stale():
    cache, params = EngineCache(), Parameters(seed=1)
    case = box_muscle_case(level=12)
    first = decompose(case, params, cache=cache)
    mtime = case.muscle.GetMTime()
    points = np.asarray(case.muscle.points)  # a view: writing into it does not tell VTK
    points[np.isclose(points[:, 2], 0.0), 2] = -10.0  # the bottom face 10 mm lower: 30 mm thick
    assert case.muscle.GetMTime() == mtime  # the trap an identity + MTime key falls into
    edited = decompose(case, params, cache=cache)
    assert np.median(edited.thickness) == pytest.approx(30.0, abs=0.5)
    assert np.median(first.thickness) == pytest.approx(20.0, abs=0.5)
    fresh = decompose(copy.deepcopy(case), params)
    assert _fibres_equal(edited, fresh) and np.array_equal(edited.thickness, fresh.thickness)


def test_in_place_edits_of_an_outline_and_a_bone_are_never_served_stale():
    cache, params = EngineCache(), Parameters(seed=1)
    case = box_muscle_case(level=12)
    decompose(case, params, cache=cache)
    # Shrink the END ring in place, around its centre.
    ring = case.areas[1].outline
    ring[:] = ring.mean(axis=0) + 0.5 * (ring - ring.mean(axis=0))
    edited = decompose(case, params, cache=cache)
    fresh = decompose(copy.deepcopy(case), params)
    assert _fibres_equal(edited, fresh)
    ends = np.array([f[-1] for f in edited.fibres])
    assert np.abs(ends[:, 1] - 15.0).max() <= 0.5 * 0.45 * 30 + 1e-6  # every end inside the smaller ring
    # Move the END plate (and the ring with it) 2 mm further out, in place.
    np.asarray(case.areas[1].bone.points)[:, 0] += 2.0
    ring[:, 0] += 2.0
    moved = decompose(case, params, cache=cache)
    assert np.allclose([f[-1][0] for f in moved.fibres], 102.0)
    assert _fibres_equal(moved, decompose(copy.deepcopy(case), params))


def test_editing_what_a_run_returned_does_not_reach_the_next_run():
    cache, params = EngineCache(), Parameters(seed=2)
    case = box_muscle_case(level=12)
    case.muscle = _soup(case.muscle)  # so that the result holds a repaired muscle from the cache
    first = decompose(case, params, cache=cache)
    np.asarray(first.area_meshes[0].points)[:] += 50.0
    np.asarray(first.checked_case.muscle.points)[:] *= 2.0
    again = decompose(case, params, cache=cache)
    assert _fibres_equal(first, again)
    assert np.allclose(again.area_meshes[0].points[:, 0], 0.0)


def test_the_cache_is_explicit_bounded_and_clearable():
    cache = EngineCache(sizes={"locator": 1})
    case = box_muscle_case(level=12)
    decompose(case, Parameters(seed=1), cache=cache)
    stats = cache.stats()
    assert stats["locator"].size == 1 and stats["cut"].size == 2 and stats["map"].size == 2
    assert stats["check"].size == 3  # the muscle and two areas
    decompose(case, Parameters(seed=2), cache=cache)
    again = cache.stats()
    assert again["locator"].hits == stats["locator"].hits + 1 and again["locator"].misses == stats["locator"].misses
    assert again["cut"].misses == stats["cut"].misses and again["check"].misses == stats["check"].misses
    # A second muscle pushes the first one's locator out of a one-entry store.
    other = pv.Sphere(radius=5.0)
    q_other = mesh_query(other, cache)
    assert cache.stats()["locator"].size == 1 and mesh_query(other, cache) is q_other
    assert mesh_query(case.muscle, cache) is not q_other and cache.stats()["locator"].size == 1
    cache.clear()
    assert len(cache) == 0 and all(s.size == 0 for s in cache.stats().values())
    with pytest.raises(ValueError, match="unknown cache store"):
        EngineCache(sizes={"locators": 3})
    with pytest.raises(ValueError, match="at least 1"):
        EngineCache(sizes={"cut": 0})


def test_without_a_cache_nothing_is_kept_between_runs():
    case = box_muscle_case(level=12)
    a = decompose(case, Parameters(seed=4))
    np.asarray(case.muscle.points)[np.isclose(np.asarray(case.muscle.points)[:, 2], 0.0), 2] = -5.0
    b = decompose(case, Parameters(seed=4))
    assert np.median(b.thickness) == pytest.approx(np.median(a.thickness) + 5.0, abs=0.5)


def _mesh_hashes(monkeypatch):
    """A list that grows by one at every hash of a mesh (not of a guide or an outline)."""
    from musclegui.core import cache as cache_module

    hashed: list[int] = []
    real = cache_module._digest

    def counting(*arrays):
        if len(arrays) > 1:            # a mesh's points and cells (a guide or outline is one array)
            hashed.append(len(arrays[0]))
        return real(*arrays)

    monkeypatch.setattr(cache_module, "_digest", counting)
    return hashed


def test_a_run_hashes_each_mesh_once_and_a_re_run_only_what_is_new(monkeypatch):
    # Each bone is asked for by its check and its cut, a cut patch by its attachment map: one
    # hash per mesh object and run. A re-run with the same muscle and bones (what the GUI's live
    # mode hands it) hashes only the cut patches, new copies at every run.
    hashed = _mesh_hashes(monkeypatch)
    case = box_muscle_case(level=12)
    cache = EngineCache()
    decompose(case, Parameters(seed=1), cache=cache)
    bones = {id(a.bone): a.bone.n_points for a in case.areas}
    meshes = [case.muscle.n_points] + list(bones.values())
    assert set(meshes) <= set(hashed)
    assert len(hashed) == len(meshes) + len(case.areas), hashed      # + one cut patch per area
    hashed.clear()
    decompose(case, Parameters(seed=1), cache=cache)
    assert len(hashed) == len(case.areas), hashed                     # the new cut patches only
    # A bone edited in place between runs is hashed again, and its run is the fresh one's.
    np.asarray(case.areas[1].bone.points)[:, 0] += 2.0
    case.areas[1].outline[:, 0] += 2.0
    hashed.clear()
    moved = decompose(case, Parameters(seed=1), cache=cache)
    assert case.areas[1].bone.n_points in hashed
    assert _fibres_equal(moved, decompose(copy.deepcopy(case), Parameters(seed=1)))


def test_the_cache_knows_a_mesh_by_its_bytes_not_by_its_id(monkeypatch):
    cache = EngineCache()
    m = pv.Sphere()
    k = cache.mesh_key(m)
    hashed = _mesh_hashes(monkeypatch)
    assert cache.mesh_key(m) == k and hashed == []                   # unchanged: no hash
    np.asarray(m.points)[0, 0] += 1e-12                               # one coordinate, an ulp or so
    assert cache.mesh_key(m) == mesh_key(m) != k and len(hashed) == 2
    zero = pv.PolyData(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), faces=[3, 0, 1, 2])
    z = cache.mesh_key(zero)
    np.asarray(zero.points)[0, 0] = -0.0                              # equal as numbers, not as bytes
    assert cache.mesh_key(zero) != z and cache.mesh_key(zero) == mesh_key(zero)
    # A mesh gone and a new one in its place (possibly at the same id) is hashed.
    del m
    hashed.clear()
    other = pv.Sphere(radius=2.0)
    assert cache.mesh_key(other) == mesh_key(other) and len(hashed) == 2
    cache.clear()
    hashed.clear()
    cache.mesh_key(other)
    assert len(hashed) == 1                                           # clear() forgets the meshes too


def test_content_keys():
    a = np.arange(12.0).reshape(4, 3)
    assert array_key(a) == array_key(a.copy()) and array_key(a) != array_key(a[::-1])
    assert array_key(a) != array_key(a.astype(np.float32))  # same values, other bytes
    assert array_key(a) != array_key(a.reshape(3, 4))
    m = pv.Sphere()
    k = mesh_key(m)
    assert mesh_key(m.copy()) == k
    np.asarray(m.points)[0, 0] += 1e-12  # one coordinate, one ulp-sized step
    assert mesh_key(m) != k
    m2 = pv.Sphere()
    np.asarray(m2.faces)  # reading does not change anything
    assert mesh_key(m2) == k
    flipped = pv.PolyData(np.asarray(m2.points), faces=np.column_stack(
        [np.full(m2.n_cells, 3), face_array(m2)[:, ::-1]]).ravel())
    assert mesh_key(flipped) != k  # same points, triangles wound the other way
    assert mesh_key(pv.PolyData()) == mesh_key(pv.PolyData()) and mesh_key(None) != mesh_key(pv.PolyData())


def test_one_cache_shared_by_threads_gives_each_run_its_own_result():
    cache = EngineCache()
    cases = [box_muscle_case(level=12), box_muscle_case(level=12, n_guides=4)]
    refs = [decompose(c, Parameters(seed=5)) for c in cases]
    results, errors = {}, []

    def work(k):
        try:
            results[k] = decompose(cases[k % 2], Parameters(seed=5), cache=cache)
        except Exception as exc:  # noqa: BLE001 - collected for the assertion
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    for k, r in results.items():
        assert _fibres_equal(r, refs[k % 2])
