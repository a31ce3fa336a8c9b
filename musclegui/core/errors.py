"""Exceptions and structured warnings shared by every stage."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path


class MuscleGuiError(Exception):
    """Base class of every error musclegui raises on purpose."""


class InputError(MuscleGuiError, ValueError):
    """Bad input: a missing, corrupt or unsuitable file, fibre or point.

    Parameters
    ----------
    message : str
        What is wrong, in words a user understands.
    path : str or Path, optional
        The file at fault. It is put in front of the message.
    guide : int, optional
        Index of the guide fibre at fault.
    slice : int, optional
        Index of the fibre slice (vertex index along the guides) at fault.
    area : int, optional
        Index of the attachment area at fault.
    """

    def __init__(self, message: str, path: str | Path | None = None, *,
                 guide: int | None = None, slice: int | None = None,
                 area: int | None = None):
        self.message = message
        self.path = Path(path) if path is not None else None
        self.guide = guide
        self.slice = slice
        self.area = area
        super().__init__(f"{self.path}: {message}" if self.path else message)


class CancelledError(MuscleGuiError):
    """Raised inside :func:`musclegui.core.decompose` when ``cancel()`` returns True."""


@dataclass(frozen=True)
class Notice:
    """A structured warning: something was repaired, guessed or is doubtful.

    Attributes
    ----------
    code : str
        Stable machine-readable identifier, e.g. ``"guides-resampled"``.
    message : str
        Human-readable explanation.
    fibres : tuple of int
        Output fibre indices concerned (may be empty).
    slice : int or None
        Fibre-slice index concerned.
    area : int or None
        Attachment-area index (into ``MuscleCase.areas``) concerned.
    guide : int or None
        Guide-fibre index concerned.
    """

    code: str
    message: str
    fibres: tuple[int, ...] = field(default_factory=tuple)
    slice: int | None = None
    area: int | None = None
    guide: int | None = None

    def to_dict(self) -> dict:
        return {"code": self.code, "message": self.message, "fibres": list(self.fibres),
                "slice": self.slice, "area": self.area, "guide": self.guide}

    @classmethod
    def from_dict(cls, d: dict) -> "Notice":
        """The notice :meth:`to_dict` wrote (a saved project's); missing keys take their defaults."""
        return cls(str(d.get("code", "")), str(d.get("message", "")), tuple(int(i) for i in d.get("fibres") or ()),
                   d.get("slice"), d.get("area"), d.get("guide"))

    def __str__(self) -> str:
        return f"[{self.code}] {self.message}"


def listed(items, most: int) -> str:
    """The first ``most`` of ``items`` (strings or numbers) joined by commas, and " ..." when there are more.

    For a notice's message, which names what it is about without running on.

    >>> listed([3, 5, 8], 2)
    '3, 5 ...'
    """
    items = list(items)
    return ", ".join(map(str, items[:most])) + (" ..." if len(items) > most else "")
