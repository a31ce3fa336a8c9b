"""A batch's summary: one CSV row per case and parameter set, and a plot of the sweep."""

from __future__ import annotations

import csv
import json
import math
from io import StringIO
from pathlib import Path

BASE_COLUMNS = ("case", "output", "parameters", "status", "error", "fibres", "seconds")
QUALITY_PREFIX = "quality."


def table(rows: list[dict]) -> tuple[list[str], list[dict]]:
    """Columns and flat records: the base columns, one per swept parameter, one per quality figure.

    ``parameters`` holds the run's parameters that differ from the
    defaults, as compact JSON; the swept ones also get a column each, so a
    spreadsheet can plot against them.
    """
    from ..core.parameters import Parameters

    defaults = Parameters().to_dict()
    swept = list(dict.fromkeys(k for r in rows for k in r["swept"]))
    quality = list(dict.fromkeys(k for r in rows for k in r["quality"]))
    columns = [*BASE_COLUMNS, *swept, *(QUALITY_PREFIX + k for k in quality)]
    records = []
    for r in rows:
        changed = {k: v for k, v in r["parameters"].items() if _jsonish(v) != _jsonish(defaults.get(k))}
        rec = {"case": r["case"], "output": r["output"] if r["status"] != "failed" else "",
               "parameters": json.dumps(changed, sort_keys=True, separators=(",", ":")),
               "status": r["status"], "error": r["error"], "fibres": r["fibres"],
               "seconds": None if r["seconds"] is None else round(float(r["seconds"]), 3)}
        rec.update({k: r["swept"].get(k) for k in swept})
        rec.update({QUALITY_PREFIX + k: r["quality"].get(k) for k in quality})
        records.append(rec)
    return columns, records


def _jsonish(v):
    return list(v) if isinstance(v, tuple) else v


def write_summary(rows: list[dict], path: str | Path) -> list[Path]:
    """Write the CSV at ``path`` (atomically) and its plot beside it (``path`` with ``.png``).

    Returns
    -------
    list of Path
        The files written; the plot is left out when matplotlib is missing.
    """
    from ..core.io.atomic import atomic_write

    path = Path(path)
    columns, records = table(rows)
    text = StringIO()
    writer = csv.DictWriter(text, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for rec in records:
        writer.writerow({k: "" if v is None else v for k, v in rec.items()})
    with atomic_write(path) as tmp:
        tmp.write_text(text.getvalue())
    written = [path]
    try:
        import matplotlib  # noqa: F401 - optional: the plot is a bonus, the CSV is the record
    except ImportError:
        return written
    png = path.with_suffix(".png")
    plot_summary(rows, png)
    written.append(png)
    return written


def _number(v) -> float | None:
    if isinstance(v, bool) or v is None:
        return None
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def plot_summary(rows: list[dict], path: str | Path, max_panels: int = 9) -> Path:
    """Fibre count, time and each numeric quality figure against the (first) swept parameter.

    One line per case and combination of the other swept parameters; without
    a sweep the x axis lists the cases. Failed rows are left out.
    """
    # Figure, not pyplot: no global figure registry or backend switch, nothing to close;
    # savefig renders a PNG with Agg whatever the session's backend.
    from matplotlib.figure import Figure

    from ..core.io.atomic import atomic_write

    ok = [r for r in rows if r["status"] != "failed"]
    swept = list(dict.fromkeys(k for r in rows for k in r["swept"]))
    metrics = [("fibres", "fibres"), ("seconds", "seconds")]
    names = list(dict.fromkeys(k for r in ok for k in r["quality"]
                               if _number(r["quality"][k]) is not None))
    metrics += [(QUALITY_PREFIX + k, k) for k in names]
    metrics = metrics[:max_panels]

    def value(r, key):
        if key.startswith(QUALITY_PREFIX):
            return _number(r["quality"].get(key[len(QUALITY_PREFIX):]))
        return _number(r[key])

    cols = min(3, len(metrics))
    rows_n = math.ceil(len(metrics) / cols)
    fig = Figure(figsize=(4.2 * cols, 3.2 * rows_n), layout="constrained")
    axes = fig.subplots(rows_n, cols, squeeze=False).ravel()
    x_key = swept[0] if swept else None
    cases = list(dict.fromkeys(r["case"] for r in rows))
    for ax, (key, title) in zip(axes, metrics):
        groups: dict[str, list] = {}
        for r in ok:
            rest = ", ".join(f"{k}={r['swept'][k]}" for k in swept[1:] if k in r["swept"])
            label = Path(r["case"]).name + (f" ({rest})" if rest else "")
            x = _number(r["swept"].get(x_key)) if x_key else cases.index(r["case"])
            y = value(r, key)
            if x is not None and y is not None:
                groups.setdefault(label, []).append((x, y))
        for label, pts in groups.items():
            pts.sort()
            ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=label)
        ax.set_title(title, fontsize=9)
        if x_key:
            ax.set_xlabel(x_key)
        else:
            ax.set_xticks(range(len(cases)), [Path(c).name for c in cases], rotation=45, ha="right",
                          fontsize=7)
        ax.tick_params(labelsize=7)
    for ax in axes[len(metrics):]:
        ax.set_visible(False)
    if x_key and len(metrics):
        handles, labels = axes[0].get_legend_handles_labels()
        if labels and len(labels) <= 12:
            axes[0].legend(fontsize=6)
    path = Path(path)
    with atomic_write(path) as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    return path
