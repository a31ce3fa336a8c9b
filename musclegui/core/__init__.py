"""The headless decomposition engine: scriptable without any GUI.

Examples
--------
Run from the repository's root (``make test`` runs these examples):

>>> import tempfile
>>> from pathlib import Path
>>> from musclegui.core import load_case, decompose, Parameters, write_fibres
>>> case = load_case("resources/samples/two_head")
>>> result = decompose(case, Parameters(surface_subdivision=8, seed=3))
>>> result.n_fibres, len(result.splits) > 0
(254, True)
>>> write_fibres(result, Path(tempfile.mkdtemp()) / "fibres.vtk").name
'fibres.vtk'

The harmonic method needs no guides (a pennate sample with its aponeuroses):

>>> pennate = load_case("resources/samples/unipennate")
>>> fibres = decompose(pennate, Parameters(fibre_method="harmonic", harmonic_fibres=100))
>>> fibres.n_fibres, fibres.quality.inside_fraction >= 0.99
(100, True)
"""

# The names are imported when first used (PEP 562): `import musclegui.core.io.safe_read` or
# `.errors` must not pay for VTK, pyvista and scipy (the command line starts its reading child
# before those imports, issue 25).
_EXPORTS = {
    "EngineCache": "cache", "CancelledError": "errors", "InputError": "errors", "MuscleGuiError": "errors",
    "Notice": "errors", "GROUPS": "model", "AttachmentArea": "model", "Decomposition": "model",
    "MuscleCase": "model", "Side": "model", "Split": "model", "METHODS": "parameters", "Parameters": "parameters",
    "PHASES": "method.pipeline", "decompose": "method.pipeline", "load_case": "io.case_folder", "save_case": "io.case_folder",
    "write_fibres": "io.mesh_files",
    "direction_field": "analysis.fibre_field", "load_segmentation": "io.segmentation",
}


def __getattr__(name):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'musclegui.core' has no attribute {name!r}")
    from importlib import import_module

    value = getattr(import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))


__all__ = [
    "AttachmentArea", "CancelledError", "Decomposition", "EngineCache", "GROUPS", "InputError", "METHODS",
    "MuscleCase", "MuscleGuiError", "Notice", "PHASES", "Parameters", "Side", "Split",
    "decompose", "direction_field", "load_case", "load_segmentation", "save_case", "write_fibres",
]
