"""Label maps (NRRD, Slicer ``.seg.nrrd``, NIfTI) to one smooth closed surface per label.

The surfaces are in LPS millimetres (:mod:`musclegui.core.io.coords`): the
image's origin, spacing and direction are applied after the surface is
built in the image's own axes.

Readers: NIfTI through VTK's ``vtkNIFTIImageReader``, whose qform/sform
matrices map its image coordinates to RAS, converted here to LPS. NRRD
through ``pynrrd`` (MIT): VTK's ``vtkNrrdReader`` ignores the ``space
directions`` rotation and the key/value pairs in which a Slicer
``.seg.nrrd`` stores segment names and label values, and it does not read
the 4-D layered ``.seg.nrrd`` that Slicer writes for overlapping segments.
The surface is VTK's ``vtkDiscreteFlyingEdges3D`` followed by
``vtkWindowedSincPolyDataFilter`` (and ``vtkQuadricDecimation`` on request),
the same pipeline as Slicer's closed-surface representation.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyvista as pv
from .. import vtk_classes as vtk
from vtkmodules.util.numpy_support import numpy_to_vtk

from .coords import RAS_TO_LPS
from ..errors import InputError
from .guarded import regular_file
from musclegui.core.mesh.isosurface import contour, sinc_smooth
from musclegui.core.mesh.meshdata import signed_volume

#: Windowed-sinc smoothing: Slicer's default smoothing factor 0.5 gives this pass band and iteration count.
PASS_BAND, ITERATIONS = 10.0 ** (-4.0 * 0.5), 20

_NRRD_SPACES = {  # NRRD "space" -> matrix taking that space to LPS
    "left-posterior-superior": np.eye(3), "lps": np.eye(3),
    "right-anterior-superior": RAS_TO_LPS, "ras": RAS_TO_LPS,
    "left-anterior-superior": np.diag([1.0, -1.0, 1.0]), "las": np.diag([1.0, -1.0, 1.0]),
}


@dataclass(frozen=True)
class LabelMap:
    """A label volume and where its voxels are.

    Attributes
    ----------
    labels : (I, J, K) or (L, I, J, K) integer ndarray
        Label values by voxel index (a leading layer axis for a layered ``.seg.nrrd``).
    to_lps : (4, 4) ndarray
        Voxel index (i, j, k, 1) to LPS millimetres.
    names : dict of (int, int) to str
        (layer, label value) -> segment name, from a ``.seg.nrrd`` header (empty otherwise).
    """

    labels: np.ndarray
    to_lps: np.ndarray
    names: dict


def _is_seg(path: Path) -> bool:
    return path.name.lower().endswith(".seg.nrrd")


def read_label_map(path: str | Path) -> LabelMap:
    """Read a ``.nrrd``, ``.seg.nrrd``, ``.nii`` or ``.nii.gz`` label map.

    Raises
    ------
    InputError
        Naming the file: missing, of another type, unreadable, not 3-D, or
        not integer labels.
    """
    path = Path(path)
    try:
        regular_file(path, "the label map")
    except FileNotFoundError:
        raise InputError("label map not found", path) from None
    name = path.name.lower()
    if name.endswith(".nrrd") or name.endswith(".nhdr"):
        return _read_nrrd(path)
    if name.endswith(".nii") or name.endswith(".nii.gz"):
        return _read_nifti(path)
    raise InputError("a label map must be .nrrd, .seg.nrrd, .nii or .nii.gz", path)


def _read_nrrd(path: Path) -> LabelMap:
    try:
        import nrrd
    except ImportError:
        raise InputError("reading NRRD needs the pynrrd package (pip install 'musclegui[segmentation]')",
                         path) from None
    try:
        # errstate: pynrrd casts "sizes: nan" to int with a RuntimeWarning, which would reach the terminal.
        with open(path, "rb") as fh, np.errstate(invalid="ignore", over="ignore"):
            header = nrrd.read_header(fh)
            data_start = fh.tell()
    except Exception as exc:  # pynrrd raises NRRDError, ValueError, OSError ...
        raise InputError(f"cannot read the NRRD file ({_one_line(exc)})", path) from None
    expected = _declared_bytes(header.get("sizes"), header.get("type"), path)
    data_path = path
    detached = header.get("datafile", header.get("data file"))
    if detached is not None:
        # pynrrd opens the file a detached header names (relative to the header), so through the guard
        # first: a FIFO there hung the process for good, and a device such as /dev/zero never ends.
        name = str(detached)
        data_path, data_start = (Path(name) if Path(name).is_absolute() else path.parent / name), 0
        try:
            regular_file(data_path, f"the NRRD header's data file {name[:80]!r}")
        except FileNotFoundError:
            raise InputError(f"the NRRD header's data file {name[:80]!r} is not found", path) from None
        except InputError as exc:
            raise InputError(exc.message, path) from None
    encoding = str(header.get("encoding", "raw")).lower()
    if encoding in ("gzip", "gz", "bzip2", "bz2"):
        _inflates_within(data_path, data_start, expected, bzip2=encoding in ("bzip2", "bz2"), header=path)
    try:
        with np.errstate(invalid="ignore", over="ignore"):
            data, header = nrrd.read(str(path))
    except Exception as exc:  # pynrrd raises NRRDError, ValueError, OSError, zlib errors ...
        raise InputError(f"cannot read the NRRD file ({_one_line(exc)})", path) from None
    data = np.asarray(data)
    if not np.issubdtype(data.dtype, np.integer):
        if not np.all(np.isfinite(data)) or not np.array_equal(data, np.round(data)):
            raise InputError(f"the NRRD file holds {data.dtype} values, not integer labels", path)
        data = data.astype(np.int64)
    try:
        with np.errstate(invalid="ignore", over="ignore"):
            to_lps = _nrrd_to_lps(header, data.ndim, path)
    except InputError:
        raise
    except (TypeError, ValueError, IndexError):  # vectors of another length than the axes, or not numbers
        raise InputError("the NRRD header's space directions, spacings or space origin do not fit its "
                         f"{data.ndim} axes", path) from None
    _finite(to_lps, "the NRRD header's space directions, spacings or space origin", path)
    names = _segment_names(header, path) if _is_seg(path) else {}
    return LabelMap(labels=data, to_lps=to_lps, names=names)


def _nrrd_to_lps(header: dict, ndim: int, path: Path) -> np.ndarray:
    """The (4, 4) voxel-index-to-LPS matrix of a NRRD header, from its space directions (or spacings) and origin."""
    if "space directions" in header:
        directions = np.asarray(header["space directions"], dtype=object)
    else:
        # A NRRD without a space: per-axis "spacings" (1 when absent) along the index axes.
        spacings = np.asarray(header.get("spacings", np.ones(ndim)), dtype=float)
        spacings = np.where(np.isfinite(spacings), spacings, np.nan)
        directions = np.array([np.eye(ndim)[k][-3:] * spacings[k] if np.isfinite(spacings[k]) else None
                               for k in range(ndim)], dtype=object)
    spatial = [k for k, row in enumerate(directions)
               if row is not None and not (isinstance(row, float) and np.isnan(row))
               and np.all(np.isfinite(np.asarray(row, dtype=float)))]
    if len(spatial) != 3 or ndim not in (3, 4) or (ndim == 4 and spatial != [1, 2, 3]):
        raise InputError(f"not a 3-D label map ({ndim} axes, {len(spatial)} spatial)", path)
    d = np.array([np.asarray(directions[k], dtype=float) for k in spatial]).T  # columns: index axes
    space = str(header.get("space", "left-posterior-superior")).lower()
    if space not in _NRRD_SPACES:
        raise InputError(f"NRRD space {space!r} is not a patient space musclegui knows (LPS, RAS, LAS)", path)
    m = _NRRD_SPACES[space]
    origin = np.asarray(header.get("space origin", np.zeros(3)), dtype=float)
    to_lps = np.eye(4)
    to_lps[:3, :3] = m @ d
    to_lps[:3, 3] = m @ origin
    return to_lps


def _finite(to_lps: np.ndarray, what: str, path: Path) -> None:
    """Refuse a voxel-to-LPS matrix with NaN or infinite entries (every surface point would be NaN)."""
    if not np.all(np.isfinite(to_lps)):
        raise InputError(f"{what} hold NaN or infinite numbers", path)


def _one_line(exc: Exception) -> str:
    """An exception as one line for a message: pynrrd quotes the file's bytes, newlines and NULs included."""
    text = "".join(c if c.isprintable() else " " for c in f"{type(exc).__name__}: {exc}")
    return " ".join(text.split())[:200]


