"""The harmonic method (issue 23, part 2), against geometry whose fascicles are known by construction."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from musclegui.core import InputError, Parameters, decompose, load_case
from musclegui.core.analysis.architecture import architecture
from musclegui.core.errors import CancelledError
from musclegui.core.mesh.geometry import MeshQuery
from musclegui.core.method.harmonic.field import area_samples
from musclegui.core.model import Side
from musclegui.core.parameters import ParameterError

SAMPLES = Path(__file__).resolve().parents[2] / "resources" / "samples"
HARMONIC = Parameters(fibre_method="harmonic")


def _built(name):
    return json.loads((SAMPLES / name / "sample.json").read_text())


@pytest.fixture(scope="module")
def pennate_runs():
    out = {}
    for name in ("unipennate", "bipennate_sheet"):
        case = load_case(SAMPLES / name)
        out[name] = (case, decompose(case, HARMONIC))
    return out


def _distance_to(mesh, points):
    tree = cKDTree(area_samples(mesh, 0.05, np.random.default_rng(0))[0])
    return tree.query(points)[0]


@pytest.mark.parametrize("name", ["unipennate", "bipennate_sheet"])
def test_pennate_fascicles_have_the_built_angle_and_length(pennate_runs, name):
    case, result = pennate_runs[name]
    built = _built(name)
    arch = architecture(result, case)
    assert result.n_fibres >= 0.99 * 300
    assert abs(np.median(arch.pennation) - built["pennation_deg"]) < 3.0
    assert abs(np.nanmedian(arch.area_angle) - built["pennation_deg"]) < 3.0
    assert np.median(arch.fascicle_length) == pytest.approx(built["fascicle_length"], rel=0.05)
    # Straight: the middle 80 % of each fascicle runs along a built direction within 5 degrees.
    dirs = np.array(built["fascicle_directions"])
    chords = np.array([f[int(0.9 * len(f))] - f[int(0.1 * len(f))] for f in result.fibres])
    chords /= np.linalg.norm(chords, axis=1)[:, None]
    off = np.degrees(np.arccos(np.clip((chords @ dirs.T).max(axis=1), -1, 1)))
    assert np.percentile(off, 95) < 5.0


@pytest.mark.parametrize("name", ["unipennate", "bipennate_sheet"])
def test_pennate_fibres_are_inside_and_run_from_a_start_area_to_an_end_area(pennate_runs, name):
    case, result = pennate_runs[name]
    assert result.quality.inside_fraction >= 0.99
    query = MeshQuery(case.muscle)
    inner = np.concatenate([f[1:-1] for f in result.fibres])
    assert np.mean(~query.outside_by(inner, 0.25)) >= 0.99
    firsts = np.array([f[0] for f in result.fibres])
    lasts = np.array([f[-1] for f in result.fibres])
    for k, area in enumerate(case.areas):
        on = (result.start_area_global == k) if area.side is Side.START else (result.end_area_global == k)
        ends = firsts[on] if area.side is Side.START else lasts[on]
        assert on.any(), area.label
        assert _distance_to(area.area, ends).max() < 0.1, area.label


def test_the_bipennate_sheet_is_reached_from_both_sides(pennate_runs):
    case, result = pennate_runs["bipennate_sheet"]
    sheet_z = 15.0
    for k in case.areas_on(Side.START):
        mine = [f for f, a in zip(result.fibres, result.start_area_global) if a == k]
        assert len(mine) > 100
        side = np.sign(np.mean([f[0][2] for f in mine]) - sheet_z)
        # Every fascicle from this face stays on its side of the sheet and ends on it.
        assert all(np.all(side * (f[:-1, 2] - sheet_z) > -0.3) for f in mine)
        assert all(abs(f[-1][2] - sheet_z) < 0.05 for f in mine)


def test_held_potentials_make_fascicles_meet_the_aponeuroses_at_right_angles():
    # The other boundary condition: START at 1 and END at 0. Its streamlines leave and meet an
    # equipotential at right angles, so the fascicles stand up from the slanted prism's faces.
    case = load_case(SAMPLES / "unipennate")
    result = decompose(case, HARMONIC.replace(harmonic_boundary="potential"))
    arch = architecture(result, case)
    last = np.array([f[-1] - f[-4] for f in result.fibres])
    last /= np.linalg.norm(last, axis=1)[:, None]
    assert np.median(np.abs(last[:, 2])) > np.cos(np.radians(15))     # the END face's normal is z
    assert np.median(arch.area_angle) > 60.0
    assert result.quality.inside_fraction >= 0.99


@pytest.mark.parametrize("name", ["box", "two_head", "half_ring", "two_origin"])
def test_the_harmonic_method_on_the_thesis_samples_stays_inside_and_ends_in_the_rings(name):
    case = load_case(SAMPLES / name)
    result = decompose(case, HARMONIC)
    q = result.quality
    assert result.n_fibres == decompose_count(case)
    assert q.inside_fraction >= 0.99
    assert q.ends_in_ring["START"] == 1.0 and q.ends_in_ring["END"] == 1.0
    assert not [n for n in result.notices if n.code in ("streamlines-lost", "fibres-outside", "fibres-share-ends")]
    # Each fibre ends on a point of its own (ended on the nearest of points spread over the area, 2 to 25
    # pairs of these samples' fibres shared one).
    for tips in (np.array([f[0] for f in result.fibres]), np.array([f[-1] for f in result.fibres])):
        assert cKDTree(tips).query(tips, k=2)[0][:, 1].min() > 1e-3
    # Both sides' areas get fibres, in proportion to their surface.
    for side, areas in ((Side.START, result.start_area_global), (Side.END, result.end_area_global)):
        for k in case.areas_on(side):
            assert (areas == k).sum() > 0.05 * result.n_fibres


def test_harmonic_fibres_on_a_small_insertion_end_spread_over_it_each_on_its_own_point():
    # The iliacus's insertion is a 39 mm2 patch, a few voxels across: its voxels reach past its rim and
    # the streamlines converge onto it, so most landed on its rim, 137 pairs of fibres on one point.
    case = load_case(SAMPLES / "iliacus")
    result = decompose(case, HARMONIC)
    assert result.quality.ends_in_ring["END"] == 1.0 and result.quality.inside_fraction >= 0.99
    assert not [n for n in result.notices if n.code == "fibres-share-ends"]
    (k,) = case.areas_on(Side.END)
    ends = np.array([f[-1] for f in result.fibres])
    nearest = cKDTree(ends).query(ends, k=2)[0][:, 1]
    spacing = np.sqrt(result.area_meshes[k].area / len(ends))
    assert nearest.min() > 0.05 * spacing
    # Spread over the patch: random points would keep 0.5 of the spacing on average (0.20 before, 0.62 now).
    assert nearest.mean() > 0.4 * spacing
    # The move onto each fibre's point is taken up along its last stretch: no kink at the end.
    for fibre in result.fibres:
        d = np.diff(fibre[-8:], axis=0)
        d /= np.linalg.norm(d, axis=1)[:, None]
        assert np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", d[1:], d[:-1]), -1, 1))).max() < 45.0


def test_held_potentials_keep_each_landing_and_say_which_fibres_share_an_end():
    # With held potentials the fibres meet the area at right angles where their streamlines land; on the
    # iliacus's small insertion these converge, and the run names the fibres that end on one point.
    case = load_case(SAMPLES / "iliacus")
    result = decompose(case, HARMONIC.replace(harmonic_boundary="potential"))
    (notice,) = [n for n in result.notices if n.code == "fibres-share-ends"]
    ends = np.array([f[-1] for f in result.fibres])
    tree = cKDTree(ends)
    pairs = tree.query_pairs(1e-5, output_type="ndarray")              # one point, to the print's precision
    assert len(pairs) and set(np.unique(pairs)) <= set(notice.fibres)
    named = np.array(notice.fibres)
    assert tree.query(ends[named], k=2)[0][:, 1].max() < 1e-3        # and each named fibre shares its end
    assert "held-potential boundary" in notice.message


def test_a_fibre_s_tail_takes_up_its_move_in_a_ramp_and_the_rest_stays():
    from musclegui.core.method.harmonic.ends import TAIL_STEPS, bend_tails

    path = np.column_stack([np.zeros(41), np.zeros(41), np.linspace(0.0, 20.0, 41)])   # 0.5 apart
    other = path + [5.0, 0.0, 0.0]
    landing = np.array([[0.0, 0.0, 20.5], [np.nan] * 3, [5.0, 0.0, 20.5]])
    ends = np.array([[0.6, 0.0, 20.5], [np.nan] * 3, [5.0, 0.0, 20.5]])
    before = path.copy()
    bent = bend_tails([path, other, other], landing, ends, step=0.5)
    assert np.array_equal(path, before)                                  # the input is not changed
    assert bent[1] is other and np.array_equal(bent[2], other)          # no end, or no move: as it was
    shift = bent[0][:, 0]
    far = 20.5 - path[:, 2] >= TAIL_STEPS * 0.5
    assert np.all(shift[far] == 0.0) and np.all(bent[0][:, 1:] == path[:, 1:])
    assert np.all(np.diff(shift) >= 0.0) and 0.45 < shift[-1] < 0.6    # growing towards the end
    turn = np.degrees(np.arctan2(np.diff(shift), 0.5))
    assert turn.max() <= np.degrees(np.arctan(0.6 / (TAIL_STEPS * 0.5))) + 1e-9


def decompose_count(case):
    from musclegui.core.method.volume import fibre_count

    return fibre_count(len(case.guides), 5, 5)


def test_a_second_origin_off_the_muscle_gets_tendon_runs_and_its_share():
    # two_origin's second origin ring lies about 7 mm off the muscle: its fibres start on it, with a
    # straight run (marked as tendon) to the muscle, and the area keeps its 20 % share.
    case = load_case(SAMPLES / "two_origin")
    result = decompose(case, HARMONIC)
    second = case.areas_on(Side.START)[1]
    mine = np.flatnonzero(result.start_area_global == second)
    share = len(mine) / result.n_fibres
    assert 0.1 < share < 0.35
    assert np.mean([not result.in_muscle[i][0] for i in mine]) > 0.5
    assert np.all(result.tendon_length[mine] >= 0)


def test_the_same_seed_gives_the_same_fibres_and_another_seed_others():
    case = load_case(SAMPLES / "unipennate")
    a = decompose(case, HARMONIC.replace(harmonic_fibres=60))
    b = decompose(case, HARMONIC.replace(harmonic_fibres=60))
    c = decompose(case, HARMONIC.replace(harmonic_fibres=60, seed=7))
    assert a.n_fibres == b.n_fibres == 60
    assert all(np.array_equal(x, y) for x, y in zip(a.fibres, b.fibres))
    assert not np.array_equal(a.fibres[0], c.fibres[0])


def test_a_case_without_guides_needs_the_harmonic_method_and_says_so():
    case = load_case(SAMPLES / "unipennate")
    assert not case.guides
    with pytest.raises(InputError, match="harmonic"):
        decompose(case, Parameters())
    assert decompose(case, HARMONIC.replace(harmonic_fibres=20)).n_fibres == 20


@pytest.mark.parametrize("phase", ["areas", "volume", "attachment", "quality"])
def test_cancel_stops_the_harmonic_run_in_every_phase(phase):
    case = load_case(SAMPLES / "unipennate")
    seen = []

    def progress(fraction, name):
        seen.append(name)

    with pytest.raises(CancelledError):
        decompose(case, HARMONIC, progress=progress, cancel=lambda: phase in seen)


def test_parameters_of_the_harmonic_method_are_checked():
    for bad in ({"fibre_method": "laplace"}, {"harmonic_boundary": "dirichlet"}, {"harmonic_step": -1.0},
                {"harmonic_fibres": -3}, {"harmonic_step": float("nan")}):
        with pytest.raises(ParameterError):
            Parameters(**bad)


def test_a_grid_step_too_fine_is_refused_before_any_work():
    case = load_case(SAMPLES / "unipennate")
    with pytest.raises(InputError, match="voxels"):
        decompose(case, HARMONIC.replace(harmonic_step=0.01))


def test_an_end_area_far_away_still_takes_the_nearest_voxels(tmp_path):
    # A patch moved 30 mm off the muscle: its voxels are the muscle's nearest, and the fibres end on it
    # with a straight tendon run.
    folder = tmp_path / "far"
    shutil.copytree(SAMPLES / "unipennate", folder)
    import pyvista as pv

    end = pv.read(folder / "ba0.vtk")
    end.points[:, 2] += 30.0
    end.save(folder / "ba0.vtk", binary=False)
    case = load_case(folder)
    result = decompose(case, HARMONIC.replace(harmonic_fibres=50))
    assert result.n_fibres == 50
    assert _distance_to(case.areas[1].area, np.array([f[-1] for f in result.fibres])).max() < 0.1
    assert all(not m[-1] for m in result.in_muscle)
    assert np.all(result.tendon_length > 20.0)


@pytest.mark.parametrize("value, words", [
    ([[0, 0, 0]], "two points"), ([[0, 0, 0], [1, 2]], "two points"), ([[0, 0, 0], ["a", 0, 0]], "numbers"),
    ([[0, 0, 0], [0, 0, 0]], "same"), ("x", "two points"), ([[0, 0, 0], [True, 0, 0]], "numbers")])
def test_a_bad_line_of_action_names_case_json(tmp_path, value, words):
    folder = tmp_path / "case"
    shutil.copytree(SAMPLES / "unipennate", folder)
    (folder / "case.json").write_text(json.dumps({"line_of_action": value}))
    with pytest.raises(InputError, match=words) as info:
        load_case(folder)
    assert info.value.path == folder / "case.json"


def test_the_line_of_action_survives_a_save_in_either_frame(tmp_path):
    from musclegui.core.io.case_folder import save_case

    case = load_case(SAMPLES / "unipennate")
    for space in ("LPS", "RAS"):
        case.space = space
        out = save_case(case, tmp_path / space)
        again = load_case(tmp_path / space)
        assert np.allclose(again.line_of_action, case.line_of_action)
        written = json.loads((tmp_path / space / "case.json").read_text())["line_of_action"]
        expect = case.line_of_action * ([-1, -1, 1] if space == "RAS" else 1)
        assert np.allclose(written, expect)
        assert out


def test_a_re_run_with_another_seed_reuses_the_field_and_an_edited_area_does_not():
    from musclegui.core.cache import EngineCache

    case = load_case(SAMPLES / "unipennate")
    cache = EngineCache()
    first = decompose(case, HARMONIC.replace(harmonic_fibres=40), cache=cache)
    again = decompose(case, HARMONIC.replace(harmonic_fibres=40, seed=4), cache=cache)
    stats = cache.stats()["field"]
    assert (stats.hits, stats.misses) == (1, 1)
    assert not np.array_equal(first.fibres[0], again.fibres[0])
    # The same seed with and without the cache: the same fibres.
    alone = decompose(case, HARMONIC.replace(harmonic_fibres=40, seed=4))
    assert all(np.array_equal(a, b) for a, b in zip(again.fibres, alone.fibres))
    moved = case.areas[1].area.copy()
    moved.points[:, 0] += 2.0
    case.areas[1].area = moved
    decompose(case, HARMONIC.replace(harmonic_fibres=40), cache=cache)
    assert cache.stats()["field"].misses == 2
