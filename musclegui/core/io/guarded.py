"""The one guard in front of every file the program reads that is not a mesh (JSON, NumPy archives).

Mesh files have theirs in :mod:`musclegui.core.io.mesh_files` (``_read_raw``: VTK in a
child process, declared sizes checked). Everything else comes through here:

- only a regular file is opened (a FIFO in place of ``project.json`` hung
  the window; a device never ends), a link is followed only to one;
- its size is capped before it is read (a JSON file of a few MB is already
  far more than any of ours);
- JSON is parsed with a depth limit (a deeply nested file raised
  ``RecursionError`` from the parser, or later from code walking it);
- a ``.npz`` is opened only when its members inflate to less than a cap
  (a zip bomb is refused before it is inflated).

Every refusal is an :class:`~musclegui.core.errors.InputError` naming the file.
``tests/core/test_one_reader.py`` fails when a module reads a file without this
guard or the mesh guard.
"""

from __future__ import annotations

import json
import math
import numbers
import os
import stat
import zipfile
from pathlib import Path

from ..errors import InputError

#: Largest JSON file read (bytes): project files, case settings, markups, parameters, reports.
MAX_JSON_BYTES = 16 * 2**20
#: Deepest nesting of a JSON document read.
MAX_JSON_DEPTH = 64
#: Largest total inflated size of a ``.npz`` read (bytes).
MAX_NPZ_BYTES = 2 * 2**30


def regular_file(path: str | Path, what: str, max_bytes: int | None = None) -> os.stat_result:
    """The file's status after checking that it is a regular file (a link to one counts) under ``max_bytes``.

    Raises
    ------
    FileNotFoundError
        When there is nothing at ``path`` (callers decide whether that is an error).
    InputError
        A FIFO, device, socket or folder; a file larger than ``max_bytes``; unreadable status.
    """
    path = Path(path)
    try:
        info = path.stat()
    except FileNotFoundError:
        raise
    except OSError as exc:
        raise InputError(f"cannot read {what} ({exc.strerror})", path) from None
    if not stat.S_ISREG(info.st_mode):
        raise InputError(f"{what}: not a regular file (a FIFO, device or folder), not read", path)
    if max_bytes is not None and info.st_size > max_bytes:
        raise InputError(f"{what}: {info.st_size:,} bytes, more than the {max_bytes:,} such a file can need; "
                         "not read", path)
    return info


def read_head(path: str | Path, size: int) -> bytes | None:
    """The first ``size`` bytes of a regular file, or None when there is none or it cannot be read (never blocks)."""
    try:
        regular_file(path, "the file")
        with open(path, "rb") as fh:
            return fh.read(size)
    except (OSError, InputError):
        return None


def finite_number(value) -> bool:
    """Whether a parsed JSON value is a finite real number (not a bool, not an integer no float can hold)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:   # an integer written with hundreds of digits
        return False


def depth(value, limit: int) -> int:
    """Nesting depth of a parsed JSON value, counted without recursion and at most ``limit + 1``."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        item, d = stack.pop()
        if isinstance(item, (dict, list)):
            deepest = max(deepest, d)
            if deepest > limit:
                return deepest
            stack.extend((v, d + 1) for v in (item.values() if isinstance(item, dict) else item))
    return deepest


def read_json(path: str | Path, what: str, max_bytes: int = MAX_JSON_BYTES, max_depth: int = MAX_JSON_DEPTH,
              before_parsing=None):
    """Parse a JSON file through the guard.

    Parameters
    ----------
    path : str or Path
    what : str
        The file in words, for messages ("the project file").
    max_bytes, max_depth : int
    before_parsing : callable, optional
        ``before_parsing(raw)`` is given the file's bytes before they are parsed, to refuse (raise
        InputError) what would take too much memory once parsed: a JSON object costs a few hundred
        bytes of Python objects for each few bytes of text.

    Returns
    -------
    object
        The parsed document.

    Raises
    ------
    FileNotFoundError
        Nothing at ``path``.
    InputError
        Not a regular file, too large, unreadable, not UTF-8, not JSON, nested too deeply.
    """
    path = Path(path)
    regular_file(path, what, max_bytes)
    try:
        with open(path, "rb") as fh:
            raw = fh.read(max_bytes + 1)
        text = raw.decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {what} ({exc})", path) from None
    if len(raw) > max_bytes:
        raise InputError(f"{what}: more than {max_bytes:,} bytes; not read", path)
    if before_parsing is not None:
        before_parsing(raw)
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{what}: not valid JSON (line {exc.lineno}: {exc.msg})", path) from None
    except RecursionError:
        raise InputError(f"{what}: nested too deeply to read", path) from None
    if depth(doc, max_depth) > max_depth:
        raise InputError(f"{what}: nested deeper than {max_depth} levels", path)
    return doc


def open_npz(path: str | Path, what: str, max_bytes: int | None = None):
    """``numpy.load`` of a ``.npz`` through the guard (no pickles; members inflating past ``max_bytes``,
    :data:`MAX_NPZ_BYTES` by default, refused before they are inflated).

    Returns the open ``NpzFile`` (use it as a context manager).
    """
    import numpy as np

    max_bytes = MAX_NPZ_BYTES if max_bytes is None else max_bytes
    path = Path(path)
    regular_file(path, what)
    try:
        with zipfile.ZipFile(path) as z:
            inflated = sum(info.file_size for info in z.infolist())
    except (OSError, zipfile.BadZipFile, ValueError) as exc:
        raise InputError(f"cannot read {what} ({exc})", path) from None
    if inflated > max_bytes:
        raise InputError(f"{what}: its arrays inflate to {inflated:,} bytes, more than {max_bytes:,}; not read",
                         path)
    try:
        return np.load(path, allow_pickle=False)
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise InputError(f"cannot read {what} ({exc})", path) from None
