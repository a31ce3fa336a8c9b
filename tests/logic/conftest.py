"""Fixtures for the logic-layer tests: a Session without any window (no display, no Qt)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.widgets.casegen import write_box_case


@pytest.fixture(scope="session")
def box_case(tmp_path_factory) -> Path:
    return write_box_case(tmp_path_factory.mktemp("box") / "box")


@pytest.fixture
def session(tmp_path):
    from musclegui.logic import Session

    s = Session(autosave_base=tmp_path / "appdata")
    s.messages = []
    s.logged.connect(lambda text, level: s.messages.append((level, text)))
    s.status.connect(lambda text, ms: s.messages.append(("status", text)))
    yield s
    s.close()
