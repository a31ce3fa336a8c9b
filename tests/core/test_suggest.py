"""Suggested guide fibres (issue 10): the field, the guides themselves, and the whole method run on them.

On every bundled sample the drawn guides are thrown away, guides are
suggested from the muscle and its areas alone, and the decomposition made
from them must pass the same geometric checks as the drawn guides' one.
"""

from __future__ import annotations

import copy
import json
from dataclasses import replace
from functools import lru_cache

import numpy as np
import pytest
import pyvista as pv

from musclegui.core import Parameters, decompose, load_case
from musclegui.core.errors import InputError
from musclegui.core.mesh.geometry import MeshQuery, triangles
from musclegui.core.model import Side
from musclegui.core.mesh.laplacian import cotangent_laplacian, harmonic_field
from musclegui.core.method.suggest import suggest_guides

from tests.helpers.geometry import segment_distances
from tests.helpers.samples import (ROOT, SAMPLES, assert_belly_spacing, assert_bends_within_or_reported, fascicles,
                                     assert_ends_on_own_areas, assert_inside)


@lru_cache(maxsize=None)
def suggested(name: str):
    """The sample with its drawn guides replaced by suggested ones (as many, with as many segments)."""
    case = load_case(ROOT / name)
    meta = json.loads((ROOT / name / "sample.json").read_text())
    guides = suggest_guides(case, count=len(case.guides), segments=meta["guide_vertices"] - 1)
    own = replace(case, guides=guides, guide_paths=[])
    return own, meta, decompose(own, Parameters(seed=0))


# ------------------------------------------------------------------ the field


def test_laplacian_rows_sum_to_zero_and_it_is_symmetric():
    box = pv.Box(level=3).triangulate()
    lap = cotangent_laplacian(np.asarray(box.points, dtype=float), triangles(box))
    assert abs(lap - lap.T).max() < 1e-12
    assert np.abs(np.asarray(lap.sum(axis=1))).max() < 1e-9


def test_harmonic_field_on_a_long_box_grows_linearly_from_end_to_end():
    box = pv.Box(bounds=(0, 100, 0, 20, 0, 10), level=20).triangulate().clean()
    pts = np.asarray(box.points, dtype=float)
    u = harmonic_field(pts, triangles(box), np.flatnonzero(pts[:, 0] < 1e-9), np.flatnonzero(pts[:, 0] > 100 - 1e-9))
    assert u.min() >= 0 and u.max() <= 1
    side = (pts[:, 0] > 5) & (pts[:, 0] < 95)
    # On the long faces u is x / 100 (the exact solution of the straight strip).
    assert np.abs(u[side] - pts[side, 0] / 100).max() < 0.02


# ------------------------------------------------------------------ the guides


@pytest.mark.parametrize("name", SAMPLES)
def test_suggested_guides_lie_on_the_surface_and_run_start_to_end(name):
    case, _, _ = suggested(name)
    q = MeshQuery(case.muscle)
    pts = np.concatenate(case.guides)
    assert np.abs(q.signed_distance(pts)).max() < 1e-6 * q.diagonal
    starts = np.concatenate([np.asarray(case.areas[i].outline) for i in case.areas_on(Side.START)])
    ends = np.concatenate([np.asarray(case.areas[i].outline) for i in case.areas_on(Side.END)])
    for k, g in enumerate(case.guides):
        to_start = np.linalg.norm(starts - g[0], axis=1).min(), np.linalg.norm(starts - g[-1], axis=1).min()
        to_end = np.linalg.norm(ends - g[0], axis=1).min(), np.linalg.norm(ends - g[-1], axis=1).min()
        assert to_start[0] < to_start[1] and to_end[1] < to_end[0], f"{name}: guide {k} does not run START to END"


@pytest.mark.parametrize("name", SAMPLES)
def test_suggested_guides_neither_touch_nor_cross_and_come_in_order(name):
    case, _, result = suggested(name)
    gs = np.stack(case.guides)
    for i in range(len(gs) - 1):
        d = segment_distances(gs[i][:-1], gs[i][1:], gs[i + 1][:-1], gs[i + 1][1:])
        assert d.min() > 0.3, f"{name}: guides {i} and {i + 1} come within {d.min():.3f} mm"
    # Stepping from one guide to the next moves the same way across at every slice: the method's
    # slice normals point into the muscle, so outward normal x fibre direction is -normal x tangent.
    tangent = np.gradient(gs, axis=1)
    sideways = np.cross(-result.slice_normals[None], tangent[1:] + tangent[:-1])
    signs = np.einsum("gjk,gjk->gj", sideways, gs[1:] - gs[:-1])
    assert np.all(signs > 0) or np.all(signs < 0), f"{name}: {np.sum(signs <= 0)} slice gaps out of order"


def test_same_input_same_guides_and_the_case_is_left_alone():
    case = load_case(ROOT / "two_head")
    before = copy.deepcopy([np.asarray(g).copy() for g in case.guides]), np.asarray(case.muscle.points).copy()
    a = suggest_guides(case)
    b = suggest_guides(case)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert all(np.array_equal(x, y) for x, y in zip(before[0], case.guides))
    assert np.array_equal(before[1], case.muscle.points)
    assert len(a) == 5 and all(g.shape == (11, 3) for g in a)


