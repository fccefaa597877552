"""A map's cells in classes, the worst over seeds, and the Markdown summary of ``tdpc-net map``.

A cell's class is its verdict (docs/metrics.md): stable and passive, stable but not
passive, unstable.  With ``--seeds N`` each point of the two axes is N cells; the
point's class is its worst seed's, and the fraction of its seeds that are stable
and passive is kept beside it.
"""

from __future__ import annotations

from typing import Any, Iterable

#: a cell's class, best first; its index is :func:`verdict_class`
CLASSES = ("stable and passive", "stable, not passive", "unstable")
GOOD, NOT_PASSIVE, UNSTABLE = 0, 1, 2


def verdict_class(row: dict[str, Any]) -> int:
    """:data:`GOOD` (stable and passive), :data:`NOT_PASSIVE` (stable, not passive) or :data:`UNSTABLE`."""
    if not row["stable"]:
        return UNSTABLE
    return GOOD if row["passive"] else NOT_PASSIVE


def points(rows: Iterable[dict[str, Any]], x_key: str, y_key: str) -> dict[tuple[Any, ...], list[dict[str, Any]]]:
    """The rows by (controller, profile, x, y): each point of a map with its seeds' rows, in first-seen order."""
    out: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for r in rows:
        out.setdefault((r["controller"], r["profile"], r[x_key], r[y_key]), []).append(r)
    return out


def seeds_verdict(cells: list[dict[str, Any]]) -> tuple[int, float]:
    """A point's class, its worst seed's, and the fraction of its seeds stable and passive."""
    classes = [verdict_class(r) for r in cells]
    return max(classes), classes.count(GOOD) / len(classes)


def worst_over_seeds(rows: Iterable[dict[str, Any]], x_key: str, y_key: str) -> list[dict[str, Any]]:
    """One row per (controller, profile, x, y): its worst seed's row, with ``class``, ``seeds``, ``pass_fraction``.

    In the order the points first appear.
    """
    out = []
    for cells in points(rows, x_key, y_key).values():
        worst, fraction = seeds_verdict(cells)
        first_worst = next(r for r in cells if verdict_class(r) == worst)
        out.append({**first_worst, "class": worst, "seeds": len(cells), "pass_fraction": fraction})
    return out


def summary_markdown(x_key: str, x_count: int, y_key: str, y_count: int, rows: list[dict[str, Any]]) -> str:
    """Per controller and profile: points in each class (the worst seed's), runs passing, cells stopped or run on."""
    points = worst_over_seeds(rows, x_key, y_key)
    lines = [f"# map: {x_key} ({x_count} values) × {y_key} ({y_count} values)", "",
             "| controller | profile | points | seeds | " + " | ".join(CLASSES)
             + " | runs stable and passive | stopped early | judged on the window |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for p in points:
        groups.setdefault((p["controller"], p["profile"]), []).append(p)
    for (c, prof), group in groups.items():
        runs = [r for r in rows if r["controller"] == c and r["profile"] == prof]
        passing = sum(1 for r in runs if verdict_class(r) == GOOD)
        counts = [sum(1 for p in group if p["class"] == k) for k in range(len(CLASSES))]
        stopped = sum(1 for r in runs if r.get("stopped_s") is not None)
        extended = sum(1 for r in runs if r.get("verdict_s", 0.0) > r["duration_s"])
        lines.append(f"| {c} | {prof} | {len(group)} | {group[0]['seeds']} | " + " | ".join(map(str, counts))
                     + f" | {passing}/{len(runs)} ({100 * passing / len(runs):.0f} %) | {stopped} | {extended} |")
    return "\n".join(lines) + "\n"
