"""Fuzz the volume-mesh and label-map readers: a damaged file gives a clean InputError or a sound result.

Issue 24, item 6. Two families, each in the style of ``test_fuzz_loaders.py``:

- volume meshes, read by :func:`musclegui.core.io.mesh_files.read_unstructured_grid`: legacy
  ``.vtk`` unstructured grids (VTK 4.2 and 5.1, binary and ASCII), ``.vtu`` (ASCII, inline
  binary, appended raw and base64, uncompressed and zlib, LZ4 and LZMA compressed, 32- and 64-bit
  block headers), and the meshio formats ``.msh`` (Gmsh 2.2 and 4.1, ASCII and binary) and ``.inp``
  (Abaqus);
- label maps, read by :func:`musclegui.core.io.segmentation.load_segmentation`: ``.nrrd``
  (raw and gzip with a space, ASCII with per-axis spacings), ``.seg.nrrd`` (3-D with ``Segment{n}_``
  fields, 4-D layered), ``.nii`` (uint8, int16) and ``.nii.gz``.

Hypothesis truncates the files, overwrites bytes, edits the numbers of their text lines (sizes,
dimensions, counts, label values) and binary headers (NIfTI fields, ``.vtu`` block headers,
legacy cell lists, Gmsh section counts, inside the gzip stream of a ``.nii.gz``) and swaps their
keywords (encodings, types, sections). The readers run in ``loader_harness.py``, in a process
capped at 2 GB of address space and 20 s per file (:class:`tests.helpers.fuzzing.CappedHarness`): a
crash, a hang, running out of memory or a traceback of another exception fails the test. A
result is checked there (finite points, every cell inside the points and of its type's size; closed
outward triangle surfaces). The seed is fixed (``derandomize=True``, no example database);
``MUSCLEGUI_FUZZ_EXAMPLES`` sets the number of examples of each family.

After the fuzz tests, one deterministic test per defect the fuzzing found, on a hand-made copy of
the file that showed it, and three for defects found reading the code beside it.
"""

from __future__ import annotations

import bz2
import gzip
import math
import os
import struct
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

hypothesis = pytest.importorskip("hypothesis")
meshio = pytest.importorskip("meshio")
nrrd = pytest.importorskip("nrrd")
from hypothesis import HealthCheck, assume, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from musclegui.core.io.mesh_files import write_polydata  # noqa: E402
from tests.helpers.fuzzing import (NIFTI_FIELDS, Base, Bases, gmsh_fields,  # noqa: E402
                                   legacy_fields, mutate, mutation, quiet_harness,
                                   vtu_appended_fields)

EXAMPLES = int(os.environ.get("MUSCLEGUI_FUZZ_EXAMPLES", "200"))
FUZZ = settings(max_examples=EXAMPLES, derandomize=True, database=None, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                       HealthCheck.filter_too_much])

#: Keywords each format's files hold, swapped for one another by the "word" mutation.
LEGACY_WORDS = (b"ASCII", b"BINARY", b"UNSTRUCTURED_GRID", b"POLYDATA", b"STRUCTURED_POINTS", b"POINTS", b"CELLS",
                b"CELL_TYPES", b"OFFSETS", b"CONNECTIVITY", b"CELL_DATA", b"POINT_DATA", b"SCALARS", b"float",
                b"double", b"int", b"vtktypeint64", b"unsigned_char", b"bit", b"string")
XML_WORDS = (b"appended", b"binary", b"ascii", b"raw", b"base64", b"Float32", b"Float64", b"Int8", b"Int32",
             b"Int64", b"UInt8", b"UInt32", b"UInt64", b"String", b"LittleEndian", b"BigEndian",
             b"vtkZLibDataCompressor", b"vtkLZ4DataCompressor", b"vtkLZMADataCompressor", b"UnstructuredGrid",
             b"PolyData", b"connectivity", b"offsets", b"types", b"Points", b"Cells", b"Piece")
GMSH_WORDS = (b"$MeshFormat", b"$EndMeshFormat", b"$Nodes", b"$EndNodes", b"$Elements", b"$EndElements",
              b"$Entities", b"$EndEntities", b"$PhysicalNames", b"2.2", b"4.1", b"4", b"5")
