"""Fuzz the loaders: damaged .vtk, .vtp, .stl, .ply and .obj files give a clean InputError or a sound result.

Hypothesis truncates valid files, overwrites bytes and edits the numbers in
their headers. The loaders run in one long-lived subprocess
(``loader_harness.py``, capped in memory and time: :class:`tests.helpers.fuzzing.CappedHarness`) so
that a crash or a hang fails the test instead of killing
pytest, and so that hundreds of examples cost one Python start. The seed is
fixed (``derandomize=True``, no example database): CI runs the same examples
every time. ``MUSCLEGUI_FUZZ_EXAMPLES`` raises the count for a longer campaign.
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from musclegui.core.io.mesh_files import polyline_polydata, write_polydata  # noqa: E402
from tests.helpers.fuzzing import overwrite, quiet_harness, truncate  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
HARNESS = Path(__file__).with_name("loader_harness.py")
EXAMPLES = int(os.environ.get("MUSCLEGUI_FUZZ_EXAMPLES", "300"))
GUIDE = np.column_stack([np.linspace(0, 30, 9), np.linspace(0, 3, 9) ** 2, np.full(9, 5.0)])
#: Values a damaged header number is replaced with: off by one, zero, negative, huge, the 8.1 cell size.
EDITS = [0, 1, -1, 2, 3, 7, 255, 256, 65535, 2**31 - 1, 2**31, 2**32 + 3, 0x00FF0003, 99999999999, 10**20]


class Bases(dict):
    """The undamaged files; a short repr, so that Hypothesis's report of a failing example stays readable."""

    def __repr__(self) -> str:
        return f"<{len(self)} base files>"


NAMES = ("m42.vtk", "m51.vtk", "ma.vtk", "m.vtp", "m.stl", "m.ply", "ma.ply", "m.obj", "f42.vtk", "fa.vtk", "f.vtp",
         "o42.vtk")


@pytest.fixture(scope="module")
def bases(tmp_path_factory) -> dict[str, tuple[bytes, str, bool, Path]]:
    """name -> (bytes, loader, strict, folder). ``strict``: cutting real data off the end must be an error."""
    folder = tmp_path_factory.mktemp("fuzz")
    sphere = pv.Sphere(theta_resolution=7, phi_resolution=5)
    line = polyline_polydata(GUIDE)
    ring = polyline_polydata(np.column_stack([np.cos(np.arange(8)), np.sin(np.arange(8)), np.zeros(8)]))
    made = {
        "m42.vtk": (lambda p: write_polydata(p, sphere), "mesh", True),           # VTK 4.2 binary, ours
        "m51.vtk": (lambda p: sphere.save(p, binary=True), "mesh", True),         # VTK 5.1 binary
        "ma.vtk": (lambda p: sphere.save(p, binary=False), "mesh", False),        # VTK 5.1 ASCII
        "m.vtp": (lambda p: sphere.save(p), "mesh", True),                        # XML, zlib-compressed
        "m.stl": (lambda p: sphere.save(p), "mesh", True),                        # binary STL
        "m.ply": (lambda p: sphere.save(p), "mesh", True),                        # binary PLY
        "ma.ply": (lambda p: sphere.save(p, binary=False), "mesh", False),        # ASCII PLY
        "m.obj": (lambda p: sphere.save(p), "mesh", False),
        "f42.vtk": (lambda p: write_polydata(p, line), "line", True),
        "fa.vtk": (lambda p: line.save(p, binary=False), "line", False),
        "f.vtp": (lambda p: line.save(p), "line", True),
        "o42.vtk": (lambda p: write_polydata(p, ring), "ring", True),
    }
    assert tuple(made) == NAMES
    out = Bases()
    for name, (write, loader, strict) in made.items():
        path = folder / name
        write(path)
        out[name] = (path.read_bytes(), loader, strict, folder)
    return out


def _header_numbers(data: bytes) -> list[tuple[int, int]]:
    """Spans of the decimal numbers on the text lines of a file (keyword lines, XML tags, PLY header)."""
    spans = []
    for line in re.finditer(rb"(?m)^[ \t]*[A-Za-z<][^\n]{0,300}$", data[:200_000]):
        if not re.fullmatch(rb"[ -~\t]*", line.group(0)):
            continue  # binary data that happens to start with a letter
        spans += [(line.start() + m.start(), line.start() + m.end()) for m in re.finditer(rb"\d+", line.group(0))]
    return spans


@pytest.fixture(scope="module")
def harness():
    # VTK's text and our warnings never reach the terminal, whatever the file.
    with quiet_harness() as h:
        yield h


mutation = st.one_of(
    st.tuples(st.just("truncate"), st.floats(0.0, 1.0, allow_nan=False)),
    st.tuples(st.just("flip"), st.lists(st.tuples(st.floats(0.0, 1.0, allow_nan=False, exclude_max=True),
                                                  st.integers(0, 255)), min_size=1, max_size=6)),
    st.tuples(st.just("number"), st.tuples(st.integers(0, 10**6), st.sampled_from(EDITS) | st.integers(-9, 10**7))),
    st.tuples(st.just("cut"), st.tuples(st.floats(0.0, 1.0, allow_nan=False), st.integers(1, 64))),
)


def mutate(data: bytes, how) -> tuple[bytes, bool]:
    """The damaged bytes, and whether real data was cut off the end (a plain truncation)."""
    kind, arg = how
    if kind == "truncate":
        return truncate(data, arg)
    if kind == "flip":
        return overwrite(data, arg), False
    if kind == "number":
        spans = _header_numbers(data)
        if not spans:
            return data, False
        start, end = spans[arg[0] % len(spans)]
        return data[:start] + str(arg[1]).encode() + data[end:], False
    where, length = arg
    at = int(where * len(data))
    return data[:at] + data[at + length:], False


@settings(max_examples=EXAMPLES, derandomize=True, database=None, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(name=st.sampled_from(NAMES), how=mutation)
def test_damaged_files_give_a_clean_error_or_a_sound_result(harness, bases, name, how):
    data, loader, strict, base_dir = bases[name]
    damaged, cut_data = mutate(data, how)
    with tempfile.TemporaryDirectory(dir=base_dir) as folder:
        path = Path(folder) / name
        path.write_bytes(damaged)
        answer = harness.load(path, loader)
        assert path.read_bytes() == damaged, "the loader changed its input"
    assert answer["outcome"] in ("loaded", "error"), (name, how, answer)
    if answer["outcome"] == "error":
        assert answer["path"] == str(path), answer
        assert "\n" not in answer["message"] and len(answer["message"]) < 400, answer
    elif strict and cut_data:
        # A cut exactly between two sections can leave a valid smaller file (a ring's points without
        # its LINES section are the same ring); anything else cut short must be an error.
        whole = harness.load(base_dir / name, loader)
        assert answer["digest"] == whole["digest"], f"{name} cut at {how[1]:.3f} loaded as something else: {answer}"


def test_the_bases_load(harness, bases):
    """The undamaged files load (so that the fuzz test damages something that works)."""
    for name, (data, loader, _, folder) in bases.items():
        path = folder / name
        answer = harness.load(path, loader)
        assert answer["outcome"] == "loaded", (name, answer)
