"""Files in and out: the case folder, mesh and markup files, segmentations, and a run's outputs.

Every reader goes through the guards here (``tests/core/test_one_reader.py``
fails on one that does not): a regular file only, header sizes checked
against the file's length and the memory budget, native parsing in a child
process, decompression counted as it inflates. Every problem with a file is
an :class:`~musclegui.core.errors.InputError` that names it.

Modules
-------
case_folder
    The thesis's folder layout (``m0``, ``f#``, ``ab#``/``ao#``...):
    :func:`~musclegui.core.io.case_folder.load_case` and ``save_case``.
case_settings
    ``case.json``: the areas' shares and line settings, the line of action.
mesh_files
    Reading and writing meshes and polylines (VTK, STL, PLY, OBJ).
markups, segmentation
    3D Slicer's ``.mrk.json`` curves, and ``.seg.nrrd`` / NIfTI label maps.
coords
    LPS inside, RAS converted on the way in and out.
atomic
    Writes that never leave a half-written file; commits of several files.
reports
    The fibres file, ``Times.csv`` and ``report.json``.
safe_read, declared, guarded
    The guards: the reading child, header checks, regular files and
    bounded JSON.

This package imports none of its modules: ``import musclegui.core.io.safe_read``
must not pay for VTK, pyvista and scipy (the command line starts its reading
child before those imports).
"""
