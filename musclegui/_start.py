"""The console scripts' first code: Ctrl-C and SIGTERM are handled before anything heavy is imported.

``pip`` writes each console script as ``from musclegui._start import decompose; sys.exit(decompose())``.
Importing this module installs one handler for both signals at once, so a Ctrl-C during the imports
of the program (tens of milliseconds of numpy, VTK and scipy) is one line and exit 130 (143 for
SIGTERM) instead of Python's traceback. The programs install their own handlers when they start
(``musclegui.cli.signals._Signals``, the batch's KeyboardInterrupt), replacing this one. Only the console
scripts import this module: a library user's handlers are left alone.

Before the interpreter has run any Python (the first few milliseconds of the process) a signal can
only take its default action; nothing written in Python can change that.
"""

import os
import sys

# The C module, not `signal`: that one imports enum and functools first, milliseconds in which a
# Ctrl-C would still be Python's KeyboardInterrupt.
import _signal

_NAME = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else "musclegui"


def _stop(number, frame):  # the handler imports nothing: it may interrupt an import
    try:
        os.write(2, f"{_NAME}: {'interrupted' if number == _signal.SIGINT else 'terminated'}\n".encode())
    except OSError:
        pass
    os._exit(130 if number == _signal.SIGINT else 143)


# Not in the processes multiprocessing starts from a console script (they import the script again, as
# ``__mp_main__``: the batch's Dask workers), and not over a signal the parent chose to ignore.
_main = sys.modules.get("__main__")
if getattr(_main, "__name__", "__main__") != "__mp_main__":
    for _number in (_signal.SIGINT, _signal.SIGTERM):
        if _signal.getsignal(_number) is not _signal.SIG_IGN:
            _signal.signal(_number, _stop)


def decompose() -> int:
    """``musclegui-decompose``."""
    from .cli.run import main

    return main()


def batch() -> int:
    """``musclegui-batch``."""
    from .batch.cli import main

    return main()