INP_WORDS = (b"*HEADING", b"*NODE", b"*ELEMENT", b"TYPE", b"C3D4", b"C3D8RH", b"C3D10", b"C3D6", b"S3", b"B31",
             b"*NSET", b"*ELSET", b"NSET", b"ELSET")
NRRD_WORDS = (b"raw", b"gzip", b"gz", b"ascii", b"text", b"hex", b"bzip2", b"uint8", b"uchar", b"int16", b"int32",
              b"float", b"double", b"uint64", b"int8", b"block", b"little", b"big", b"left-posterior-superior",
              b"right-anterior-superior", b"scanner-xyz", b"domain", b"list", b"space", b"vector", b"sizes",
              b"dimension", b"encoding", b"type", b"endian", b"space directions", b"space origin", b"kinds",
              b"byte skip", b"line skip", b"none", b"Segment0_LabelValue", b"Segment1_Layer", b"Segment0_ID")
NIFTI_WORDS = (b"n+1", b"ni1", b"n+2")

#: name -> (how it is written, strict); strict: cutting real data off the end must be an error.
VOLUMES = {
    "v42.vtk": ("legacy 4.2 binary", True), "v51.vtk": ("legacy 5.1 binary", True),
    "a42.vtk": ("legacy 4.2 ascii", False), "a51.vtk": ("legacy 5.1 ascii", False),
    "w.vtu": ("write_polydata", True), "xr.vtu": ("appended raw", True), "xz.vtu": ("appended raw zlib", True),
    "x4.vtu": ("appended base64 lz4", True), "xa.vtu": ("ascii", True), "xb.vtu": ("binary", True),
    "xl.vtu": ("binary lzma", True), "g22.msh": ("gmsh22", False), "g22b.msh": ("gmsh22 binary", False),
    "g41.msh": ("gmsh", False), "g41b.msh": ("gmsh binary", False), "m.inp": ("abaqus", False),
}
LABEL_MAPS = {
    "r.nrrd": ("raw", True), "g.nrrd": ("gzip", True), "t.nrrd": ("ascii", False), "s.seg.nrrd": ("segments", True),
    "l.seg.nrrd": ("layers", True), "n.nii": ("uint8", True), "n.nii.gz": ("uint8", True), "n16.nii": ("int16", True),
}


def _grid() -> pv.UnstructuredGrid:
    """Two hexahedra and the twelve tetrahedra of two more voxels of a 3 x 3 x 2 lattice, a point and a cell array."""
    lattice = pv.ImageData(dimensions=(3, 3, 2), spacing=(1.0, 1.5, 2.0)).cast_to_unstructured_grid()
    voxels = lattice.cell_connectivity.reshape(-1, 8)
    hexahedra = voxels[:2][:, [0, 1, 3, 2, 4, 5, 7, 6]]  # VTK's voxel order to its hexahedron order
    tets = pv.UnstructuredGrid(np.r_[8, voxels[2], 8, voxels[3]], [11, 11], lattice.points).triangulate()
    cells = np.concatenate([np.column_stack([np.full(2, 8), hexahedra]).ravel(),
                            np.column_stack([np.full(tets.n_cells, 4), tets.cell_connectivity.reshape(-1, 4)]).ravel()])
    grid = pv.UnstructuredGrid(cells, np.array([12, 12] + [10] * tets.n_cells, np.uint8), lattice.points)
    grid.point_data["temperature"] = np.arange(grid.n_points, dtype=float)
    grid.cell_data["region"] = np.arange(grid.n_cells, dtype=np.int32)
    return grid


