"""A map's pictures: per controller and profile, the verdict over the two axes and a metric beside it.

Each picture has two panels over the same grid.  The left one is the verdict of each
cell in three classes — stable and passive (green), stable but not passive (amber),
unstable (red) — with the boundary of the stable-and-passive region drawn along the
cell edges where the class changes.  The right one shades each cell by a metric (a
:data:`LAYERS` entry: the tracking error, or the lowest continuous energy relative
to the operator's input), the unstable cells hatched grey over it, the same boundary
drawn.  Over several seeds a cell is the worst of them: unstable if one seed is, not
passive if one is not, the metric's worst value; the fraction of seeds that passed
is written in a cell where some but not all did (on a grid small enough to read it).

matplotlib is an optional extra (``pip install 'tdpc-net[plot]'``): it is imported
when a picture is drawn, and :class:`MissingExtra` says how to install it where it
is not.  The figures are drawn without pyplot (a ``Figure`` on an Agg canvas): no
global state, no display.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from ..scenario import describe
from .axes import BACKWARD, FORWARD, ROUND_TRIP, Axis
from .summary import CLASSES, GOOD, UNSTABLE, points, seeds_verdict

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

#: the extra that installs matplotlib
EXTRA = "plot"
#: the colours of the verdict's classes (summary.CLASSES, in the order of their codes; those of compare's SVG)
COLOURS = ("#4caf50", "#ffb300", "#e53935")
#: an unstable cell over the metric: grey, hatched
UNSTABLE_SHADE, HATCH_COLOUR = "#d9d9d9", "#555555"
#: the figure's size [in] and the PNG's resolution [dots per inch]
SIZE_IN, DPI = (7.4, 3.6), 200
#: the largest grid side on which the pass fraction over seeds is written in its cells, and the boundary
#: is its full width [pt] (on a finer grid, in proportion, down to 0.6 pt)
LABELLED_SIDE_MAX, BOUNDARY_PT = 12, 1.6
#: the delay axes' labels (they are no scenario key)
DELAY_LABELS = {ROUND_TRIP: "round trip [s]", FORWARD: "forward delay T_f [s]", BACKWARD: "backward delay T_b [s]"}
#: a scenario key's name ends in its unit; the label shows the unit in brackets instead
UNIT_SUFFIX = re.compile(r"_(s|hz|mps|kg|m|N|J|Nspm|per_s)$")


class MissingExtra(ImportError):
    """matplotlib, which the pictures need, is not installed."""


@dataclass(frozen=True)
class Layer:
    """The metric a picture's right panel shades its cells by.

    Parameters
    ----------
    name : what ``--layer`` calls it.
    title : the panel's title.
    key : the row's metric (docs/metrics.md).
    label : the colour bar's label, its unit in brackets (matplotlib's mathtext).
    colormap : a matplotlib colormap's name.
    per : a second row key the metric is divided by (None: the metric itself).
    higher_is_worse : over seeds, the worst value is the highest (else the lowest).
    linear_within : the colours are linear within ±this and logarithmic beyond (None: linear throughout).
    """

    name: str
    title: str
    key: str
    label: str
    colormap: str
    per: str | None = None
    higher_is_worse: bool = True
    linear_within: float | None = None

    def value(self, row: dict[str, Any]) -> float:
        """The cell's figure (NaN where the row has none, or divides by 0)."""
        v = _float(row.get(self.key))
        if self.per is None:
            return v
        d = _float(row.get(self.per))
        return v / d if d != 0 and math.isfinite(d) else math.nan

    def worst(self, values: Sequence[float]) -> float:
        """The worst of one cell's seeds; NaN if one of them has no figure."""
        if not values or any(math.isnan(v) for v in values):
            return math.nan
        return max(values) if self.higher_is_worse else min(values)


#: the right panel's metrics, by name
LAYERS: dict[str, Layer] = {layer.name: layer for layer in (
    Layer("tracking", "tracking error", "rms_track_mps", r"rms($v_s - v_m$) [m/s]", "viridis"),
    # linear within the passivity bound's 1 % of the input (metrics.passive_fraction's default)
    Layer("energy", "lowest energy", "min_E_cont_J", r"min $E_\mathrm{cont}$ / $E_\mathrm{in,m}$ [–]", "magma",
          per="E_in_m_J", higher_is_worse=False, linear_within=0.01),
)}


def layer_named(name: str) -> Layer:
    """The :data:`LAYERS` entry called ``name``; an unknown one is named with the known ones."""
    try:
        return LAYERS[name]
    except KeyError:
        raise ValueError(f"map picture: no layer {name!r}; the layers are {', '.join(LAYERS)}") from None


