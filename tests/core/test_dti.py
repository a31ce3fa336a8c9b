"""The DTI check (issue 23, part 4): a decomposition against tracts whose directions are known."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

from musclegui.core import InputError, Parameters, decompose, load_case
from musclegui.core.analysis.dti import compare_tracts, read_tracts
from musclegui.core.io.mesh_files import polyline_polydata
from musclegui.samples.aponeuroses import synthetic_tracts

SAMPLES = Path(__file__).resolve().parents[2] / "resources" / "samples"


@pytest.fixture(scope="module")
def unipennate():
    case = load_case(SAMPLES / "unipennate")
    return case, decompose(case, Parameters(fibre_method="harmonic"))


def test_the_harmonic_fibres_follow_the_built_tracts(unipennate):
    case, result = unipennate
    cmp = compare_tracts(result, synthetic_tracts(noise_deg=0.0), case.muscle)
    assert cmp.points > 5000 and cmp.tracts == 200
    assert cmp.median < 3.0 and cmp.p95 < 10.0 and cmp.within(10) > 0.95
    assert np.median(cmp.tract_lengths) == pytest.approx(np.median(cmp.fascicle_lengths), rel=0.05)
    # Scattered tracts (3 degrees) still agree within 10 degrees almost everywhere.
    noisy = compare_tracts(result, synthetic_tracts(noise_deg=3.0), case.muscle)
    assert noisy.within(10) > 0.9 and noisy.median > cmp.median


def test_fibres_that_stand_up_from_the_aponeuroses_are_told_apart(unipennate):
    case, _ = unipennate
    upright = decompose(case, Parameters(fibre_method="harmonic", harmonic_boundary="potential"))
    cmp = compare_tracts(upright, synthetic_tracts(), case.muscle)
    assert cmp.median > 30.0 and cmp.within(10) < 0.2
    assert np.median(cmp.fascicle_lengths) < 0.6 * np.median(cmp.tract_lengths)


def test_tracts_are_read_from_a_file_and_their_direction_does_not_matter(unipennate, tmp_path):
    case, result = unipennate
    tracts = synthetic_tracts(count=40)
    lines = [t[::-1] if k % 2 else t for k, t in enumerate(tracts)]      # half of them run backwards
    merged = pv.merge([polyline_polydata(t) for t in lines])
    merged.save(tmp_path / "tracts.vtk")
    read = read_tracts(tmp_path / "tracts.vtk")
    assert len(read) == 40
    both = compare_tracts(result, read, case.muscle)
    forward = compare_tracts(result, tracts, case.muscle)
    assert both.median == pytest.approx(forward.median, abs=1e-6)


def test_a_tract_file_without_lines_or_off_the_muscle_is_refused_by_name(unipennate, tmp_path):
    case, result = unipennate
    pv.Sphere().save(tmp_path / "surface.vtk")
    with pytest.raises(InputError, match="polyline") as info:
        read_tracts(tmp_path / "surface.vtk")
    assert info.value.path == tmp_path / "surface.vtk"
    (tmp_path / "broken.vtk").write_bytes(b"# vtk DataFile Version 4.2\nbroken\nASCII\nDATASET POLYDATA\nPOINTS 9")
    with pytest.raises(InputError):
        read_tracts(tmp_path / "broken.vtk")
    far = [t + [500.0, 0.0, 0.0] for t in synthetic_tracts(count=5)]
    with pytest.raises(InputError, match="inside the muscle"):
        compare_tracts(result, far, case.muscle)