def _write_volume(path: Path, grid: pv.UnstructuredGrid, how: str) -> None:
    from vtkmodules.vtkIOLegacy import vtkUnstructuredGridWriter
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridWriter

    if how == "write_polydata":
        write_polydata(path, grid, space=None)  # ours: appended, base64, zlib
        return
    if how.startswith("legacy"):
        writer = vtkUnstructuredGridWriter()
        writer.SetFileVersion(42 if "4.2" in how else 51)
        writer.SetFileTypeToBinary() if "binary" in how else writer.SetFileTypeToASCII()
    elif path.suffix == ".vtu":
        writer = vtkXMLUnstructuredGridWriter()
        mode, *rest = how.split()
        getattr(writer, f"SetDataModeTo{mode.capitalize()}")()
        writer.SetEncodeAppendedData("raw" not in rest)
        compressor = next((c for c in ("zlib", "lz4", "lzma") if c in rest), None)
        getattr(writer, {"zlib": "SetCompressorTypeToZLib", "lz4": "SetCompressorTypeToLZ4",
                         "lzma": "SetCompressorTypeToLZMA", None: "SetCompressorTypeToNone"}[compressor])()
        writer.SetHeaderTypeToUInt32() if compressor in ("zlib", "lz4") else writer.SetHeaderTypeToUInt64()
    else:
        _write_meshio(path, grid, how)
        return
    writer.SetFileName(str(path))
    writer.SetInputData(grid)
    assert writer.Write() == 1


def _write_meshio(path: Path, grid: pv.UnstructuredGrid, how: str) -> None:
    """Through meshio; Gmsh 4.1 as tetrahedra only, since meshio writes one cell type per entity there."""
    points = np.asarray(grid.points)
    if how.startswith("gmsh") and "22" not in how:
        blocks = [("tetra", grid.triangulate().cell_connectivity.reshape(-1, 4))]
    else:
        conn = grid.cell_connectivity
        blocks = [("hexahedron", conn[:16].reshape(-1, 8)), ("tetra", conn[16:].reshape(-1, 4))]
    data = {}
    if how.startswith("gmsh"):
        # Tags meshio would otherwise fill in with a warning on stdout.
        data = {f"gmsh:{k}": [np.full(len(b), 1 + i) for i, (_, b) in enumerate(blocks)]
                for k in ("physical", "geometrical")}
    mesh = meshio.Mesh(points, blocks, cell_data=data)
    meshio.write(path, mesh, file_format=how.split()[0], **({"binary": "binary" in how} if data else {}))


def _labels() -> np.ndarray:
    labels = np.zeros((6, 5, 4), np.uint8)
    labels[1:4, 1:4, 1:3] = 1
    labels[3:5, 2:4, 1:3] = 2
    return labels


def _write_label_map(path: Path, how: str) -> None:
    labels = _labels()
    space = {"space": "left-posterior-superior", "space directions": np.diag([0.5, 0.6, 1.2]),
             "space origin": [1.0, -2.0, 3.0]}
    segments = {"Segment0_ID": "S1", "Segment0_Name": "muscle", "Segment0_LabelValue": "1", "Segment0_Layer": "0",
                "Segment1_ID": "S2", "Segment1_Name": "bone", "Segment1_LabelValue": "2", "Segment1_Layer": "0"}
    if how in ("raw", "gzip"):
        nrrd.write(str(path), labels, dict(space, encoding=how))
    elif how == "ascii":
        # No space: the voxel sides are per-axis spacings along the index axes.
        nrrd.write(str(path), labels, {"encoding": "ascii", "spacings": [0.5, 0.6, 1.2]})
    elif how == "segments":
        nrrd.write(str(path), labels, dict(space, encoding="gzip", **segments))
    elif how == "layers":
        # Slicer's layout for overlapping segments: a list axis first, each segment value 1 of its layer.
        layered = np.stack([(labels == 1), (labels >= 1)]).astype(np.uint8)
        header = dict(space, encoding="raw", kinds=["list", "domain", "domain", "domain"],
                      **{"space directions": [[np.nan] * 3, *np.diag([0.5, 0.6, 1.2]).tolist()]},
                      **dict(segments, Segment1_LabelValue="1", Segment1_Layer="1"))
        nrrd.write(str(path), layered, header)
    else:
        _write_nifti(path, labels.astype(np.int16) * 3 if how == "int16" else labels)


