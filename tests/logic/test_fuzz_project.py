"""Fuzz project.json: any JSON a user or a damaged disk can leave gives the rest of the project, never a traceback.

Hypothesis builds JSON documents around a real project's (types swapped, values out of range, lists
where objects go, deep nesting within the guard's cap) and checks them (``checked_project``), then
applies what is left to a freshly loaded scene (``apply_project``), as opening does. Either the file
is refused as not a project (InputError), or both steps succeed and every style that reached the
scene is sound. Fixed seed (``derandomize``): CI runs the same examples every time.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from musclegui.core.errors import InputError  # noqa: E402
from musclegui.logic.project import apply_project  # noqa: E402
from musclegui.logic.project_schema import FORMAT  # noqa: E402
from musclegui.logic.project_schema import checked_project  # noqa: E402
from musclegui.logic.scene import Scene  # noqa: E402

EXAMPLES = int(os.environ.get("MUSCLEGUI_FUZZ_EXAMPLES", "300"))
BOX = Path(__file__).resolve().parents[2] / "resources" / "samples" / "box"

scalars = st.one_of(st.none(), st.booleans(), st.integers(-2**70, 2**70), st.floats(allow_nan=True),
                    st.text(max_size=12))
json_values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=5),
                                                            st.dictionaries(st.text(max_size=8), inner, max_size=5)),
                           max_leaves=25)
style = st.fixed_dictionaries({}, optional={"name": json_values, "colour": json_values, "opacity": json_values,
                                            "visible": json_values, "point_labels": json_values,
                                            "point_locked": json_values, "point_hidden": json_values,
                                            "side": st.one_of(st.sampled_from(["start", "end"]), json_values)})
entries = st.one_of(st.lists(st.one_of(style, json_values), max_size=6), json_values)
parameters = st.one_of(st.dictionaries(st.sampled_from(["surface_subdivision", "volume_subdivision", "seed",
                                                        "method", "fibre_method", "harmonic_step", "tendon_gap",
                                                        "split_gaps", "unknown"]), json_values, max_size=5),
                       json_values)
documents = st.fixed_dictionaries({"format": st.one_of(st.just(FORMAT), json_values)},
                                  optional={"version": json_values, "parameters": parameters,
                                            "muscle": st.one_of(style, json_values), "bones": entries,
                                            "guides": entries, "areas": entries, "result": json_values,
                                            "autosave": json_values, "saved": json_values})


@pytest.fixture(scope="module")
def case():
    from musclegui.core.io.case_folder import load_case

    return load_case(BOX)


@settings(max_examples=EXAMPLES, derandomize=True, database=None, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(doc=documents)
def test_any_project_json_is_refused_or_applied_whole(case, doc):
    try:
        data, problems = checked_project(doc, Path("project.json"))
    except InputError as exc:
        assert doc.get("format") != FORMAT and "not a musclegui project" in str(exc)
        return
    assert all(isinstance(p, str) and ": " in p for p in problems)
    scene = Scene()
    scene.load_case(case)
    params = apply_project(scene, data)
    assert params.surface_subdivision >= 1 and params.volume_subdivision >= 1
    for item in scene.items:
        assert len(item.colour) == 3 and all(0 <= c <= 1 for c in item.colour)
        assert 0 <= item.opacity <= 1 and isinstance(item.visible, bool)
        assert isinstance(item.name, str) and item.name
    for item in scene.guides + scene.outlines:
        assert len(item.point_labels) == len(item.points)
        assert all(math.isfinite(v) for v in item.points.ravel())
