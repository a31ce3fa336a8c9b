"""The one place that converts angles between radians and degrees.

The engine works in radians throughout (bend angles, ``pennation_threshold``,
as the thesis does); degrees are for people: the GUI's fields and labels,
messages, and the ``start_angle``/``end_angle`` arrays of the fibre file.
"""

from __future__ import annotations

import numpy as np


def to_degrees(angle):
    """Radians to degrees.

    Parameters
    ----------
    angle : float or array_like
        In radians.

    Returns
    -------
    float or ndarray
        A float for a scalar, an array (a new one) for an array.
    """
    out = np.degrees(np.asarray(angle, dtype=float))
    return float(out) if np.ndim(out) == 0 else out


def to_radians(angle):
    """Degrees to radians; a float for a scalar, a new array for an array."""
    out = np.radians(np.asarray(angle, dtype=float))
    return float(out) if np.ndim(out) == 0 else out
