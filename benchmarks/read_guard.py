"""What guarding the readers against hostile files costs, on a 1M-triangle mesh (issue 8.1).

Two guards were on the table:

* checking the sizes a header declares against the file before VTK reads it
  in this process (:func:`musclegui.core.io.declared.check_declared`);
* reading in a child process (:class:`musclegui.core.io.safe_read.IsolatedReader`),
  so that a crash there is an error here.

For each format this measures, back to back: VTK's read in this process with
no guard, the header check alone, a read in a freshly started child (what the
first file of a session pays), a read in a warm child, and the whole
``load_mesh`` as shipped (header check + warm child + building the PolyData).

Run::

    PYTHONPATH=$PWD python benchmarks/read_guard.py [--triangles 1000000] [--repeat 5]

Writes ``benchmarks/results/read_guard.txt``. Timings on a shared machine are
inflated by other work; compare the columns of one run, not runs.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import pyvista as pv
import vtk

from musclegui.core.io.declared import check_declared
from musclegui.core.io.mesh_files import load_mesh, write_polydata
from musclegui.core.io.safe_read import IsolatedReader
from timing import call_seconds

READERS = {".vtk": vtk.vtkDataSetReader, ".vtp": vtk.vtkXMLPolyDataReader, ".stl": vtk.vtkSTLReader,
           ".ply": vtk.vtkPLYReader, ".obj": vtk.vtkOBJReader}


def in_process(path: Path) -> int:
    reader = READERS[path.suffix]()
    reader.SetFileName(str(path))
    reader.Update()
    return pv.wrap(reader.GetOutputDataObject(0)).n_cells


def median_s(fn, repeat: int) -> float:
    """Median seconds of ``repeat`` calls."""
    return float(statistics.median(call_seconds(fn, repeat)[0]))


def cold_reads(path: Path, repeat: int) -> list[float]:
    """Seconds of the first read of ``path`` by each of ``repeat`` new IsolatedReaders (child start included)."""
    seconds = []
    for _ in range(repeat):
        with IsolatedReader() as reader:
            t = time.perf_counter()
            reader.read(path)
            seconds.append(time.perf_counter() - t)
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--triangles", type=int, default=1_000_000)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--out", type=Path, default=Path(__file__).with_name("results") / "read_guard.txt")
    args = parser.parse_args()
    theta = 1000
    phi = max(3, args.triangles // (2 * theta) + 2)
    sphere = pv.Sphere(theta_resolution=theta, phi_resolution=phi)
    rows = [f"mesh: {sphere.n_cells:,} triangles, {sphere.n_points:,} points; median of {args.repeat}",
            "",
            f"{'format':<7}{'MB':>7}{'VTK here':>10}{'header':>9}{'child cold':>12}{'child warm':>12}"
            f"{'load_mesh':>11}{'warm/here':>11}",
            "-" * 79]
    with tempfile.TemporaryDirectory() as folder:
        tiny = Path(folder) / "tiny.vtk"
        write_polydata(tiny, pv.Sphere(theta_resolution=6, phi_resolution=4))
        starts = cold_reads(tiny, args.repeat)
        for ext in READERS:
            path = Path(folder) / f"big{ext}"
            if ext == ".vtk":
                write_polydata(path, sphere)
            else:
                sphere.save(path)
            mb = path.stat().st_size / 1e6
            here = median_s(lambda: in_process(path), args.repeat)
            header = median_s(lambda: check_declared(path), args.repeat)
            colds = cold_reads(path, args.repeat)
            with IsolatedReader() as reader:
                reader.read(tiny)
                warm = median_s(lambda: reader.read(path), args.repeat)
            load_mesh(path)  # warm the shared reader
            full = median_s(lambda: load_mesh(path), args.repeat)
            rows.append(f"{ext:<7}{mb:>7.1f}{here:>9.3f}s{header * 1e3:>7.1f}ms{statistics.median(colds):>11.3f}s"
                        f"{warm:>11.3f}s{full:>10.3f}s{warm / here:>10.2f}x")
            print(rows[-1], flush=True)
    rows += ["", f"starting a child and reading a tiny file: {statistics.median(starts):.3f} s (median)",
             "VTK here: the unguarded read in this process; header: check_declared alone;",
             "child cold: a new IsolatedReader's first read (start + read + send); child warm: later reads;",
             "load_mesh: what the loaders cost now (header check + warm child + PolyData)."]
    text = "\n".join(rows) + "\n"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