#: Largest label map read (voxels times bytes per voxel), against the memory left: a declared
#: 100,000^3 grid aborted the process with bad_alloc.
LABEL_MAP_FRACTION = 0.5


def _declared_bytes(sizes, kind, path: Path) -> int:
    """Bytes a NRRD's header declares (``sizes`` times the type's size), refused above the memory left."""
    if kind is None:
        raise InputError("cannot read the NRRD file: its header has no type field", path)
    try:
        counts = [int(v) for v in np.atleast_1d(sizes)]
        itemsize = int(np.dtype(nrrd_dtype(kind)).itemsize)
    except (TypeError, ValueError, OverflowError, KeyError):  # KeyError: a type no label map has ("block")
        raise InputError(f"cannot read the NRRD file: its header's sizes {sizes!r:.60} or type {kind!r:.40} "
                         "are not those of a label map", path) from None
    if not counts or min(counts) < 1:
        raise InputError(f"the NRRD header declares sizes {counts} (each must be at least 1)", path)
    return _fits_in_memory(counts, itemsize, path)


def _fits_in_memory(counts, itemsize: int, path: Path) -> int:
    """Bytes of a label map of ``counts`` voxels of ``itemsize`` bytes, refused above its share of the memory left."""
    from musclegui.core.checks.budget import available_memory

    total = int(itemsize)
    for c in counts:
        total *= int(c)  # Python integers: 10^5 x 10^5 x 10^5 must not overflow
    room = available_memory()
    if room and total > LABEL_MAP_FRACTION * room:
        raise InputError(f"the label map declares {' x '.join(map(str, counts))} voxels ({total:,} bytes), more "
                         f"than the memory left ({room:,} bytes); not read", path)
    return total


