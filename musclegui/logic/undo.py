"""A Qt-free undo stack for the logic layer.

Qt's QUndoStack would tie the logic (and its tests) to Qt; no small
permissive library offers an undo stack with macros and a clean state, so
this is hand-written. Method names follow QUndoStack's (``push``,
``beginMacro``, ``isClean``…) so that code written against Qt's stack, such
as the point tool, works unchanged; the widgets build their Undo/Redo
actions from :attr:`UndoStack.changed`.
"""

from __future__ import annotations

from psygnal import Signal


class Command:
    """One undoable user action: ``redo`` applies it, ``undo`` reverts it."""

    def __init__(self, text: str = ""):
        self._text = text

    def text(self) -> str:
        return self._text

    def redo(self) -> None:  # pragma: no cover - every command overrides it
        raise NotImplementedError

    def undo(self) -> None:  # pragma: no cover
        raise NotImplementedError


class Macro(Command):
    """Several commands undone and redone as one step."""

    def __init__(self, text: str):
        super().__init__(text)
        self.children: list[Command] = []

    def redo(self) -> None:
        for c in self.children:
            c.redo()

    def undo(self) -> None:
        for c in reversed(self.children):
            c.undo()


class UndoStack:
    """Linear undo history with macros and a clean (saved) index.

    Signals
    -------
    changed()
        After any push, undo, redo, clear or clean-state change.
    cleanChanged(bool)
    """

    changed = Signal()
    cleanChanged = Signal(bool)

    def __init__(self):
        self._commands: list[Command] = []
        self._index = 0             # commands[:index] are applied
        self._clean: int | None = 0  # None: the saved state is no longer reachable
        self._macros: list[Macro] = []

    # ----------------------------------------------------------- queries
    def count(self) -> int:
        return len(self._commands)

    def index(self) -> int:
        return self._index

    def canUndo(self) -> bool:  # noqa: N802 - QUndoStack's spelling
        return self._index > 0 and not self._macros

    def canRedo(self) -> bool:  # noqa: N802
        return self._index < len(self._commands) and not self._macros

    def undoText(self) -> str:  # noqa: N802
        return self._commands[self._index - 1].text() if self.canUndo() else ""

    def redoText(self) -> str:  # noqa: N802
        return self._commands[self._index].text() if self.canRedo() else ""

    def command(self, i: int) -> Command:
        return self._commands[i]

    def isClean(self) -> bool:  # noqa: N802
        return self._clean == self._index and not self._macros

    # ----------------------------------------------------------- changes
    def _notify(self, was_clean: bool) -> None:
        self.changed.emit()
        if self.isClean() != was_clean:
            self.cleanChanged.emit(self.isClean())

    def push(self, command: Command) -> None:
        """Apply ``command`` and record it (dropping whatever could be redone)."""
        was_clean = self.isClean()
        command.redo()
        if self._macros:
            self._macros[-1].children.append(command)
            return
        self._record(command)
        self._notify(was_clean)

    def _record(self, command: Command) -> None:
        del self._commands[self._index:]
        if self._clean is not None and self._clean > self._index:
            self._clean = None
        self._commands.append(command)
        self._index += 1

    def beginMacro(self, text: str) -> None:  # noqa: N802
        self._macros.append(Macro(text))

    def endMacro(self) -> None:  # noqa: N802
        was_clean = self._clean == self._index
        macro = self._macros.pop()
        if self._macros:
            self._macros[-1].children.append(macro)
            return
        if macro.children:
            self._record(macro)
        self.changed.emit()
        if self.isClean() != was_clean:
            self.cleanChanged.emit(self.isClean())

    def undo(self) -> None:
        if not self.canUndo():
            return
        was_clean = self.isClean()
        self._index -= 1
        self._commands[self._index].undo()
        self._notify(was_clean)

    def redo(self) -> None:
        if not self.canRedo():
            return
        was_clean = self.isClean()
        self._commands[self._index].redo()
        self._index += 1
        self._notify(was_clean)

    def drop_last(self, command: Command) -> bool:
        """Undo and forget ``command`` if it is the last one applied (an item that ended up empty).

        Returns True when it was dropped; nothing is left to redo for it.
        """
        if self._macros or self._index == 0 or self._commands[self._index - 1] is not command:
            return False
        was_clean = self.isClean()
        self._index -= 1
        command.undo()
        del self._commands[self._index:]
        if self._clean is not None and self._clean > self._index:
            self._clean = None
        self._notify(was_clean)
        return True

    def setClean(self) -> None:  # noqa: N802
        was_clean = self.isClean()
        self._clean = self._index
        self._notify(was_clean)

    def clear(self) -> None:
        was_clean = self.isClean()
        self._commands.clear()
        self._macros.clear()
        self._index = 0
        self._clean = 0
        self._notify(was_clean)
