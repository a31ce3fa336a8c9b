"""``python -m musclegui.batch``: the same as the ``musclegui-batch`` console script."""

import sys

from .cli import main

sys.exit(main())
