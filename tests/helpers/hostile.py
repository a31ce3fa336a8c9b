"""The command line run as a separate process, limited to 2 GB and 60 s, and what its hostile tests look at."""

from __future__ import annotations

import hashlib
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "resources" / "samples"
PROG = "musclegui-decompose"
ERROR = f"{PROG}: error: "
LIMIT = 2 * 2**30
TIMEOUT = 60


def _limits():
    resource.setrlimit(resource.RLIMIT_AS, (LIMIT, LIMIT))


def _env() -> dict:
    return dict(os.environ, PYTHONPATH=str(ROOT))


def spawn(*args, **kwargs) -> subprocess.Popen:
    """The CLI as a separate process, owning its signals, limited to 2 GB of address space."""
    return subprocess.Popen([sys.executable, "-m", "musclegui.cli", *map(str, args)], env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_limits,
                            **kwargs)


def run_cli(*args) -> subprocess.CompletedProcess:
    started = time.monotonic()
    proc = spawn(*args)
    out, err = proc.communicate(timeout=TIMEOUT)
    assert time.monotonic() - started < TIMEOUT
    assert proc.returncode >= 0, f"killed by signal {-proc.returncode}: {err}"
    assert "Traceback" not in err and "Exception ignored" not in err, err
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def one_line(err: str) -> str:
    lines = err.splitlines()
    assert len(lines) == 1, err
    return lines[0]


def digest(folder: Path) -> dict[str, str]:
    """Every entry of the folder: a file's content hash, a link's target."""
    out = {}
    for p in sorted(folder.iterdir()):
        if p.is_symlink():
            out[p.name] = "-> " + os.readlink(p)
        elif p.is_file():
            out[p.name] = hashlib.sha256(p.read_bytes()).hexdigest()
        else:
            out[p.name] = "dir"
    return out


def temporaries(*folders: Path) -> list[str]:
    return [p.name for f in folders if f.is_dir() for p in f.iterdir() if ".partial-" in p.name]
