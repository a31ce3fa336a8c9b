"""The one radians/degrees conversion (core/angles.py)."""

from __future__ import annotations

import math

import numpy as np

from musclegui.core.angles import to_degrees, to_radians


def test_scalars_and_arrays():
    assert isinstance(to_degrees(math.pi), float) and to_degrees(math.pi) == 180.0
    assert to_degrees(4 * math.pi / 9) == 80.0  # the default threshold reads 80 degrees
    assert isinstance(to_radians(90), float) and to_radians(90) == math.pi / 2
    a = np.array([0.0, math.pi / 2, math.pi])
    got = to_degrees(a)
    assert np.array_equal(got, [0.0, 90.0, 180.0]) and got is not a
    assert np.allclose(to_radians(to_degrees(a)), a, rtol=0, atol=1e-15)
    assert np.array_equal(a, [0.0, math.pi / 2, math.pi])  # the input is not changed


def test_no_other_conversion_in_the_package():
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[2] / "musclegui"
    pattern = re.compile(r"np\.(degrees|radians|deg2rad|rad2deg)\(|math\.(degrees|radians)\(|"
                         r"(np|math)\.pi\s*/\s*180|180(\.0)?\s*/\s*(np|math)\.pi")
    found = [f"{p.relative_to(root)}:{i}" for p in root.rglob("*.py") if p.name != "angles.py"
             for i, line in enumerate(p.read_text().splitlines(), 1) if pattern.search(line)]
    assert found == []