@dataclass(frozen=True, eq=False)
class Grid:
    """One controller and profile's cells over the axes' sorted values; arrays are (y, x), NaN where missing.

    ``classes`` holds the worst class over the seeds (:data:`GOOD`, :data:`NOT_PASSIVE`,
    :data:`UNSTABLE`), ``pass_fraction`` the fraction of seeds stable and passive,
    ``values`` the layer's worst figure.
    """

    controller: str
    profile: str
    x_values: tuple[float, ...]
    y_values: tuple[float, ...]
    classes: np.ndarray
    pass_fraction: np.ndarray
    values: np.ndarray
    seeds: int


def grids(rows: Sequence[dict[str, Any]], *, x: Axis, y: Axis, layer: Layer) -> list[Grid]:
    """The rows as one :class:`Grid` per (controller, profile), in the order they first appear."""
    xs, ys = sorted(set(x.values)), sorted(set(y.values))
    xi, yi = {v: i for i, v in enumerate(xs)}, {v: j for j, v in enumerate(ys)}
    cells: dict[tuple[str, str], dict[tuple[int, int], list[dict[str, Any]]]] = {}
    for (controller, profile, xv, yv), seeds in points(rows, x.key, y.key).items():
        try:
            at = (yi[float(yv)], xi[float(xv)])
        except KeyError:
            raise ValueError(f"map picture: a row at {x.key} = {xv}, {y.key} = {yv} is not on the axes") from None
        cells.setdefault((controller, profile), {})[at] = seeds
    out = []
    for (controller, profile), by_cell in cells.items():
        classes, fraction, values = (np.full((len(ys), len(xs)), np.nan) for _ in range(3))
        for at, seeds in by_cell.items():
            classes[at], fraction[at] = seeds_verdict(seeds)
            values[at] = layer.worst([layer.value(r) for r in seeds])
        seeds_n = max(len(s) for s in by_cell.values())
        out.append(Grid(controller, profile, tuple(xs), tuple(ys), classes, fraction, values, seeds_n))
    return out


