"""Compare a decomposition with DTI tracts of the same muscle (issue 23): angles and fascicle lengths.

Usage::

    python benchmarks/architecture.py CASE_DIR TRACTS.vtk [--fibres thesis|harmonic] [--boundary flux|potential]
                                      [--json OUT.json] [--plot OUT.png]
    python benchmarks/architecture.py --synthetic [--noise DEG] [--plot OUT.png]

With real data: the tracts (polylines, e.g. exported from DSI Studio or SlicerDMRI as a ``.vtk``)
must be in the case's frame (LPS, mm). The script decomposes the case, compares the fibres'
direction with each tract's at every tract point inside the muscle (0-90 degrees: a tract has no
direction of travel) and prints the median and 95th percentile angle, the shares within 10, 20 and
30 degrees, and the tract lengths inside the muscle beside the fascicle lengths.

``--synthetic`` runs it on the unipennate sample against its built fascicles as "tracts"
(``musclegui.samples.aponeuroses.synthetic_tracts``, with ``--noise`` degrees of scatter), for both
of the harmonic method's boundary conditions.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from musclegui.core import Parameters, decompose, load_case  # noqa: E402
from musclegui.core.analysis.dti import WITHIN_DEG, compare_tracts, read_tracts  # noqa: E402


def _row(label: str, cmp) -> str:
    within = "  ".join(f"{cmp.within(d) * 100:5.1f}" for d in WITHIN_DEG)
    return (f"{label:28s} {cmp.points:7d} {cmp.median:7.2f} {cmp.p95:7.2f}  {within}   "
            f"{np.median(cmp.tract_lengths):6.1f} {np.median(cmp.fascicle_lengths):6.1f}")


HEADER = (f"{'run':28s} {'points':>7s} {'median':>7s} {'p95':>7s}  "
          + "  ".join(f"<={d:g}°" for d in WITHIN_DEG) + "   tract  fascicle (median mm)")


def _plot(path: Path, runs: list[tuple[str, object]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    for label, cmp in runs:
        a.hist(cmp.angles, bins=np.arange(0, 91, 2.5), histtype="step", linewidth=1.5, label=label, density=True)
    a.set_xlabel("angle between fibre and tract (°)")
    a.set_ylabel("share of tract points")
    a.legend(fontsize=8)
    cmp = runs[0][1]
    top = max(np.max(cmp.tract_lengths), *(np.max(c.fascicle_lengths) for _, c in runs)) * 1.05
    bins = np.linspace(0, top, 40)
    b.hist(cmp.tract_lengths, bins=bins, histtype="stepfilled", alpha=0.35, color="grey", label="tracts",
           density=True)
    for label, c in runs:
        b.hist(c.fascicle_lengths, bins=bins, histtype="step", linewidth=1.5, label=label, density=True)
    b.set_xlabel("length inside the muscle (mm)")
    b.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("case", nargs="?", type=Path)
    p.add_argument("tracts", nargs="?", type=Path)
    p.add_argument("--fibres", default="harmonic", choices=("thesis", "harmonic"))
    p.add_argument("--boundary", default="flux", choices=("flux", "potential"))
    p.add_argument("--synthetic", action="store_true")
    p.add_argument("--noise", type=float, default=3.0)
    p.add_argument("--json", type=Path)
    p.add_argument("--plot", type=Path)
    args = p.parse_args(argv)
    runs = []
    if args.synthetic:
        from musclegui.samples.aponeuroses import synthetic_tracts

        case = load_case(ROOT / "resources" / "samples" / "unipennate")
        tracts = synthetic_tracts(noise_deg=args.noise)
        for boundary in ("flux", "potential"):
            result = decompose(case, Parameters(fibre_method="harmonic", harmonic_boundary=boundary))
            runs.append((f"harmonic, {boundary}", compare_tracts(result, tracts, case.muscle)))
    else:
        if args.case is None or args.tracts is None:
            p.error("CASE_DIR and TRACTS.vtk are needed (or --synthetic)")
        case = load_case(args.case)
        tracts = read_tracts(args.tracts)
        result = decompose(case, Parameters(fibre_method=args.fibres, harmonic_boundary=args.boundary))
        runs.append((f"{args.fibres}" + (f", {args.boundary}" if args.fibres == "harmonic" else ""),
                     compare_tracts(result, tracts, case.muscle)))
    print(HEADER)
    for label, cmp in runs:
        print(_row(label, cmp))
    if args.json:
        args.json.write_text(json.dumps({label: cmp.summary() for label, cmp in runs}, indent=2) + "\n")
    if args.plot:
        _plot(args.plot, runs)
    return 0


if __name__ == "__main__":
    sys.exit(main())
