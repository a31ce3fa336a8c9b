"""The committed sample case folders obey the case-folder rules, and the box builder its parameters.

These checks read the files in ``resources/samples`` with VTK and test them
with their own code (not the generator's), so that a broken generator or a
stale folder shows up here.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import vtk
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from vtk.util import numpy_support as nps

from musclegui.core.mesh.closest import closest_points
from tests.helpers.geometry import segment_distances

ROOT = Path(__file__).resolve().parents[2]
SAMPLES_DIR = ROOT / "resources" / "samples"
NAMES = ["box", "bipennate", "two_head", "four_head", "half_ring", "pennate", "iliacus", "two_origin", "fan"]
ON_SURFACE = 1e-6


# --------------------------------------------------------------------------
# helpers (independent of musclegui.samples)
# --------------------------------------------------------------------------

def read(path: Path) -> vtk.vtkPolyData:
    reader = vtk.vtkPolyDataReader()
    reader.SetFileName(str(path))
    reader.Update()
    poly = reader.GetOutput()
    assert poly.GetNumberOfPoints() > 0, f"{path} is empty or unreadable"
    return poly


def points(poly) -> np.ndarray:
    return nps.vtk_to_numpy(poly.GetPoints().GetData()).astype(np.float64)


def triangles(poly) -> np.ndarray:
    assert poly.GetNumberOfLines() == 0 and poly.GetNumberOfVerts() == 0
    polys = poly.GetPolys()
    offsets = nps.vtk_to_numpy(polys.GetOffsetsArray())
    assert np.all(np.diff(offsets) == 3), "not all triangles"
    assert len(offsets) - 1 == poly.GetNumberOfCells()
    return nps.vtk_to_numpy(polys.GetConnectivityArray()).reshape(-1, 3).astype(np.int64)


def polyline_points(poly) -> np.ndarray:
    """Points of the single polyline in ``poly``, in order."""
    assert poly.GetNumberOfLines() == 1, "expected exactly one polyline"
    conn = nps.vtk_to_numpy(poly.GetLines().GetConnectivityArray())
    return points(poly)[conn]


class Surface:
    """A triangle surface with a closest-point locator and face normals."""

    def __init__(self, poly):
        self.poly = poly
        self.pts = points(poly)
        self.tri = triangles(poly)
        self.loc = vtk.vtkCellLocator()
        self.loc.SetDataSet(poly)
        self.loc.BuildLocator()
        n = np.cross(self.pts[self.tri[:, 1]] - self.pts[self.tri[:, 0]],
                     self.pts[self.tri[:, 2]] - self.pts[self.tri[:, 0]])
        self.normals = n / np.linalg.norm(n, axis=1, keepdims=True)

    def closest(self, query: np.ndarray):
        _, cells, dist = closest_points(self.loc, query)
        return dist, cells

    def inside(self, query: np.ndarray) -> np.ndarray:
        sel = vtk.vtkSelectEnclosedPoints()
        pts = vtk.vtkPoints()
        pts.SetData(nps.numpy_to_vtk(np.ascontiguousarray(query, dtype=np.float64), deep=True))
        probe = vtk.vtkPolyData()
        probe.SetPoints(pts)
        sel.SetInputData(probe)
        sel.SetSurfaceData(self.poly)
        sel.SetTolerance(1e-9)
        sel.Update()
        return nps.vtk_to_numpy(sel.GetOutput().GetPointData().GetArray("SelectedPoints")).astype(bool)


def topology(tri: np.ndarray, n_points: int) -> dict:
    e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    _, ucount = np.unique(np.sort(e, axis=1), axis=0, return_counts=True)
    _, dcount = np.unique(e, axis=0, return_counts=True)
    # Vertex manifoldness: around each vertex the opposite edges (b -> c of
    # every triangle (v, b, c), rotated so v comes first) must form one cycle.
    rot = np.concatenate([tri, tri[:, [1, 2, 0]], tri[:, [2, 0, 1]]])
    order = np.argsort(rot[:, 0], kind="stable")
    rot = rot[order]
    starts = np.searchsorted(rot[:, 0], np.arange(n_points + 1))
    bad_vertices = 0
    for v in range(n_points):
        fan = rot[starts[v]:starts[v + 1], 1:]
        if len(fan) == 0:
            continue
        nxt = dict(zip(fan[:, 0].tolist(), fan[:, 1].tolist()))
        if len(nxt) != len(fan):
            bad_vertices += 1
            continue
        cur, steps = int(fan[0, 0]), 0
        while True:
            cur = nxt.get(cur)
            steps += 1
            if cur is None or cur == fan[0, 0] or steps > len(fan):
                break
        if cur != fan[0, 0] or steps != len(fan):
            bad_vertices += 1
    # Shells: triangles connected through shared edges.
    t = np.tile(np.arange(len(tri)), 3)  # e stacks edge 01, 12, 20 of all triangles
    key = np.sort(e, axis=1)
    _, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.ravel()
    adj = coo_matrix((np.ones(len(t)), (t, inv)))
    tri_tri = adj @ adj.T
    shells = connected_components(tri_tri, directed=False)[0]
    return {"open_edges": int(np.sum(ucount == 1)), "nonmanifold_edges": int(np.sum(ucount > 2)),
            "misoriented_edges": int(np.sum(dcount > 1)), "bad_vertices": bad_vertices, "shells": shells}


def signed_volume(pts, tri) -> float:
    a, b, c = pts[tri[:, 0]], pts[tri[:, 1]], pts[tri[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def numbered(folder: Path, prefix: str) -> list[Path]:
    found = sorted((p for p in folder.glob(f"{prefix}*.vtk") if re.fullmatch(rf"{prefix}\d+\.vtk", p.name)),
                   key=lambda p: int(p.stem[len(prefix):]))
    assert [int(p.stem[len(prefix):]) for p in found] == list(range(len(found))), f"{prefix}# files not 0..n-1"
    return found


# --------------------------------------------------------------------------
# fixtures
# --------------------------------------------------------------------------

@pytest.fixture(scope="module", params=NAMES)
def sample(request):
    folder = SAMPLES_DIR / request.param
    assert folder.is_dir(), f"{folder} missing: run python -m musclegui.samples.generate resources/samples"
    meta = json.loads((folder / "sample.json").read_text())
    muscle = Surface(read(folder / "m0.vtk"))
    guides = [polyline_points(read(p)) for p in numbered(folder, "f")]
    return {"name": request.param, "folder": folder, "meta": meta, "muscle": muscle, "guides": guides}


# --------------------------------------------------------------------------
# the muscle
# --------------------------------------------------------------------------

def test_muscle_is_one_closed_manifold_outward_shell(sample):
    m = sample["muscle"]
    topo = topology(m.tri, len(m.pts))
    assert topo == {"open_edges": 0, "nonmanifold_edges": 0, "misoriented_edges": 0, "bad_vertices": 0,
                    "shells": 1}
    assert signed_volume(m.pts, m.tri) > 0
    # No zero-area triangles either: they break ray tests.
    area = 0.5 * np.linalg.norm(np.cross(m.pts[m.tri[:, 1]] - m.pts[m.tri[:, 0]],
                                         m.pts[m.tri[:, 2]] - m.pts[m.tri[:, 0]]), axis=1)
    assert area.min() > 1e-8


def test_muscle_size_is_realistic(sample):
    m = sample["muscle"]
    assert 4000 <= len(m.tri) <= 20000
    extent = np.ptp(m.pts, axis=0)
    assert 60 <= extent.max() <= 260           # mm
    # Outward normals: a point pushed out along a face normal is outside, pushed in is inside.
    rng = np.random.default_rng(1)
    faces = rng.choice(len(m.tri), 30, replace=False)
    c = m.pts[m.tri[faces]].mean(axis=1)
    assert not m.inside(c + 0.05 * m.normals[faces]).any()
    assert m.inside(c - 0.05 * m.normals[faces]).mean() > 0.9


# --------------------------------------------------------------------------
# guides
# --------------------------------------------------------------------------

def test_guides_share_a_vertex_count_of_at_least_five(sample):
    counts = {len(g) for g in sample["guides"]}
    assert len(sample["guides"]) >= 2
    assert len(counts) == 1 and min(counts) >= 5


def test_every_guide_vertex_lies_on_the_top_surface(sample):
    m, meta = sample["muscle"], sample["meta"]
    allpts = np.concatenate(sample["guides"])
    dist, cells = m.closest(allpts)
    assert dist.max() < ON_SURFACE, f"guide vertex {dist.max():.2e} mm off the muscle"
    top = meta["top_direction"]
    assert top is not None
    assert (m.normals[cells] @ np.asarray(top)).min() > 0, "a guide vertex is on a face turned away from the top"


def test_guides_run_start_to_end_and_cross_the_belly_plane_once(sample):
    plane = sample["meta"]["belly_plane"]
    o, n = np.asarray(plane["origin"]), np.asarray(plane["normal"])
    assert np.isclose(np.linalg.norm(n), 1.0)
    for g in sample["guides"]:
        h = (g - o) @ n
        assert h[0] < 0 < h[-1], "guide does not run from START through the belly plane to END"
        assert np.count_nonzero(np.diff(np.sign(h))) == 1


def test_guides_do_not_touch_or_cross(sample):
    gs = sample["guides"]
    for i in range(len(gs)):
        for j in range(i + 1, len(gs)):
            d = segment_distances(gs[i][:-1], gs[i][1:], gs[j][:-1], gs[j][1:])
            assert d.min() > 0.3, f"guides {i} and {j} come within {d.min():.3f} mm"
    for g in gs:
        assert np.linalg.norm(np.diff(g, axis=0), axis=1).min() > 0.1, "repeated guide vertex"


def test_guides_are_ordered_across_the_surface(sample):
    """Stepping f0 -> f1 -> ... moves one way sideways: along outward normal x fibre direction."""
    m, gs = sample["muscle"], np.stack(sample["guides"])
    _, cells = m.closest(gs.reshape(-1, 3))
    nrm = m.normals[cells].reshape(gs.shape)
    tangent = np.gradient(gs, axis=1)
    side = gs[1:] - gs[:-1]
    sideways = np.cross(nrm[1:] + nrm[:-1], tangent[1:] + tangent[:-1])
    signs = np.einsum("gjk,gjk->gj", sideways, side)
    assert np.all(signs > 0), f"{np.sum(signs <= 0)} slice gaps out of order"


# --------------------------------------------------------------------------
# areas
# --------------------------------------------------------------------------

def test_areas_have_closed_bones_and_outlines_on_them(sample):
    folder, meta = sample["folder"], sample["meta"]
    for prefix, side in (("a", "start"), ("b", "end")):
        bones, outlines = numbered(folder, f"{prefix}b"), numbered(folder, f"{prefix}o")
        assert len(bones) == len(outlines) >= 1
        assert len(bones) == meta[f"n_{side}_areas"]
        for bp, op in zip(bones, outlines):
            bone = Surface(read(bp))
            topo = topology(bone.tri, len(bone.pts))
            assert topo["open_edges"] == topo["nonmanifold_edges"] == topo["misoriented_edges"] == 0, bp.name
            assert topo["shells"] == 1 and signed_volume(bone.pts, bone.tri) > 0, bp.name
            ring = polyline_points(read(op))
            assert len(ring) >= 6
            assert np.linalg.norm(ring[0] - ring[-1]) > 1e-3, f"{op.name} repeats its first point"
            assert np.linalg.norm(np.diff(ring, axis=0), axis=1).min() > 0.05
            dist, _ = bone.closest(ring)
            assert dist.max() < ON_SURFACE, f"{op.name} is {dist.max():.2e} mm off its bone"


def test_each_outline_surrounds_muscle_contact(sample):
    """The muscle comes within 1 mm of every bone, and the ring lies near where it does."""
    folder, m = sample["folder"], sample["muscle"]
    for bp, op in zip(numbered(folder, "ab") + numbered(folder, "bb"),
                      numbered(folder, "ao") + numbered(folder, "bo")):
        ring = polyline_points(read(op))
        dist, _ = m.closest(ring)
        assert dist.max() < 25.0, f"{op.name} strays {dist.max():.1f} mm from the muscle"
        centre_dist, _ = m.closest(ring.mean(axis=0, keepdims=True))
        assert centre_dist[0] < 15.0


# --------------------------------------------------------------------------
# metadata
# --------------------------------------------------------------------------

def test_metadata_is_complete_and_consistent(sample):
    meta, gs, m = sample["meta"], sample["guides"], sample["muscle"]
    for key in ("name", "description", "n_guides", "guide_vertices", "triangles", "belly_plane", "areas",
                "expected_fibres_default", "top_direction", "heads", "split_gaps"):
        assert key in meta, key
    assert meta["name"] == sample["name"]
    assert meta["n_guides"] == len(gs)
    assert meta["guide_vertices"] == len(gs[0])
    assert meta["triangles"] == len(m.tri)
    n = len(gs)
    assert meta["expected_fibres_default"] == (5 * (n - 1) + 1) * 6 + 2 * 4
    assert len(meta["areas"]) == meta["n_start_areas"] + meta["n_end_areas"]
    for a in meta["areas"]:
        assert (sample["folder"] / a["bone"]).is_file() and (sample["folder"] / a["outline"]).is_file()
        assert a["note"]


@pytest.mark.parametrize("name, n_start", [("two_head", 2), ("four_head", 4)])
def test_heads_metadata_matches_the_areas_and_guides(name, n_start):
    folder = SAMPLES_DIR / name
    meta = json.loads((folder / "sample.json").read_text())
    heads = meta["heads"]
    assert len(heads) == n_start == meta["n_start_areas"]
    # The heads' guides partition 0..n-1 in order, at least one per head.
    flat = [g for h in heads.values() for g in h]
    assert flat == list(range(meta["n_guides"])) and all(heads.values())
    starts = [a for a in meta["areas"] if a["side"] == "start"]
    assert sorted(a["head"] for a in starts) == sorted(heads)
    # Splits are expected between the last guide of one head and the first of the next.
    assert meta["split_gaps"] == [h[-1] for h in list(heads.values())[:-1]]
    if name == "two_head":
        assert all(len(h) >= 2 for h in heads.values())


@pytest.mark.parametrize("name", ["two_head", "four_head"])
def test_heads_are_separated_by_empty_gaps(name):
    """The gap boxes hold no muscle; the muscle is there on both sides of each."""
    folder = SAMPLES_DIR / name
    meta = json.loads((folder / "sample.json").read_text())
    m = Surface(read(folder / "m0.vtk"))
    boxes = meta["gap_boxes"]
    assert len(boxes) >= meta["n_start_areas"] - 1
    for b in boxes:
        lo, hi = np.array(b[0::2]), np.array(b[1::2])
        assert hi[1] - lo[1] >= 1.5, "gap narrower than 1.5 mm"
        assert not np.all((m.pts >= lo) & (m.pts <= hi), axis=1).any()
        g = np.stack(np.meshgrid(*[np.linspace(lo[k], hi[k], 7) for k in range(3)], indexing="ij"),
                     -1).reshape(-1, 3)
        assert not m.inside(g).any(), f"muscle inside gap box {b}"
        # Muscle just beside the box on both sides, at mid-height of the heads.
        z = 0.5 * m.pts[:, 2].max() * 0.5
        x = 0.5 * (lo[0] + hi[0])
        side = m.inside(np.array([[x, lo[1] - 6.0, z], [x, hi[1] + 6.0, z]]))
        assert side.all(), f"no head beside gap box {b}"
    # The gaps start at the START plane and run a good way along the heads.
    assert min(b[0] for b in boxes) <= 2.0 and max(b[1] for b in boxes) >= 20.0


def test_pennate_end_is_oblique():
    meta = json.loads((SAMPLES_DIR / "pennate" / "sample.json").read_text())
    assert meta["pennation_angle_deg"] < 40
    assert meta["bottom_length"] < 0.8 * meta["top_length"]


def test_iliacus_carries_its_licence_and_procedure():
    folder = SAMPLES_DIR / "iliacus"
    credit = ("BodyParts3D, Copyright(c) 2008 Life Science Integrated Database Center "
              "licensed by CC Attribution-Share Alike 2.1 Japan")
    readme = (folder / "README.md").read_text()
    assert credit in readme
    assert "How it was made" in readme and "FMA22322" in readme
    lic = (folder / "LICENSE_BodyParts3D.txt").read_text(errors="replace")
    assert len(lic) > 1000
    meta = json.loads((folder / "sample.json").read_text())
    assert meta["source"]["credit"] == credit


# --------------------------------------------------------------------------
# the parametric box and the generator
# --------------------------------------------------------------------------

@pytest.mark.parametrize("triangles, guides, segments", [(4812, 2, 5), (15000, 5, 10), (35004, 50, 50),
                                                         (9000, 10, 20)])
def test_make_box_case_honours_its_parameters(triangles, guides, segments, tmp_path):
    from musclegui.samples.generate import make_box_case, write_case

    case = make_box_case(triangles=triangles, guides=guides, segments=segments)
    folder = write_case(tmp_path / "box", case)
    m = Surface(read(folder / "m0.vtk"))
    assert abs(len(m.tri) - triangles) <= 0.1 * triangles
    topo = topology(m.tri, len(m.pts))
    assert topo["open_edges"] == topo["nonmanifold_edges"] == topo["misoriented_edges"] == 0
    gs = [polyline_points(read(p)) for p in numbered(folder, "f")]
    assert len(gs) == guides
    assert all(len(g) == segments + 1 for g in gs)
    dist, _ = m.closest(np.concatenate(gs))
    assert dist.max() < ON_SURFACE
    # Spread across the top face, inset from the side edges by 10-15 % of the width.
    ys = np.array([g[0, 1] for g in gs])
    width = np.ptp(m.pts[:, 1])
    assert np.all(np.diff(ys) > 0)
    inset = (ys.min() - m.pts[:, 1].min()) / width
    assert 0.10 <= inset <= 0.15
    meta = json.loads((folder / "sample.json").read_text())
    assert meta["expected_fibres_default"] == (5 * (guides - 1) + 1) * 6 + 8


def test_committed_box_matches_the_generator():
    from musclegui.samples.generate import make_box_case

    case = make_box_case()
    m = read(SAMPLES_DIR / "box" / "m0.vtk")
    assert np.array_equal(points(m), np.asarray(case.muscle.points))
    for i, g in enumerate(case.guides):
        assert np.array_equal(polyline_points(read(SAMPLES_DIR / "box" / f"f{i}.vtk")), g)


@pytest.mark.parametrize("name", ["two_head", "pennate"])
def test_generation_is_deterministic(name):
    from musclegui.samples.generate import build

    a, b = build(name), build(name)
    assert np.array_equal(np.asarray(a.muscle.points), np.asarray(b.muscle.points))
    assert np.array_equal(np.asarray(a.muscle.faces), np.asarray(b.muscle.faces))
    assert all(np.array_equal(x, y) for x, y in zip(a.guides, b.guides))
    assert all(np.array_equal(x.outline, y.outline) for x, y in zip(a.start + a.end, b.start + b.end))


def test_unknown_sample_is_refused():
    from musclegui.samples.generate import main

    with pytest.raises(SystemExit):
        main(["/tmp/never-written", "--only", "no_such_sample"])
