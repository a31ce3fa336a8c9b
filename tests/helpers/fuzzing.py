"""Damaging files for the fuzz tests, and the capped process that reads them (``tests/core/loader_harness.py``).

A base file is damaged by one :data:`mutation`: cut off at a point, bytes overwritten, a number of
its text lines replaced (:data:`EDITS`), a run of bytes cut out, one of its keywords swapped for
another of its format's (encodings, types, section names), or a number of its binary header
replaced (:attr:`Base.fields`: a NIfTI header, the block headers of a ``.vtu``'s appended data,
the binary cell lists of a legacy ``.vtk``, the section headers of a binary Gmsh file).
:class:`CappedHarness` runs the loaders on the damaged files in a process limited to
:data:`MEMORY_CAP` bytes of address space and :data:`TIME_CAP` seconds per file.
"""

from __future__ import annotations

from contextlib import contextmanager

import gzip
import json
import math
import os
import re
import resource
import select
import signal
import struct
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from hypothesis import strategies as st

from .hostile import LIMIT, ROOT

#: Values a damaged header number is replaced with: off by one, zero, negative, huge, the 8.1 cell size.
EDITS = [0, 1, -1, 2, 3, 7, 255, 256, 65535, 2**31 - 1, 2**31, 2**32 + 3, 0x00FF0003, 99999999999, 10**20]
#: And, besides those, for a binary float field (a NIfTI voxel size, offset or matrix entry).
FLOAT_EDITS = [-0.0, 0.5, 1e-30, 1e30, 3.4e38, math.inf, -math.inf, math.nan, 348.0, 352.0]
#: Address space of the harness and of the reading child it starts (the command line's cap in hostile tests).
MEMORY_CAP = LIMIT
#: Seconds one file may take: the files are a few kB, so anything near this is a hang.
TIME_CAP = float(os.environ.get("MUSCLEGUI_FUZZ_TIME_CAP", "20"))
HARNESS = ROOT / "tests" / "core" / "loader_harness.py"


@dataclass(frozen=True, repr=False)
class Base:
    """An undamaged file and how to damage and judge it.

    Attributes
    ----------
    data : bytes
        The file as written.
    loader : str
        The harness's loader for it (``"volume"``, ``"segmentation"``, ...).
    strict : bool
        Cutting real data off its end must be an error (or give the whole file's result).
    path : Path
        The base file itself; damaged copies go into temporary folders beside it, under its name.
    fields : tuple of (int, str)
        Binary header numbers, as (offset, :mod:`struct` format with its byte order).
    words : tuple of bytes
        Keywords of its format, which a ``"word"`` mutation swaps for one another.
    gzipped : bool
        The whole file is one gzip stream (``.nii.gz``): ``fields`` are offsets into what it inflates
        to, and a mutation marked ``inside`` damages that and compresses it again.
    """

    data: bytes
    loader: str
    strict: bool
    path: Path
    fields: tuple = ()
    words: tuple = ()
    gzipped: bool = False

    def __repr__(self) -> str:
        return f"<{self.path.name}: {self.loader}, {len(self.data)} bytes>"


class Bases(dict):
    """The undamaged files by name; a short repr, so that Hypothesis's report of a failing example stays readable."""

    def __repr__(self) -> str:
        return f"<{len(self)} base files>"


_TEXT_LINE = re.compile(rb"(?m)^[^\n]{1,300}$")
_PRINTABLE = re.compile(rb"[ -~\t\r]*")
_KEYWORD = re.compile(rb"[ \t]*[A-Za-z<$*]")


def text_numbers(data: bytes, keyword_lines: bool) -> list[tuple[int, int]]:
    """Spans of the decimal numbers on a file's printable lines.

    Parameters
    ----------
    data : bytes
    keyword_lines : bool
        Only lines that start with a keyword (a letter, ``<``, ``$`` or ``*``, after blanks): the
        headers of the binary formats. Otherwise every printable line, data included: a Gmsh
        file's counts and a legacy ASCII file's cell sizes stand on lines of numbers.
    """
    spans = []
    for line in _TEXT_LINE.finditer(data[:200_000]):
        text = line.group(0)
        if not _PRINTABLE.fullmatch(text) or (keyword_lines and not _KEYWORD.match(text)):
            continue  # binary data that happens to sit between two newlines, or a data line
        spans += [(line.start() + m.start(), line.start() + m.end()) for m in re.finditer(rb"\d+", text)]
    return spans


