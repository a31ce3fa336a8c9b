"""Geometry of the two anatomy-like samples, ``two_origin`` and ``fan``.

The committed folders in ``resources/samples`` are read back and measured
(areas by cutting them out of their bones, gaps by closest-point queries,
inside/outside by the engine's mesh query); the generator is checked to
rebuild them bit for bit. Engine results on these cases are tested elsewhere.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

from musclegui.core.method.areas import cut_out_area
from musclegui.core.mesh.closest import cell_locator, closest_points
from musclegui.core.mesh.geometry import mesh_query
from musclegui.core.io.case_folder import load_case
from musclegui.samples.case import write_case
from musclegui.samples.generate import build
from musclegui.samples.geometry import edge_report

ROOT = Path(__file__).resolve().parents[2]
SAMPLES_DIR = ROOT / "resources" / "samples"
NAMES = ["two_origin", "fan"]


def read(name: str, file: str) -> pv.PolyData:
    return pv.read(SAMPLES_DIR / name / file)


def meta(name: str) -> dict:
    return json.loads((SAMPLES_DIR / name / "sample.json").read_text())


def distance(surface: pv.PolyData, points) -> np.ndarray:
    """Unsigned distance of points to a triangle surface (closest point on its triangles)."""
    return closest_points(cell_locator(surface), np.asarray(points, dtype=float).reshape(-1, 3))[2]


def guides(name: str) -> np.ndarray:
    return np.stack([np.asarray(read(name, f"f{i}.vtk").points) for i in range(meta(name)["n_guides"])])


@pytest.fixture(scope="module")
def built():
    """Each sample built twice, independently."""
    return {name: (build(name), build(name)) for name in NAMES}


def _arrays(case):
    out = {"m0": np.asarray(case.muscle.points), "m0_faces": np.asarray(case.muscle.faces)}
    out.update({f"f{i}": g for i, g in enumerate(case.guides)})
    for prefix, items in (("a", case.start), ("b", case.end)):
        for i, a in enumerate(items):
            out[f"{prefix}b{i}"] = np.asarray(a.bone.points)
            out[f"{prefix}b{i}_faces"] = np.asarray(a.bone.faces)
            out[f"{prefix}o{i}"] = np.asarray(a.outline)
    return out


# --------------------------------------------------------------------------
# both samples
# --------------------------------------------------------------------------

@pytest.mark.parametrize("name", NAMES)
def test_generator_is_deterministic(name, built):
    one, two = (_arrays(c) for c in built[name])
    assert one.keys() == two.keys()
    for key in one:
        assert np.array_equal(one[key], two[key]), f"{name}: {key} differs between two builds"


@pytest.mark.parametrize("name", NAMES)
def test_committed_files_match_the_generator(name, built, tmp_path):
    folder = write_case(tmp_path / name, built[name][0])
    committed = sorted(p.name for p in (SAMPLES_DIR / name).glob("*.vtk"))
    assert committed == sorted(p.name for p in folder.glob("*.vtk"))
    for file in committed:
        new, old = pv.read(folder / file), read(name, file)
        assert np.array_equal(np.asarray(new.points), np.asarray(old.points)), f"{name}/{file}: points differ"
        assert np.array_equal(np.asarray(new.faces), np.asarray(old.faces)), f"{name}/{file}: triangles differ"
        assert np.array_equal(np.asarray(new.lines), np.asarray(old.lines)), f"{name}/{file}: lines differ"
    assert json.loads((folder / "sample.json").read_text()) == meta(name)
    # The engine's reader agrees on the points (the case is LPS, untagged).
    case = load_case(SAMPLES_DIR / name)
    for i, g in enumerate(case.guides):
        assert np.array_equal(np.asarray(g), np.asarray(read(name, f"f{i}.vtk").points))


@pytest.mark.parametrize("name", NAMES)
def test_muscle_is_closed_manifold_outward_and_small(name):
    muscle = read(name, "m0.vtk").triangulate()
    rep = edge_report(muscle)
    assert rep["boundary_edges"] == rep["nonmanifold_edges"] == rep["misoriented_edges"] == 0, rep
    assert rep["shells"] == 1 and rep["volume"] > 0, rep
    assert muscle.n_cells <= 12000
    for bone in sorted((SAMPLES_DIR / name).glob("[ab]b*.vtk")):
        b = pv.read(bone)
        assert b.n_cells <= 4000, bone.name
        r = edge_report(b)
        assert r["boundary_edges"] == r["nonmanifold_edges"] == 0 and r["shells"] == 1 and r["volume"] > 0
    total = sum(p.stat().st_size for p in (SAMPLES_DIR / name).iterdir())
    assert total < 1.5e6


# --------------------------------------------------------------------------
# two_origin
# --------------------------------------------------------------------------

def test_two_origin_area_shares_are_80_20():
    areas = [cut_out_area(read("two_origin", f"ab{i}.vtk"), np.asarray(read("two_origin", f"ao{i}.vtk").points)).area
             for i in (0, 1)]
    share = areas[1] / sum(areas)
    assert abs(share - 0.2) <= 0.015, areas
    assert meta("two_origin")["origin_shares"] == {"0": round(1 - share, 3), "1": round(share, 3)}


def test_two_origin_small_origin_is_5_to_8_mm_off_the_muscle():
    muscle = read("two_origin", "m0.vtk")
    ring = np.asarray(read("two_origin", "ao1.vtk").points)
    patch = cut_out_area(read("two_origin", "ab1.vtk"), ring).mesh
    d = np.concatenate([distance(muscle, ring), distance(muscle, patch.points)])
    assert 5.0 <= d.min() <= 8.0, d.min()
    assert meta("two_origin")["small_origin_gap_mm"] == pytest.approx(d.min(), abs=1e-3)
    # ... and lies behind the muscle's lateral (+y) START corner, not its middle.
    centre = ring.mean(axis=0)
    y = np.asarray(muscle.points)[:, 1]
    assert centre[1] > y.min() + 0.7 * np.ptp(y)
    # The large origin is where the muscle touches its bone.
    ring0 = np.asarray(read("two_origin", "ao0.vtk").points)
    assert distance(muscle, ring0).max() < 3.0


def test_two_origin_line_insertion_lies_on_the_shaft_along_the_edge():
    shaft, muscle = read("two_origin", "bb0.vtk"), read("two_origin", "m0.vtk")
    line = read("two_origin", "bo0.vtk")
    assert line.n_lines == 1 and line.n_points == 11
    ids = np.asarray(line.lines)
    assert ids[0] == 11 and list(ids[1:]) == list(range(11)), "the line must be open, its first point not repeated"
    pts = np.asarray(line.points)
    assert distance(shaft, pts).max() <= 1e-9
    assert not np.allclose(pts[0], pts[-1])
    # Along the muscle's edge, which is pressed onto the shaft.
    assert distance(muscle, pts).max() < 1.0
    entry = meta("two_origin")["line_attachments"][0]
    assert entry["side"] == "end" and entry["index"] == 0 and entry["band_width_mm"] == 3.0
    assert np.allclose(entry["points"], pts, atol=1e-12)
    length = np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()
    assert entry["length_mm"] == pytest.approx(length, abs=1e-3)
    assert 50.0 <= length <= 80.0
    # The line spans most of the edge: compare extents along the line's direction.
    u = (pts[-1] - pts[0]) / np.linalg.norm(pts[-1] - pts[0])
    mp = np.asarray(muscle.points)
    edge = mp[distance(shaft, mp) < 0.05]
    assert len(edge) > 20, "the muscle's edge does not touch the shaft"
    assert (pts[-1] - pts[0]) @ u >= 0.7 * np.ptp(edge @ u)
    # The edge is thin: all of its contact lies within the 3 mm band around the line.
    dense = np.concatenate([a + np.linspace(0, 1, 50, endpoint=False)[:, None] * (b - a)
                            for a, b in zip(pts[:-1], pts[1:])] + [pts[-1:]])
    near = np.min(np.linalg.norm(edge[:, None, :] - dense[None, :, :], axis=2), axis=1)
    reach = (edge - pts[0]) @ u
    within = (reach > 0.5) & (reach < (pts[-1] - pts[0]) @ u - 0.5)
    assert near[within].max() < entry["band_width_mm"]


# --------------------------------------------------------------------------
# fan
# --------------------------------------------------------------------------

def test_fan_insertion_is_5_mm_beyond_the_tip():
    muscle = read("fan", "m0.vtk")
    ring = np.asarray(read("fan", "bo0.vtk").points)
    patch = cut_out_area(read("fan", "bb0.vtk"), ring).mesh
    d = np.concatenate([distance(muscle, ring), distance(muscle, patch.points)])
    assert 4.5 <= d.min() and d.max() <= 5.5, (d.min(), d.max())
    assert meta("fan")["insertion_gap_mm"] == pytest.approx(d.min(), abs=1e-3)
    assert not mesh_query(muscle).contains(patch.points).any()


def test_fan_is_broad_at_start_and_narrow_at_end():
    g = guides("fan")
    muscle = read("fan", "m0.vtk")
    # Width across at the first and last stations, from the guides' spread and the muscle's bounds.
    first, last = np.ptp(g[:, 0], axis=0), np.ptp(g[:, -1], axis=0)
    assert np.linalg.norm(first) > 3 * np.linalg.norm(last)
    assert 80.0 <= np.ptp(np.asarray(muscle.points)[:, 1]) <= 100.0


def test_fan_midline_turns_by_30_degrees_or_more():
    mid = guides("fan").mean(axis=0)
    a, b = mid[1] - mid[0], mid[-1] - mid[-2]
    turn = np.degrees(np.arccos(a @ b / np.linalg.norm(a) / np.linalg.norm(b)))
    assert 30.0 <= turn <= 50.0, turn


def test_fan_chord_from_middle_to_end_leaves_through_the_concave_side():
    muscle = read("fan", "m0.vtk")
    g = guides("fan")
    start = g[:, g.shape[1] // 2].mean(axis=0)
    end = np.asarray(read("fan", "bo0.vtk").points).mean(axis=0)
    t = np.linspace(0.05, 0.95, 91)
    inside = mesh_query(muscle).contains(start + t[:, None] * (end - start))
    # It runs outside (over the top, concave face) and then back into the
    # muscle before the END: a straight muscle would keep it inside.
    first_out = np.flatnonzero(~inside)
    assert len(first_out), "the chord never leaves the muscle"
    assert inside[first_out[0]:].any(), "the chord leaves the muscle but never comes back in before the END"
    # Outside by more than a rounding error: at least 1.5 mm somewhere.
    sd = mesh_query(muscle).signed_distance(start + t[:, None] * (end - start))
    assert sd[: np.flatnonzero(inside[first_out[0]:])[0] + first_out[0]].max() > 1.5


def test_fan_lies_in_its_bowl():
    muscle, bowl = read("fan", "m0.vtk"), read("fan", "ab0.vtk")
    ring = np.asarray(read("fan", "ao0.vtk").points)
    assert distance(bowl, ring).max() <= 1e-9
    # The ring is on the concave face, close under the muscle's edge (2 mm outside the contact).
    assert distance(muscle, ring).max() < 4.0
    # The muscle's bottom touches the bowl over a large patch and never goes into it.
    mp = np.asarray(muscle.points)
    d = distance(bowl, mp)
    assert np.sum(d < 0.05) > 500
    # (Vertices on the sphere lie up to 0.02 mm beyond the bowl's flat facets.)
    assert not mesh_query(bowl).contains(mp[d > 0.05]).any()
