"""Cancel takes effect at the next poll in every phase, and progress moves inside the phases (issue 9.3)."""

from __future__ import annotations

import pytest

import musclegui.core.progress as progress_module
from musclegui.core import Parameters, decompose
from musclegui.core.errors import CancelledError
from musclegui.core.method.pipeline import PHASES
from musclegui.core.progress import Progress

from .conftest import box_muscle_case


class Recorder:
    """A cancel callable that flips to True after ``flip`` polls, and a progress callable; both count."""

    def __init__(self, flip: int | None = None):
        self.flip, self.polls, self.reports, self.after_flip = flip, 0, [], 0
        self.phase = None

    def cancel(self) -> bool:
        self.polls += 1
        if self.flip is not None and self.polls > self.flip:
            self.after_flip += 1
            return True
        return False

    def progress(self, fraction, phase):
        if self.flip is not None and self.polls > self.flip:
            self.after_flip += 1
        self.reports.append((fraction, phase, self.polls))
        self.phase = phase


@pytest.fixture(scope="module")
def large():
    """The box at SS = VS = 12: 659 fibres, so the matching runs the sparse auction with its pricing rounds."""
    case = box_muscle_case()
    params = Parameters(seed=0, surface_subdivision=12, volume_subdivision=12)
    rec = Recorder()
    old = progress_module.REPORT_INTERVAL
    progress_module.REPORT_INTERVAL = 0.0       # every report, not one per 50 ms: the test counts them
    try:
        result = decompose(case, params, progress=rec.progress, cancel=rec.cancel)
    finally:
        progress_module.REPORT_INTERVAL = old
    return case, params, rec, result


def test_progress_is_monotone_and_moves_inside_the_attachment_phase(large):
    _, _, rec, result = large
    fractions = [f for f, _, _ in rec.reports]
    assert fractions == sorted(fractions) and fractions[-1] == 1.0
    assert list(dict.fromkeys(p for _, p, _ in rec.reports)) == list(PHASES[:-1])
    inside = sorted({f for f, p, _ in rec.reports if p == "attachment"})
    # Many distinct fractions within the phase, not one jump at its end.
    assert len(inside) >= 20, inside
    lo = max(f for f, p, _ in rec.reports if p == "volume")
    assert sum(lo < f < inside[-1] for f in inside) >= 19
    # And the phase polls cancel throughout: many polls between its reports.
    att_polls = [n for _, p, n in rec.reports if p == "attachment"]
    assert att_polls[-1] - att_polls[0] >= 100


@pytest.mark.parametrize("share", [0.02, 0.15, 0.3, 0.45, 0.6, 0.75, 0.9, 0.99])
def test_cancel_raises_at_the_first_poll_that_says_so(large, share):
    case, params, full, _ = large
    rec = Recorder(flip=int(share * full.polls))
    with pytest.raises(CancelledError, match="cancelled during"):
        decompose(case, params, progress=rec.progress, cancel=rec.cancel)
    # No work after the flip: the first True raises, nothing more is reported or polled.
    assert rec.after_flip == 1
    assert rec.polls == rec.flip + 1


def test_cancel_during_matching_names_the_phase(large):
    case, params, full, _ = large
    polls = [n for _, p, n in full.reports if p == "attachment"]
    rec = Recorder(flip=(polls[0] + polls[-1]) // 2)
    with pytest.raises(CancelledError, match="attachment"):
        decompose(case, params, progress=rec.progress, cancel=rec.cancel)
    assert rec.after_flip == 1


def test_a_sub_range_maps_into_its_parent_and_never_goes_back():
    seen = []
    bar = Progress(lambda f, p: seen.append((round(f, 6), p)), None, 0.2, 0.6, "attachment", interval=0.0)
    half = bar.sub(0.5, 1.0)
    half(0.5)
    bar(0.1)            # behind what is shown: not reported
    steps = half.steps(4)
    steps[3](1.0)
    assert seen == [(0.5, "attachment"), (0.6, "attachment")]
