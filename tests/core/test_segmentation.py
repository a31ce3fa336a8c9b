"""Label maps to surfaces: NRRD, Slicer .seg.nrrd and NIfTI (issue 11.3)."""

from __future__ import annotations

import gzip
import struct
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

from musclegui.core import load_case
from musclegui.core.errors import InputError
from musclegui.core.io.segmentation import load_segmentation
from musclegui.core.mesh.voxels import inside_voxels

nrrd = pytest.importorskip("nrrd")

SAMPLES = Path(__file__).resolve().parents[2] / "resources" / "samples"
H = 0.5  # voxel size, mm


def voxelize(mesh: pv.PolyData, origin, dims, h: float = H) -> np.ndarray:
    """(I, J, K) uint8 array, 1 where the voxel centre origin + h * ijk is inside ``mesh`` (VTK's stencil)."""
    return inside_voxels(mesh, origin, dims, h).astype(np.uint8, order="C")


def grid_for(mesh: pv.PolyData, h: float = H):
    lo = np.array(mesh.bounds[::2]) - 2.0
    hi = np.array(mesh.bounds[1::2]) + 2.0
    return lo, tuple((np.ceil((hi - lo) / h) + 1).astype(int))


def rotation(axis, degrees) -> np.ndarray:
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    t = np.radians(degrees)
    return np.eye(3) + np.sin(t) * k + (1 - np.cos(t)) * k @ k


def assert_matches(surface: pv.PolyData, muscle: pv.PolyData, h: float = H):
    assert surface.n_cells > 1000 and surface.n_open_edges == 0 and surface.is_manifold
    distance = np.abs(surface.compute_implicit_distance(muscle)["implicit_distance"])
    assert np.percentile(distance, 95) < h
    assert surface.volume == pytest.approx(muscle.volume, rel=0.03)
    # outward normals: the signed volume is positive
    faces = surface.faces.reshape(-1, 4)[:, 1:]
    p = np.asarray(surface.points)
    signed = np.einsum("ij,ij->i", p[faces[:, 0]], np.cross(p[faces[:, 1]], p[faces[:, 2]])).sum() / 6
    assert signed == pytest.approx(surface.volume, rel=1e-6)


@pytest.fixture(scope="module")
def muscle():
    return load_case(SAMPLES / "half_ring").muscle


def test_nrrd_surface_within_a_voxel(tmp_path, muscle):
    lo, dims = grid_for(muscle)
    labels = voxelize(muscle, lo, dims) * 3
    nrrd.write(str(tmp_path / "m.nrrd"), labels, {"space": "left-posterior-superior",
                                                  "space directions": np.eye(3) * H, "space origin": lo})
    surfaces = load_segmentation(tmp_path / "m.nrrd")
    assert list(surfaces) == [3]
    assert_matches(surfaces[3], muscle)


def test_rotated_direction_matrix_gives_the_same_world_surface(tmp_path, muscle):
    r = rotation([1, 2, 0.5], 37.0)
    centre = np.array(muscle.center)
    # The image grid is rotated by r: voxelize the muscle in the grid's own axes.
    local = muscle.copy()
    local.points = (np.asarray(muscle.points) - centre) @ r  # r^T (p - c)
    lo, dims = grid_for(local)
    labels = voxelize(local, lo, dims)
    origin = centre + r @ lo
    nrrd.write(str(tmp_path / "rot.nrrd"), labels, {"space": "left-posterior-superior",
                                                    "space directions": (r * H).T, "space origin": origin})
    assert_matches(load_segmentation(tmp_path / "rot.nrrd")[1], muscle)
    # the same, stored in RAS: converted
    ras = np.diag([-1.0, -1.0, 1.0])
    nrrd.write(str(tmp_path / "ras.nrrd"), labels, {"space": "right-anterior-superior",
                                                    "space directions": (ras @ r * H).T,
                                                    "space origin": ras @ origin})
    assert_matches(load_segmentation(tmp_path / "ras.nrrd")[1], muscle)