def _float(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def is_log(axis: Axis) -> bool:
    """Drawn on a log scale: a ``:log`` range, or a list of positive values evenly spaced in the logarithm."""
    v = sorted(set(axis.values))
    if axis.log:
        return True
    if len(v) < 3 or v[0] <= 0:
        return False
    steps = np.diff(np.log(v))
    return bool(np.allclose(steps, steps[0], rtol=1e-6)) and not bool(np.allclose(np.diff(v), v[1] - v[0], rtol=1e-6))


def edges(values: Sequence[float], *, log: bool) -> np.ndarray:
    """The cells' edges around sorted ``values``: midpoints between neighbours (geometric on a log axis,
    arithmetic otherwise), the outer ones half a step beyond the ends."""
    v = np.asarray(values, dtype=float)
    if log:
        return np.exp(edges(np.log(v), log=False))
    if len(v) == 1:
        half = 0.5 * abs(v[0]) or 0.5
        return np.array([v[0] - half, v[0] + half])
    mid = (v[1:] + v[:-1]) / 2
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


def boundary(good: np.ndarray, x_edges: np.ndarray, y_edges: np.ndarray) -> list[tuple[tuple[float, float], ...]]:
    """The cell edges between a stable-and-passive cell and another (a missing cell is neither).

    ``good`` is (y, x): 1 where the cell is stable and passive, 0 where it is not, NaN where missing.
    Each segment is ((x0, y0), (x1, y1)), the edges of neighbouring cells along one line joined
    into one: the vertical ones first, left to right and bottom to top, then the horizontal ones.
    """
    vertical = _runs(good[:, :-1], good[:, 1:])                   # (edge between columns i, i + 1; rows a … b)
    horizontal = _runs(good[:-1, :].T, good[1:, :].T)             # (edge between rows j, j + 1; columns a … b)
    return ([((x_edges[i + 1], y_edges[a]), (x_edges[i + 1], y_edges[b + 1])) for i, a, b in vertical]
            + [((x_edges[a], y_edges[j + 1]), (x_edges[b + 1], y_edges[j + 1])) for j, a, b in horizontal])


def _runs(a: np.ndarray, b: np.ndarray) -> list[tuple[int, int, int]]:
    """Where ``a`` and ``b`` (both known) differ, as runs (line, first, last) of consecutive cells.

    The arrays are (cell along the line, line).
    """
    differs = ~(np.isnan(a) | np.isnan(b)) & (a != b)
    runs = []
    for line in range(differs.shape[1]):
        first: int | None = None
        for k, d in enumerate([*differs[:, line], False]):
            if d and first is None:
                first = k
            elif not d and first is not None:
                runs.append((line, first, k - 1))
                first = None
    return runs


def axis_label(key: str) -> str:
    """An axis's label with its unit: ``round_trip_s`` → "round trip [s]", ``environment.K`` → "K [N/m]".

    The unit is the scenario key's (:func:`tdpc_net.scenario.describe`); a name that two
    sections share keeps its section ("slave mass [kg]"); a key the scenario does not
    know is its own label.
    """
    if key in DELAY_LABELS:
        return DELAY_LABELS[key]
    units = {k: unit for k, _, unit, _ in describe()}
    if key not in units:
        return key
    section, _, name = key.rpartition(".")
    shared = sum(1 for k in units if k.rpartition(".")[2] == name) > 1
    text = f"{section} {name}" if shared else name
    unit = units[key]
    if unit in ("", "-"):
        return text
    return f"{UNIT_SUFFIX.sub('', text)} [{unit}]"


def title_of(grid: Grid, rows: Sequence[dict[str, Any]], extra: str = "") -> str:
    """The controller, the profile, and ΔT and the duration where every cell has the same."""
    delays = "constant delays" if grid.profile == "constant" else f"profile {grid.profile}"   # the table's name
    parts = [f"{grid.controller}, {delays}"]
    for key, text in (("dt_s", "ΔT = {:g} ms"), ("duration_s", "{:g} s")):
        seen = {r.get(key) for r in rows if r["controller"] == grid.controller and r["profile"] == grid.profile
                and r.get("stopped_s") is None}                # a cell stopped early ran less than its duration
        if len(seen) == 1 and isinstance(v := seen.pop(), (int, float)):
            parts.append(text.format(v * 1e3 if key == "dt_s" else v))
    if grid.seeds > 1:
        parts.append(f"worst of {grid.seeds} seeds")
    return ", ".join(parts) + (f" — {extra}" if extra else "")


def _matplotlib() -> type[Figure]:
    """``matplotlib.figure.Figure``, or :class:`MissingExtra` naming the extra."""
    try:
        import matplotlib  # noqa: F401  the package first: a submodule already loaded would hide its absence
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise MissingExtra(f"map pictures need matplotlib: pip install 'tdpc-net[{EXTRA}]'") from exc
    return Figure


def figure(grid: Grid, *, x: Axis, y: Axis, layer: Layer, title: str) -> Figure:
    """The picture of one grid: the verdict on the left, ``layer`` on the right (an Agg canvas attached)."""
    figure_class = _matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import BoundaryNorm, ListedColormap, SymLogNorm
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    fig = figure_class(figsize=SIZE_IN, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    verdict, metric = fig.subplots(1, 2, sharey=True)
    xlog, ylog = is_log(x), is_log(y)
    xe, ye = edges(grid.x_values, log=xlog), edges(grid.y_values, log=ylog)
    verdict.pcolormesh(xe, ye, np.ma.masked_invalid(grid.classes), cmap=ListedColormap(COLOURS),
                       norm=BoundaryNorm([-0.5, 0.5, 1.5, 2.5], len(COLOURS)))
    counted = _pass_fractions(verdict, grid)
    values = np.ma.masked_invalid(np.where(grid.classes == UNSTABLE, np.nan, grid.values))
    norm = None if layer.linear_within is None else SymLogNorm(layer.linear_within)
    shaded = metric.pcolormesh(xe, ye, values, cmap=layer.colormap, norm=norm)
    _hatch_unstable(metric, grid, xe, ye)
    colorbar = fig.colorbar(shaded, ax=metric, fraction=0.08, pad=0.03)
    colorbar.set_label(layer.label, fontsize=8)
    colorbar.ax.tick_params(labelsize=7)
    if layer.linear_within is not None:
        from matplotlib.ticker import FuncFormatter
        colorbar.ax.yaxis.set_major_formatter(FuncFormatter(_plain))
    good = np.where(np.isnan(grid.classes), np.nan, (grid.classes == GOOD).astype(float))
    line = boundary(good, xe, ye)
    width = float(np.clip(BOUNDARY_PT * LABELLED_SIDE_MAX / max(good.shape), 0.6, BOUNDARY_PT))  # finer grid: thinner
    verdict_title = f"verdict (k/{grid.seeds}: seeds that passed)" if counted else "verdict"
    for ax, name in ((verdict, verdict_title), (metric, layer.title)):
        _boundary(ax, line, width)
        _scale(ax, "x", xlog)
        _scale(ax, "y", ylog)
        ax.set_xlim(xe[0], xe[-1])
        ax.set_ylim(ye[0], ye[-1])
        ax.set_xlabel(axis_label(x.key), fontsize=9)
        ax.tick_params(labelsize=8)
        ax.set_title(name, fontsize=9)
    verdict.set_ylabel(axis_label(y.key), fontsize=9)
    handles: list[Any] = [Patch(facecolor=c, label=t) for c, t in zip(COLOURS, CLASSES)]
    handles.append(Patch(facecolor=UNSTABLE_SHADE, edgecolor=HATCH_COLOUR, hatch="///", linewidth=0,
                         label="unstable (right panel)"))
    handles.append(Line2D([], [], color="black", linewidth=width, label="boundary of stable and passive"))
    fig.legend(handles=handles, loc="outside lower center", ncols=5, fontsize=8, frameon=False,
               handlelength=1.4, columnspacing=1.2)
    fig.suptitle(title, fontsize=10)
    return fig


def _scale(ax: Axes, which: str, log: bool) -> None:
    """A log axis with its ticks written as plain numbers (1, 10, 100), as a paper's figure has them."""
    if not log:
        return
    from matplotlib.ticker import FuncFormatter, NullFormatter
    axis = ax.xaxis if which == "x" else ax.yaxis
    (ax.set_xscale if which == "x" else ax.set_yscale)("log")
    axis.set_major_formatter(FuncFormatter(_plain))
    axis.set_minor_formatter(NullFormatter())


def _plain(v: float, _: Any = None) -> str:
    """A tick's number as written: 1, 10, 0.01, with a minus sign where it is negative."""
    return f"{v:g}".replace("-", "−")


def _boundary(ax: Axes, segments: list[tuple[tuple[float, float], ...]], width: float) -> None:
    from matplotlib.collections import LineCollection
    ax.add_collection(LineCollection(segments, colors="black", linewidths=width, capstyle="projecting",
                                     gid="boundary"), autolim=False)


def _hatch_unstable(ax: Axes, grid: Grid, xe: np.ndarray, ye: np.ndarray) -> None:
    from matplotlib import rc_context
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Rectangle
    cells = [Rectangle((xe[i], ye[j]), xe[i + 1] - xe[i], ye[j + 1] - ye[j])
             for j, i in zip(*np.nonzero(grid.classes == UNSTABLE))]
    with rc_context({"hatch.linewidth": 0.6}):          # matplotlib ≥ 3.10 reads it as it makes the collection
        ax.add_collection(PatchCollection(cells, facecolor=UNSTABLE_SHADE, edgecolor=HATCH_COLOUR, linewidth=0,
                                          hatch="///", gid="unstable"), autolim=False)


def _pass_fractions(ax: Axes, grid: Grid) -> bool:
    """Over several seeds, "k/n" in a cell some but not all of whose seeds passed (a small grid only);
    whether one was written."""
    ny, nx = grid.classes.shape
    if grid.seeds < 2 or max(nx, ny) > LABELLED_SIDE_MAX:
        return False
    written = False
    for j in range(ny):
        for i in range(nx):
            f = grid.pass_fraction[j, i]
            if 0 < f < 1:
                ax.text(grid.x_values[i], grid.y_values[j], f"{round(f * grid.seeds)}/{grid.seeds}",
                        ha="center", va="center", fontsize=7)
                written = True
    return written


def draw_maps(rows: Sequence[dict[str, Any]], *, x: Axis, y: Axis, out: Path, layer: str = "tracking",
              title_extra: str = "") -> list[Path]:
    """Draw every (controller, profile) of a map's rows as ``<out>/maps/<controller>-<profile>.png`` and ``.svg``.

    Parameters
    ----------
    rows : the map's table (:mod:`tdpc_net.maps.table`): ``controller``, ``profile``,
        ``seed``, the axes' keys, ``stable``, ``passive`` and the layer's metrics.
    x, y : the map's axes, drawn along x and y.
    out : the map's folder; the pictures go into its ``maps/``.
    layer : the right panel's metric, a :data:`LAYERS` name.
    title_extra : appended to each picture's title.

    Returns
    -------
    The files written, PNG then SVG per picture.

    Raises
    ------
    ValueError : an unknown layer, or a row off the axes.
    MissingExtra : matplotlib is not installed.
    """
    chosen = layer_named(layer)
    _matplotlib()
    folder = out / "maps"
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for grid in grids(rows, x=x, y=y, layer=chosen):
        fig = figure(grid, x=x, y=y, layer=chosen, title=title_of(grid, rows, title_extra))
        stem = folder / f"{grid.controller}-{grid.profile}"
        written += save(fig, stem)
    return written


def save(fig: Figure, stem: Path) -> list[Path]:
    """``stem``.png and ``stem``.svg; the same figure gives the same bytes (no date, fixed SVG ids)."""
    from matplotlib import rc_context

    paths = [stem.with_suffix(".png"), stem.with_suffix(".svg")]
    with rc_context({"svg.hashsalt": "tdpc-net"}):
        fig.savefig(paths[0], dpi=DPI, metadata={"Software": "tdpc-net"})
        fig.savefig(paths[1], metadata={"Creator": "tdpc-net", "Date": None})
    return paths
