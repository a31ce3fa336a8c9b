"""The architecture histograms (fascicle length, pennation) on a matplotlib figure, for the window and --plots.

One drawing for both: the application's Architecture tab puts it on a Qt
canvas, the command line's ``--plots OUT.png`` on matplotlib's Agg canvas.
Matplotlib is imported only here, when a plot is asked for.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from musclegui.core.errors import InputError

__all__ = ["draw_architecture", "write_architecture_plot", "HISTOGRAM_BINS"]

#: Bars of each histogram.
HISTOGRAM_BINS = 30


def _finite(values) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    return v[np.isfinite(v)]


def draw_architecture(figure, arch, title: str = "", summary: bool = True) -> None:
    """Draw the fascicle-length and pennation histograms of ``arch`` on ``figure`` (cleared first).

    Parameters
    ----------
    figure : matplotlib.figure.Figure
    arch : Architecture
        From :func:`musclegui.core.analysis.architecture.architecture`.
    title : str
        Put above the two plots with the muscle's figures.
    summary : bool
        Whether the muscle's figures go above the plots (the window's tab
        says them in its own line).
    """
    figure.clear()
    left, right = figure.subplots(1, 2)
    lengths, pennation = _finite(arch.fascicle_length), _finite(arch.pennation)
    if len(lengths):
        left.hist(lengths, bins=HISTOGRAM_BINS, color="#4c78a8")
        left.axvline(float(np.median(lengths)), color="#e45756", linewidth=1.2)
    left.set_xlabel("fascicle length (mm)")
    left.set_ylabel("fibres")
    if len(pennation):
        right.hist(pennation, bins=np.linspace(0.0, 90.0, HISTOGRAM_BINS + 1), color="#72b7b2")
        right.axvline(float(np.median(pennation)), color="#e45756", linewidth=1.2)
    right.set_xlim(0.0, 90.0)
    right.set_xlabel("pennation to the line of action (°)")
    if summary:
        text = (f"volume {arch.volume:,.0f} mm³ · mean fascicle {arch.mean_fascicle_length:.1f} mm · "
                f"PCSA {arch.pcsa:,.0f} mm² ({arch.pcsa_pennation:,.0f} with cos pennation)")
        figure.suptitle(f"{title}\n{text}" if title else text, fontsize=9)


def write_architecture_plot(path: str | Path, arch, title: str = "", batch=None) -> Path:
    """Write the histograms as a PNG (through an atomic write, into ``batch`` when given).

    Raises
    ------
    InputError
        When matplotlib is not installed (it is optional: ``pip install matplotlib``).
    """
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise InputError("the plots need matplotlib, which is not installed (pip install matplotlib)",
                         Path(path)) from None
    from musclegui.core.io.atomic import atomic_write

    figure = Figure(figsize=(9.0, 3.6), dpi=110, layout="constrained")
    FigureCanvasAgg(figure)
    draw_architecture(figure, arch, title)
    with atomic_write(Path(path), batch) as tmp:
        figure.savefig(tmp, format="png")
    return Path(path)
