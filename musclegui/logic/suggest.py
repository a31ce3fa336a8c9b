"""Suggested guide fibres as one undoable edit of the scene (issue 10), without Qt.

The engine (:func:`musclegui.core.method.suggest.suggest_guides`) needs only the
muscle and its START and END areas. Here the scene becomes its input, the
suggestion is computed as a :class:`~musclegui.logic.jobs.Job`, and the
guides it gives *replace* the guides in the scene in a single undo step (a
macro of one removal per old guide and one addition per new guide), so that
Ctrl+Z brings back exactly what was there (docs/decisions.md, "Suggested
guides in the GUI").
"""

from __future__ import annotations

import functools

from dataclasses import dataclass
from typing import Callable

import numpy as np

from musclegui.core.errors import InputError, MuscleGuiError
from musclegui.core.cache import mesh_key
from musclegui.core.model import Side

from .commands import AddItem, RemoveItem
from .scene import GUIDE, GuideItem, Scene
from .undo import UndoStack

#: Fewest and most guides the action offers (the engine needs 2; more than this is no longer a sketch).
MIN_COUNT, MAX_COUNT = 2, 40
#: Segments per suggested guide (the engine's default: 11 control points to edit).
SEGMENTS = 10


@dataclass(frozen=True)
class Outcome:
    """What a suggestion did to the scene.

    Attributes
    ----------
    added : int
        Guides suggested and added.
    replaced : int
        Guides that were there before and were removed in the same undo step.
    """

    added: int
    replaced: int

    def message(self) -> str:
        text = f"Suggested {self.added} guide fibres"
        if self.replaced:
            text += f", replacing the {self.replaced} there before"
        return text + " (Ctrl+Z undoes it; edit them like drawn guides)."


def check_input(scene: Scene, count: int) -> None:
    """Refuse at once what the engine would refuse later, in one line naming what is missing.

    Raises
    ------
    InputError
        A count out of range, no muscle, or no usable area on a side.
    """
    if not MIN_COUNT <= int(count) <= MAX_COUNT:
        raise InputError(f"between {MIN_COUNT} and {MAX_COUNT} guides can be suggested; {count} were asked for")
    if scene.muscle is None:
        raise InputError("load or import a muscle before suggesting guide fibres")
    for side in (Side.START, Side.END):
        usable = [o for o in scene.outlines if o.side is side
                  and (o.area is not None or (o.closed and len(o.points) >= 3))]
        if not usable:
            raise InputError(f"guides cannot be suggested without a {side.name} area: outline one on a bone "
                             f"({'A' if side is Side.START else 'Shift+A'}) first")


def _inputs(scene: Scene) -> tuple:
    """What the suggestion depends on: the muscle and the areas (not the guides it replaces)."""
    muscle = scene.muscle
    return (muscle.uid if muscle is not None else None, mesh_key(muscle.mesh) if muscle is not None else None,
            tuple((o.uid, o.side, o.closed, o.points.tobytes(), id(o.area)) for o in scene.outlines))


def replace_guides(scene: Scene, undo: UndoStack, guides: list[np.ndarray], text: str) -> Outcome:
    """Replace every guide of the scene with ``guides`` in one undo step.

    Parameters
    ----------
    scene, undo
        The scene and its undo stack.
    guides : list of (k, 3) ndarray
        The new guides, in order (START to END each).
    text : str
        The undo step's name.

    Returns
    -------
    Outcome
    """
    old = list(scene.guides)
    undo.beginMacro(text)
    try:
        for item in old:
            undo.push(RemoveItem(scene, item, f"{text}: remove {item.name}"))
        for i, pts in enumerate(guides):
            # The old guides are gone by now, so the palette starts again at the first colour.
            item = GuideItem(kind=GUIDE, name=f"Guide {i}", colour=scene.next_guide_colour(),
                             points=np.array(pts, dtype=float))
            undo.push(AddItem(scene, item, f"{text}: add {item.name}"))
    finally:
        undo.endMacro()
    return Outcome(added=len(guides), replaced=len(old))


def suggest_job(scene: Scene, undo: UndoStack, count: int, report: Callable[[str, str], None],
                done: Callable[[Outcome], None] | None = None, segments: int = SEGMENTS):
    """A job that suggests ``count`` guides for the scene and puts them in place of its guides.

    Parameters
    ----------
    scene, undo
        Where the guides go and the stack that records it.
    count : int
    report : callable (message, level)
        Called with the outcome (``info``) or with why nothing changed (``warning``).
    done : callable (Outcome), optional
        Called after the guides are in place.
    segments : int

    Returns
    -------
    Job

    Raises
    ------
    InputError
        The scene cannot give a suggestion (:func:`check_input`); nothing is submitted.
    """
    from musclegui.core.method.suggest import suggest_guides

    from .jobs import Job

    count = int(count)
    check_input(scene, count)
    case = scene.to_case()  # copies: the compute step shares nothing with the scene
    before = _inputs(scene)

    # A partial of a module-level function: the job runner may compute it in another process.
    compute = functools.partial(suggest_guides, case, count=count, segments=segments)

    def apply(guides):
        if _inputs(scene) != before:
            # A new case or an area edit arrived while this waited (a run held it): its guides would
            # belong to other areas.
            report("The muscle or its areas changed before the suggestion was ready; nothing was changed. "
                   "Suggest again.", "warning")
            return
        outcome = replace_guides(scene, undo, guides, f"Suggest {count} guide fibres")
        report(outcome.message(), "info")
        if done is not None:
            done(outcome)

    def failed(exc):
        why = str(exc) if isinstance(exc, (MuscleGuiError, ValueError)) else f"{type(exc).__name__}: {exc}"
        report(f"No guides suggested: {why}", "warning")

    return Job(f"Suggest {count} guide fibres", compute, apply, failed)
