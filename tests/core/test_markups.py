"""Slicer Markups JSON in and out, and the coordinate-system rule (issue 11.1, 11.2)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

from musclegui.core import Parameters, decompose, load_case, save_case
from musclegui.core.errors import InputError
from musclegui.core.io.mesh_files import load_polyline, write_polydata

from tests.helpers.slicer import RAS, slicer_markup, write_slicer
from musclegui.core.io.markups import read_markup_polyline, read_markups

BOX = Path(__file__).resolve().parents[2] / "resources" / "samples" / "box"
PARAMS = Parameters(surface_subdivision=3, volume_subdivision=2, seed=1)


def to_markups_case(src: Path, dst: Path, space: str, muscle_ext: str = ".vtk") -> Path:
    """The box sample with every guide and outline as a Slicer markups file instead of .vtk."""
    shutil.copytree(src, dst)
    for f in sorted(dst.glob("f*.vtk")):
        pts = load_polyline(f)
        # A second markup in the same file (a landmark list) must be ignored.
        landmark = slicer_markup("Fiducial", "landmarks", pts[:1], space)
        write_slicer(dst / f"{f.stem}.mrk.json", [slicer_markup("Curve", f.stem, pts, space), landmark])
        f.unlink()
    for f in sorted(dst.glob("[ab]o*.vtk")):
        pts = load_polyline(f, ring=True)
        write_slicer(dst / f"{f.stem}.mrk.json", [slicer_markup("ClosedCurve", f.stem, pts, space)])
        f.unlink()
    if muscle_ext != ".vtk":
        muscle = pv.read(dst / "m0.vtk")
        (dst / "m0.vtk").unlink()
        write_polydata(dst / f"m0{muscle_ext}", muscle, space=None)
    return dst


@pytest.fixture(scope="module")
def vtk_fibres():
    return decompose(load_case(BOX), PARAMS).fibres


def same_fibres(a, b, atol):
    assert len(a) == len(b) > 0
    for fa, fb in zip(a, b):
        assert fa.shape == fb.shape
        assert np.abs(fa - fb).max() < atol


@pytest.mark.parametrize("space", ["LPS", "RAS"])
def test_slicer_markups_case_gives_the_fibres_of_the_vtk_case(tmp_path, vtk_fibres, space):
    folder = to_markups_case(BOX, tmp_path / "c", space)
    assert not list(folder.glob("f*.vtk"))
    case = load_case(folder)
    assert [p.name for p in case.guide_paths] == [f"f{i}.mrk.json" for i in range(5)]
    assert [a.outline_path.name for a in case.areas] == ["ao0.mrk.json", "bo0.mrk.json"]
    assert case.space == "LPS"
    mixed = [n for n in case.notices if n.code == "space-converted"]
    if space == "RAS":
        # LPS meshes with RAS markups: one notice naming every converted file, and only those.
        assert len(mixed) == 1
        for name in ("f0.mrk.json", "f4.mrk.json", "ao0.mrk.json", "bo0.mrk.json"):
            assert name in mixed[0].message
        assert "m0.vtk" not in mixed[0].message
    else:
        assert mixed == []
    same_fibres(decompose(case, PARAMS).fibres, vtk_fibres, atol=1e-6)


def test_stl_muscle_with_markups(tmp_path, vtk_fibres):
    folder = to_markups_case(BOX, tmp_path / "c", "RAS", muscle_ext=".stl")
    case = load_case(folder)
    assert case.muscle_path.name == "m0.stl"
    # An untagged STL is LPS: nothing converted but the markups.
    assert np.allclose(case.muscle.bounds, load_case(BOX).muscle.bounds, atol=1e-4)
    # STL stores float32 coordinates: the fibres agree to well under a micrometre per mm of size.
    same_fibres(decompose(case, PARAMS).fibres, vtk_fibres, atol=1e-3)


def test_ras_tagged_meshes_are_converted(tmp_path, vtk_fibres):
    folder = tmp_path / "c"
    shutil.copytree(BOX, folder)
    for f in folder.glob("*.vtk"):
        poly = pv.read(f)
        poly.points = np.asarray(poly.points) @ RAS
        write_polydata(f, poly, space="RAS")
    case = load_case(folder)
    assert case.space == "LPS" and not [n for n in case.notices if n.code == "space-converted"]
    assert np.allclose(case.muscle.bounds, (0, 120, -20, 20, 0, 20))
    # the half turn keeps the winding: the muscle still has positive volume and outward normals
    assert case.muscle.volume == pytest.approx(96000, rel=1e-3)
    same_fibres(decompose(case, PARAMS).fibres, vtk_fibres, atol=1e-6)
    # only the muscle in RAS: a mixed case, and the notice names it alone
    (folder / "m0.vtk").unlink()
    shutil.copy(BOX / "f0.vtk", folder / "f0.vtk")
    write_polydata(folder / "m0.vtk", pv.read(BOX / "m0.vtk"), space=None)
    notice = [n for n in load_case(folder).notices if n.code == "space-converted"]
    assert len(notice) == 1 and "f1.vtk" in notice[0].message and "f0.vtk" not in notice[0].message


def test_vtk_wins_over_markups_and_markups_fill_gaps(tmp_path):
    folder = tmp_path / "c"
    shutil.copytree(BOX, folder)
    shifted = load_polyline(folder / "f2.vtk") + [0, 0, 0]
    write_slicer(folder / "f2.mrk.json", [slicer_markup("Curve", "f2", shifted[:3])])
    case = load_case(folder)
    assert case.guide_paths[2].name == "f2.vtk" and len(case.guides[2]) == len(shifted)
    (folder / "f2.vtk").unlink()
    case = load_case(folder)
    assert case.guide_paths[2].name == "f2.mrk.json" and np.allclose(case.guides[2], shifted[:3])


def test_reader_follows_slicer_conventions(tmp_path):
    pts = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 9.0, 11.0]])
    markup = slicer_markup("Curve", "g", pts, "RAS", units=["um", "UCUM", "micrometer"],
                           extra_points=[(None, "undefined"), ([9, 9, 9], "preview"), (None, "missing")])
    path = write_slicer(tmp_path / "g.mrk.json", [markup, slicer_markup("ClosedCurve", "o", pts[::-1], "LPS")])
    first, second = read_markups(path)
    # Slicer 5 writes no "name" (the node name lives in the scene)
    assert (first.type, first.name, first.space) == ("Curve", "", "RAS")
    # Slicer keeps positions in mm whatever the display unit it writes (its reader does not scale them);
    # the unit is kept for a notice. Unplaced points are left out.
    assert np.allclose(first.points, pts) and first.units == "um"
    assert second.type == "ClosedCurve" and np.allclose(second.points, pts[::-1])
    points, space = read_markup_polyline(path, ring=True)
    assert space == "LPS" and np.allclose(points, pts[::-1])
    # coordinateSystem and coordinateUnits may be absent: Slicer's defaults are LPS and mm
    bare = {"@schema": "x", "markups": [{"type": "Curve", "controlPoints": [{"position": list(p)} for p in pts]}]}
    (tmp_path / "bare.mrk.json").write_text(json.dumps(bare))
    assert np.allclose(read_markup_polyline(tmp_path / "bare.mrk.json")[0], pts)


@pytest.mark.parametrize("content, message", [
    ("{not json", "the markups file: not valid JSON"),
    ('{"markups": 3}', "no \"markups\" list"),
    ('{"markups": [{"type": "Fiducial", "controlPoints": []}]}', "no guide \\(Curve\\) markup \\(found: Fiducial\\)"),
    ('{"markups": [{"type": "Curve", "controlPoints": [{"position": [0, 0, 0]}, {"position": [1, 0, 0]}]},'
     ' {"type": "Curve", "name": "other", "controlPoints": []}]}', "holds 2 guide"),
    ('{"markups": [{"type": "Curve", "coordinateSystem": "XYZ", "controlPoints": []}]}', "neither LPS nor RAS"),
    ('{"markups": [{"type": "Curve", "coordinateUnits": ["in", "DCM", "inch"], "controlPoints": []}]}', "UCUM"),
    ('{"markups": [{"type": "Curve", "coordinateUnits": 3, "controlPoints": []}]}', "coordinateUnits"),
    ('{"markups": [{"type": "Curve", "coordinateSystem": 2, "controlPoints": []}]}', "neither LPS nor RAS"),
    ('{"markups": [{"type": "Curve", "controlPoints": [{"position": [0, 0]}]}]}', "control point 1"),
    ('{"markups": [{"type": "Curve", "controlPoints": [{"position": [0, NaN, 0]}]}]}', "three finite"),
    ('{"markups": [{"type": "Curve", "controlPoints": [{"position": [0, 1' + "0" * 400 + ', 0]}]}]}',
     "three finite"),                                    # an integer no float can hold
    ('{"markups": [{"type": "Curve", "controlPoints": [' + ", ".join(['{"position": [0, 0, 0]}'] * 100_001)
     + ']}]}', "holds 100,003 JSON objects"),
    ('{"markups": [{"type": "Curve", "controlPoints": [{"position": [0, 0, 0]}, '
     '{"position": [1, 1, 1], "positionStatus": "undefined"}]}]}', "1 placed control points"),
])
def test_bad_markups_name_the_file(tmp_path, content, message):
    path = tmp_path / "f0.mrk.json"
    path.write_text(content)
    with pytest.raises(InputError, match=message) as info:
        read_markup_polyline(path)
    assert "f0.mrk.json" in str(info.value)


def test_bad_markups_file_in_a_case_is_named(tmp_path):
    folder = to_markups_case(BOX, tmp_path / "c", "LPS")
    (folder / "f3.mrk.json").write_text('{"markups": [{"type": "Line", "controlPoints": []}]}')
    with pytest.raises(InputError, match="f3.mrk.json"):
        load_case(folder)


def test_save_case_writes_markups_slicer_reads_back(tmp_path):
    case = load_case(BOX)
    written = save_case(case, tmp_path / "c", markups_too=True)
    names = sorted(p.name for p in written)
    assert {"f0.mrk.json", "f4.mrk.json", "ao0.mrk.json", "bo0.mrk.json", "f0.vtk"} <= set(names)
    doc = json.loads((tmp_path / "c" / "ao0.mrk.json").read_text())
    assert doc["@schema"].endswith("markups-schema-v1.0.3.json#")
    (m,) = doc["markups"]
    assert (m["type"], m["coordinateSystem"], m["coordinateUnits"]) == ("ClosedCurve", "LPS", "mm")
    assert all(cp["positionStatus"] == "defined" and len(cp["position"]) == 3 for cp in m["controlPoints"])
    assert len(m["controlPoints"]) == len(case.areas[0].outline)
    # With the .vtk guides and outlines gone, the markups alone give the same case.
    for f in (tmp_path / "c").glob("[fab]*.vtk"):
        if f.stem[:1] == "f" or f.stem[1:2] == "o":
            f.unlink()
    back = load_case(tmp_path / "c")
    assert all(np.allclose(a, b) for a, b in zip(back.guides, case.guides)) and len(back.guides) == 5
    assert all(np.allclose(a.outline, b.outline) for a, b in zip(back.areas, case.areas))


def test_save_case_overwrite_removes_stale_markups(tmp_path):
    case = load_case(BOX)
    save_case(case, tmp_path, markups_too=True)
    case.guides = case.guides[:3]
    save_case(case, tmp_path, overwrite=True)
    assert sorted(p.name for p in tmp_path.glob("f*")) == ["f0.vtk", "f1.vtk", "f2.vtk"]
    assert len(load_case(tmp_path).guides) == 3


@pytest.mark.parametrize("system, space", [("0", "RAS"), ("1", "LPS"), (0, "RAS"), (1, "LPS")])
def test_older_slicers_numbered_coordinate_systems_are_read(tmp_path, system, space):
    # Slicer before 4.11 wrote coordinateSystem as a number: 0 for RAS, 1 for LPS.
    pts = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
    stored = pts * ([-1, -1, 1] if space == "RAS" else 1)
    doc = {"markups": [{"type": "Curve", "coordinateSystem": system,
                        "controlPoints": [{"position": list(p)} for p in stored]}]}
    (tmp_path / "f0.mrk.json").write_text(json.dumps(doc))
    (m,) = read_markups(tmp_path / "f0.mrk.json")
    assert m.space == space and np.allclose(m.points, pts)


@pytest.mark.parametrize("units", ["cm", "um", "\u00b5m", ["cm", "UCUM", "centimeter"]])
def test_other_display_units_keep_the_values_in_mm_and_say_so(tmp_path, units):
    from musclegui.core import load_case

    folder = tmp_path / "case"
    shutil.copytree(BOX, folder)
    guide = load_case(folder).guides[0]
    (folder / "f0.vtk").unlink()
    write_slicer(folder / "f0.mrk.json", [slicer_markup("Curve", "f0", guide, "LPS", units=units)])
    case = load_case(folder)
    assert np.allclose(case.guides[0], guide)
    notes = [n.message for n in case.notices if n.code == "markup-units"]
    assert len(notes) == 1 and "f0.mrk.json" in notes[0] and "taken as mm" in notes[0]


def test_a_markups_file_of_millions_of_points_is_refused_before_it_is_parsed(tmp_path, monkeypatch):
    # Five million empty objects are 15 MB of text, under the JSON cap, but about a GB once parsed.
    import json

    from musclegui.core.io import guarded

    path = tmp_path / "f0.mrk.json"
    path.write_text('{"markups": [{"type": "Curve", "controlPoints": [' + ",".join(["{}"] * 5_000_000) + "]}]}")

    def never(*args, **kwargs):
        raise AssertionError("the file was parsed")

    monkeypatch.setattr(guarded, "json", type("NoJson", (), {"loads": staticmethod(never),
                                                             "JSONDecodeError": json.JSONDecodeError}))
    with pytest.raises(InputError, match="f0.mrk.json.*5,000,002 JSON objects"):
        read_markup_polyline(path)
