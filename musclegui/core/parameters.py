"""The decomposition parameters, with the thesis's defaults."""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable
from dataclasses import asdict, dataclass, fields, replace

import numpy as np

from .errors import InputError

#: Interpolation methods accepted everywhere a spline is fitted.
METHODS = ("catmull-rom", "natural", "parabolic-runout", "cubic-runout", "constrained")


class ParameterError(InputError):
    """A parameter of the wrong type or out of its range.

    Parameters
    ----------
    name : str
        The parameter's field name, put in front of the message.
    message : str
        What is wrong with its value.
    """

    def __init__(self, name: str, message: str):
        self.parameter = name
        super().__init__(f"{name} {message}")


#: Whole-number fields and their inclusive ranges (None: no upper bound).
#: The upper bounds of the three subdivisions are left to core.budget, which
#: knows the case; the others are far above any useful value and only stop a
#: typo from running for hours (2**-64 is below double precision, so more
#: bisection steps cannot move a split's edge).
_WHOLE = {"interpolation_subdivision": (1, None), "surface_subdivision": (1, None),
          "volume_subdivision": (1, None), "bisection_steps": (1, 64), "max_rounds": (0, 1000),
          "seed": (0, None), "direction_tests": (1, 100_000), "harmonic_fibres": (0, 100_000)}
_FLAGS = ("offset_fibers", "flip_normals", "force_flip_normals", "snap_top_fibres", "tendon_runs")
_REALS = ("pennation_threshold", "min_depth", "split_depth_fraction", "max_shortening", "tendon_gap",
          "line_band_width", "harmonic_step")
#: How a side with several areas shares its fibres out (see :mod:`musclegui.core.method.shares`).
SHARE_MODES = ("auto", "area", "free")
#: The methods that make the fibres: the thesis's, from the guides, or the harmonic field (:mod:`musclegui.core.method.harmonic.field`).
FIBRE_METHODS = ("thesis", "harmonic")
#: The harmonic field's boundary conditions at the areas.
HARMONIC_BOUNDARIES = ("flux", "potential")


def _whole(name: str, value, low: int, high: int | None) -> int:
    # bool is an int to Python, and 2.0 would silently pass int(): both are refused.
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise ParameterError(name, f"must be a whole number, got {value!r}")
    value = int(value)
    if value < low or (high is not None and value > high):
        span = f"at least {low}" if high is None else f"from {low} to {high}"
        raise ParameterError(name, f"must be a whole number {span}, got {value}")
    return value


def _flag(name: str, value) -> bool:
    # "no" or 0.5 must not count as True: only real booleans are taken.
    if not isinstance(value, (bool, np.bool_)):
        raise ParameterError(name, f"must be True or False, got {value!r}")
    return bool(value)