def nrrd_dtype(kind) -> str:
    """numpy's name of a NRRD ``type`` field (the ones label maps use)."""
    names = {"signed char": "i1", "int8": "i1", "int8_t": "i1", "uchar": "u1", "unsigned char": "u1",
             "uint8": "u1", "uint8_t": "u1", "short": "i2", "short int": "i2", "signed short": "i2",
             "signed short int": "i2", "int16": "i2", "int16_t": "i2", "ushort": "u2", "unsigned short": "u2",
             "unsigned short int": "u2", "uint16": "u2", "uint16_t": "u2", "int": "i4", "signed int": "i4",
             "int32": "i4", "int32_t": "i4", "uint": "u4", "unsigned int": "u4", "uint32": "u4",
             "uint32_t": "u4", "longlong": "i8", "long long": "i8", "long long int": "i8", "signed long long": "i8",
             "signed long long int": "i8", "int64": "i8", "int64_t": "i8", "ulonglong": "u8",
             "unsigned long long": "u8", "unsigned long long int": "u8", "uint64": "u8", "uint64_t": "u8",
             "float": "f4", "double": "f8"}
    return names[str(kind).strip().lower()]


def _inflates_within(path: Path, start: int, limit: int, bzip2: bool = False, header: Path | None = None) -> None:
    """Refuse gzip (or bzip2) data that inflates past ``limit`` bytes, counted as it inflates (a bomb is never held).

    ``path`` holds the data from ``start``; ``header``, the file named in messages, is ``path`` unless
    the header is detached.
    """
    import bz2
    import zlib

    header = path if header is None else header
    inflater = bz2.BZ2Decompressor() if bzip2 else zlib.decompressobj(zlib.MAX_WBITS | 16)

    def held_back() -> bool:  # output that max_length kept for the next call
        return (not inflater.needs_input and not inflater.eof) if bzip2 else bool(inflater.unconsumed_tail)

    total = 0
    try:
        with open(path, "rb") as fh:
            fh.seek(start)
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                # max_length bounds each step's output: memory stays at a few MB whatever the ratio.
                out = inflater.decompress(chunk, 1 << 22)
                total += len(out)
                while held_back() and total <= limit:
                    out = inflater.decompress(b"" if bzip2 else inflater.unconsumed_tail, 1 << 22)
                    total += len(out)
                if total > limit or inflater.eof:
                    break
    except (zlib.error, OSError, EOFError) as exc:  # bz2 raises OSError ("Invalid data stream")
        raise InputError(f"the NRRD file's {'bzip2' if bzip2 else 'gzip'} data is damaged ({exc})", header) from None
    if total > limit:
        raise InputError(f"the NRRD file's {'bzip2' if bzip2 else 'gzip'} data inflates past the {limit:,} bytes "
                         "its header declares; not read", header)


