"""One line of status text for the command lines: rewritten in place on a terminal, a new line in a log file."""

from __future__ import annotations

__all__ = ["StatusLine"]


class StatusLine:
    """Writes status text to ``stream``; on a terminal each text replaces the last one.

    Parameters
    ----------
    stream : file-like
        Where to write (stderr for the command lines).
    enabled : bool
        False makes the subclasses' ``__call__`` write nothing (``-q``).
    width : int
        On a terminal every text is padded to this many characters, so a
        shorter one covers the end of the longer one before it.

    Attributes
    ----------
    tty : bool
        The stream is an enabled terminal.
    open : bool
        A terminal line is written and not yet ended: a message printed now
        must start on a new line first.
    """

    def __init__(self, stream, enabled: bool, width: int):
        self.stream = stream
        self.enabled = enabled
        self.tty = enabled and hasattr(stream, "isatty") and stream.isatty()
        self.width = width
        self.open = False

    def show(self, text: str) -> None:
        """Write ``text``: over the last line on a terminal, as a line of its own elsewhere."""
        if self.tty:
            self.stream.write("\r" + text.ljust(self.width))
            self.open = True
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        """End the terminal line, so that what follows starts on a line of its own."""
        if self.open:
            self.stream.write("\n")
            self.stream.flush()
            self.open = False
