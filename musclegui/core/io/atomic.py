"""Atomic writes: a temporary beside the target, renamed into place; commits of several files.

A writer that dies leaves its temporary (``.<name>.partial-<pid>-...``), never a
half-written target; a later run removes a dead writer's leftovers. A
:class:`WriteBatch` renames a group of files together, with a journal that
:func:`finish_interrupted_commits` completes after a crash.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import stat
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path


from ..errors import InputError


# --------------------------------------------------------------------------- writing

#: Our temporary files: ``.<name>.partial-<pid>-<random><suffix>`` beside the
#: target. The pid lets a later run tell a dead writer's leftovers from a live
#: one's; the suffix keeps the extension, which VTK and pyvista choose the
#: format by.
_TEMP_RE = re.compile(r"^\.(?P<stem>.+)\.partial-(?P<pid>[0-9]+)-[a-z0-9_]{8}(?P<suffix>\.[^.]*)?$")
#: Temporaries of musclegui before 0.2 (``.output-7z71iqk9.vtk``): recognised
#: only for the stems it wrote, since the pattern alone is too loose.
_LEGACY_TEMP_RE = re.compile(r"^\.(?P<stem>.+)-[a-z0-9_]{8}(?P<suffix>\.[^.]*)$")
#: A temporary untouched for this long is no longer being written.
STALE_TEMP_SECONDS = 300.0


def _temp_prefix(path: Path) -> str:
    return f".{path.stem}.partial-{os.getpid()}-"


#: A commit's journal: ``.musclegui-commit-<pid>-<random>.json`` in its first target's folder.
_JOURNAL_RE = re.compile(r"^\.musclegui-commit-(?P<pid>[0-9]+)-[a-z0-9_]{8}\.json$")


class WriteBatch:
    """Files written to temporaries and renamed over their targets together.

    :func:`atomic_write` with a batch leaves its temporary in place;
    :meth:`commit` renames them all, :meth:`discard` deletes them. As a
    context manager it commits on success and discards on an exception, so
    that a failure while writing the last file (a full disk, say) leaves
    every target as it was.

    A commit of several files is all or nothing across a kill: before the
    first rename, :meth:`prepare` writes a journal naming the temporaries
    (durable, in the first target's folder), and the journal goes after the
    last. A process killed in between leaves the journal, and the next
    :func:`finish_interrupted_commits` on that folder renames what is left,
    so the outputs are all the new ones; a kill before the journal leaves
    all the old ones.
    """

    def __init__(self):
        self._staged: list[tuple[Path, Path]] = []
        self._journal: Path | None = None

    def add(self, tmp: Path, path: Path) -> None:
        """Take over a written temporary ``tmp`` that is to become ``path``."""
        self._staged.append((tmp, path))

    def prepare(self) -> None:
        """Write the journal that makes the commit complete after a kill (from here on, the new files win)."""
        if self._journal is not None or len(self._staged) < 2:
            return
        folder = self._staged[0][1].parent
        fd, name = tempfile.mkstemp(prefix=f".musclegui-commit-{os.getpid()}-", suffix=".json", dir=folder)
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump({"renames": [str(tmp) for tmp, _ in self._staged]}, fh)
            fh.flush()
            os.fsync(fh.fileno())
        self._journal = Path(name)

    def commit(self) -> None:
        """Rename every temporary over its target, in the order they were written."""
        self.prepare()
        while self._staged:
            tmp, path = self._staged[0]
            try:
                os.replace(tmp, path)
            except OSError as exc:
                raise OSError(exc.errno, exc.strerror, str(path)) from None
            self._staged.pop(0)
        self._drop_journal()

    def discard(self) -> None:
        """Delete every temporary not yet committed (and the journal: the old files stay)."""
        for tmp, _ in self._staged:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        self._staged.clear()
        self._drop_journal()

    def _drop_journal(self) -> None:
        if self._journal is not None:
            with contextlib.suppress(OSError):
                os.unlink(self._journal)
            self._journal = None

    def __enter__(self) -> "WriteBatch":
        return self

    def __exit__(self, kind, value, tb) -> None:
        if kind is None:
            self.commit()
        self.discard()


def finish_interrupted_commits(folder: str | Path) -> list[Path]:
    """Complete the commits that a killed process left half done in ``folder``; returns the files put in place.

    Only a journal of a process that is no longer running is taken, and only
    its own temporaries (named ``.<stem>.partial-<its pid>-...``) are renamed,
    each to the target its name encodes, in the same folder: a damaged or
    planted journal can move nothing else.
    """
    from .guarded import read_json

    done: list[Path] = []
    try:
        entries = [e for e in os.scandir(folder) if _JOURNAL_RE.match(e.name)]
    except OSError:
        return done
    for entry in entries:
        pid = int(_JOURNAL_RE.match(entry.name)["pid"])
        if pid == os.getpid() or _alive(pid):
            continue
        try:
            doc = read_json(entry.path, "an interrupted commit's journal", max_bytes=1 << 20)
        except (OSError, InputError):
            doc = None
        names = doc.get("renames", []) if isinstance(doc, dict) else []
        for name in names if isinstance(names, list) else []:
            tmp = Path(str(name))
            found = _TEMP_RE.match(tmp.name)
            if not found or int(found["pid"]) != pid:
                continue
            try:
                if not stat.S_ISREG(tmp.lstat().st_mode):
                    continue
                target = tmp.parent / f"{found['stem']}{found['suffix'] or ''}"
                os.replace(tmp, target)
            except OSError:
                continue
            done.append(target)
        with contextlib.suppress(OSError):
            os.unlink(entry.path)
    return done


def _umask() -> int:
    """The process's umask, read without changing it where the system allows.

    ``os.umask`` can only be read by setting it, which is process-wide: an
    autosave thread must not open a window in which other threads create
    world-writable files, so Linux's /proc is asked first.
    """
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextmanager
def atomic_write(path: str | Path, batch: WriteBatch | None = None):
    """Write a file through a temporary beside it, renamed over it when done.

    A crash, a kill or a full disk therefore never leaves half a file under
    the target's name, and a symbolic link at the target is replaced, never
    written through. This is the one atomic writer of the package (the GUI's
    project file uses it too).

    Parameters
    ----------
    path : str or Path
        The target. Missing parent folders are created.
    batch : WriteBatch, optional
        Leave the temporary to ``batch`` (renamed by its ``commit()``)
        instead of renaming it at once.

    Yields
    ------
    Path
        The temporary to write into (same folder and extension as ``path``).

    Raises
    ------
    OSError
        Any failure, with ``filename`` set to ``path``, never to the
        temporary's name, which means nothing to a user.
    """
    path = Path(path)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=_temp_prefix(path), suffix=path.suffix, dir=path.parent)
        os.close(fd)
        tmp = Path(name)
        # mkstemp makes the file owner-only; give it the mode any new file would get.
        os.chmod(tmp, 0o666 & ~_umask())
        yield tmp
        with open(tmp, "rb+") as fh:  # durable before it replaces the old file
            os.fsync(fh.fileno())
        if batch is not None:
            batch.add(tmp, path)
            tmp = None
        else:
            os.replace(tmp, path)
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)


def remove_own_temps(folder: str | Path, pid: int | None = None) -> None:
    """Delete the temporaries process ``pid`` (default: this one) left in ``folder``.

    Safe to call from a signal handler that is about to end the process.
    """
    pid = os.getpid() if pid is None else pid
    with contextlib.suppress(OSError):
        for entry in os.scandir(folder):
            match = _TEMP_RE.match(entry.name)
            if match and int(match["pid"]) == pid:
                with contextlib.suppress(OSError):
                    os.unlink(entry.path)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True  # someone else's live process, or not a pid at all: keep
    return True


def remove_stale_temps(folder: str | Path, stems: tuple[str, ...] = (),
                       older_than: float = STALE_TEMP_SECONDS) -> list[Path]:
    """Delete temporaries a killed run left in ``folder``.

    A file is removed only when it matches our pattern, has not been
    modified for ``older_than`` seconds and the process named in it is not
    alive (a writer on another machine sharing the folder is protected by
    the age alone). Temporaries of older versions (``.output-7z71iqk9.vtk``)
    carry no pid and are removed by age, only for the given target ``stems``.

    Parameters
    ----------
    folder : str or Path
    stems : tuple of str
        Target names without extension (``"output"``, ``"aa0"``) whose
        old-style temporaries may be removed.
    older_than : float
        Seconds.

    Returns
    -------
    list of Path
        The files removed.
    """
    removed = []
    now = time.time()
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        if not entry.name.startswith("."):
            continue
        ours = _TEMP_RE.match(entry.name)
        legacy = None if ours else _LEGACY_TEMP_RE.match(entry.name)
        if not ours and not (legacy and legacy["stem"] in stems):
            continue
        try:
            if not entry.is_file(follow_symlinks=False) or now - entry.stat(follow_symlinks=False).st_mtime < older_than:
                continue
            if ours and _alive(int(ours["pid"])):
                continue
            os.unlink(entry.path)
            removed.append(Path(entry.path))
        except OSError:
            continue
    return removed


