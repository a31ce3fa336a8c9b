"""``python -m musclegui.cli``: the same as the ``musclegui-decompose`` console script."""

from .run import main

if __name__ == "__main__":
    main()
