"""The harmonic method (not in the thesis): fibres along a potential field between the areas.

``field`` solves Laplace's equation on the muscle's voxels with the START
and END areas as its boundary and traces streamlines through it; ``run`` is
:func:`~musclegui.core.method.pipeline.decompose` with
``fibre_method="harmonic"``: the field, the tracing, the fibres' assembly and
the same trust checks as the thesis's method. See ``docs/method.md``, "The
harmonic method".
"""
