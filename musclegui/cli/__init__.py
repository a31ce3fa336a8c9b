"""``musclegui-decompose DIR [IS SS VS [PT]]``: the thesis's command line.

It reads the case folder DIR, decomposes the muscle and writes
``DIR/output.vtk`` (or ``-o PATH``), appends a row to ``DIR/Times.csv`` and
caches the areas it cut as ``aa#.vtk``/``ba#.vtk`` for the next run. It
never overwrites an input file.

``--directions`` writes the fibre direction field for FE models (a ``.vti``
grid, or the cells of ``--mesh IN.vtu``) and ``--tubes`` the fibres as closed
tubes; both are checked before the run and written with the fibres.

Exit codes: 0 success, 1 bad input (one line naming the file), 2 bad usage,
130 interrupted (Ctrl-C), 143 terminated (SIGTERM).

Every output path (``-o``, ``--report``, Times.csv, the area caches) is
checked before the decomposition starts, and the result files are written to
temporaries and renamed into place together only when all of them were
written, so a failure leaves no half-done run. A symbolic link at any output
path is refused: it may point at an input.

The modules: :mod:`.run` (``main``, the run in order), :mod:`.args` (the parser, the
usage text and the usage checks), :mod:`.checks` (the output paths checked before the
run), :mod:`.outputs` (the extra files and the suggested guides), :mod:`.signals`
(Ctrl-C and SIGTERM). ``python -m musclegui.cli`` runs :mod:`.__main__`. This file
imports nothing: the console script's start-up is tuned for speed (issue 25).
"""
