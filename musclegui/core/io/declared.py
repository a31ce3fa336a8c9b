"""Check the sizes a mesh file's header declares against the file, before VTK reads it.

VTK's readers believe these sizes: a cell list that says its first polygon has
16,711,683 corners makes the legacy reader walk off its buffer, a PLY header
for more data than the file holds makes ``ply.c`` read garbage, and an XML
piece of 99,999,999,999 points is allocated before anything is read. Every
read runs in a child process anyway (:mod:`musclegui.core.io.safe_read`), so
these checks are not what keeps the process alive; they are what turns "VTK
crashed" into a sentence that says what is wrong with the file ("polygon 0
says it has 16711683 corners but the POLYGONS list has 575 numbers left",
"the file ends early: POINTS declares 11 points (264 bytes) but the file
holds only 221 bytes of it (83%)").

Hand-written because no library parses these headers without reading the
data (which is exactly what crashes). Only what is cheap is checked: counts
against the file's length, the legacy cell lists (vectorised when every cell
has the same size, the usual case), PLY face indices when every face has the
same corner count. Anything this code does not model is left to VTK in the
child, so a file this module does not understand is never rejected for that.
"""

from __future__ import annotations

import mmap
import os
import re
from pathlib import Path

import numpy as np

#: Above this many cells of mixed sizes the legacy cell walk (a Python loop,
#: since each cell's start depends on the previous one) is left to the child.
MAX_WALKED_CELLS = 300_000

_LEGACY_TYPES = {b"bit": 0, b"unsigned_char": 1, b"char": 1, b"unsigned_short": 2, b"short": 2,
                 b"unsigned_int": 4, b"int": 4, b"unsigned_long": 8, b"long": 8, b"float": 4, b"double": 8,
                 b"vtktypeint64": 8, b"vtktypeuint64": 8, b"vtktypeint32": 4, b"vtktypeuint32": 4,
                 b"vtkidtype": 4}
_CELL_WORDS = {b"VERTICES": ("vertex", "vertices", "points"), b"LINES": ("line", "lines", "points"),
               b"POLYGONS": ("polygon", "polygons", "corners"),
               b"TRIANGLE_STRIPS": ("strip", "strips", "points")}
_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
              "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}
#: zlib (VTK's default XML compressor) and LZ4 cannot shrink data more than ~1032:1.
_ZLIB_RATIO = 1100
#: LZMA shrank 100 MB of zeros 6,814:1; this bound leaves it ten times that.
_LZMA_RATIO = 70_000


class Problem(Exception):
    """What is wrong with the file, in words for the user (no file name)."""


