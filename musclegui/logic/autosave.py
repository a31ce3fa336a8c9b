"""Autosave per running instance (no Qt).

Each running musclegui owns one folder ``<base>/autosave/<pid>-<random>/``
holding a ``lock`` file that it keeps locked (``fcntl.flock``) while it
runs. A closing instance deletes only its own folder; recovery offers only
folders whose lock nobody holds, i.e. those of instances that died. The lock,
not the PID alone, tells a live instance from a dead one: a PID is reused by
the system, a lock dies with its process. Where ``fcntl`` is missing
(Windows) the PID written in the lock file is checked instead.
"""

from __future__ import annotations

import os
import secrets
import shutil
import time
from pathlib import Path

from .project import PROJECT_FILE, read_project_file

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None

LOCK_FILE = "lock"


def autosave_root(base: str | Path) -> Path:
    return Path(base) / "autosave"


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True
    return True


def _owner_alive(folder: Path) -> bool:
    """Whether the instance that owns an autosave folder is still running."""
    lock = folder / LOCK_FILE
    try:
        text = lock.read_text().strip()
    except OSError:
        return False
    if fcntl is None:
        try:
            return _pid_alive(int(text.split()[0]))
        except (ValueError, IndexError):
            return False
    try:
        fd = os.open(lock, os.O_RDWR)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True  # someone holds it
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return False
    finally:
        os.close(fd)


class Autosaver:
    """The autosave folder of this instance.

    Parameters
    ----------
    base : str or Path
        The application-data folder; autosaves go into ``base/autosave``.

    The folder and its lock are made on the first :meth:`ready`, so an
    instance that never autosaves leaves nothing behind.
    """

    def __init__(self, base: str | Path):
        self.root = autosave_root(base)
        self.folder = self.root / f"{os.getpid()}-{secrets.token_hex(3)}"
        self._lock_fd: int | None = None

    def _acquire(self) -> None:
        if self._lock_fd is not None:
            return
        self.folder.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.folder / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
        if fcntl is not None:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()} {time.time():.0f}\n".encode())
        self._lock_fd = fd

    def ready(self) -> Path:
        """This instance's folder, made and locked (the lock stays with this process): write into it."""
        self._acquire()
        return self.folder

    def discard(self) -> None:
        """Delete this instance's folder (a clean exit); other instances' folders are left alone."""
        if self._lock_fd is not None:
            os.close(self._lock_fd)  # closing releases the lock
            self._lock_fd = None
        shutil.rmtree(self.folder, ignore_errors=True)

    def crashed(self) -> list[dict]:
        """Autosaves of instances that are no longer running, newest first.

        Each is the ``autosave`` entry of its project file plus ``folder``.
        """
        found = []
        if not self.root.is_dir():
            return found
        for folder in self.root.iterdir():
            if not folder.is_dir() or folder == self.folder or _owner_alive(folder):
                continue
            try:
                data = read_project_file(folder)
            except Exception:  # noqa: BLE001 - a broken autosave is just not offered
                continue
            if not data or "autosave" not in data:
                continue
            info = dict(data["autosave"])
            info["folder"] = folder
            found.append(info)
        found.sort(key=lambda i: -float(i.get("time", 0) or 0))
        return found

    @staticmethod
    def discard_other(folder: str | Path) -> None:
        """Delete a dead instance's autosave (recovered or declined)."""
        folder = Path(folder)
        if (folder / PROJECT_FILE).exists() or (folder / LOCK_FILE).exists():
            shutil.rmtree(folder, ignore_errors=True)
