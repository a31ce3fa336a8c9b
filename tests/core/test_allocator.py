"""musclegui.allocator: the programs keep freed memory instead of paging it in again."""

from __future__ import annotations

import subprocess
import sys

import pytest

# Frees 24 MB of 1 MB arrays and allocates them again, as a run's stages do; prints the page faults
# of the second allocation.
PROBE = r"""
import resource, sys
import numpy as np
if sys.argv[1] == "keep":
    from musclegui.allocator import keep_freed_memory
    assert keep_freed_memory()
def round_trip():
    arrays = [np.ones(131072) for _ in range(24)]
    del arrays
round_trip()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
round_trip()
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def faults(mode: str) -> int:
    out = subprocess.run([sys.executable, "-c", PROBE, mode], capture_output=True, text=True, timeout=120, check=True)
    return int(out.stdout.strip())


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt: Linux only")
def test_kept_memory_is_not_paged_in_again():
    # The default allocator maps and unmaps 1 MB arrays one by one: every page faults again.
    assert faults("default") > 4000
    assert faults("keep") < 500


def test_a_second_call_changes_nothing():
    from musclegui.allocator import keep_freed_memory

    first = keep_freed_memory()
    assert keep_freed_memory() == first