def _header_int(header: dict, key: str, default: int, path: Path) -> int:
    value = header.get(key, default)
    try:
        number = int(str(value).strip())
    except (TypeError, ValueError):
        raise InputError(f"the header field {key} must be a whole number, got {str(value)[:40]!r}", path) from None
    if not 0 <= number < 2**31:
        raise InputError(f"the header field {key} = {str(value)[:40]} is out of range", path)
    return number


def _segment_names(header: dict, path: Path) -> dict:
    """(layer, label value) -> name from Slicer's ``SegmentN_*`` header keys.

    Slicer 4.11 and later give each segment a ``_LabelValue`` and a
    ``_Layer``. Slicer 4.10 and earlier wrote neither: each segment was its
    own layer of a 4-D volume (or the only one of a 3-D one), set to 1, and
    that is how a header without them is read (as Slicer reads it). Two
    segments of one name are both kept, the second named ``"name (2)"``.
    """
    found = sorted((int(m.group(1)), key) for key in header
                   if (m := re.fullmatch(r"Segment([0-9]{1,6})_ID", key)))
    legacy = not any(re.fullmatch(r"Segment[0-9]{1,6}_(LabelValue|Layer)", key) for key in header)
    out, seen = {}, {}
    for order, (n, key) in enumerate(found):
        if legacy:
            value, layer = 1, order
        else:
            value = _header_int(header, f"Segment{n}_LabelValue", n + 1, path)
            layer = _header_int(header, f"Segment{n}_Layer", 0, path)
        name = str(header.get(f"Segment{n}_Name", header[key]))
        seen[name] = seen.get(name, 0) + 1
        out[(layer, value)] = name if seen[name] == 1 else f"{name} ({seen[name]})"
    return out


def repeated_names(labels) -> list[str]:
    """Among the labels :func:`load_segmentation` gives, those it renamed because the name was taken (``"name (2)"``)."""
    names = {x for x in labels if isinstance(x, str)}
    return sorted(n for n in names if re.search(r" \([2-9][0-9]*\)$", n) and n.rsplit(" (", 1)[0] in names)


