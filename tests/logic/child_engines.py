"""Engines for the engine process's tests, imported by the child by name (``module:function``)."""

from __future__ import annotations

import os
import time

from musclegui.core.errors import CancelledError


def spin_until_cancelled(case, params, progress=None, cancel=None, **engine):
    """Computes (in Python, holding the child's main thread) until cancelled, at most 60 s."""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if cancel():
            raise CancelledError("cancelled")
        sum(range(1000))
    return None


def die(case, params, **engine):
    """Ends the child as a crash in VTK would (no Python exception, no answer)."""
    os._exit(7)
