"""Every file the program reads goes through a guard (issue 24): this fails when a new reader skips one.

The guards are :mod:`musclegui.core.io.guarded` (regular files only, size caps, JSON depth, npz
inflation) and :mod:`musclegui.core.io.mesh_files`' mesh path (VTK in a child process, declared sizes and
cells checked). The test walks every module's syntax tree for the calls that read a file and
allows them only inside the guards and the few places listed below, each with its reason.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "musclegui"

#: (module, function) pairs that may read directly, and why. A function of None: the whole module.
ALLOWED = {
    ("core/io/guarded.py", None): "the guard itself",
    ("core/io/safe_read.py", None): "the reading child process and its pipe",
    ("core/io/declared.py", None): "the header checks, part of the mesh guard (regular files only, mmap)",
    ("core/io/mesh_files.py", "_read_raw"): "the mesh guard: opens a regular file to see that it can",
    ("core/io/atomic.py", "atomic_write"): "reopens its own temporary to make it durable",
    ("core/io/atomic.py", "_umask"): "/proc/self/status",
    ("core/checks/budget.py", None): "/proc/meminfo and the cgroup's memory files",
    ("logic/autosave.py", "_owner_alive"): "the lock file this program writes into its own folder",
    ("logic/engine_process.py", None): "frames on the pipes to and from the program's own engine process",
    ("core/analysis/reports.py", "append_times_csv"): "reads Times.csv's last header, a regular file (checked)",
    ("batch/task.py", "inputs_hash"): "hashes input files after guarded.regular_file",
    ("samples/iliacus.py", None): "the sample generator, run by developers on BodyParts3D's files",
    # Guarded by their headers, but read in this process (issue 24: the child would be safer still).
    ("core/io/segmentation.py", None): "NRRD and NIfTI after guarded.regular_file, the header's sizes against "
                                    "memory and gzip data counted as it inflates",
}

READ_ATTRS = {("pv", "read"), ("pyvista", "read"), ("np", "load"), ("numpy", "load"), ("json", "load"),
              ("json", "loads"), ("nrrd", "read"), ("pickle", "load"), ("pickle", "loads")}


def _reads(node: ast.Call) -> str | None:
    f = node.func
    if isinstance(f, ast.Attribute):
        if isinstance(f.value, ast.Name) and (f.value.id, f.attr) in READ_ATTRS:
            return f"{f.value.id}.{f.attr}"
        if f.attr in ("read_text", "read_bytes"):
            return f".{f.attr}()"
        if f.attr.endswith("Reader") and f.attr.startswith("vtk"):
            return f.attr
    if isinstance(f, ast.Name):
        if f.id.startswith("vtk") and f.id.endswith("Reader"):
            return f.id
        if f.id == "open":
            mode = node.args[1] if len(node.args) > 1 else next((k.value for k in node.keywords if k.arg == "mode"),
                                                                 None)
            text = mode.value if isinstance(mode, ast.Constant) and isinstance(mode.value, str) else "r"
            if not any(c in text for c in "wax"):
                return f"open(mode={text!r})"
    return None


def _calls(path: Path):
    tree = ast.parse(path.read_text())
    stack = [(tree, None)]
    while stack:
        node, func = stack.pop()
        for child in ast.iter_child_nodes(node):
            name = child.name if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)) else func
            if isinstance(child, ast.Call):
                what = _reads(child)
                if what:
                    yield name, what, child.lineno
            stack.append((child, name))


def test_every_reading_call_is_inside_a_guard():
    offenders = []
    for path in sorted(PACKAGE.rglob("*.py")):
        module = path.relative_to(PACKAGE).as_posix()
        for func, what, line in _calls(path):
            if (module, None) in ALLOWED or (module, func) in ALLOWED:
                continue
            offenders.append(f"{module}:{line} {func or '<module>'}: {what}")
    assert offenders == [], ("read a file through musclegui.core.io.guarded or core.io.mesh_files' readers:\n  "
                             + "\n  ".join(offenders))


def test_the_walk_finds_a_reader_that_skips_the_guard(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("import json\n\ndef load(p):\n    return json.loads(open(p).read())\n")
    assert [(f, w) for f, w, _ in _calls(bad)] == [("load", "json.loads"), ("load", "open(mode='r')")]
