"""Sample muscles: generated case folders for tests, benchmarks and demos.

The committed folders live in ``resources/samples/<name>/``; rebuild them with
``python -m musclegui.samples.generate resources/samples``. See
:mod:`musclegui.samples.generate` for the list and :func:`make_box_case` for
the benchmark's parametric box.
"""

from .box import make_box_case
from .case import SampleArea, SampleCase, expected_fibres, write_case

__all__ = ["make_box_case", "write_case", "SampleCase", "SampleArea", "expected_fibres"]
