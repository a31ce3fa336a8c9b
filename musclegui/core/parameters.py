"""The decomposition parameters, with the thesis's defaults."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

#: Interpolation methods accepted everywhere a spline is fitted.
METHODS = ("catmull-rom", "natural", "parabolic-runout", "cubic-runout", "constrained")


@dataclass(frozen=True)
class Parameters:
    """Every parameter of the method (method.md), with the thesis's defaults.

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

    def __post_init__(self):
        for name in ("interpolation_subdivision", "surface_subdivision", "volume_subdivision"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name} must be a whole number of at least 1, got {value!r}")
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}; got {self.method!r}")
        if not (0 < self.pennation_threshold <= math.pi):
            raise ValueError(f"pennation_threshold must be in (0, pi] radians, got {self.pennation_threshold!r}")
        if not (self.min_depth > 0 and math.isfinite(self.min_depth)):
            raise ValueError(f"min_depth must be positive, got {self.min_depth!r}")
        if not (0 < self.split_depth_fraction <= 1):
            raise ValueError(f"split_depth_fraction must be in (0, 1], got {self.split_depth_fraction!r}")
        if self.bisection_steps < 1:
            raise ValueError("bisection_steps must be at least 1")
        if not (0 <= self.max_shortening < 1):
            raise ValueError(f"max_shortening must be in [0, 1), got {self.max_shortening!r}")
        if self.max_rounds < 0:
            raise ValueError("max_rounds must be at least 0")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise ValueError(f"seed must be a whole number of at least 0, got {self.seed!r}")
        if not (self.area_far_tolerance > 0 and math.isfinite(self.area_far_tolerance)):
            raise ValueError(f"area_far_tolerance must be positive, got {self.area_far_tolerance!r}")
        if self.direction_tests < 1:
            raise ValueError("direction_tests must be at least 1")
        if self.split_gaps is not None:
            gaps = tuple(self.split_gaps)
            if not all(isinstance(g, int) and not isinstance(g, bool) and g >= 0 for g in gaps):
                raise ValueError(f"split_gaps must be whole numbers of at least 0 (guide gaps), got {self.split_gaps!r}")
            # Frozen: normalise through object.__setattr__ so lists from JSON compare and hash as tuples.
            object.__setattr__(self, "split_gaps", tuple(sorted(set(gaps))))

    def replace(self, **changes) -> "Parameters":
        """Return a copy with some fields changed (validated again)."""
        return replace(self, **changes)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "Parameters":
        """Build from a dict, ignoring unknown keys (forward compatibility)."""
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in known})
