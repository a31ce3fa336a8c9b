"""Hold Python's cyclic garbage collector while a program imports its libraries.

Importing numpy, scipy, VTK, pyvista (and Qt, for the window) makes a few
hundred thousand objects that the cyclic collector tracks, nearly all of
which live as long as the process. With the collector running, every
700 new objects start a collection, and each full one walks everything
made so far: start-up then pays for walking its own modules again and again,
and finds almost nothing to free (imports leave very little cyclic garbage):
a measurable share of the command line's and the window's start
(docs/performance.md, "The collector during start-up"; decision 211).

Like :mod:`musclegui.allocator`, this is for the programs (the command line,
the launcher), which own their process; a library must not switch the
collector off behind its caller's back.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def held(*, freeze: bool = False) -> Iterator[None]:
    """No automatic cyclic collection inside the block; the collector's state is restored after it.

    Parameters
    ----------
    freeze : bool, default False
        Move every object tracked at the end of the block to the permanent
        generation (``gc.freeze``), so that later full collections do not
        walk the libraries just imported. Without a collection first: the
        little garbage the imports left is kept (decision 211 measured it),
        a better bargain than a full collection at every start.

    Examples
    --------
    >>> import gc
    >>> with held():
    ...     gc.isenabled()
    False
    >>> gc.isenabled()
    True
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if freeze:
            gc.freeze()
        if enabled:
            gc.enable()