def _write_nifti(path: Path, labels: np.ndarray) -> None:
    """VTK's NIfTI writer, with an sform and a qform (a rotation-free one, so VTK can store both)."""
    from vtkmodules.vtkCommonMath import vtkMatrix4x4
    from vtkmodules.vtkIOImage import vtkNIFTIImageWriter

    image = pv.ImageData(dimensions=labels.shape, spacing=(0.5, 0.6, 1.2))
    image.point_data["labels"] = labels.ravel(order="F")
    matrix = vtkMatrix4x4()
    for r, row in enumerate([[-1, 0, 0, 10], [0, -1, 0, 20], [0, 0, 1, -5], [0, 0, 0, 1]]):
        for c, value in enumerate(row):
            matrix.SetElement(r, c, value)
    writer = vtkNIFTIImageWriter()
    writer.SetFileName(str(path))
    writer.SetInputData(image)
    writer.SetSFormMatrix(matrix)
    writer.SetQFormMatrix(matrix)
    writer.Write()
    assert path.stat().st_size > 0


def _base(path: Path, loader: str, strict: bool) -> Base:
    data = path.read_bytes()
    name = path.name
    fields, words, gzipped = (), (), False
    if name.endswith(".vtk"):
        words = LEGACY_WORDS
        fields = legacy_fields(data) if b"BINARY" in data[:200] else ()
    elif name.endswith(".vtu"):
        words = XML_WORDS
        fields = vtu_appended_fields(data) if b'<AppendedData encoding="raw"' in data else ()
    elif name.endswith(".msh"):
        words = GMSH_WORDS
        fields = gmsh_fields(data) if data.split(b"\n")[1].split()[1] == b"1" else ()
    elif name.endswith(".inp"):
        words = INP_WORDS
    elif name.endswith(".nrrd"):
        words = NRRD_WORDS
    else:
        words, fields, gzipped = NIFTI_WORDS, NIFTI_FIELDS, name.endswith(".gz")
    return Base(data, loader, strict, path, fields, words, gzipped)


@pytest.fixture(scope="module")
def bases(tmp_path_factory) -> Bases:
    """The undamaged files, written by musclegui, VTK, pyvista, meshio and pynrrd."""
    folder = tmp_path_factory.mktemp("fuzz-volumes")
    grid = _grid()
    out = Bases()
    for name, (how, strict) in VOLUMES.items():
        _write_volume(folder / name, grid, how)
        out[name] = _base(folder / name, "volume", strict)
    for name, (how, strict) in LABEL_MAPS.items():
        _write_label_map(folder / name, how)
        out[name] = _base(folder / name, "segmentation", strict)
    return out


@pytest.fixture(scope="module")
def harness():
    # VTK's text, meshio's and pynrrd's warnings and ours never reach the terminal, whatever the file.
    with quiet_harness() as h:
        yield h


def _damaged_gives_an_error_or_a_sound_result(harness, base: Base, how) -> None:
    damaged, cut_data = mutate(base, how)
    assume(damaged != base.data)
    with tempfile.TemporaryDirectory(dir=base.path.parent) as folder:
        path = Path(folder) / base.path.name
        path.write_bytes(damaged)
        answer = harness.load(path, base.loader)
        assert path.read_bytes() == damaged, "the loader changed its input"
    assert answer["outcome"] in ("loaded", "error"), (base, how, answer)
    if answer["outcome"] == "error":
        assert answer["path"] == str(path), answer
        message = answer["message"]
        assert message.startswith(f"{path}: ") and message[len(str(path)) + 2:].strip(), answer
        assert "\n" not in message and len(message) < 400, answer
        assert "Traceback" not in message, answer
    elif base.strict and cut_data:
        # A cut exactly between two sections can leave a valid file of the same content (a legacy file
        # without its attribute sections); anything else cut short must be an error.
        whole = harness.whole(base)
        assert answer["digest"] == whole["digest"], f"{base} cut by {how} loaded as something else: {answer}"


@FUZZ
@given(name=st.sampled_from(sorted(VOLUMES)), how=mutation)
def test_damaged_volume_meshes_give_a_clean_error_or_a_sound_result(harness, bases, name, how):
    _damaged_gives_an_error_or_a_sound_result(harness, bases[name], how)


@FUZZ
@given(name=st.sampled_from(sorted(LABEL_MAPS)), how=mutation)
def test_damaged_label_maps_give_a_clean_error_or_a_sound_result(harness, bases, name, how):
    _damaged_gives_an_error_or_a_sound_result(harness, bases[name], how)