def _nifti_declared_bytes(path: Path) -> int:
    """Bytes a NIfTI-1 header declares (its dims times bitpix / 8), refused above the memory left.

    Read from the 348-byte header (through gzip for ``.nii.gz``) before VTK's reader,
    which allocated a 10^12-voxel image on the header's word and aborted.
    """
    import gzip
    import struct
    import zlib

    try:
        opener = gzip.open if path.name.lower().endswith(".gz") else open
        with opener(path, "rb") as fh:
            head = fh.read(348)
    except (OSError, EOFError, zlib.error) as exc:  # zlib.error: damaged deflate data inside the gzip stream
        raise InputError(f"cannot read the NIfTI header ({exc})", path) from None
    if len(head) < 348:
        raise InputError("the NIfTI file is shorter than its 348-byte header", path)
    for order in "<>":
        if struct.unpack(order + "i", head[:4])[0] == 348:
            break
    else:
        raise InputError("not a NIfTI-1 file (its header size is not 348)", path)
    dim = struct.unpack(order + "8h", head[40:56])
    bitpix = struct.unpack(order + "h", head[72:74])[0]
    if not 1 <= dim[0] <= 7 or any(d < 1 for d in dim[1:dim[0] + 1]) or bitpix not in (8, 16, 32, 64, 128):
        raise InputError(f"the NIfTI header declares dims {dim[:dim[0] + 1] if 0 <= dim[0] <= 7 else dim} "
                         f"and {bitpix} bits per voxel, which no label map has", path)
    return _fits_in_memory(dim[1:dim[0] + 1], bitpix // 8, path)


def _read_nifti(path: Path) -> LabelMap:
    """A NIfTI label map, read by VTK's reader in the reading child (native code, like the mesh readers)."""
    from .safe_read import READER, ReadFailed, default_timeout

    _nifti_declared_bytes(path)
    try:
        raw = READER.read(path, timeout=default_timeout(path))
    except ReadFailed as exc:
        raise InputError(f"cannot read the NIfTI file: {exc.reason}", path) from None
    scalars = raw.image_data.get("scalars")
    if raw.error or "ERROR" in raw.messages or raw.kind != "vtkImageData" or scalars is None or not raw.n_points:
        raise InputError("cannot read the NIfTI file", path)
    dims = [int(d) for d in raw.image["dims"]]
    if raw.image.get("components") != 1:
        raise InputError("the NIfTI file has more than one value per voxel; not a label map", path)
    if scalars.size != dims[0] * dims[1] * dims[2]:
        raise InputError(f"the NIfTI file's {scalars.size} voxels do not fill its {dims} grid", path)
    data = scalars.reshape(dims[2], dims[1], dims[0]).transpose(2, 1, 0)
    if not np.issubdtype(data.dtype, np.integer):
        if not np.all(np.isfinite(data)) or not np.array_equal(data, np.round(data)):
            raise InputError(f"the NIfTI file holds {data.dtype} values, not integer labels", path)
        data = data.astype(np.int64)
    # The reader's sform (preferred, as in Slicer) or qform maps its image coordinates (origin + spacing * ijk)
    # to RAS; without either, NIfTI's fallback is the bare pixel spacing.
    ras = raw.image_data.get("sform", raw.image_data.get("qform", np.eye(4)))
    index = np.eye(4)
    index[:3, :3] = np.diag(raw.image["spacing"])
    index[:3, 3] = raw.image["origin"]
    lps = np.eye(4)
    lps[:3, :3] = RAS_TO_LPS
    with np.errstate(invalid="ignore", over="ignore"):
        to_lps = lps @ np.asarray(ras, float) @ index
    _finite(to_lps, "the NIfTI file's sform, qform, voxel size or origin", path)
    return LabelMap(labels=np.ascontiguousarray(data), to_lps=to_lps, names={})


def _image(mask_labels: np.ndarray) -> vtk.vtkImageData:
    """A vtkImageData in index space (origin 0, spacing 1), padded by one voxel so every surface closes."""
    padded = np.pad(mask_labels, 1)
    image = vtk.vtkImageData()
    image.SetDimensions(*padded.shape)
    image.SetOrigin(-1.0, -1.0, -1.0)
    flat = np.ascontiguousarray(padded.transpose(2, 1, 0)).ravel()
    image.GetPointData().SetScalars(numpy_to_vtk(flat, deep=True))
    return image


def label_surface(label_map: LabelMap, value: int, layer: int = 0, smooth: bool = True,
                  decimate: float = 0.0) -> pv.PolyData:
    """One smooth closed surface of the voxels with label ``value``, in LPS millimetres.

    Parameters
    ----------
    label_map : LabelMap
    value : int
    layer : int
        Layer of a layered ``.seg.nrrd`` (ignored for a 3-D map).
    smooth : bool
        Windowed-sinc smoothing (Slicer's default strength).
    decimate : float
        Fraction of triangles to remove (0 keeps all).

    Returns
    -------
    pyvista.PolyData
        Triangles with outward normals (positive signed volume); empty when
        no voxel has the label.
    """
    labels = label_map.labels[layer] if label_map.labels.ndim == 4 else label_map.labels
    mask = (labels == value).astype(np.uint8)
    if not mask.any():
        return pv.PolyData()
    # Smoothing works in millimetres in the image's axes (anisotropic voxels smoothed by their real size);
    # the rotation into LPS comes last, so it cannot change the shape.
    spacing = _spacing(label_map.to_lps)
    image = _image(mask)
    image.SetSpacing(*spacing)
    image.SetOrigin(*(-np.asarray(spacing)))
    poly = contour(image, 1, discrete=True)
    if smooth:
        poly = sinc_smooth(poly, ITERATIONS, PASS_BAND)
    if decimate > 0:
        dec = vtk.vtkQuadricDecimation()
        dec.SetInputData(poly)
        dec.SetTargetReduction(float(decimate))
        dec.VolumePreservationOn()
        dec.Update()
        poly = dec.GetOutput()
    out = pv.wrap(poly).triangulate().clean()
    points = np.asarray(out.points) / spacing  # back to voxel indices
    out.points = points @ label_map.to_lps[:3, :3].T + label_map.to_lps[:3, 3]
    if signed_volume(np.asarray(out.points, dtype=float), out.faces.reshape(-1, 4)[:, 1:]) < 0:
        out = out.flip_faces() if hasattr(out, "flip_faces") else _flipped(out)
    return out


#: Voxel sides (mm) a label map may have, a nanometre to a kilometre. VTK builds the surface in float32:
#: a side of 2e-41 mm (a damaged NIfTI header) has a few bits of precision left, and smoothing merged
#: corners into a surface with holes.
VOXEL_SIDES = (1e-6, 1e6)


def _spacing(to_lps: np.ndarray) -> np.ndarray:
    spacing = np.linalg.norm(to_lps[:3, :3], axis=0)
    low, high = VOXEL_SIDES
    if not np.all(np.isfinite(spacing)) or np.any(spacing < low) or np.any(spacing > high):
        raise InputError(f"the label map's voxel sides ({', '.join(f'{v:.3g}' for v in spacing)} mm) are zero, "
                         f"invalid or outside {low:g} to {high:g} mm")
    return spacing


def _flipped(mesh: pv.PolyData) -> pv.PolyData:
    faces = mesh.faces.reshape(-1, 4).copy()
    faces[:, 1:] = faces[:, :0:-1]
    return pv.PolyData(mesh.points.copy(), faces=faces.ravel())


#: More distinct values than this in one layer: an intensity image (CT, MR), not a label map. Slicer's
#: segmentations hold at most 255 per layer; an atlas may hold a few hundred.
MAX_LABELS = 1000


def _refuse_intensities(labels: np.ndarray, path: Path) -> None:
    """Refuse a volume of intensities (a CT given as a label map) before any surface is built."""
    layers = labels if labels.ndim == 4 else labels[None]
    for layer in layers:
        # A cheap look first: a sample of voxels already shows thousands of values in a CT.
        sample = layer.ravel()[:: max(1, layer.size // 2_000_000)]
        distinct = len(np.unique(sample))
        if distinct > MAX_LABELS:
            raise InputError(f"holds {distinct:,} distinct values (more than {MAX_LABELS:,}): an intensity image "
                             "(CT or MR), not a label map; segment it first (3D Slicer's Segment Editor)", path)
        if np.any(sample < 0):
            raise InputError("holds negative values: an intensity image (CT in Hounsfield units?), not a label "
                             "map", path)


def load_segmentation(path: str | Path, smooth: bool = True, decimate: float = 0.0) -> dict:
    """One smooth closed surface per label of a label map, in LPS millimetres.

    Parameters
    ----------
    path : str or Path
        ``.nrrd``, Slicer's ``.seg.nrrd``, ``.nii`` or ``.nii.gz``.
    smooth : bool
        Windowed-sinc smoothing (Slicer's default strength).
    decimate : float
        Fraction of triangles to remove, 0 (default) to 1.

    Returns
    -------
    dict
        Label -> pyvista.PolyData. The label is the integer value for a
        plain label map ((layer, value) for a 4-D one); for a ``.seg.nrrd``
        it is the segment's name from the header (the value when the
        header names none; a repeated name gets " (2)", " (3)", ...). Each surface carries its value and layer in
        field arrays ``label_value`` and ``layer``. Label 0 (background) is
        left out.

    Raises
    ------
    InputError
        Naming the file (see :func:`read_label_map`), when it has no label
        but background, or when it is an intensity image (more than
        :data:`MAX_LABELS` values in a layer, or negative ones).
    """
    path = Path(path)
    if not 0.0 <= float(decimate) < 1.0:
        raise ValueError(f"decimate must be a fraction in [0, 1), got {decimate}")
    label_map = read_label_map(path)
    _refuse_intensities(label_map.labels, path)
    layers = range(label_map.labels.shape[0]) if label_map.labels.ndim == 4 else [0]
    out: dict = {}
    for layer in layers:
        labels = label_map.labels[layer] if label_map.labels.ndim == 4 else label_map.labels
        for value in np.unique(labels):
            if value == 0:
                continue
            try:
                surface = label_surface(label_map, int(value), layer, smooth=smooth, decimate=decimate)
            except InputError as exc:
                raise InputError(exc.message, path) from None
            if _is_seg(path):
                key = label_map.names.get((layer, int(value)), int(value))
            else:
                key = (layer, int(value)) if label_map.labels.ndim == 4 else int(value)
            surface.field_data["label_value"] = [int(value)]
            surface.field_data["layer"] = [layer]
            out[key] = surface
    if not out:
        raise InputError("the label map has no labels other than 0 (background)", path)
    return out