def test_an_explicit_top_puts_the_guides_on_that_face():
    case = load_case(ROOT / "box")
    up = suggest_guides(case, top=(0, 0, 1))
    down = suggest_guides(case, top=(0, 0, -1))
    assert np.allclose(np.concatenate(up)[:, 2], 20.0) and np.allclose(np.concatenate(down)[:, 2], 0.0)
    # The box's guides on top span the width evenly, inset from the edges (y in [-20, 20]).
    across = np.array([g[:, 1].mean() for g in up])
    assert np.all(np.abs(np.diff(across) - np.diff(across).mean()) < 0.5) and -20 < across.min() < -10


def test_refusals_are_one_clear_line():
    case = load_case(ROOT / "box")
    with pytest.raises(InputError, match="at least 2 guides"):
        suggest_guides(case, count=1)
    with pytest.raises(InputError, match="END side"):
        suggest_guides(replace(case, areas=[a for a in case.areas if a.side is Side.START]))
    with pytest.raises(InputError, match="not a direction"):
        suggest_guides(case, top=(0, 0, 0))
    with pytest.raises(InputError, match="points from the START to the END"):
        suggest_guides(case, top=(1, 0, 0))


# ------------------------------------------------------------------ the method on suggested guides


@pytest.mark.parametrize("name", SAMPLES)
def test_decomposition_on_suggested_guides_lies_inside_the_muscle(name):
    case, meta, result = suggested(name)
    assert result.n_fibres == meta["expected_fibres_default"]
    need = 0.97 if name == "iliacus" else 0.99  # issue 10: 97 % on the real muscle
    assert_inside(case.muscle, fascicles(result), name, need)  # built tendon runs leave it by design


@pytest.mark.parametrize("name", SAMPLES)
def test_decomposition_on_suggested_guides_ends_on_its_own_areas(name):
    case, _, result = suggested(name)
    assert_ends_on_own_areas(case, result, name)


@pytest.mark.parametrize("name", SAMPLES)
def test_decomposition_on_suggested_guides_keeps_its_spacing_and_bends(name):
    _, meta, result = suggested(name)
    assert_belly_spacing(meta, result, name)
    assert_bends_within_or_reported(result)


def test_two_head_suggestion_fills_both_heads():
    case, _, result = suggested("two_head")
    counts = np.bincount(result.start_area_global, minlength=len(case.areas))
    heads = counts[case.areas_on(Side.START)]
    assert len(heads) == 2 and heads.min() >= 0.25 * result.n_fibres, f"fibres per head: {heads.tolist()}"
    assert result.splits, "the split between the heads was not found"


# ------------------------------------------------------------------ the command line


def _cli(*args):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "musclegui.cli", *map(str, args)], capture_output=True,
                          text=True, timeout=300)


def test_cli_auto_guides_on_a_folder_without_guides(tmp_path):
    import shutil

    for f in (ROOT / "two_head").glob("*.vtk"):
        if not f.name.startswith("f"):
            shutil.copy(f, tmp_path / f.name)
    run = _cli(tmp_path, "--auto-guides", 6, "--report", tmp_path / "r.json", "-q")
    assert run.returncode == 0, run.stderr
    assert json.loads((tmp_path / "r.json").read_text())["counts"]["fibres"] == (5 * 5 + 1) * 6 + 8
    written = sorted(p.name for p in (tmp_path / "suggested").glob("f*.vtk"))
    assert written == [f"f{i}.vtk" for i in range(6)]
    assert not list(tmp_path.glob("f*.vtk")), "suggestions must not be written as the case's own guides"
    # The written guides are the ones suggested.
    from musclegui.core.io.mesh_files import load_polyline

    case = load_case(tmp_path)
    for i, g in enumerate(suggest_guides(case, 6, 10)):
        assert np.allclose(load_polyline(tmp_path / "suggested" / f"f{i}.vtk"), g, atol=1e-5)
    # A second run with fewer guides leaves no stale suggestion behind.
    assert _cli(tmp_path, "--auto-guides", 4, "-q").returncode == 0
    assert sorted(p.name for p in (tmp_path / "suggested").glob("f*.vtk")) == [f"f{i}.vtk" for i in range(4)]


def test_cli_auto_guides_replaces_but_never_touches_the_drawn_guides(tmp_path):
    import hashlib
    import shutil

    shutil.copytree(ROOT / "box", tmp_path / "box")
    folder = tmp_path / "box"
    before = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.glob("f*.vtk")}
    run = _cli(folder, "--auto-guides", 3)
    assert run.returncode == 0, run.stderr
    assert "3 suggested guide fibres in place of the folder's 5" in run.stderr
    assert {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.glob("f*.vtk")} == before
    assert run.stdout.startswith(f"{(5 * 2 + 1) * 6 + 8} fibres")


@pytest.mark.parametrize("bad", ["1", "x", "0"])
def test_cli_auto_guides_refuses_a_bad_count_in_one_line(bad, tmp_path):
    run = _cli(ROOT / "box", "--auto-guides", bad, "-o", tmp_path / "o.vtk")
    assert run.returncode == 2 and len(run.stderr.strip().splitlines()) == 1 and "--auto-guides" in run.stderr


@pytest.mark.parametrize("count", [5, 6])
def test_suggested_guides_keep_off_the_slopes_between_heads(count):
    """No suggested guide lies so near the cleft between two_head's heads that a split's edge is at it."""
    case = load_case(ROOT / "two_head")
    guides = suggest_guides(case, count=count)
    result = decompose(replace(case, guides=guides, guide_paths=[]), Parameters(seed=0))
    assert result.splits
    assert not [n for n in result.notices if n.code == "split-at-guide"]