def _real(name: str, value) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ParameterError(name, f"must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ParameterError(name, f"must be a finite number, got {value!r}")
    return value


def _gaps(value) -> tuple[int, ...]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        raise ParameterError("split_gaps", f"must be a list of guide-gap numbers or None, got {value!r}")
    gaps = tuple(value)
    if not all(isinstance(g, numbers.Integral) and not isinstance(g, (bool, np.bool_)) and g >= 0 for g in gaps):
        raise ParameterError("split_gaps", f"must be whole numbers of at least 0 (guide gaps), got {value!r}")
    return tuple(sorted({int(g) for g in gaps}))


@dataclass(frozen=True)
class Parameters:
    """Every parameter of the method (docs/method.md, "Parameters"), with the thesis's defaults.

    Parameters
    ----------
    interpolation_subdivision : int
        IS: new segments per fibre segment in the final lengthwise smoothing
        (IS-1 new points inside each segment). 1 turns smoothing off.
    surface_subdivision : int
        SS: fibres per gap between two neighbouring guide fibres.
    volume_subdivision : int
        VS: layers through the depth (VS+1 layers, top and bottom included).
    method : str
        Spline used for every interpolation: ``"catmull-rom"`` (centripetal,
        default), ``"natural"``, ``"parabolic-runout"``, ``"cubic-runout"`` or
        ``"constrained"``.
    offset_fibers : bool
        DoOffsetFibers: randomly shift inner-layer fibres to break the "rake" look.
    flip_normals : bool
        DoFlipNormals: test the normals' direction and flip them if they point out.
    force_flip_normals : bool
        DoForceFlipNormals: always flip the normals (the test is skipped).
    pennation_threshold : float
        Largest bend (radians) allowed where a fibre meets its attachment
        point, measured between the last fibre segment and the segment to the
        attachment point (0 = straight on). Default 4*pi/9 (80 degrees).
    min_depth : float
        Thickness below which a top vertex is taken to lie over a split, in the
        mesh's units (thesis: 1.0 mm). Scaled automatically for meshes in metres.
    split_depth_fraction : float
        Bisection target: fraction of the neighbouring guide's depth (0.8).
    bisection_steps : int
        Bisection iterations when locating a split's edges (20).
    max_shortening : float
        Largest shortening per round at the bottom layer (0.1 = 10 %).
    max_rounds : int
        Bend-check and shortening rounds before giving up with a warning (10).
    seed : int
        Seed of every random choice; the same seed gives the same output.
    direction_tests : int
        Random top vertices used by the normal-direction test.
    snap_top_fibres : bool
        Move the interpolated top-surface vertices onto the muscle surface
        along their slice normal (not in the thesis; False reproduces it).
    area_far_tolerance : float
        How far (mm; scaled for meshes in metres) an attachment area's
        outline may lie outside the muscle before the run warns
        ``area-far`` (the median distance of its points outside the muscle).
        Real insertion outlines sit a few mm off where the tendon runs (the
        bundled iliacus: up to 2.4 mm); an outline on the far face of a bone
        lies its thickness away.
    split_gaps : tuple of int or None
        Guide gaps that may hold a split between heads (gap g lies between
        guide g and guide g+1). None looks in every gap, as the thesis does;
        marking the gaps by hand is the thesis's remedy when the detection
        is unstable, e.g. for a long and a short head.
    tendon_runs : bool
        Keep each fibre inside the muscle until the muscle ends: a run to
        the bone that would cross a concave face is routed inside, and an
        attachment point beyond the muscle is reached by a straight tendon
        run (:mod:`musclegui.core.method.tendon`; not in the thesis). False keeps
        the thesis's straight, smoothed runs.
    tendon_gap : float
        An attachment point farther than this (mm; scaled for metres) off
        the muscle gets a straight tendon run, from where its run leaves the
        muscle for good.
        The bundled samples' rings lie 2 mm outside the contact, so their
        points lie up to 2.8 mm off the muscle: 3 mm leaves them as the
        thesis makes them.
    line_band_width : float
        Width (mm) of the band on the bone that a line attachment covers
        (:mod:`musclegui.core.method.lines`), unless ``case.json`` gives the area
        its own. 3 mm: a linea aspera or gluteal tuberosity is 2-5 mm wide.
    area_shares : str
        How a side with several areas shares its fibres out:
        ``"auto"`` (default) gives each area fibres in proportion to its
        surface, or to the share ``case.json`` asks for, unless the run
        found splits between heads and no share was asked (then the heads
        decide, as in the thesis); ``"area"`` always shares; ``"free"`` is
        the thesis's pooled matching, shares ignored.
    fibre_method : str
        ``"thesis"`` (default): the fibres follow the guides (stages 2-7).
        ``"harmonic"``: the fibres are the streamlines of a potential flow
        from the START areas to the END areas through the muscle's volume
        (:mod:`musclegui.core.method.harmonic.field`; not in the thesis). It needs no
        guides and takes areas on the muscle's own surface or inside it
        (aponeuroses), so it can make a pennate muscle's fascicles.
    harmonic_boundary : str
        The harmonic field's condition at the areas: ``"flux"`` (default),
        an even inflow over the START areas and outflow over the END areas,
        which lets fascicles meet an aponeurosis at a slant; or
        ``"potential"``, START held at 1 and END at 0, whose fascicles meet
        every area at right angles.
    harmonic_step : float
        Voxel size of the harmonic field (mm; scaled for metres). 0 (default)
        chooses one that puts about 60,000 voxels inside the muscle.
    harmonic_fibres : int
        Fibres the harmonic method traces. 0 (default) takes as many as the
        thesis's method would for the guides given (IS/SS/VS), or 300
        without guides.
    """

    interpolation_subdivision: int = 10
    surface_subdivision: int = 5
    volume_subdivision: int = 5
    method: str = "catmull-rom"
    offset_fibers: bool = True
    flip_normals: bool = True
    force_flip_normals: bool = False
    pennation_threshold: float = 4 * math.pi / 9
    min_depth: float = 1.0
    split_depth_fraction: float = 0.8
    bisection_steps: int = 20
    max_shortening: float = 0.1
    max_rounds: int = 10
    seed: int = 0
    direction_tests: int = 15
    snap_top_fibres: bool = True
    area_far_tolerance: float = 5.0
    split_gaps: tuple[int, ...] | None = None
    tendon_runs: bool = True
    tendon_gap: float = 3.0
    line_band_width: float = 3.0
    area_shares: str = "auto"
    fibre_method: str = "thesis"
    harmonic_boundary: str = "flux"
    harmonic_step: float = 0.0
    harmonic_fibres: int = 0

    def __post_init__(self):
        # Normalise through object.__setattr__ (the dataclass is frozen) so that
        # numpy scalars, lists from JSON and integral floats compare and hash as
        # plain Python values.
        for name, (low, high) in _WHOLE.items():
            object.__setattr__(self, name, _whole(name, getattr(self, name), low, high))
        for name in _FLAGS:
            object.__setattr__(self, name, _flag(name, getattr(self, name)))
        for name in _REALS:
            object.__setattr__(self, name, _real(name, getattr(self, name)))
        if not isinstance(self.method, str) or self.method not in METHODS:
            raise ParameterError("method", f"must be one of {', '.join(METHODS)}; got {self.method!r}")
        if not (0 < self.pennation_threshold <= math.pi):
            raise ParameterError("pennation_threshold", f"must be in (0, pi] radians, got {self.pennation_threshold!r}")
        if not self.min_depth > 0:
            raise ParameterError("min_depth", f"must be positive, got {self.min_depth!r}")
        if not (0 < self.split_depth_fraction <= 1):
            raise ParameterError("split_depth_fraction", f"must be in (0, 1], got {self.split_depth_fraction!r}")
        if not (0 <= self.max_shortening < 1):
            raise ParameterError("max_shortening", f"must be in [0, 1), got {self.max_shortening!r}")
        if not (self.area_far_tolerance > 0 and math.isfinite(self.area_far_tolerance)):
            raise ParameterError("area_far_tolerance", f"must be positive, got {self.area_far_tolerance!r}")
        if self.split_gaps is not None:
            object.__setattr__(self, "split_gaps", _gaps(self.split_gaps))
        if not self.tendon_gap >= 0:
            raise ParameterError("tendon_gap", f"must be at least 0, got {self.tendon_gap!r}")
        if not self.line_band_width > 0:
            raise ParameterError("line_band_width", f"must be positive, got {self.line_band_width!r}")
        if not isinstance(self.area_shares, str) or self.area_shares not in SHARE_MODES:
            raise ParameterError("area_shares", f"must be one of {', '.join(SHARE_MODES)}; got {self.area_shares!r}")
        if not isinstance(self.fibre_method, str) or self.fibre_method not in FIBRE_METHODS:
            raise ParameterError("fibre_method", f"must be one of {', '.join(FIBRE_METHODS)}; "
                                 f"got {self.fibre_method!r}")
        if not isinstance(self.harmonic_boundary, str) or self.harmonic_boundary not in HARMONIC_BOUNDARIES:
            raise ParameterError("harmonic_boundary", f"must be one of {', '.join(HARMONIC_BOUNDARIES)}; "
                                 f"got {self.harmonic_boundary!r}")
        if not self.harmonic_step >= 0:
            raise ParameterError("harmonic_step", f"must be at least 0 (0 chooses it), got {self.harmonic_step!r}")

    def replace(self, **changes) -> "Parameters":
        """Return a copy with some fields changed (validated again)."""
        return replace(self, **changes)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "Parameters":
        """Build from a dict, ignoring unknown keys (forward compatibility)."""
        if not isinstance(data, dict):
            raise ParameterError("parameters", f"must be a mapping of names to values, got {type(data).__name__}")
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in known})


def checked_cancel(cancel):
    """Wrap a ``cancel()`` callback of :func:`~musclegui.core.decompose` so that its answer is checked.

    Parameters
    ----------
    cancel : callable or None
        Returns True to stop the run. None, False and 0 go on.

    Returns
    -------
    callable or None
        None when ``cancel`` is None; else a callable returning a plain bool.

    Raises
    ------
    ParameterError
        When ``cancel`` is not callable, or (at call time) returns something
        that is not a yes or no, e.g. an array, whose truth value Python
        would call ambiguous.
    """
    if cancel is None:
        return None
    if not callable(cancel):
        raise ParameterError("cancel", f"must be a function returning True or False, got {type(cancel).__name__}")

    def checked() -> bool:
        answer = cancel()
        if answer is None or isinstance(answer, (bool, np.bool_)) or (
                isinstance(answer, numbers.Integral) and answer in (0, 1)):
            return bool(answer)
        raise ParameterError("cancel", f"must return True or False, got {type(answer).__name__} {answer!r:.60}")

    return checked
