"""The muscle from a label map on the command line: --muscle SEG --segment NAME."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from musclegui.cli.run import main
from musclegui.core import load_case
from musclegui.core.mesh.voxels import inside_voxels

nrrd = pytest.importorskip("nrrd")

BOX = Path(__file__).resolve().parents[2] / "resources" / "samples" / "box"
STEP = 1.0


@pytest.fixture(scope="module")
def segmented(tmp_path_factory):
    """The box case without m0.vtk, and a .seg.nrrd holding the box muscle ("belly") and a small "bone"."""
    folder = tmp_path_factory.mktemp("seg") / "case"
    shutil.copytree(BOX, folder)
    muscle = load_case(folder).muscle
    (folder / "m0.vtk").unlink()
    lo = np.array(muscle.bounds[::2]) - 3 * STEP
    dims = np.ceil((np.array(muscle.bounds[1::2]) - lo) / STEP).astype(int) + 6
    labels = inside_voxels(muscle, lo, dims, STEP).astype(np.uint8)
    labels[:3, :3, :3] = 2                                    # a second segment, away from the belly
    header = {"space": "left-posterior-superior", "space directions": np.eye(3) * STEP, "space origin": lo,
              "Segment0_ID": "S1", "Segment0_Name": "belly", "Segment0_LabelValue": "1", "Segment0_Layer": "0",
              "Segment1_ID": "S2", "Segment1_Name": "bone", "Segment1_LabelValue": "2", "Segment1_Layer": "0"}
    seg = folder.parent / "muscle.seg.nrrd"
    nrrd.write(str(seg), labels, header)
    return folder, seg


def test_the_named_segment_is_the_muscle(segmented, tmp_path, capsys):
    folder, seg = segmented
    out = tmp_path / "f.vtk"
    assert main([str(folder), "--muscle", str(seg), "--segment", "belly", "-o", str(out), "-q"]) == 0, \
        capsys.readouterr().err
    import pyvista as pv

    fibres = pv.read(out)
    assert fibres.n_cells == 134
    # The fibres fill the segmented box: 120 mm long between its end faces.
    assert fibres.bounds[1] - fibres.bounds[0] == pytest.approx(120.0, abs=4.0)


@pytest.mark.parametrize("args, words", [
    (["--segment", "tendon"], "has no segment 'tendon' (it has belly, bone)"),
    ([], "holds 2 segments"),
])
def test_a_missing_or_unnamed_segment_is_one_line_naming_the_file(segmented, tmp_path, capsys, args, words):
    folder, seg = segmented
    assert main([str(folder), "--muscle", str(seg), *args, "-o", str(tmp_path / "f.vtk"), "-q"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(seg) in err[0] and words in err[0]


def test_segment_without_muscle_is_a_usage_error(segmented, capsys):
    folder, _ = segmented
    assert main([str(folder), "--segment", "belly", "-q"]) == 2
    assert "--segment is used only with --muscle" in capsys.readouterr().err