def test_the_bases_load(harness, bases):
    """The undamaged files load (so that the fuzz tests damage something that works), each as written."""
    grid = _grid()
    for name, base in bases.items():
        answer = harness.whole(base)
        assert answer["outcome"] == "loaded", (name, answer)
        if base.loader == "volume":
            cells = grid.triangulate().n_cells if name.startswith("g41") else grid.n_cells
            assert answer["size"] == [grid.n_points, cells], (name, answer)
        else:
            assert len(answer["size"]) == 2, (name, answer)  # two labels, two surfaces


# --------------------------------------------------------------------------- what the fuzzing found

def _refused(path: Path, match: str, load=None) -> str:
    """The one-line InputError message reading ``path`` gives, checked to name the file and match ``match``."""
    from musclegui.core.errors import InputError
    from musclegui.core.io.segmentation import load_segmentation

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a warning would reach the user's terminal
        with pytest.raises(InputError, match=match) as info:
            (load or load_segmentation)(path)
    message = str(info.value)
    assert info.value.path == path and message.startswith(f"{path}: ") and "\n" not in message, message
    return message


def _nrrd_text(tmp_path: Path, header: str, data: bytes = bytes(120)) -> Path:
    path = tmp_path / "m.nrrd"
    path.write_bytes(b"NRRD0004\n" + header.encode() + b"\n\n" + data)
    return path


def test_a_nrrd_without_a_type_field_is_refused(tmp_path):
    # g.nrrd with its "type" keyword swapped: a KeyError traceback before.
    _refused(_nrrd_text(tmp_path, "raw: uint8\ndimension: 3\nsizes: 6 5 4\nencoding: raw"), "has no type field")
    _refused(_nrrd_text(tmp_path, "type: block\ndimension: 3\nsizes: 6 5 4\nencoding: raw"), "type 'block'")


def test_a_nrrd_error_that_quotes_the_file_is_one_line(tmp_path):
    # g.nrrd with a NUL in its magic line: pynrrd's message quoted it, newline and all.
    path = tmp_path / "m.nrrd"
    path.write_bytes(b"NRRD0\x0004\ntype: uint8\ndimension: 3\nsizes: 6 5 4\nencoding: raw\n\n" + bytes(120))
    assert "\x00" not in _refused(path, "Invalid NRRD magic line")


@pytest.mark.parametrize("field, value", [("sizes", "nan 5 4"), ("space origin", "(nan,-2,3)"),
                                          ("space origin", "(1,2)"), ("spacings", "0.5 0.6")])
def test_nrrd_geometry_that_is_not_finite_or_does_not_fit_its_axes_is_refused(tmp_path, field, value):
    # A NaN origin gave surfaces of NaN points; a short origin or spacings list a ValueError or IndexError
    # traceback; "sizes: nan" a RuntimeWarning on the terminal.
    lines = {"type": "uint8", "dimension": "3", "sizes": "6 5 4", "encoding": "raw"}
    if field != "spacings":
        lines.update({"space": "left-posterior-superior", "space directions": "(0.5,0,0) (0,0.6,0) (0,0,1.2)",
                      "space origin": "(1,-2,3)"})
    lines[field] = value
    data = _labels().tobytes(order="F")
    path = _nrrd_text(tmp_path, "\n".join(f"{k}: {v}" for k, v in lines.items()), data)
    _refused(path, {"sizes": "sizes", "space origin": "space origin", "spacings": "spacings"}[field])


def test_a_nifti_whose_voxels_are_too_small_for_float32_is_refused(tmp_path):
    # n.nii with 2 bytes cut out of its pixdim (the fuzzing's example): the header's later fields
    # shift, no sform or qform is left, and the z side is 2.3e-41 mm; label 153's surface had 8 open edges.
    path = tmp_path / "m.nii"
    _write_nifti(path, _labels())
    data = path.read_bytes()
    path.write_bytes(data[:88] + data[90:])
    _refused(path, r"voxel sides \(0\.5, 0\.6, 2\.28e-41 mm\)")


def test_a_nifti_with_an_infinite_sform_is_refused_without_a_warning(tmp_path):
    path = tmp_path / "m.nii"
    _write_nifti(path, _labels())
    data = bytearray(path.read_bytes())
    struct.pack_into("<f", data, 292, math.inf)  # srow_x's translation
    path.write_bytes(bytes(data))
    _refused(path, "NaN or infinite")