def word_spans(data: bytes, words) -> list[tuple[int, int]]:
    """Spans of the whole-word occurrences of ``words`` (bytes) in the first 200 kB of ``data``."""
    if not words:
        return []
    alternatives = b"|".join(re.escape(w) for w in sorted(words, key=len, reverse=True))
    pattern = re.compile(rb"(?<![A-Za-z0-9_$*])(?:" + alternatives + rb")(?![A-Za-z0-9_])")
    return [m.span() for m in pattern.finditer(data[:200_000])]


_NUMBER = st.sampled_from(EDITS) | st.integers(-9, 10**7)
#: A text number may also become one that is not finite, or not a whole number, or underflows.
_TEXT_NUMBER = _NUMBER | st.sampled_from(["nan", "inf", "-inf", "1e999", "1e-320", "-0", "0.0", "1.5", "0x10"])
#: One damage: ``(kind, argument, inside)``; ``inside`` applies it to what a gzipped base inflates to.
mutation = st.tuples(
    st.one_of(
        st.tuples(st.just("truncate"), st.floats(0.0, 1.0, allow_nan=False)),
        st.tuples(st.just("flip"), st.lists(st.tuples(st.floats(0.0, 1.0, allow_nan=False, exclude_max=True),
                                                      st.integers(0, 255)), min_size=1, max_size=6)),
        st.tuples(st.just("number"), st.tuples(st.integers(0, 10**6), _TEXT_NUMBER)),
        st.tuples(st.just("anynumber"), st.tuples(st.integers(0, 10**6), _TEXT_NUMBER)),
        st.tuples(st.just("cut"), st.tuples(st.floats(0.0, 1.0, allow_nan=False), st.integers(1, 64))),
        st.tuples(st.just("word"), st.tuples(st.integers(0, 10**6), st.integers(0, 10**6))),
        st.tuples(st.just("field"), st.tuples(st.integers(0, 10**6), st.sampled_from(EDITS + FLOAT_EDITS) | _NUMBER)),
    ),
    st.booleans(),
)


def _pack(fmt: str, value) -> bytes:
    """``value`` in a binary field: floats as they are, integers wrapped to the field's width (as a bad writer would)."""
    if fmt[-1] in "efd":
        return struct.pack(fmt, float(value))
    width = struct.calcsize(fmt)
    number = int(value) if isinstance(value, int) or math.isfinite(value) else -1
    return struct.pack(fmt[:-1] + fmt[-1].upper(), number % 2 ** (8 * width))


def truncate(data: bytes, fraction: float) -> tuple[bytes, bool]:
    """The first ``fraction`` of the bytes, and whether real data (not only white space) was cut off."""
    cut = int(fraction * len(data))
    return data[:cut], bool(data[cut:].strip())


def overwrite(data: bytes, edits) -> bytes:
    """The bytes with ``(fraction of the length, byte value)`` edits applied."""
    out = bytearray(data)
    for where, value in edits:
        out[int(where * len(out))] = value
    return bytes(out)


@contextmanager
def quiet_harness():
    """A :class:`CappedHarness` for a test module; on closing, nothing may have reached its stderr."""
    h = CappedHarness()
    try:
        yield h
    finally:
        h.close()
    assert h.stderr() == "", h.stderr()[-2000:]


def _damage(data: bytes, kind: str, arg, base: Base) -> tuple[bytes, bool]:
    if kind == "truncate":
        return truncate(data, arg)
    if kind == "flip":
        return overwrite(data, arg), False
    if kind in ("number", "anynumber"):
        spans = text_numbers(data, keyword_lines=kind == "number")
        if not spans:
            return data, False
        start, end = spans[arg[0] % len(spans)]
        return data[:start] + str(arg[1]).encode() + data[end:], False
    if kind == "word":
        spans = word_spans(data, base.words)
        if not spans:
            return data, False
        start, end = spans[arg[0] % len(spans)]
        return data[:start] + base.words[arg[1] % len(base.words)] + data[end:], False
    if kind == "field":
        if not base.fields:
            return data, False
        at, fmt = base.fields[arg[0] % len(base.fields)]
        packed = _pack(fmt, arg[1])
        return data[:at] + packed + data[at + len(packed):], False
    where, length = arg
    at = int(where * len(data))
    return data[:at] + data[at + length:], False


