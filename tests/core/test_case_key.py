"""case_key: the content key under which live mode keeps a result computed ahead of a request."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from musclegui.core import Parameters, decompose, load_case
from musclegui.core.cache import EngineCache, case_key

SAMPLES = Path(__file__).resolve().parents[2] / "resources" / "samples"


@pytest.fixture(scope="module")
def two_head():
    return load_case(SAMPLES / "two_head")


def _copy(case):
    return dataclasses.replace(
        case, muscle=case.muscle.copy(), guides=[g.copy() for g in case.guides],
        areas=[dataclasses.replace(a, bone=None if a.bone is None else a.bone.copy(),
                                   outline=None if a.outline is None else a.outline.copy(),
                                   area=None if a.area is None else a.area.copy()) for a in case.areas])


def test_equal_content_gives_equal_keys_whatever_the_objects(two_head):
    assert case_key(two_head, Parameters()) == case_key(_copy(two_head), Parameters())


@pytest.mark.parametrize("edit", [
    "guide point moved", "guide point moved by one ulp", "guide removed", "muscle point moved",
    "outline point moved", "bone point moved", "area name", "guide path"])
def test_any_change_of_the_input_changes_the_key(two_head, edit):
    base = case_key(two_head, Parameters())
    case = _copy(two_head)
    if edit == "guide point moved":
        case.guides[2][5, 1] += 0.2
    elif edit == "guide point moved by one ulp":
        case.guides[2][5, 1] = np.nextafter(case.guides[2][5, 1], np.inf)
    elif edit == "guide removed":
        case.guides.pop()
    elif edit == "muscle point moved":
        np.asarray(case.muscle.points)[7, 0] += 1e-9       # in place: VTK is not told
    elif edit == "outline point moved":
        area = next(a for a in case.areas if a.outline is not None)
        area.outline[0, 2] += 0.1
    elif edit == "bone point moved":
        area = next(a for a in case.areas if a.bone is not None)
        np.asarray(area.bone.points)[0, 0] += 0.5
    elif edit == "area name":
        case.areas[0].name = "renamed"
    elif edit == "guide path":
        case.guide_paths = [Path("elsewhere.vtk")] + list(case.guide_paths[1:])
    assert case_key(case, Parameters()) != base


def test_every_parameter_is_in_the_key(two_head):
    base = case_key(two_head, Parameters())
    assert case_key(two_head, Parameters(seed=1)) != base
    assert case_key(two_head, Parameters(split_depth_fraction=0.79)) != base
    assert case_key(two_head, Parameters()) == base


def test_a_kept_result_matches_a_fresh_run_of_any_input_with_its_key(two_head):
    # What live mode relies on: equal keys, equal fibres (the engine is deterministic per seed).
    cache = EngineCache()
    moved = _copy(two_head)
    moved.guides[2][5, 1] += 0.4
    kept = (case_key(moved, Parameters()), decompose(moved, Parameters(), cache=cache))
    released = _copy(moved)
    assert case_key(released, Parameters()) == kept[0]
    fresh = decompose(released, Parameters())
    assert len(fresh.fibres) == len(kept[1].fibres)
    assert all(np.array_equal(a, b) for a, b in zip(fresh.fibres, kept[1].fibres))
    # And the input it was kept for differs from the one before the drag.
    assert case_key(two_head, Parameters()) != kept[0]
