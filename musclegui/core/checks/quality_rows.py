"""The quality figures as rows a person reads, each flagged when it falls short (the GUI's Quality tab, the CLI).

Qt-free, so that the command line warns about the same figures, with the
same thresholds, as the window's Quality tab flags.
"""

from __future__ import annotations

import math

#: Below this share of ends inside their own ring (per side) or of fibre points inside the muscle,
#: the figure is flagged: issue 7's acceptance level for the samples.
SHARE_FLAG = 0.99


def _share(value) -> str:
    return "–" if value is None or not math.isfinite(value) else f"{100 * value:.1f} %"


def _length(value, unit: str) -> str:
    return "–" if value is None or not math.isfinite(value) else f"{value:.3g} {unit}"


def quality_rows(quality, unit: str = "mm") -> list[tuple[str, str, bool, str]]:
    """(figure, value, flagged, explanation) of each row the panel shows.

    Parameters
    ----------
    quality : musclegui.core.checks.quality.Quality
    unit : str
        The muscle's length unit ("mm", or "m" for a muscle in metres).

    Returns
    -------
    list of (str, str, bool, str)
        The figure's name, its value as shown, whether it falls short (a share under
        :data:`SHARE_FLAG`, any crossing pair or bend over the threshold), and its tooltip.
    """
    q = quality
    rows = [
        ("Fibre points inside the muscle", f"{_share(q.inside_fraction)} of {q.points_checked}",
         math.isfinite(q.inside_fraction) and q.inside_fraction < SHARE_FLAG,
         "Share of the points looked at (vertices and segment middles, over each fibre's inner 90 %) that lie "
         "inside the muscle or within 0.5 mm of its surface"),
    ]
    for side in ("START", "END"):
        share = q.ends_in_ring.get(side)
        rows.append((f"{side} ends inside their outline", _share(share) if share is not None else "– (no outline)",
                     share is not None and share < SHARE_FLAG,
                     f"Share of the fibres' {side} ends that lie inside the outline of their own area"))
    rows += [
        ("Spacing in the belly (least / median)",
         f"{_length(q.spacing_min, unit)} / {_length(q.spacing_median, unit)}", False,
         "Distance from each fibre's midpoint to the nearest other fibre's"),
        ("Crossing pairs of neighbours", str(q.crossing_pairs), q.crossing_pairs > 0,
         "Fibres next to each other in the volume's grid that pass through each other"),
        ("Pairs running as one", str(q.merging_pairs), q.merging_pairs > 0,
         "Pairs of fibres closer than a tenth of the fibres' spacing over half their length or more: "
         "they duplicate each other"),
        ("Coverage (95 % of the volume within)", _length(q.coverage_p95, unit), False,
         "95th percentile of the distance from points spread through the muscle to the nearest fibre"),
        ("Fibre length (least / median / most)",
         f"{_length(q.length_min, unit)} / {_length(q.length_median, unit)} / {_length(q.length_max, unit)}", False,
         "Lengths of the fibres, their runs to the bones included"),
        ("Largest bend at an attachment", "–" if not math.isfinite(q.bend_max) else f"{q.bend_max:.1f}°", False,
         "Largest angle between a fibre's last segment and its run to the bone"),
        ("Fibres over the bend threshold", str(q.bends_over_threshold), q.bends_over_threshold > 0,
         "Fibres whose bend at either end is over the bend threshold after shortening"),
        ("Largest turn inside a fibre", "–" if not math.isfinite(q.inner_bend_max) else f"{q.inner_bend_max:.1f}°",
         False, "Largest angle between two consecutive segments inside a fibre"),
        ("Turn, 95th percentile", "–" if not math.isfinite(q.turn_p95) else f"{q.turn_p95:.1f}°", False,
         "95th percentile of the turn between successive segments of every fibre resampled to 20 equal segments"),
        ("Fascicle points inside the muscle",
         f"{_share(q.fascicle_inside_fraction)} ({q.tendon_fibres} with a tendon run)",
         math.isfinite(q.fascicle_inside_fraction) and q.fascicle_inside_fraction < SHARE_FLAG,
         "Share of the points on the fascicles (every point but the tendon runs, which leave the muscle where it "
         "ends and run straight to the bone) that lie inside the muscle or within 0.5 mm of its surface"),
    ]
    for label, entry in sorted(q.area_fibres.items()):
        asked = entry.get("asked")
        off = asked is not None and abs(entry["share"] - asked) > 0.03
        rows.append((f"Fibres on {label}",
                     f"{entry['fibres']} ({_share(entry['share'])}"
                     + (f", asked {_share(asked)})" if asked is not None else ")"), off,
                     f"Fibres attached to {label} and their share of the side; the share asked for is the area's "
                     "share of its side's surface, or the one set in case.json (none where the side is matched "
                     "freely, e.g. split into heads)"))
    return rows


def short_figures(quality, unit: str = "mm") -> list[str]:
    """The flagged rows of :func:`quality_rows`, as ``"figure: value"``, for a one-line warning."""
    return [f"{name}: {value}" for name, value, flagged, _ in quality_rows(quality, unit) if flagged]
