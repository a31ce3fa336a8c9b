"""A Ctrl-C at any time in the first second of a run: exit 130 and one line (issue 24, part 5).

The console scripts start in ``musclegui._start``, which takes both signals before the program's
imports. The interpreter's own start (before it runs any Python of ours: a few milliseconds, more
on a loaded machine) is out of reach of Python code, so each delay is counted from the moment the
process has taken SIGTERM (``SigCgt`` in ``/proc/PID/status``: Python itself never catches it), not
from a clock: the test does not depend on how fast the machine is.
"""

from __future__ import annotations

import random
import shutil
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

BOX = Path(__file__).resolve().parents[2] / "resources" / "samples" / "box"
SCRIPT = Path(sys.executable).with_name("musclegui-decompose")


def _takes_sigterm(pid: int) -> bool:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return True      # it has ended already: nothing to wait for
    mask = next(line for line in status.splitlines() if line.startswith("SigCgt:")).split()[1]
    return bool(int(mask, 16) >> (signal.SIGTERM - 1) & 1)


def _interrupt(case: Path, out: Path, delay: float):
    proc = subprocess.Popen([str(SCRIPT), str(case), "-o", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 30
    while not _takes_sigterm(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.0005)
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    lines = [line for line in err.replace("\r", "\n").splitlines() if line.strip() and "%]" not in line]
    return delay, proc.returncode, lines, err


@pytest.mark.skipif(not SCRIPT.exists() or not Path("/proc/self/status").exists(),
                    reason="the console script is not installed, or no /proc")
def test_fifty_ctrl_c_at_random_times_in_the_first_second(tmp_path):
    rng = random.Random(24)
    delays = [rng.uniform(0.0, 1.0) for _ in range(50)]
    cases = []
    for k in range(5):
        shutil.copytree(BOX, tmp_path / f"c{k}")
        cases.append(tmp_path / f"c{k}")
    with ThreadPoolExecutor(5) as pool:
        results = list(pool.map(lambda kd: _interrupt(cases[kd[0] % 5], tmp_path / f"o{kd[0]}.vtk", kd[1]),
                                enumerate(delays)))
    bad = [(round(d, 3), code, lines[-2:]) for d, code, lines, err in results
           if not (code == 130 and lines == ["musclegui-decompose: interrupted"]) and not (code == 0 and not
                                                                                          "Traceback" in err)]
    assert not bad, bad
    assert sum(code == 130 for _, code, _, _ in results) >= 40   # most were stopped mid-run, not after it
