"""Architecture figures (issue 23, part 3), against geometry whose answer is known by construction."""

from __future__ import annotations

import csv
import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from musclegui.cli import run as cli
from musclegui.core import Parameters, decompose, load_case
from musclegui.core.analysis.architecture import CSV_COLUMNS, architecture

SAMPLES = Path(__file__).resolve().parents[2] / "resources" / "samples"


@pytest.fixture(scope="module")
def box():
    case = load_case(SAMPLES / "box")
    return case, decompose(case, Parameters())


def test_the_box_is_parallel_fibred_and_its_pcsa_is_its_cross_section(box):
    case, result = box
    arch = architecture(result, case)
    # The box sample is 120 x 40 x 20 mm, its areas on the two 40 x 20 faces.
    assert arch.volume == pytest.approx(120 * 40 * 20, rel=1e-3)
    assert np.median(arch.fascicle_length) == pytest.approx(120.0, rel=0.02)
    assert np.median(arch.pennation) < 2.0 and np.max(arch.pennation) < 5.0
    assert arch.pcsa == pytest.approx(40 * 20, rel=0.02)
    assert arch.pcsa_pennation <= arch.pcsa
    axis = arch.line_of_action[1] - arch.line_of_action[0]
    assert abs(axis[0]) / np.linalg.norm(axis) > 0.999      # along the box's length


def _with_fibres(result, fibres, marks=None):
    n = len(fibres)
    take = np.arange(n) % len(result.layer)
    return dataclasses.replace(result, fibres=fibres, in_muscle=marks, tendon_length=None, fascicle_length=None,
                               layer=result.layer[take], group=result.group[take])


@pytest.mark.parametrize("degrees", [0.0, 12.0, 31.0, 60.0])
def test_straight_fascicles_at_a_built_angle_have_that_pennation_and_no_curvature(box, degrees):
    case, result = box
    line = architecture(result, case).line_of_action
    axis = (line[1] - line[0]) / np.linalg.norm(line[1] - line[0])
    side = np.cross(axis, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    t = np.radians(degrees)
    direction = np.cos(t) * axis + np.sin(t) * side
    fibres = [line[0] + k * side + np.linspace(0, 40, 30)[:, None] * direction for k in range(5)]
    arch = architecture(_with_fibres(result, fibres), case)
    assert np.allclose(arch.pennation, degrees, atol=1e-6)
    assert np.allclose(arch.fascicle_length, 40.0) and np.allclose(arch.curvature, 0.0, atol=1e-6)


def test_an_arc_of_radius_r_has_curvature_one_over_r(box):
    case, result = box
    radius, phi = 50.0, np.radians(60)
    s = np.linspace(0, phi, 201)
    arc = np.column_stack([radius * np.sin(s), radius * (1 - np.cos(s)), np.zeros_like(s)]) + [10, 0, 10]
    arch = architecture(_with_fibres(result, [arc]), case)
    assert arch.curvature[0] == pytest.approx(1 / radius, rel=0.01)
    assert arch.fascicle_length[0] == pytest.approx(radius * phi, rel=1e-4)


def test_the_tendon_runs_are_not_fascicle(box):
    case, result = box
    fibre = np.column_stack([np.linspace(0, 100, 101), np.zeros(101), np.full(101, 10.0)])
    marks = np.ones(101, bool)
    marks[:10] = marks[-21:] = False                      # 10 mm and 20 mm of tendon
    arch = architecture(_with_fibres(result, [fibre], [marks]), case)
    assert arch.fascicle_length[0] == pytest.approx(69.0)


def test_the_command_line_writes_the_table_and_the_report_carries_the_muscle(tmp_path):
    folder = tmp_path / "box"
    shutil.copytree(SAMPLES / "box", folder)
    table, report = tmp_path / "arch.csv", tmp_path / "r.json"
    assert cli.main([str(folder), "-q", "-o", str(tmp_path / "o.vtk"), "--report", str(report),
                     "--architecture", str(table)]) == 0
    rows = list(csv.reader(table.open()))
    assert tuple(rows[0]) == CSV_COLUMNS and len(rows) == 1 + 134
    lengths = np.array([float(r[3]) for r in rows[1:]])
    assert np.median(lengths) == pytest.approx(120.0, rel=0.02)
    doc = json.loads(report.read_text())["architecture"]
    assert doc["pcsa"] == pytest.approx(800.0, rel=0.02) and doc["pennation_deg"]["median"] < 2.0


def test_an_architecture_table_must_be_csv(tmp_path, capsys):
    folder = tmp_path / "box"
    shutil.copytree(SAMPLES / "box", folder)
    assert cli.main([str(folder), "--architecture", str(tmp_path / "a.txt")]) == 2
    assert "--architecture" in capsys.readouterr().err