def test_a_nifti_gz_with_damaged_deflate_data_is_refused(tmp_path):
    # n.nii.gz with its middle byte zeroed: a zlib.error traceback before.
    path = tmp_path / "m.nii.gz"
    _write_nifti(path, _labels())
    data = bytearray(path.read_bytes())
    data[len(data) // 2] = 0
    path.write_bytes(bytes(data))
    _refused(path, "cannot read the NIfTI header")


@pytest.mark.parametrize("name, components", [("xa.vtu", "2147483648"), ("xl.vtu", "99999999999")])
def test_a_vtu_declaring_absurd_components_is_refused_from_its_header(tmp_path, name, components):
    # VTK allocates and fills components x points values before reading one: it kept the reader busy
    # until the 30 s timeout (20 s of fuzzing's cap); LZMA files were not checked at all.
    from musclegui.core.io.mesh_files import read_unstructured_grid

    path = tmp_path / name
    _write_volume(path, _grid(), VOLUMES[name][0])
    text = path.read_bytes()
    points = text.index(b'Name="Points" NumberOfComponents="3"')
    path.write_bytes(text[:points] + f'Name="Points" NumberOfComponents="{components}"'.encode()
                     + text[points + len(b'Name="Points" NumberOfComponents="3"'):])
    started = time.monotonic()
    _refused(path, f"'Points' declares {components} components", read_unstructured_grid)
    assert time.monotonic() - started < 10


def test_a_meshio_error_over_several_lines_is_one_line(tmp_path):
    # m.inp with its *HEADING keyword swapped for *NSET: meshio's message ended in two newlines.
    from musclegui.core.io.mesh_files import read_unstructured_grid

    path = tmp_path / "m.inp"
    _write_volume(path, _grid(), "abaqus")
    path.write_bytes(path.read_bytes().replace(b"*HEADING", b"*NSET", 1))
    _refused(path, "NSET", read_unstructured_grid)


# --------------------------------------------------------------------------- found reading the code, beside the fuzzing

@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="FIFOs are POSIX")
def test_a_detached_nrrd_header_naming_a_fifo_is_refused_without_blocking(tmp_path):
    # pynrrd opened the data file a detached header names, past the guard: a FIFO blocked for good.
    os.mkfifo(tmp_path / "m.raw")
    path = tmp_path / "m.nhdr"
    path.write_text("NRRD0004\ntype: uint8\ndimension: 3\nsizes: 6 5 4\nencoding: raw\ndata file: m.raw\n\n")
    _refused(path, "data file 'm.raw': not a regular file")
    (tmp_path / "m.raw").unlink()
    _refused(path, "data file 'm.raw' is not found")


def test_a_detached_nrrd_data_file_still_reads(tmp_path):
    from musclegui.core.io.segmentation import load_segmentation

    (tmp_path / "m.raw.gz").write_bytes(gzip.compress(_labels().tobytes(order="F")))
    (tmp_path / "m.nhdr").write_text("NRRD0004\ntype: uint8\ndimension: 3\nsizes: 6 5 4\nencoding: gzip\n"
                                     "data file: m.raw.gz\n\n")
    assert sorted(load_segmentation(tmp_path / "m.nhdr")) == [1, 2]


def test_a_bzip2_bomb_is_refused_as_it_inflates(tmp_path):
    # Only gzip data was counted as it inflated; pynrrd inflated bzip2 whole (here 20 MB from 50 bytes).
    path = _nrrd_text(tmp_path, "type: uint8\ndimension: 3\nsizes: 10 10 10\nencoding: bzip2",
                      bz2.compress(bytes(20_000_000), 9))
    assert path.stat().st_size < 1000
    _refused(path, "bzip2 data inflates past the 1,000 bytes its header declares")
    _nrrd_text(tmp_path, "type: uint8\ndimension: 3\nsizes: 6 5 4\nencoding: bzip2",
               bz2.compress(_labels().tobytes(order="F")))
    from musclegui.core.io.segmentation import load_segmentation

    assert sorted(load_segmentation(path)) == [1, 2]
