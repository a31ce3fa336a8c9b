"""The headless decomposition engine: scriptable without any GUI.

Examples
--------
>>> from musclegui.core import load_case, decompose, Parameters, write_fibres
>>> case = load_case("resources/samples/two_head")         # doctest: +SKIP
>>> result = decompose(case, Parameters(surface_subdivision=8, seed=3))  # doctest: +SKIP
>>> write_fibres(result, "fibres.vtk")                       # doctest: +SKIP
"""

from .cache import EngineCache
from .errors import CancelledError, InputError, MuscleGuiError, Notice
from .model import GROUPS, AttachmentArea, Decomposition, MuscleCase, Side, Split
from .parameters import METHODS, Parameters
from .pipeline import PHASES, decompose
from .io import load_case, save_case, write_fibres
from .fibre_field import direction_field
from .segmentation import load_segmentation

__all__ = [
    "AttachmentArea", "CancelledError", "Decomposition", "EngineCache", "GROUPS", "InputError", "METHODS",
    "MuscleCase", "MuscleGuiError", "Notice", "PHASES", "Parameters", "Side", "Split",
    "decompose", "direction_field", "load_case", "load_segmentation", "save_case", "write_fibres",
]