def write_nifti(path: Path, labels: np.ndarray, sform: np.ndarray, pixdim) -> None:
    """A NIfTI-1 file written byte by byte (independently of VTK): sform only, uint8 data."""
    header = bytearray(348)
    struct.pack_into("<i", header, 0, 348)
    struct.pack_into("<8h", header, 40, 3, *labels.shape, 1, 1, 1, 1)
    struct.pack_into("<hh", header, 70, 2, 8)  # DT_UINT8, 8 bits
    struct.pack_into("<8f", header, 76, 1.0, *pixdim, 0, 0, 0, 0)
    struct.pack_into("<f", header, 108, 352.0)  # vox_offset
    struct.pack_into("<f", header, 112, 1.0)  # scl_slope
    struct.pack_into("<hh", header, 252, 0, 2)  # qform_code unknown, sform_code aligned
    struct.pack_into("<12f", header, 280, *sform[:3].ravel())
    header[344:348] = b"n+1\0"
    data = bytes(header) + b"\0\0\0\0" + np.asfortranarray(labels).tobytes(order="F")
    if path.name.endswith(".gz"):
        data = gzip.compress(data)
    path.write_bytes(data)


@pytest.mark.parametrize("name", ["m.nii", "m.nii.gz"])
def test_nifti_sform_is_ras_and_converted(tmp_path, muscle, name):
    r = rotation([0.3, -1, 0.2], -25.0)
    centre = np.array(muscle.center)
    local = muscle.copy()
    local.points = (np.asarray(muscle.points) - centre) @ r
    lo, dims = grid_for(local)
    labels = voxelize(local, lo, dims) * 7
    # LPS world = centre + r (lo + H ijk); NIfTI stores RAS, and the x flip makes the matrix left-handed.
    flip = np.diag([-1.0, 1.0, 1.0])  # i axis stored reversed, as many scanners do
    labels = labels[::-1]
    lps = np.eye(4)
    lps[:3, :3] = r * H @ flip
    lps[:3, 3] = centre + r @ (lo + np.array([H * (dims[0] - 1), 0, 0]))  # world of the first stored voxel
    sform = np.diag([-1.0, -1.0, 1.0, 1.0]) @ lps
    write_nifti(tmp_path / name, labels, sform, (H, H, H))
    surfaces = load_segmentation(tmp_path / name)
    assert list(surfaces) == [7]
    assert_matches(surfaces[7], muscle)


def test_seg_nrrd_names_and_layers(tmp_path):
    a = pv.Sphere(radius=6, center=(0, 0, 0), theta_resolution=60, phi_resolution=60)
    b = pv.Cube(center=(15, 0, 0), x_length=10, y_length=8, z_length=8).triangulate().subdivide(3)
    c = pv.Sphere(radius=4, center=(3, 0, 0), theta_resolution=60, phi_resolution=60)  # overlaps a
    both = a.merge(b).merge(c)
    lo, dims = grid_for(both)
    layer0 = voxelize(a, lo, dims) * 1 + voxelize(b, lo, dims) * 2
    layer1 = voxelize(c, lo, dims) * 1
    header = {"space": "left-posterior-superior", "kinds": ["list", "domain", "domain", "domain"],
              "space directions": [[np.nan] * 3, [H, 0, 0], [0, H, 0], [0, 0, H]], "space origin": lo,
              "Segment0_ID": "Segment_1", "Segment0_Name": "biceps", "Segment0_LabelValue": "1",
              "Segment0_Layer": "0", "Segment1_ID": "Segment_2", "Segment1_Name": "humerus",
              "Segment1_LabelValue": "2", "Segment1_Layer": "0", "Segment2_ID": "Segment_3",
              "Segment2_Name": "radius", "Segment2_LabelValue": "1", "Segment2_Layer": "1"}
    nrrd.write(str(tmp_path / "s.seg.nrrd"), np.stack([layer0, layer1]), header)
    surfaces = load_segmentation(tmp_path / "s.seg.nrrd")
    assert sorted(surfaces) == ["biceps", "humerus", "radius"]
    assert surfaces["biceps"].volume == pytest.approx(a.volume, rel=0.03)
    assert surfaces["humerus"].volume == pytest.approx(b.volume, rel=0.03)
    assert surfaces["radius"].volume == pytest.approx(c.volume, rel=0.05)
    assert np.allclose(surfaces["radius"].center, (3, 0, 0), atol=H)
    assert list(surfaces["radius"].field_data["layer"]) == [1]


