"""What is checked before the decomposition starts about where its files go: writable, room on the
disk and in memory, no project file overwritten, which area caches the run may write.

Each refusal is one line naming the path (InputError, exit code 1), so that an output problem
costs the user seconds, not the whole run.
"""

from __future__ import annotations

import os
from pathlib import Path

#: Bytes per output point in a fibre file (float64 coordinates and the cell
#: arrays; measured 24.4 B on the samples), for the free-space check.
_FILE_BYTES_PER_POINT = 26


def check_writable(target: Path, what: str, append: bool = False) -> None:
    """Raise InputError (one line naming ``target``) unless the run can write it.

    Run before the decomposition, so that an output problem costs the user
    seconds, not the whole run. Permissions are probed, not read off the
    mode bits, except for an existing file's own write bits, which are
    honoured even for root: a read-only result is the user's way of saying
    "keep this".
    """
    import tempfile

    from ..core.errors import InputError

    label = f"{what} {target}" if what else str(target)
    if target.is_symlink():
        raise InputError(f"{label}: is a symbolic link; musclegui never writes through or over a link in case "
                         "it points at an input (remove it, or give the real path)")
    if target.exists():
        if target.is_dir():
            raise InputError(f"{label}: is a folder, not a file")
        if not target.is_file():
            raise InputError(f"{label}: is not a regular file")
        if not target.stat().st_mode & 0o222 or not os.access(target, os.W_OK):
            raise InputError(f"{label}: the file is read-only; it is not overwritten")
        links = target.stat().st_nlink
        if append and links > 1:
            # A hard link (cp -al, ln): appending would write into every file it is linked to.
            raise InputError(f"{label}: the file has {links} hard links, so appending to it would write into "
                             "the other linked files too (a copy made with cp -al, or ln); it is not appended "
                             "to: replace it by a copy of its own (cp FILE FILE.new && mv FILE.new FILE)")
    parent = target.parent
    while not parent.exists():
        if parent.is_symlink():
            raise InputError(f"{label}: {parent} is a broken symbolic link")
        parent = parent.parent
    if not parent.is_dir():
        raise InputError(f"{label}: {parent} is a file, not a folder")
    if target.parent.exists():
        if append and target.exists():
            return
        # mkstemp in the folder is the only test that also holds for root and for
        # read-only mounts; the probe is deleted at once.
        try:
            fd, probe = tempfile.mkstemp(prefix=".musclegui-probe-", dir=parent)
        except OSError as exc:
            raise InputError(f"{label}: cannot write in {parent} ({exc.strerror or exc})") from None
        os.close(fd)
        os.unlink(probe)
    elif not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{label}: cannot create files in {parent} (permission denied)")



def _not_a_project(target: Path) -> None:
    """Refuse a --report that would overwrite the application's project file (it would lose the project)."""
    from ..core.errors import InputError
    from ..logic.project_schema import FORMAT

    from ..core.io.guarded import read_json

    # A project file is small; anything large, unreadable or not JSON is no project of ours.
    try:
        data = read_json(target, "--report", max_bytes=1 << 20)
    except (OSError, InputError):
        return
    if isinstance(data, dict) and data.get("format") == FORMAT:
        raise InputError(f"--report {target}: is a musclegui project file; a report written over it would lose "
                         "the project (give the report another name)")



def _check_tubes(target: Path, points: int) -> None:
    """Refuse --tubes before the run when the tubes of ``points`` fibre points cannot fit in memory."""
    from ..core.checks import budget
    from ..core.errors import InputError
    from ..core.analysis.fibre_field import tube_bytes

    need, room = tube_bytes(points), budget.available_memory()
    if room and need > budget.USABLE_FRACTION * room:
        raise InputError(f"--tubes {target}: the tubes of {points:,} fibre points need about {need / 2**30:.1f} GB "
                         f"of memory, and {room / 2**30:.1f} GB is available; leave out --tubes or lower IS, SS "
                         "or VS")



def _check_space(output: Path, points: int) -> None:
    """Refuse a fibre file that cannot fit on its disk (a full disk found at the end loses the run)."""
    from ..core.errors import InputError

    parent = output.parent
    while not parent.exists():
        parent = parent.parent
    try:
        st = os.statvfs(parent)
    except (OSError, AttributeError):
        return
    free = st.f_bavail * st.f_frsize
    need = points * _FILE_BYTES_PER_POINT
    if need > free:
        raise InputError(f"-o {output}: the fibre file needs about {need / 2**20:.3g} MB and only "
                         f"{free / 2**20:.3g} MB is free on that disk")



def _area_targets(folder: Path, case) -> list[tuple[int, Path]]:
    """The area caches this run may write: areas cut from a bone whose aa#/ba# file is not there yet,
    or is a cache of ours cut from another outline or bone (its content key differs)."""
    from ..core.io.case_folder import cut_source_key, read_source_key

    out = []
    for i, area in enumerate(case.areas):
        target = folder / f"{area.side.prefix}a{area.index}.vtk"
        if area.area_path is not None:
            continue
        if not os.path.lexists(target):
            out.append((i, target))
        elif not target.is_symlink() and read_source_key(target) not in (None, cut_source_key(area)):
            out.append((i, target))   # our own stale cache: replaced (a file without a key may be the user's)
    return out