def mutate(base: Base, how) -> tuple[bytes, bool]:
    """The damaged bytes of ``base``, and whether real data was cut off the end (a plain truncation).

    ``how`` is one :data:`mutation`. A ``"field"`` edit of a gzipped base, and any other marked
    ``inside``, damages what it inflates to, which is then compressed again: the header inside the
    stream is reached, not only the stream's own bytes.
    """
    (kind, arg), inside = how
    if base.gzipped and (inside or kind == "field"):
        damaged, cut_data = _damage(gzip.decompress(base.data), kind, arg, base)
        return gzip.compress(damaged, mtime=0), cut_data
    return _damage(base.data, kind, arg, base)


# --------------------------------------------------------------------------- binary fields of the base files

#: NIfTI-1 header fields (offset, format) that say how to read the voxels (little-endian, as VTK writes it).
NIFTI_FIELDS = (((0, "<i"),) + tuple((40 + 2 * k, "<h") for k in range(8)) + ((70, "<h"), (72, "<h"))
                + tuple((76 + 4 * k, "<f") for k in range(8))
                + ((108, "<f"), (112, "<f"), (116, "<f"), (120, "<h"), (252, "<h"), (254, "<h"))
                + tuple((256 + 4 * k, "<f") for k in range(18)))


def vtu_appended_fields(data: bytes) -> tuple:
    """The block headers of a ``.vtu``'s raw appended data: byte counts, or block counts and compressed sizes."""
    top = re.search(rb"<VTKFile\b[^>]*>", data).group(0)
    width = 8 if b'header_type="UInt64"' in top else 4
    fmt = "<Q" if width == 8 else "<I"
    start = data.index(b"_", data.index(b'<AppendedData encoding="raw"')) + 1
    fields = []
    for m in re.finditer(rb'\boffset="(\d+)"', data[:start]):
        at = start + int(m.group(1))
        if b"compressor=" in top:
            blocks = struct.unpack_from(fmt, data, at)[0]
            fields += [(at + k * width, fmt) for k in range(3 + blocks)]
        else:
            fields.append((at, fmt))
    return tuple(fields)


def legacy_fields(data: bytes) -> tuple:
    """Every number of a binary legacy unstructured grid's cell sections (big-endian, as VTK writes them).

    VTK 4.2 keeps ``CELLS n size`` as one int32 list of (count, ids...); 5.1 as ``OFFSETS`` and
    ``CONNECTIVITY`` of 64-bit ints; both have ``CELL_TYPES n`` int32 after. Stops at the first
    attribute section (``CELL_DATA``, ``POINT_DATA``).
    """
    widths = {b"float": 4, b"double": 8, b"int": 4, b"vtktypeint64": 8, b"vtktypeint32": 4}
    new_cells = data.startswith(b"# vtk DataFile Version 5")
    pos, fields, counts = 0, [], {}
    for _ in range(4):  # the version line, title, BINARY and DATASET lines
        pos = data.index(b"\n", pos) + 1

    def block(count, kind):
        nonlocal pos
        width = widths[kind]
        if kind != b"float" and kind != b"double":
            fields.extend((pos + k * width, ">q" if width == 8 else ">i") for k in range(count))
        pos += count * width
        pos += data[pos:pos + 1] == b"\n"  # VTK ends each binary block with a newline

    while pos < len(data):
        end = data.index(b"\n", pos)
        words = data[pos:end].split()
        pos = end + 1
        if not words:
            continue
        if words[0] == b"POINTS":
            block(3 * int(words[1]), words[2])
        elif words[0] == b"CELLS" and new_cells:
            counts = {b"OFFSETS": int(words[1]), b"CONNECTIVITY": int(words[2])}
        elif words[0] == b"CELLS":
            block(int(words[2]), b"int")
        elif words[0] in counts:
            block(counts[words[0]], words[1])
        elif words[0] == b"CELL_TYPES":
            block(int(words[1]), b"int")
        else:
            break
    return tuple(fields)