def check_declared(path: str | Path) -> str | None:
    """What is wrong with the sizes a file declares, or None.

    Parameters
    ----------
    path : str or Path
        A ``.vtk`` (legacy), ``.ply``, ``.stl``, ``.vtp`` or ``.vtu``; other formats
        are not checked.

    Returns
    -------
    str or None
        A one-line description of the first inconsistency found, or None
        when the header agrees with the file (as far as it was checked).
    """
    path = Path(path)
    check = {".vtk": _legacy, ".ply": _ply, ".stl": _stl, ".vtp": _xml, ".vtu": _xml}.get(path.suffix.lower())
    if check is None:
        return None
    try:
        size = os.path.getsize(path)
        if size == 0:
            return None  # the caller's "empty file" message is clearer
        with open(path, "rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as data:
            check(data, size)
    except Problem as exc:
        return str(exc)
    except Exception:  # noqa: BLE001
        # Unreadable here, or a header this code misjudges: never reject a file
        # for that. VTK reads it in the child, which turns any crash into an error.
        return None
    return None


def _ends_early(start: int, end: int, size: int, what: str) -> Problem:
    """The data of one section runs from ``start`` to ``end`` but the file stops at ``size``."""
    needed, present = end - start, max(0, size - start)
    pct = min(99, int(100 * present / needed)) if needed else 0
    return Problem(f"the file ends early: {what} ({_bytes(needed)}) but the file holds only "
                   f"{_bytes(present)} of it ({pct}%)")


# --------------------------------------------------------------------------- legacy .vtk

def _legacy(data, size: int) -> None:
    """Walk the header keywords of a legacy file, checking each section's size."""
    pos = 0
    lines = []
    for _ in range(4):
        end = data.find(b"\n", pos, pos + 1024)
        if end < 0:
            return
        lines.append(bytes(data[pos:end]).strip())
        pos = end + 1
    m = re.match(rb"# vtk DataFile Version (\d+)\.(\d+)", lines[0])
    if not m or lines[2].upper() not in (b"ASCII", b"BINARY"):
        return  # VTK's reader says what is wrong with a file that is not legacy VTK
    version = (int(m.group(1)), int(m.group(2)))
    dataset = lines[3].split()
    if len(dataset) != 2 or dataset[0].upper() != b"DATASET" or dataset[1].upper() != b"POLYDATA":
        return
    scan = _BinaryScan(data, size, pos) if lines[2].upper() == b"BINARY" else _AsciiScan(data, size, pos)
    new_cells = version >= (5, 0)
    n_points = None
    problems: list[str] = []
    cell_lists = []
    while True:
        words = scan.keyword()
        if words is None:
            break
        key = words[0].upper()
        if key == b"POINTS":
            n, kind = _count(words, 1, "POINTS"), _type(words, 2)
            n_points = n
            found = scan.skip(3 * n, kind, "POINTS", _plural(n, "point", "points"))
            if found is not None and found > 3 * n:
                problems.append(f"the file says POINTS {n} but {found} coordinates follow "
                                f"({found // 3} points)")
        elif key in _CELL_WORDS:
            n, total = _count(words, 1, key.decode()), _count(words, 2, key.decode())
            if new_cells:
                offsets = scan.array(b"OFFSETS", n, key.decode())
                conn = scan.array(b"CONNECTIVITY", total, key.decode())
                cell_lists.append((key, offsets, conn, True))
            else:
                cell_lists.append((key, scan.ints(total, key.decode(), _plural(n, *_CELL_WORDS[key][:2])), n, False))
        elif key == b"FIELD":
            if not scan.field(_count(words, 2, "FIELD")):
                break
        elif key in (b"POINT_DATA", b"CELL_DATA", b"METADATA"):
            break  # the geometry is checked; VTK reads the rest
        else:
            # VTK stops at an unknown keyword without a word, keeping what it read so far:
            # a file cut inside "LINES" would come back as bare points.
            end = " where the file ends" if scan.at_end() else ""
            raise Problem(f"unknown section {words[0].decode('latin-1')[:30]!r}{end} "
                          f"(expected POINTS, LINES, POLYGONS, POINT_DATA...)")
    for key, a, b, new in cell_lists:
        ids = _new_cells(key, a, b) if new else _old_cells(key, a, b)
        if ids is not None and n_points is not None:
            _in_range(ids, n_points, _CELL_WORDS[key][0], "points", problems)
    if problems:
        raise Problem("; ".join(problems[:2]))


def _count(words, k: int, section: str) -> int:
    try:
        n = int(words[k])
    except (IndexError, ValueError):
        raise Problem(f"the {section} line has no valid count: {b' '.join(words).decode('latin-1')[:60]}") from None
    if n < 0:
        raise Problem(f"the {section} line declares a negative count ({n})")
    return n


def _type(words, k: int) -> bytes:
    kind = words[k].lower() if len(words) > k else b""
    if kind not in _LEGACY_TYPES or kind == b"bit":
        raise Problem(f"unknown data type {kind.decode('latin-1')[:20]!r} in the POINTS line")
    return kind


def _old_cells(key: bytes, d: np.ndarray, n: int) -> np.ndarray | None:
    """Check a VTK 4 cell list ``[npts, id, id, ..., npts, ...]``; return its point ids."""
    one, many, corners = _CELL_WORDS[key]
    if n == 0:
        return d[:0]
    if len(d) == 0:
        raise Problem(f"the {key.decode()} line declares {n} {many} but an empty cell list")
    k = int(d[0])
    if k >= 0 and len(d) == n * (k + 1) and np.all(d[:: k + 1] == k):
        return d.reshape(n, k + 1)[:, 1:]  # a view: _in_range needs only its min and max
    if n > MAX_WALKED_CELLS:
        return None  # mixed sizes and many cells: left to VTK in the child
    values = d.tolist()
    at = 0
    starts = []
    for cell in range(n):
        if at >= len(values):
            raise Problem(f"the {key.decode()} list ends after {cell} of its {n} {many}")
        npts = values[at]
        if npts < 0 or at + 1 + npts > len(values):
            raise Problem(f"{one} {cell} says it has {npts} {corners} but the {key.decode()} list has "
                          f"{len(values) - at - 1} numbers left")
        starts.append(at)
        at += npts + 1
    if at != len(values):
        raise Problem(f"the {key.decode()} list holds {len(values) - at} numbers more than its {n} {many} use")
    mask = np.ones(len(d), dtype=bool)
    mask[starts] = False
    return d[mask]


def _new_cells(key: bytes, offsets: np.ndarray, conn: np.ndarray) -> np.ndarray:
    """Check a VTK 5 cell list (OFFSETS and CONNECTIVITY); return its point ids."""
    if len(offsets) == 0:
        if len(conn):
            raise Problem(f"the {key.decode()} OFFSETS are empty but CONNECTIVITY holds {len(conn)} ids")
        return conn
    if offsets[0] != 0 or offsets[-1] != len(conn) or np.any(np.diff(offsets) < 0):
        raise Problem(f"the {key.decode()} OFFSETS do not match CONNECTIVITY (they must rise from 0 to "
                      f"{len(conn)}, found {int(offsets[0])} to {int(offsets[-1])})")
    return conn


def _in_range(ids: np.ndarray, n_points: int, one: str, points: str, problems: list[str]) -> None:
    if ids.size == 0 or (ids.min() >= 0 and ids.max() < n_points):
        return
    ids = ids.ravel()
    bad = (ids < 0) | (ids >= n_points)
    if bad.any():
        first = int(ids[bad][0]) if not (ids[bad] >= n_points).any() else int(ids[ids >= n_points].max())
        problems.append(f"a {one} refers to point {first} but the file has {n_points} {points}")


class _BinaryScan:
    """Keyword lines and raw big-endian blocks of a binary legacy file."""

    def __init__(self, data, size: int, pos: int):
        self.data, self.size, self.pos = data, size, pos

    def keyword(self):
        while self.pos < self.size and self.data[self.pos:self.pos + 1] in (b"\n", b"\r", b" ", b"\t"):
            self.pos += 1
        if self.pos >= self.size:
            return None
        end = self.data.find(b"\n", self.pos, self.pos + 512)
        if end < 0:
            end = self.size
        words = bytes(self.data[self.pos:end]).split()
        self.pos = end + 1
        if not words or not re.fullmatch(rb"[A-Za-z_]+", words[0]):
            return None  # not a keyword line: VTK's reader will report it
        return words

    def at_end(self) -> bool:
        return self.pos >= self.size

    def _take(self, nbytes: int, what: str) -> int:
        start = self.pos
        if start + nbytes > self.size:
            raise _ends_early(start, start + nbytes, self.size, what)
        self.pos = start + nbytes
        return start

    def skip(self, count: int, kind: bytes, section: str, what: str):
        self._take(count * _LEGACY_TYPES[kind], f"{section} declares {what}")
        return None

    def ints(self, count: int, section: str, what: str) -> np.ndarray:
        start = self._take(count * 4, f"{section} declares {what}")
        # Copies, never views: a view would keep the mmap from closing.
        return np.frombuffer(self.data, dtype=">i4", count=count, offset=start).astype(np.int32)

    def array(self, word: bytes, count: int, section: str) -> np.ndarray:
        words = self.keyword()
        if words is None or words[0].upper() != word or len(words) < 2:
            raise Problem(f"{word.decode()} is missing in the {section} section")
        kind = words[1].lower()
        width = _LEGACY_TYPES.get(kind)
        if width not in (4, 8):
            raise Problem(f"unknown {word.decode()} type {kind.decode('latin-1')[:20]!r} in the {section} section")
        start = self._take(count * width, f"{section} {word.decode()} declares {count} numbers")
        return np.frombuffer(self.data, dtype=">i8" if width == 8 else ">i4", count=count,
                             offset=start).astype(np.int64)

    def field(self, n_arrays: int) -> bool:
        for _ in range(n_arrays):
            words = self.keyword()
            if words is None or len(words) < 4:
                return False
            ncomp, ntuples = _count(words, 1, "FIELD array"), _count(words, 2, "FIELD array")
            width = _LEGACY_TYPES.get(words[3].lower())
            if not width:
                return False  # string or bit arrays: sized by their content; VTK reads them
            self._take(ncomp * ntuples * width, f"the FIELD array {words[0].decode('latin-1')[:30]} declares "
                                                 f"{ncomp * ntuples} values")
        return True


# VTK reads keywords in any case; these are the ones a POLYDATA file can hold.
_KEYWORD_LINE = re.compile(rb"^[ \t]*(POINTS|VERTICES|LINES|POLYGONS|TRIANGLE_STRIPS|POINT_DATA|CELL_DATA|FIELD|"
                           rb"METADATA|OFFSETS|CONNECTIVITY)\b[^\n]*$", re.M | re.I)


class _AsciiScan:
    """Keyword lines and whitespace-separated numbers of an ASCII legacy file."""

    def __init__(self, data, size: int, pos: int):
        self.data, self.size = data, size
        self.keys = _KEYWORD_LINE.finditer(data, pos)
        self.next = next(self.keys, None)
        self.pos = pos

    def keyword(self):
        m = self.next
        if m is None:
            return None
        self.next = next(self.keys, None)
        self.pos = m.end()
        return bytes(m.group(0)).split()

    def at_end(self) -> bool:
        return self.next is None and not self._block().strip()

    def _block(self) -> bytes:
        end = self.next.start() if self.next is not None else self.size
        return bytes(self.data[self.pos:end])

    def skip(self, count: int, kind: bytes, section: str, what: str) -> int:
        tokens = self._block().split()
        if len(tokens) < count:
            raise Problem(f"the file ends early: {section} declares {what} but only {len(tokens)} of its "
                          f"{count} numbers are there")
        extra = next((t for t in tokens[count:] if not re.fullmatch(rb"[-+.0-9eEnNaAiIfF]+", t)), None)
        if extra is not None:
            raise Problem(f"unexpected {extra.decode('latin-1')[:30]!r} after the {section} data"
                          f"{' where the file ends' if extra == tokens[-1] and self.next is None else ''}")
        return len(tokens)

    def ints(self, count: int, section: str, what: str) -> np.ndarray:
        tokens = self._block().split()
        if len(tokens) < count:
            raise Problem(f"the file ends early: {section} declares {what} but only {len(tokens)} of its "
                          f"{count} numbers are there")
        try:
            return np.array(tokens[:count]).astype(np.int64)
        except (ValueError, OverflowError):
            raise Problem(f"the {section} list holds something that is not a whole number") from None

    def array(self, word: bytes, count: int, section: str) -> np.ndarray:
        words = self.keyword()
        if words is None or words[0].upper() != word:
            raise Problem(f"{word.decode()} is missing in the {section} section")
        return self.ints(count, section, f"{count} {word.decode()} numbers")

    def field(self, n_arrays: int) -> bool:
        return False  # array names are free text: the keyword scan cannot step over them


# --------------------------------------------------------------------------- PLY

def _ply(data, size: int) -> None:
    if not data[:3] == b"ply":
        return
    end = data.find(b"end_header", 0, 65536)
    if end < 0:
        # ply.c reads on past the end into memory it never filled: its result varies from run to run.
        raise Problem("the file ends inside its PLY header (no end_header line)" if size < 65536 else
                      "the PLY header has no end_header line in its first 64 kB")
    nl = data.find(b"\n", end)
    if nl < 0:
        raise Problem("the file ends inside its PLY header")
    body = nl + 1
    header = bytes(data[:end]).decode("latin-1").splitlines()
    fmt = None
    elements: list[list] = []  # [name, count, [(kind, type, count_type)]]
    for line in header:
        words = line.split()
        if not words:
            continue
        if words[0] == "format" and len(words) >= 2:
            fmt = words[1]
        elif words[0] == "element" and len(words) >= 3:
            try:
                count = int(words[2])
            except ValueError:
                raise Problem(f"the PLY element {words[1][:30]} has no valid count ({words[2][:20]})") from None
            if count < 0:
                raise Problem(f"the PLY element {words[1][:30]} declares a negative count ({count})")
            elements.append([words[1], count, []])
        elif words[0] == "property" and elements:
            if len(words) >= 5 and words[1] == "list":
                elements[-1][2].append(("list", _PLY_TYPES.get(words[3]), _PLY_TYPES.get(words[2]), words[4]))
            elif len(words) >= 3:
                elements[-1][2].append(("fixed", _PLY_TYPES.get(words[1]), None, words[2]))
    if fmt == "ascii":
        rows = bytes(data[body:]).count(b"\n") + (0 if data[size - 1:size] == b"\n" else 1)
        wanted = sum(count for _, count, _ in elements)
        if rows < wanted:
            raise Problem(f"the file ends early: its PLY header declares {wanted} rows but only {rows} lines follow")
        return
    if fmt not in ("binary_little_endian", "binary_big_endian"):
        return
    order = "<" if fmt == "binary_little_endian" else ">"
    if any(t is None or (kind == "list" and c is None) for _, _, props in elements for kind, t, c, _ in props):
        return  # an unknown property type: ply.c reports it
    pos = body
    n_vertices = None
    for name, count, props in elements:
        lists = [p for p in props if p[0] == "list"]
        fixed = sum(np.dtype(t).itemsize for kind, t, _, _ in props if kind == "fixed")
        what = _plural(count, f"{name} row", f"{name} rows")
        if not lists:
            if pos + count * fixed > size:
                raise _ends_early(pos, pos + count * fixed, size, f"the PLY header declares {what}")
            pos += count * fixed
            if name == "vertex":
                n_vertices = count
            continue
        # Every list holds at least its count: the least the element can take.
        least = count * (fixed + sum(np.dtype(c).itemsize for _, _, c, _ in lists))
        if pos + least > size:
            raise _ends_early(pos, pos + least, size, f"the PLY header declares {what} (at least)")
        if len(lists) != 1 or props[0][0] != "list" or count == 0:
            return  # several lists: each row's size depends on all of them; left to VTK
        _, id_type, count_type, prop = props[0]
        csize, isize = np.dtype(count_type).itemsize, np.dtype(id_type).itemsize
        k = int(np.frombuffer(data, dtype=order + count_type, count=1, offset=pos)[0])
        row = csize + k * isize + fixed
        fits = min(count, (size - pos) // row) if k >= 0 else 0
        block = np.frombuffer(data, dtype=np.uint8, count=fits * row, offset=pos).reshape(fits, row).copy()
        counts = block[:, :csize].copy().view(order + count_type).ravel()
        if k < 0 or not np.all(counts == k):
            _ply_walk(data, size, pos, count, name, order, count_type, id_type, fixed)
            return  # rows of mixed sizes: the walk checked the length; the ids are checked after reading
        if fits < count:
            if size - pos - fits * row < (count - fits) * csize:  # even empty lists would not fit
                raise _ends_early(pos, pos + count * row, size, f"the PLY header declares {what}")
            _ply_walk(data, size, pos, count, name, order, count_type, id_type, fixed)
            return
        if name == "face" and n_vertices is not None and prop in ("vertex_indices", "vertex_index") and k:
            ids = block[:, csize:csize + k * isize].copy().view(order + id_type).ravel()
            problems: list[str] = []
            _in_range(ids.astype(np.int64), n_vertices, "face", "vertices", problems)
            if problems:
                raise Problem(problems[0])
        pos += count * row


def _ply_walk(data, size: int, pos: int, count: int, name: str, order: str, count_type: str, id_type: str,
              fixed: int) -> None:
    """Step over rows of mixed list lengths (a Python loop: each row's start depends on the one before)."""
    if count > MAX_WALKED_CELLS:
        return
    csize, isize = np.dtype(count_type).itemsize, np.dtype(id_type).itemsize
    reader = np.dtype(order + count_type)
    begin = pos
    for row in range(count):
        if pos + csize > size:
            raise _ends_early(begin, pos + csize, size, f"the PLY file stops in {name} row {row} of {count}")
        k = int(np.frombuffer(data, dtype=reader, count=1, offset=pos)[0])
        if k < 0:
            raise Problem(f"{name} row {row} of the PLY file says its list has {k} entries")
        pos += csize + k * isize + fixed
    if pos > size:
        raise _ends_early(begin, pos, size, f"the PLY header declares {count} {name} rows")


# --------------------------------------------------------------------------- STL

def _stl(data, size: int) -> None:
    if size < 84:
        if not bytes(data[:5]).lower() == b"solid":
            raise Problem(f"the file is {size} bytes: too short for a binary STL (84 bytes of header)")
        return
    n = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
    if bytes(data[:5]).lower() == b"solid" and size != 84 + 50 * n:
        return  # ASCII STL (binary ones may start with "solid" too, but then the size matches)
    if size < 84 + 50 * n:
        raise _ends_early(84, 84 + 50 * n, size, f"its header declares {_plural(n, 'triangle', 'triangles')}")


# --------------------------------------------------------------------------- XML .vtp and .vtu

_PIECE = re.compile(rb"<Piece\b([^>]*)>")
_ATTR = re.compile(rb'(\w+)\s*=\s*"([^"]*)"')
_SECTION = re.compile(rb"<(/?)(Points|PointData|CellData|Cells|Verts|Lines|Strips|Polys|DataArray)\b([^>]*)>")
#: The piece's counts of the tuples of each section's arrays (at least: a connectivity array holds more).
_TUPLES = {b"Points": (b"NumberOfPoints",), b"PointData": (b"NumberOfPoints",), b"Cells": (b"NumberOfCells",),
           b"CellData": (b"NumberOfCells", b"NumberOfVerts", b"NumberOfLines", b"NumberOfStrips", b"NumberOfPolys"),
           b"Verts": (b"NumberOfVerts",), b"Lines": (b"NumberOfLines",), b"Strips": (b"NumberOfStrips",),
           b"Polys": (b"NumberOfPolys",)}


def _xml(data, size: int) -> None:
    head_end = data.find(b"<AppendedData", 0, min(size, 1 << 24))
    head_end = head_end if head_end >= 0 else min(size, 1 << 24)
    top = re.compile(rb"<VTKFile\b([^>]*)>").search(data, 0, min(head_end, 65536))
    if top is None:
        return
    compressed = b"compressor" in dict(_ATTR.findall(top.group(1)))
    compressor = dict(_ATTR.findall(top.group(1))).get(b"compressor", b"")
    # LZMA can shrink data by far more than zlib: its pieces' sizes are left to the child's memory limit,
    # and only an absurd number of components is refused.
    lzma = b"LZMA" in compressor
    limit = size * (_LZMA_RATIO if lzma else _ZLIB_RATIO if compressed else 1)
    even = " (even compressed)" if compressed else ""
    pieces = list(_PIECE.finditer(data, 0, head_end))  # on the mmap: no copy of a big inline file
    for k, m in enumerate(pieces):
        attrs = dict(_ATTR.findall(m.group(1)))
        need = 0
        counts = {}
        for key, per in ((b"NumberOfPoints", 12), (b"NumberOfCells", 1), (b"NumberOfVerts", 1),
                         (b"NumberOfLines", 1), (b"NumberOfStrips", 1), (b"NumberOfPolys", 1)):
            if key not in attrs:
                continue
            try:
                n = int(attrs[key])
            except ValueError:
                raise Problem(f"the piece's {key.decode()} is not a whole number "
                              f"({attrs[key].decode('latin-1')[:20]})") from None
            if n < 0:
                raise Problem(f"the piece declares a negative {key.decode()} ({n})")
            # Points: 3 Float32 at least; cells: one offset byte at least.
            counts[key] = n
            need += n * per
            if n * per > limit and not lzma:
                raise Problem(f"the file declares {key.decode()}=\"{n}\", which takes at least "
                              f"{_bytes(n * per)}, but the file is only {_bytes(size)}{even}")
        if need > limit and not lzma:
            raise Problem(f"the file's piece declares at least {_bytes(need)} of data, but the file is only "
                          f"{_bytes(size)}{even}")
        _components(data, m.end(), pieces[k + 1].start() if k + 1 < len(pieces) else head_end, counts, limit,
                    f"{_bytes(size)}{even}")


def _components(data, start: int, end: int, counts: dict, limit: int, size: str) -> None:
    """Each DataArray's NumberOfComponents times its section's tuples, one byte each at least, against ``limit``.

    VTK allocates and fills that many values before it reads one: an ASCII ``.vtu`` whose points
    declared 2147483648 components kept the reader busy for minutes, until the reading child's timeout.
    """
    section = None
    for tag in _SECTION.finditer(data, start, end):
        closing, name, attrs = tag.groups()
        if name != b"DataArray":
            section = None if closing else name
            continue
        attrs = dict(_ATTR.findall(attrs))
        if closing or section is None or b"NumberOfComponents" not in attrs or attrs.get(b"type") == b"Bit":
            continue  # a Bit array packs 8 values in a byte
        label = attrs.get(b"Name", section).decode("latin-1")[:30]
        try:
            n = int(attrs[b"NumberOfComponents"])
        except ValueError:
            raise Problem(f"the array {label!r}'s NumberOfComponents is not a whole number "
                          f"({attrs[b'NumberOfComponents'].decode('latin-1')[:20]})") from None
        tuples = sum(counts.get(key, 0) for key in _TUPLES[section])
        if n < 0:
            raise Problem(f"the array {label!r} declares a negative NumberOfComponents ({n})")
        if n * tuples > limit:
            raise Problem(f"the array {label!r} declares {n} components for each of its {tuples} tuples, which "
                          f"takes at least {_bytes(n * tuples)}, but the file is only {size}")


def _plural(n: int, one: str, many: str) -> str:
    return f"{n} {one if n == 1 else many}"


def _bytes(n: int) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{n} bytes"
