"""A hand-edited or damaged project.json: each bad part dropped alone and named, the rest used (issue 24)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from musclegui.core.errors import InputError
from musclegui.logic import project as projects
from musclegui.logic.project_schema import checked_project

PATH = Path("project.json")


def _good() -> dict:
    return {"format": "musclegui-project", "version": 1, "parameters": {"surface_subdivision": 7, "seed": 3},
            "muscle": {"name": "belly", "colour": [0.8, 0.3, 0.3], "opacity": 0.4, "visible": True},
            "bones": [{"name": "femur", "colour": [1, 1, 1], "opacity": 1.0, "visible": True}],
            "guides": [{"name": "g0", "point_labels": ["origin", "", "insertion"], "point_locked": [2]}],
            "areas": [{"name": "ao0", "side": "start", "point_hidden": [0]}, {"name": "bo0", "side": "end"}]}


def test_a_good_file_comes_back_whole():
    data, problems = checked_project(_good(), PATH)
    assert problems == []
    assert data["parameters"] == {"surface_subdivision": 7, "seed": 3}
    assert data["bones"][0]["name"] == "femur" and data["guides"][0]["point_locked"] == [2]
    assert [a["side"] for a in data["areas"]] == ["start", "end"]


@pytest.mark.parametrize("change, field", [
    (lambda d: d.update(bones=5), "bones: must be a list"),
    (lambda d: d.update(areas=[1, {"side": "end"}]), "areas[0]: must be an object"),
    (lambda d: d["areas"][0].update(side=["x"]), "areas[0].side"),
    (lambda d: d["guides"][0].update(point_locked=5), "guides[0].point_locked"),
    (lambda d: d["guides"][0].update(point_labels=[1, 2]), "guides[0].point_labels"),
    (lambda d: d["bones"][0].update(colour="red"), "bones[0].colour"),
    (lambda d: d["muscle"].update(opacity=7), "muscle.opacity"),
    (lambda d: d["muscle"].update(opacity=10**400), "muscle.opacity"),      # no float holds it
    (lambda d: d["bones"][0].update(colour=[10**400, 0, 0]), "bones[0].colour"),
    (lambda d: d["muscle"].update(visible="yes"), "muscle.visible"),
    (lambda d: d["parameters"].update(surface_subdivision="ten"), "parameters.surface_subdivision"),
    (lambda d: d.update(parameters=[1]), "parameters: must be an object"),
    (lambda d: d.update(result=3), "result: must be an object"),
    (lambda d: d.update(version="1"), "version"),
])
def test_each_damaged_part_is_named_and_dropped_alone(change, field):
    data = _good()
    change(data)
    checked, problems = checked_project(json.loads(json.dumps(data)), PATH)
    assert len(problems) == 1 and problems[0].startswith(field), problems
    # What was right is still there.
    if not field.startswith("parameters"):
        assert checked["parameters"] == {"surface_subdivision": 7, "seed": 3}
    else:
        assert "surface_subdivision" not in checked["parameters"] or field.startswith("parameters:")
    if not field.startswith("muscle"):
        assert checked["muscle"]["name"] == "belly"


def test_not_a_project_is_refused():
    for doc in ({"format": "other"}, [1, 2], "x", None):
        with pytest.raises(InputError, match="not a musclegui project"):
            checked_project(doc, PATH)


def test_a_damaged_project_opens_with_the_rest_and_says_what_was_left_out(session, tmp_path):
    # The whole chain: a saved project, hand-edited, opened by the Qt-free session.
    from musclegui.core.io.case_folder import load_case, save_case

    box = Path(__file__).resolve().parents[2] / "resources" / "samples" / "box"
    folder = tmp_path / "p"
    save_case(load_case(box), folder)
    doc = _good()
    doc["bones"] = 5
    doc["guides"] = [{"name": "first", "point_locked": "all"}, {"name": "second"}]
    doc["parameters"]["volume_subdivision"] = -3
    (folder / projects.PROJECT_FILE).write_text(json.dumps(doc))
    session.open_case(folder)
    names = [g.name for g in session.scene.guides]
    assert names[:2] == ["first", "second"]
    assert session.params.surface_subdivision == 7 and session.params.volume_subdivision == 5
    warned = [text for level, text in session.messages if level == "warning"]
    for field in ("bones: must be a list", "guides[0].point_locked", "parameters.volume_subdivision"):
        assert any(f"project.json: {field}" in t for t in warned), (field, warned)