def gmsh_fields(data: bytes) -> tuple:
    """The binary section headers of a binary Gmsh file (and its node ids and element rows, in 2.2).

    Gmsh 2.2 writes a node as (int32 id, 3 doubles) and an element block as (type, count, tags)
    then int32 rows; 4.1 opens ``$Nodes`` and ``$Elements`` with four size_t counts, then blocks of
    (int dim, int tag, int kind or parametric, size_t count).
    """
    version = data.split(b"\n", 2)[1].split()[0]
    fields = []
    if version.startswith(b"4"):
        for section in (b"$Nodes\n", b"$Elements\n"):
            at = data.index(section) + len(section)
            fields += [(at + 8 * k, "<q") for k in range(4)]
            fields += [(at + 32 + 4 * k, "<i") for k in range(3)] + [(at + 44, "<q")]
            if section == b"$Elements\n":
                fields += [(at + 52 + 8 * k, "<q") for k in range(15)]  # the first three tetrahedra
        return tuple(fields)
    at = data.index(b"$Nodes\n") + len(b"$Nodes\n")
    line = data.index(b"\n", at)
    n_nodes = int(data[at:line])
    fields += [(line + 1 + 28 * k, "<i") for k in range(n_nodes)]
    at = data.index(b"$Elements\n") + len(b"$Elements\n")
    pos = data.index(b"\n", at) + 1
    n_elements = int(data[at:pos])
    corners = {4: 4, 5: 8}
    seen = 0
    while seen < n_elements:
        kind, count, tags = struct.unpack_from("<3i", data, pos)
        row = 1 + tags + corners[kind]
        fields += [(pos + 4 * k, "<i") for k in range(3 + count * row)]
        pos += 4 * (3 + count * row)
        seen += count
    return tuple(fields)


# --------------------------------------------------------------------------- the capped harness

def _caps() -> None:  # pragma: no cover - runs in the harness process before it starts
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))


class CappedHarness:
    """``tests/core/loader_harness.py`` in a process of its own, capped in memory and time; restarted after a crash.

    The harness and the reading child it starts share one process group (a session of their own),
    so that a hang ends both. The address-space cap is inherited by the reading child, whose own
    larger limit cannot raise it.

    Parameters
    ----------
    seconds : float
        Time one file may take before it counts as a hang.
    """

    def __init__(self, seconds: float = TIME_CAP):
        self.seconds = seconds
        self.errors = tempfile.TemporaryFile()
        self.proc: subprocess.Popen | None = None
        self._whole: dict = {}

    def start(self) -> None:
        """Start the harness process (done by :meth:`load` when none runs)."""
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
        self.proc = subprocess.Popen([sys.executable, str(HARNESS)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=self.errors, env=env, preexec_fn=_caps, start_new_session=True)

    def load(self, path: Path, loader: str) -> dict:
        """The harness's answer for one file; ``outcome`` ``"crash"`` or ``"hang"`` when it gave none."""
        if self.proc is None or self.proc.poll() is not None:
            self.start()
        self.proc.stdin.write((json.dumps({"path": str(path), "loader": loader}) + "\n").encode())
        self.proc.stdin.flush()
        ready, _, _ = select.select([self.proc.stdout], [], [], self.seconds)
        if not ready:
            self._kill()
            return {"outcome": "hang", "problem": f"no answer within {self.seconds:.0f} s"}
        answer = self.proc.stdout.readline()
        if not answer:
            code = self.proc.wait()
            self._kill()
            return {"outcome": "crash", "problem": f"the loader process died (exit status {code})"}
        return json.loads(answer)

    def whole(self, base: Base) -> dict:
        """The answer for the undamaged base file (asked once)."""
        if base.path not in self._whole:
            self._whole[base.path] = self.load(base.path, base.loader)
        return self._whole[base.path]

    def stderr(self) -> str:
        """What the harness and its reading children wrote to stderr so far."""
        self.errors.seek(0)
        return self.errors.read().decode("utf-8", "replace")

    def _kill(self) -> None:
        proc, self.proc = self.proc, None
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # the group is this harness's own session
        except ProcessLookupError:
            pass
        proc.wait()
        proc.stdin.close()
        proc.stdout.close()

    def close(self) -> None:
        """End the harness (its reading child ends when its stdin closes)."""
        if self.proc is not None:
            self.proc.stdin.close()
            self.proc.wait(timeout=60)
            self.proc.stdout.close()
            self.proc = None
