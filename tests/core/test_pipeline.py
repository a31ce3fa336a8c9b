"""The whole method on a hand-made box: counts, containment, attachment, reproducibility, control."""

from __future__ import annotations

import numpy as np
import pytest

from musclegui.core import CancelledError, InputError, Parameters, decompose
from musclegui.core.mesh.geometry import MeshQuery
from musclegui.core.model import GROUPS
from musclegui.core.method.pipeline import PHASES
from musclegui.core.method.volume import fibre_count

from .conftest import box_muscle_case


def inner_points(fibres, keep=0.9):
    out = []
    for f in fibres:
        cut = int(round(len(f) * (1 - keep) / 2))
        out.append(f[cut:len(f) - cut])
    return np.concatenate(out)


def test_box_decomposition_geometry(box_case):
    result = decompose(box_case, Parameters(seed=2))
    assert result.n_fibres == fibre_count(5, 5, 5) == 134
    q = MeshQuery(box_case.muscle)
    # Fibres fill the muscle: their inner 90 % lies inside it (0.5 mm tolerance).
    inside = q.signed_distance(inner_points(result.fibres)) < 0.5
    assert inside.mean() >= 0.99
    # They fill it through its depth and across its width, not just a sheet.
    mid = np.array([f[len(f) // 2] for f in result.fibres])
    assert mid[:, 2].min() < 1.0 and mid[:, 2].max() > 19.0
    assert np.ptp(mid[:, 1]) > 0.6 * 30
    # Both ends sit on an area of their own side.
    for end, attr in ((0, "start_area_global"), (-1, "end_area_global")):
        areas = getattr(result, attr)
        for k, f in enumerate(result.fibres):
            area = box_case.areas[areas[k]]
            assert area.side.name == ("START" if end == 0 else "END")
            patch = MeshQuery(result.area_meshes[areas[k]])
            assert abs(patch.signed_distance(f[end:][:1])[0]) < 1e-6
    # Each attachment point takes at most one fibre.
    starts = np.array([f[0] for f in result.fibres])
    assert len(np.unique(starts.round(9), axis=0)) == result.n_fibres
    # Smoothing: (K-1)*IS+1 points per fibre, K = 11 guide vertices + 2 attachment points.
    assert all(len(f) == (13 - 1) * 10 + 1 for f in result.fibres)
    assert not result.exceeding.size
    assert result.normals_flipped in (True, False)
    assert np.allclose(np.abs(result.slice_normals[:, 2]), 1.0)
    assert np.allclose(result.thickness, 20.0)


def test_groups_and_layers(box_case):
    result = decompose(box_case, Parameters(volume_subdivision=4, surface_subdivision=3))
    n_top = 3 * 4 + 1
    counts = {g: int(np.count_nonzero(result.group == k)) for k, g in enumerate(GROUPS)}
    assert counts == {"top": n_top, "inner": 3 * n_top, "bottom": n_top, "left": 3, "right": 3}
    assert set(result.layer.tolist()) == set(range(5))
    poly = result.to_polydata()
    assert poly.n_lines == result.n_fibres
    for name in ("layer", "depth", "group", "start_area", "end_area", "start_angle", "end_angle", "exceeds"):
        assert name in poly.cell_data
    assert np.array_equal(poly.cell_data["layer"], result.layer)


def test_same_seed_same_output_other_seed_other_offsets(box_case):
    a = decompose(box_case, Parameters(seed=11))
    b = decompose(box_case, Parameters(seed=11))
    c = decompose(box_case, Parameters(seed=12))
    assert all(np.array_equal(x, y) for x, y in zip(a.fibres, b.fibres))
    assert not all(np.array_equal(x, y) for x, y in zip(a.fibres, c.fibres))


def test_reversed_guides_give_the_same_volume():
    fwd = decompose(box_muscle_case(), Parameters(offset_fibers=False))
    bwd = decompose(box_muscle_case(reverse=True), Parameters(offset_fibers=False))
    assert fwd.normals_flipped != bwd.normals_flipped
    assert np.allclose(fwd.slice_normals, bwd.slice_normals)
    mids = lambda r: np.sort(np.array([f[len(f) // 2] for f in r.fibres]).round(6), axis=0)
    assert np.allclose(mids(fwd), mids(bwd), atol=1e-6)


def test_no_flip_test_keeps_outward_normals_and_fails_clearly():
    case = box_muscle_case()
    flipped = decompose(case).normals_flipped
    # Forcing the wrong direction leaves no muscle under the guides: a clear error, not garbage.
    wrong = Parameters(flip_normals=False) if flipped else Parameters(force_flip_normals=True)
    with pytest.raises(InputError, match="guide fibre 0 does not lie on the muscle"):
        decompose(case, wrong)


def test_progress_and_timings(box_case):
    seen = []
    result = decompose(box_case, progress=lambda f, p: seen.append((f, p)))
    fractions = [f for f, _ in seen]
    assert fractions == sorted(fractions) and fractions[-1] == 1.0
    # Phases come in order (long ones report inside themselves too), each ending the bar's share it owns.
    assert list(dict.fromkeys(p for _, p in seen)) == list(PHASES[:-1])
    times = [result.timings[p] for p in PHASES]
    assert times == sorted(times)


def test_cancel_stops_promptly(box_case):
    calls = []

    def cancel():
        calls.append(1)
        return len(calls) > 3

    with pytest.raises(CancelledError):
        decompose(box_case, cancel=cancel)


def test_all_methods_run_the_whole_pipeline(box_case):
    q = MeshQuery(box_case.muscle)
    for method in ("natural", "parabolic-runout", "cubic-runout", "constrained"):
        result = decompose(box_case, Parameters(method=method))
        assert result.n_fibres == 134
        assert (q.signed_distance(inner_points(result.fibres)) < 0.5).mean() >= 0.99


def test_parameters_are_validated():
    with pytest.raises(ValueError, match="surface_subdivision"):
        Parameters(surface_subdivision=0)
    with pytest.raises(ValueError, match="method"):
        Parameters(method="bezier")


def test_unequal_guides_are_resampled_with_a_notice():
    case = box_muscle_case()
    g = case.guides[1]
    x = np.linspace(g[0, 0], g[-1, 0], 17)
    case.guides[1] = np.column_stack([x, np.full(17, g[0, 1]), np.full(17, g[0, 2])])
    result = decompose(case)
    assert any(n.code == "guides-resampled" for n in result.notices)
    assert result.n_fibres == 134


def test_a_muscle_in_metres_scales_the_constants():
    mm = box_muscle_case()
    m = box_muscle_case()
    m.muscle = m.muscle.scale(1e-3)
    m.guides = [g * 1e-3 for g in m.guides]
    for area in m.areas:
        area.bone = area.bone.scale(1e-3)
        area.outline = area.outline * 1e-3
    a = decompose(mm, Parameters(offset_fibers=False))
    b = decompose(m, Parameters(offset_fibers=False))
    assert any(n.code == "units-metres" for n in b.notices)
    assert b.n_fibres == a.n_fibres
    # The same fibres, a thousand times smaller: the minimum depth did not empty any layer.
    assert np.allclose(b.thickness * 1e3, a.thickness, rtol=1e-6)
    mids = lambda r: np.array([f[len(f) // 2] for f in r.fibres])
    assert np.allclose(mids(b) * 1e3, mids(a), atol=1e-3)


def test_an_area_without_surface_is_named():
    import pyvista as pv

    case = box_muscle_case()
    flat = pv.PolyData(np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]]), faces=[3, 0, 1, 2])
    case.areas[1].area = flat  # a degenerate cached patch
    with pytest.raises(InputError, match="END area 0"):
        decompose(case)


def test_concurrent_decompositions_agree(box_case):
    """The GUI runs the engine in a worker thread; shared caches must not mix up runs."""
    import sys
    import threading

    reference = decompose(box_case, Parameters(seed=4))
    results, errors = [None] * 3, []

    def work(k):
        try:
            results[k] = decompose(box_case, Parameters(seed=4))
        except Exception as exc:  # noqa: BLE001 - collected for the assertion
            errors.append(exc)

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-5)
    try:
        threads = [threading.Thread(target=work, args=(k,)) for k in range(3)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(old)
    assert not errors
    for r in results:
        assert all(np.array_equal(a, b) for a, b in zip(reference.fibres, r.fibres))


def test_seed_is_validated():
    for bad in (-1, 1.5, None, True):
        with pytest.raises(ValueError, match="seed"):
            Parameters(seed=bad)


def test_guides_drawn_from_end_to_start_are_turned_round():
    forward = decompose(box_muscle_case(), Parameters(seed=5))
    case = box_muscle_case()
    case.guides = [g[::-1].copy() for g in case.guides]
    backward = decompose(case, Parameters(seed=5))
    assert any(n.code == "guides-reversed" for n in backward.notices)
    assert not any(n.code == "guides-reversed" for n in forward.notices)
    assert all(np.array_equal(a, b) for a, b in zip(forward.fibres, backward.fibres))


def test_a_guide_off_the_muscle_is_named_with_its_file(tmp_path):
    from musclegui.core import load_case, save_case

    case = box_muscle_case()
    save_case(case, tmp_path / "case")
    loaded = load_case(tmp_path / "case")
    loaded.guides[0] = loaded.guides[0] + [0.0, -25.0, 0.0]  # beside the muscle, not on it
    with pytest.raises(InputError, match="guide fibre 0 does not lie on the muscle") as info:
        decompose(loaded)
    assert info.value.path is not None and info.value.path.name == "f0.vtk"


def test_the_fibres_handed_over_before_the_checks_are_the_results(box_case):
    """``on_fibres`` gets, once, what the result will hold but the trust checks' figures and notices."""
    drafts, phases = [], []
    result = decompose(box_case, Parameters(seed=2), on_fibres=drafts.append,
                       progress=lambda f, p: phases.append(p))
    assert len(drafts) == 1
    draft = drafts[0]
    assert draft is not result and draft.fibres is result.fibres, "the same fibres, which nothing changes"
    assert draft.quality is None and result.quality is not None
    assert all(n in result.notices for n in draft.notices)
    assert np.array_equal(draft.layer, result.layer) and np.array_equal(draft.end_area, result.end_area)
    assert "quality" not in draft.timings and "quality" in result.timings
    # The draft is the same with or without a listener: the result does not depend on it.
    alone = decompose(box_case, Parameters(seed=2))
    assert len(alone.fibres) == len(result.fibres)
    assert all(np.array_equal(a, b) for a, b in zip(alone.fibres, result.fibres))
    assert alone.notices == result.notices


def test_a_run_cancelled_in_its_checks_hands_over_its_fibres_and_returns_nothing(box_case):
    drafts = []

    def cancel():
        return bool(drafts)   # cancelled from the moment the fibres were handed over

    with pytest.raises(CancelledError):
        decompose(box_case, Parameters(seed=2), on_fibres=drafts.append, cancel=cancel)
    assert len(drafts) == 1 and drafts[0].n_fibres == fibre_count(5, 5, 5)