def test_bad_label_maps_name_the_file(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_segmentation(tmp_path / "none.nrrd")
    (tmp_path / "x.mha").write_text("x")
    with pytest.raises(InputError, match="must be .nrrd"):
        load_segmentation(tmp_path / "x.mha")
    (tmp_path / "bad.nrrd").write_bytes(b"NRRD0004\ntype: garbage\n\n")
    with pytest.raises(InputError, match="bad.nrrd: cannot read"):
        load_segmentation(tmp_path / "bad.nrrd")
    (tmp_path / "bad.nii").write_bytes(b"\0" * 400)
    with pytest.raises(InputError, match="bad.nii"):
        load_segmentation(tmp_path / "bad.nii")
    nrrd.write(str(tmp_path / "empty.nrrd"), np.zeros((4, 4, 4), np.uint8))
    with pytest.raises(InputError, match="empty.nrrd: the label map has no labels"):
        load_segmentation(tmp_path / "empty.nrrd")
    nrrd.write(str(tmp_path / "float.nrrd"), np.full((4, 4, 4), 0.5))
    with pytest.raises(InputError, match="not integer labels"):
        load_segmentation(tmp_path / "float.nrrd")


def test_nrrd_without_space_uses_spacings_and_decimation_keeps_the_volume(tmp_path):
    labels = np.zeros((24, 24, 12), np.uint8)
    labels[4:20, 4:20, 3:9] = 4  # 8 x 8 x 12 mm at spacings 0.5, 0.5, 2
    nrrd.write(str(tmp_path / "s.nrrd"), labels, {"spacings": [0.5, 0.5, 2.0]})
    full = load_segmentation(tmp_path / "s.nrrd")[4]
    # the box's faces sit half a voxel outside the labelled voxel centres
    assert np.allclose(full.bounds, (1.75, 9.75, 1.75, 9.75, 5.0, 17.0), atol=0.5)
    assert full.volume == pytest.approx(8 * 8 * 12, rel=0.05)
    half = load_segmentation(tmp_path / "s.nrrd", decimate=0.5)[4]
    assert half.n_cells < 0.6 * full.n_cells and half.n_open_edges == 0
    assert half.volume == pytest.approx(full.volume, rel=0.03)
    with pytest.raises(ValueError, match="decimate"):
        load_segmentation(tmp_path / "s.nrrd", decimate=1.0)


def _two_spheres(tmp_path):
    a = pv.Sphere(radius=6, center=(0, 0, 0), theta_resolution=40, phi_resolution=40)
    b = pv.Sphere(radius=4, center=(16, 0, 0), theta_resolution=40, phi_resolution=40)
    lo, dims = grid_for(a.merge(b))
    return a, b, lo, dims


def test_a_seg_nrrd_of_slicer_4_10_reads_each_layer_as_its_segment(tmp_path):
    # Slicer <= 4.10: no _LabelValue or _Layer keys; each segment is a layer of 1s.
    a, b, lo, dims = _two_spheres(tmp_path)
    layers = np.stack([voxelize(a, lo, dims), voxelize(b, lo, dims)]).astype(np.uint8)
    header = {"space": "left-posterior-superior", "kinds": ["list", "domain", "domain", "domain"],
              "space directions": [[np.nan] * 3, [H, 0, 0], [0, H, 0], [0, 0, H]], "space origin": lo,
              "Segment0_ID": "Segment_1", "Segment0_Name": "muscle",
              "Segment1_ID": "Segment_2", "Segment1_Name": "bone"}
    nrrd.write(str(tmp_path / "old.seg.nrrd"), layers, header)
    surfaces = load_segmentation(tmp_path / "old.seg.nrrd")
    assert sorted(surfaces) == ["bone", "muscle"]
    assert surfaces["muscle"].volume == pytest.approx(a.volume, rel=0.05)
    assert surfaces["bone"].volume == pytest.approx(b.volume, rel=0.08)


def test_two_segments_of_one_name_are_both_kept_and_told_apart(tmp_path):
    from musclegui.core.io.segmentation import repeated_names

    a, b, lo, dims = _two_spheres(tmp_path)
    labels = (voxelize(a, lo, dims) * 1 + voxelize(b, lo, dims) * 2).astype(np.uint8)
    header = {"space": "left-posterior-superior", "space directions": [[H, 0, 0], [0, H, 0], [0, 0, H]],
              "space origin": lo,
              "Segment0_ID": "S1", "Segment0_Name": "Segment", "Segment0_LabelValue": "1", "Segment0_Layer": "0",
              "Segment1_ID": "S2", "Segment1_Name": "Segment", "Segment1_LabelValue": "2", "Segment1_Layer": "0"}
    nrrd.write(str(tmp_path / "dup.seg.nrrd"), labels, header)
    surfaces = load_segmentation(tmp_path / "dup.seg.nrrd")
    assert sorted(surfaces) == ["Segment", "Segment (2)"]
    assert surfaces["Segment"].volume == pytest.approx(a.volume, rel=0.05)
    assert surfaces["Segment (2)"].volume == pytest.approx(b.volume, rel=0.08)
    assert repeated_names(surfaces) == ["Segment (2)"]


@pytest.mark.parametrize("kind", ["many", "negative"])
def test_an_intensity_volume_is_refused_in_one_line(tmp_path, kind):
    rng = np.random.default_rng(0)
    if kind == "many":
        volume = rng.integers(0, 3000, size=(40, 40, 40)).astype(np.int16)    # a CT's spread of values
    else:
        volume = np.full((20, 20, 20), -1000, dtype=np.int16)
        volume[5:15, 5:15, 5:15] = 40
    nrrd.write(str(tmp_path / "ct.nrrd"), volume, {"space": "left-posterior-superior",
                                                  "space directions": np.eye(3), "space origin": np.zeros(3)})
    with pytest.raises(InputError, match="intensity image") as info:
        load_segmentation(tmp_path / "ct.nrrd")
    assert info.value.path == tmp_path / "ct.nrrd"


@pytest.mark.parametrize("damage", ["cut", "garbage header", "huge dims"])
def test_a_damaged_nifti_is_an_input_error_read_in_the_child(tmp_path, damage):
    # VTK's NIfTI reader is native code: it runs in the reading child, so a damaged file is an error
    # here, whatever the reader does with it there.
    labels = np.zeros((20, 20, 20), np.uint8)
    labels[5:15, 5:15, 5:15] = 1
    path = tmp_path / "m.nii"
    write_nifti(path, labels, np.eye(4), (1.0, 1.0, 1.0))
    blob = bytearray(path.read_bytes())
    if damage == "cut":
        blob = blob[: 352 + 1000]
    elif damage == "garbage header":
        blob[40:56] = b"\xff" * 16
    else:
        struct.pack_into("<8h", blob, 40, 3, 32000, 32000, 32000, 1, 1, 1, 1)
    path.write_bytes(bytes(blob))
    with pytest.raises(InputError) as info:
        load_segmentation(path)
    assert info.value.path == path
