"""What musclegui-batch shows on a terminal: a progress bar, the dashboard, and a quiet Ctrl-C (issue 26)."""

from __future__ import annotations

import io
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")

from musclegui.batch.runner import Progress  # noqa: E402

BOX = Path(__file__).resolve().parents[2] / "resources" / "samples" / "box"


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_terminal_gets_a_bar_and_a_log_file_plain_lines():
    tty = _Terminal()
    bar = Progress(tty, every=0.0)
    bar(3, 1, 4, 12.0)
    text = tty.getvalue()
    assert text.startswith("\r") and "[############............]  50% 3 done, 1 failed, 4 left, ETA 0:12" in text
    log = io.StringIO()
    plain = Progress(log, every=0.0)
    plain(3, 1, 4, 12.0)
    assert log.getvalue() == "musclegui-batch: 3 done, 1 failed, 4 left, ETA 0:12\n"


def test_dashboard_without_bokeh_is_a_usage_error(tmp_path, capsys, monkeypatch):
    import importlib.util

    from musclegui.batch.cli import main

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "bokeh" else real(name, *a))
    folder = tmp_path / "a"
    shutil.copytree(BOX, folder)
    assert main([str(folder), "--dashboard", "--workers", "1"]) == 2
    assert "--dashboard needs the bokeh package" in capsys.readouterr().err


@pytest.mark.skipif(sys.platform == "win32", reason="process groups and SIGINT")
def test_ctrl_c_in_the_terminal_says_interrupted_and_nothing_else(tmp_path):
    # A terminal's Ctrl-C reaches the whole process group: the command line, the scheduler's and the
    # workers' processes. Only one line may come of it, and the exit code 130.
    cases = []
    for name in "abcd":
        shutil.copytree(BOX, tmp_path / name)
        cases.append(str(tmp_path / name))
    batch = Path(sys.executable).with_name("musclegui-batch")
    proc = subprocess.Popen([str(batch), *cases, "--workers", "2", "--force"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True, text=True)
    deadline = time.monotonic() + 60
    # Wait for the first finished case: the cluster runs and work is in flight.
    while time.monotonic() < deadline and not any((tmp_path / n / "output.vtk").exists() for n in "abcd"):
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    lines = [line for line in err.replace("\r", "\n").splitlines() if line.strip()]
    noise = [line for line in lines if not line.startswith("musclegui-batch: ")]
    assert proc.returncode == 130, err
    assert not noise and "Traceback" not in err, err
    assert lines[-1] == "musclegui-batch: interrupted"


@pytest.mark.skipif(sys.platform == "win32", reason="SIGTERM")
@pytest.mark.parametrize("number, code, word", [(signal.SIGTERM, 143, "terminated"), (signal.SIGINT, 130, "interrupted")])
def test_a_signal_to_the_batch_alone_closes_its_cluster_cleanly(tmp_path, number, code, word):
    # Sent to the command line only (a scheduler's kill, a service manager): it closes the cluster on
    # the way out, so no worker is left and Python's resource tracker finds no leaked semaphore.
    for name in "ab":
        shutil.copytree(BOX, tmp_path / name)
    batch = Path(sys.executable).with_name("musclegui-batch")
    proc = subprocess.Popen([str(batch), str(tmp_path / "a"), str(tmp_path / "b"), "--workers", "2", "--force"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True, text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not any((tmp_path / n / "output.vtk").exists() for n in "ab"):
        time.sleep(0.1)
    proc.send_signal(number)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert "leaked" not in err and "Traceback" not in err, err
    assert err.strip().splitlines()[-1] == f"musclegui-batch: {word}"
    # Anyone left of its process group? The workers end as the cluster closes; give them the seconds
    # that takes on a loaded machine, then name what is left.
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.2)
    else:
        left = subprocess.run(["ps", "-o", "pid,stat,etimes,args", "-g", str(proc.pid)], capture_output=True,
                              text=True).stdout
        pytest.fail(f"processes of the batch outlived it:\n{left}")
