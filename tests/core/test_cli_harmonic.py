"""The command line with the harmonic method, its architecture table and its plots."""

from __future__ import annotations

import csv
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from musclegui.cli.run import main

SAMPLES = Path(__file__).resolve().parents[2] / "resources" / "samples"
ERROR = "musclegui-decompose: error: "


@pytest.fixture
def pennate(tmp_path) -> Path:
    folder = tmp_path / "unipennate"
    shutil.copytree(SAMPLES / "unipennate", folder)
    return folder


def test_a_harmonic_run_writes_fibres_table_report_and_plots(pennate, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    code = main([str(pennate), "--fibres", "harmonic", "-o", str(out / "f.vtp"), "--report", str(out / "r.json"),
                 "--architecture", str(out / "a.csv"), "--plots", str(out / "p.png"), "-q"])
    assert code == 0, capsys.readouterr().err
    report = json.loads((out / "r.json").read_text())
    assert report["parameters"]["fibre_method"] == "harmonic"
    assert abs(report["architecture"]["pennation_deg"]["median"] - 25.0) < 3.0
    with open(out / "a.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 300
    assert abs(np.median([float(r["end_area_angle_deg"]) for r in rows]) - 25.0) < 3.0
    assert (out / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # Nothing of the run's temporaries is left, and the case folder holds only what it held.
    assert sorted(p.name for p in out.iterdir()) == ["a.csv", "f.vtp", "p.png", "r.json"]


def test_the_thesis_method_on_a_case_without_guides_is_one_line_naming_the_other(pennate, capsys):
    assert main([str(pennate), "-q"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(ERROR) and "--fibres harmonic" in err[0]


@pytest.mark.parametrize("args, words", [
    (["--plots", "p.pdf"], "must end in .png"),
    (["--fibres", "laplace"], "invalid choice"),
    (["--boundary", "dirichlet"], "invalid choice"),
])
def test_bad_harmonic_options_are_usage_errors(pennate, tmp_path, capsys, args, words):
    args = [a if not a.endswith(".pdf") else str(tmp_path / a) for a in args]
    assert main([str(pennate), "--fibres", "harmonic", *args] if args[0] != "--fibres" else [str(pennate), *args]) == 2
    assert words in capsys.readouterr().err


def test_plots_through_a_symbolic_link_are_refused_before_the_run(pennate, tmp_path, capsys):
    target = tmp_path / "elsewhere.png"
    target.write_bytes(b"keep")
    link = tmp_path / "p.png"
    os.symlink(target, link)
    assert main([str(pennate), "--fibres", "harmonic", "-o", str(tmp_path / "f.vtp"), "--plots", str(link),
                 "-q"]) != 0
    assert target.read_bytes() == b"keep"
    assert not (tmp_path / "f.vtp").exists()
    assert "--plots" in capsys.readouterr().err
