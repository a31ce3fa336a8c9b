"""Ctrl-C and SIGTERM while the command line runs: one line, exit 130 or 143, no temporaries left.

Nothing here imports anything heavy, and the handler imports nothing at all.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

from .args import EXIT_INTERRUPTED, EXIT_TERMINATED, PROG


def signal_outcome(number: int) -> tuple[str, int]:
    """What a program of musclegui says and returns when Ctrl-C (SIGINT) or SIGTERM ends it."""
    if number == signal.SIGINT:
        return "interrupted", EXIT_INTERRUPTED
    return "terminated", EXIT_TERMINATED



class _Signals:
    """Ctrl-C and SIGTERM end the program at once: one line, exit 130 or 143.

    Installed first thing by :func:`main` when it owns the process. The
    handler runs between two Python bytecodes (a SIGINT inside VTK's C++
    code only sets a flag there), writes its line with ``os.write``, deletes
    this process's temporaries in the output folders and leaves with
    ``os._exit``. No exception unwinds through half-built objects, no
    ``__del__`` or atexit hook runs, and nothing is left for interpreter
    teardown, where a KeyboardInterrupt used to give tracebacks and VTK's
    destructors segfaults.
    """

    def __init__(self):
        self.folders: set[Path] = set()
        #: ``remove_own_temps`` of core.io.atomic, set once it is imported (no
        #: temporaries can exist before). The handler itself imports nothing:
        #: an import inside a signal handler that interrupted an import
        #: finds half-initialised modules.
        self.cleanup = None
        self.progress = None
        for number in (signal.SIGINT, signal.SIGTERM):
            signal.signal(number, self._handle)

    def _handle(self, number, frame):
        if self.cleanup is not None:
            for folder in self.folders:
                self.cleanup(folder)
        lead = "\n" if self.progress is not None and self.progress.open else ""
        word, status = signal_outcome(number)
        with _suppress_os_error():
            os.write(2, f"{lead}{PROG}: {word}\n".encode())
        os._exit(status)

    @staticmethod
    def release() -> None:
        """Ignore both signals from now on: the run is over and only the exit is left."""
        for number in (signal.SIGINT, signal.SIGTERM):
            signal.signal(number, signal.SIG_IGN)



class _suppress_os_error:
    # contextlib.suppress, without importing contextlib inside the signal handler.
    def __enter__(self):
        return self

    def __exit__(self, kind, value, tb):
        return kind is not None and issubclass(kind, OSError)

