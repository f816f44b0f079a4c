"""Atlas figures: where in parameter space the suspension gets stuck, and which motion it has.

One function per figure, each drawing the atlas table (``atlas/atlas.parquet``, one row
per cell, C order with the first axis slowest) over its axes:

* 1 axis: a profile against the axis;
* 2 axes: a map, first axis horizontal;
* 3 axes: small multiples of maps, one panel per slice of the third axis.

Maps of the stuck-prone share carry the stuck-free boundary (the ``[report]
stuck_free_threshold`` contour: the wedge-angle design window), and, where the axes
allow it, the self-locking limit ``tan(theta) = mu`` and the industry wedge angle 37.5 deg.
The dominant-structure map colours each cell by its most frequent family with the
study's :class:`~wedgemc.report.style.FamilyColors`, so a family has one colour in every
figure, and dots the cells where several attractors coexist.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib import colormaps
from matplotlib.collections import LineCollection
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.lines import Line2D
from matplotlib.ticker import PercentFormatter
from matplotlib.patches import Patch

from wedgemc.atlas.aggregate import AtlasAxis
from wedgemc.report import style

__all__ = ["plot_atlas_quantity", "plot_structure_map", "QUANTITIES", "INDUSTRY_THETA_DEG"]

#: The wedge angle of today's freight trucks (README, *State and parameters*), marked on theta axes.
INDUSTRY_THETA_DEG = 37.5
#: Small multiples of a 3-axis atlas: at most this many slices of the third axis.
MAX_PANELS = 12
#: Cells up to which map values are written into the cells.
ANNOTATE_CELLS = 64

#: Style of the stuck-free boundary and of the reference lines.
BOUNDARY_STYLE = {"color": "#1F4E9A", "linewidth": 2.0}
INDUSTRY_STYLE = {"color": "#111111", "linewidth": 1.3, "linestyle": ":"}
SELF_LOCKING_STYLE = {"color": "#111111", "linewidth": 1.5, "linestyle": "--"}

#: Atlas columns that can be mapped: (title, colour-bar label, colour map).
QUANTITIES: dict[str, tuple[str, str, str]] = {
    "stuck_prone_fraction": ("Where the suspension gets stuck: share of stuck-prone attractors",
                             "stuck-prone share of the instances", "YlOrRd"),
    "mean_stuck_fraction": ("Share of each forcing period spent STUCK (mean over the instances)",
                            "mean stuck fraction of the period", "OrRd"),
}


# --- grid helpers --------------------------------------------------------------------------


def _grid(atlas: pd.DataFrame, axes: Sequence[AtlasAxis], column: str) -> np.ndarray:
    shape = tuple(a.bins for a in axes)
    values = atlas[column].to_numpy()
    if values.dtype.kind in "fiub":
        values = values.astype(float)
        values = np.where(atlas["count"].to_numpy() > 0, values, np.nan)
    return values.reshape(shape)


def _edges(axis: AtlasAxis) -> np.ndarray:
    return axis.edges() * style.parameter_scale(axis.name)


def _centres(axis: AtlasAxis) -> np.ndarray:
    return axis.centres() * style.parameter_scale(axis.name)


def _set_axis(ax, axis: AtlasAxis, which: str, units: str) -> None:
    label = style.parameter_label(axis.name, units)
    getattr(ax, f"set_{which}label")(label, fontsize=style.FONT_LABEL)
    if axis.log:
        getattr(ax, f"set_{which}scale")("log")
    lo, hi = _edges(axis)[[0, -1]]
    if hi > lo:
        getattr(ax, f"set_{which}lim")(lo, hi)


def _slices(axis: AtlasAxis) -> list[int]:
    if axis.bins <= MAX_PANELS:
        return list(range(axis.bins))
    return sorted(set(np.linspace(0, axis.bins - 1, MAX_PANELS).round().astype(int).tolist()))


def _panel_title(axis: AtlasAxis, index: int, units: str) -> str:
    lo, hi = _edges(axis)[[index, index + 1]]
    name = style.parameter_label(axis.name, units, with_unit=False)
    unit = style.parameter_unit(axis.name, units)
    return f"{name} {lo:.3g} – {hi:.3g} {unit if unit != '–' else ''}".rstrip()


def _layout(n: int) -> tuple[int, int]:
    cols = min(n, max(1, math.ceil(math.sqrt(n))), 4)
    return math.ceil(n / cols), cols


def _finish_panels(grid, n: int, rows: int, cols: int) -> None:
    """Hide unused panels; axis labels only at the outer edge of the panels in use."""
    for index, ax in enumerate(grid):
        if index >= n:
            ax.set_visible(False)
            continue
        row, col = divmod(index, cols)
        bottom = index + cols >= n  # nothing drawn below this panel
        ax.xaxis.set_tick_params(labelbottom=bottom)
        if not bottom:
            ax.set_xlabel("")
        if col:
            ax.set_ylabel("")


# --- reference lines ------------------------------------------------------------------------


def _reference_lines(ax, x: AtlasAxis, y: AtlasAxis | None, fixed: dict[str, float]) -> list:
    """Self-locking limit and industry angle where the axes show theta; legend handles."""
    handles = []
    names = (x.name, y.name if y is not None else None)
    if "theta" not in names:
        return handles
    theta_is_x = names[0] == "theta"
    theta_axis = x if theta_is_x else y
    lo, hi = _edges(theta_axis)[[0, -1]]
    line = ax.axvline if theta_is_x else ax.axhline
    if lo <= INDUSTRY_THETA_DEG <= hi:
        line(INDUSTRY_THETA_DEG, **INDUSTRY_STYLE, zorder=6)
        handles.append(Line2D([], [], **INDUSTRY_STYLE, label=f"industry angle {INDUSTRY_THETA_DEG:g}°"))
    other = y if theta_is_x else x
    if other is not None and other.name == "mu":
        mu = np.linspace(*_edges(other)[[0, -1]], 200)
        theta = np.degrees(np.arctan(mu))
        keep = (theta >= lo) & (theta <= hi)
        if keep.any():
            xy = (theta[keep], mu[keep]) if theta_is_x else (mu[keep], theta[keep])
            ax.plot(*xy, **SELF_LOCKING_STYLE, zorder=6)
            handles.append(Line2D([], [], **SELF_LOCKING_STYLE, label=r"self-locking limit $\tan\theta = \mu$"))
    elif "mu" in fixed:
        limit = math.degrees(math.atan(fixed["mu"]))
        if lo <= limit <= hi:
            line(limit, **SELF_LOCKING_STYLE, zorder=6)
            handles.append(Line2D([], [], **SELF_LOCKING_STYLE, label=r"self-locking limit $\tan\theta = \mu$"))
    return handles


# --- quantity maps -------------------------------------------------------------------------


def plot_atlas_quantity(atlas: pd.DataFrame, axes: Sequence[AtlasAxis], quantity: str, path: str | Path, *,
                        units: str = "SI", threshold: float | None = None, context: str = "",
                        fixed: dict[str, float] | None = None) -> Path:
    """A share of the atlas cells (stuck-prone share, mean stuck fraction) over 1-3 axes.

    Parameters
    ----------
    atlas, axes
        The atlas table and its axes (:func:`wedgemc.atlas.aggregate.aggregate_atlas`).
    quantity
        A key of :data:`QUANTITIES`.
    path
        PNG to write.
    units
        ``"SI"`` or ``"dimensionless"`` (axis labels).
    threshold
        Stuck-prone share of the stuck-free boundary, drawn as a contour (maps only).
    context
        A line under the title (study name, fixed parameters).
    fixed
        Fixed model parameters (for the self-locking limit when mu is not an axis).

    Returns
    -------
    pathlib.Path
    """
    title, label, cmap_name = QUANTITIES[quantity]
    fixed = dict(fixed or {})
    cmap = colormaps[cmap_name].with_extremes(bad=style.EMPTY_CELL_COLOR)
    values = _grid(atlas, axes, quantity)
    # A share of instances spans 0..1 in every study (maps compare); a mean stuck fraction
    # rarely passes 0.3, so its scale ends at the data (rounded up to a tenth).
    top = 1.0 if quantity == "stuck_prone_fraction" else _round_up(values)
    if len(axes) == 1:
        fig = _profile_figure(values, axes[0], label, cmap, units, threshold, fixed, top,
                              quantity == "stuck_prone_fraction")
    else:
        fig = _map_figure(values, axes, label, cmap, units, threshold, fixed, quantity == "stuck_prone_fraction",
                          top)
    fig.suptitle(title + (f"\n{context}" if context else ""), fontsize=style.FONT_TITLE)
    return style.save_figure(fig, path)


def _round_up(values: np.ndarray) -> float:
    peak = float(np.nanmax(values)) if np.isfinite(values).any() else 1.0
    return min(1.0, max(0.1, math.ceil(peak * 10 - 1e-9) / 10))


def _profile_figure(values: np.ndarray, axis: AtlasAxis, label: str, cmap, units: str,
                    threshold: float | None, fixed: dict[str, float], top: float, boundary: bool):
    fig = style.new_figure(8.6, 4.2)
    ax = fig.subplots()
    style.style_axes(ax)
    edges, centres = _edges(axis), _centres(axis)
    finite = np.isfinite(values)
    ax.bar(centres[finite], values[finite], width=np.diff(edges)[finite], color=cmap(values[finite] / top),
           edgecolor="white", linewidth=0.4, align="center", zorder=3)
    handles = _reference_lines(ax, axis, None, fixed)
    if threshold is not None and boundary:
        ax.axhline(threshold, **BOUNDARY_STYLE, linestyle="--", zorder=5)
        handles.append(Line2D([], [], **BOUNDARY_STYLE, linestyle="--",
                              label=f"stuck-free threshold {threshold:.0%}"))
    _set_axis(ax, axis, "x", units)
    ax.set_ylim(0, top * 1.02)
    ax.yaxis.set_major_formatter(PercentFormatter(1.0))
    ax.set_ylabel(label, fontsize=style.FONT_LABEL)
    if handles:
        ax.legend(handles=handles, fontsize=style.FONT_LEGEND, loc="upper right", framealpha=0.9)
    return fig


def _map_figure(values: np.ndarray, axes: Sequence[AtlasAxis], label: str, cmap, units: str,
                threshold: float | None, fixed: dict[str, float], boundary: bool, top: float):
    x, y = axes[0], axes[1]
    panels = [None] if len(axes) == 2 else _slices(axes[2])
    rows, cols = _layout(len(panels))
    width = 7.4 if len(panels) == 1 else 3.3 * cols + 1.2
    fig = style.new_figure(width, 5.6 if len(panels) == 1 else 2.9 * rows + 1.3)
    grid = np.atleast_1d(fig.subplots(rows, cols, sharex=True, sharey=True, squeeze=False)).ravel()
    mesh, handles = None, []
    for ax, k in zip(grid, panels):
        style.style_axes(ax)
        ax.grid(False)
        z = values if k is None else values[:, :, k]
        mesh = ax.pcolormesh(_edges(x), _edges(y), z.T, cmap=cmap, vmin=0.0, vmax=top, shading="flat",
                             zorder=1)
        if boundary and threshold is not None:
            drawn = _stuck_free_outline(ax, x, y, z, threshold)
            if drawn and not any(h.get_label().startswith("stuck-free") for h in handles):
                handles.append(Line2D([], [], **BOUNDARY_STYLE,
                                      label=f"stuck-free region (share < {threshold:.0%})"))
        for h in _reference_lines(ax, x, y, fixed):
            if h.get_label() not in [g.get_label() for g in handles]:
                handles.append(h)
        if z.size <= ANNOTATE_CELLS and len(panels) == 1:
            _annotate(ax, x, y, z, top)
        _set_axis(ax, x, "x", units)
        _set_axis(ax, y, "y", units)
        if k is not None:
            ax.set_title(_panel_title(axes[2], k, units), fontsize=style.FONT_TICK)
    _finish_panels(grid, len(panels), rows, cols)
    bar = fig.colorbar(mesh, ax=list(grid[:len(panels)]), label=label, shrink=0.9 if len(panels) == 1 else 0.6)
    bar.ax.yaxis.set_major_formatter(PercentFormatter(1.0))
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=style.FONT_LEGEND,
                   frameon=False)
    return fig


def _stuck_free_outline(ax, x: AtlasAxis, y: AtlasAxis, z: np.ndarray, threshold: float) -> bool:
    """Outline the stuck-free cells along cell edges (exact, unlike an interpolated contour)."""
    free = np.isfinite(z) & (z < threshold)
    if not free.any():
        return False
    xe, ye = _edges(x), _edges(y)
    padded = np.pad(free, 1, constant_values=False)
    segments = []
    # An edge is on the outline where a stuck-free cell meets a cell that is not (or the border).
    for i, j in zip(*np.nonzero(padded[1:, 1:-1] != padded[:-1, 1:-1])):
        segments.append([(xe[i], ye[j]), (xe[i], ye[j + 1])])
    for i, j in zip(*np.nonzero(padded[1:-1, 1:] != padded[1:-1, :-1])):
        segments.append([(xe[i], ye[j]), (xe[i + 1], ye[j])])
    ax.add_collection(LineCollection(segments, **{"colors": BOUNDARY_STYLE["color"],
                                                  "linewidths": BOUNDARY_STYLE["linewidth"]},
                                     capstyle="projecting", zorder=5))
    return True


def _annotate(ax, x: AtlasAxis, y: AtlasAxis, z: np.ndarray, top: float) -> None:
    for i, xc in enumerate(_centres(x)):
        for j, yc in enumerate(_centres(y)):
            v = z[i, j]
            if np.isfinite(v):
                ax.text(xc, yc, f"{v:.0%}", ha="center", va="center", fontsize=7,
                        color="white" if v > 0.6 * top else "#222222", zorder=7)


# --- dominant structure ----------------------------------------------------------------------


def plot_structure_map(atlas: pd.DataFrame, axes: Sequence[AtlasAxis], colors: style.FamilyColors,
                       path: str | Path, *, units: str = "SI", context: str = "",
                       fixed: dict[str, float] | None = None, instances: pd.DataFrame | None = None) -> Path:
    """The dominant mapping-structure family of every atlas cell (categorical).

    Colours come from ``colors`` (the same family has the same colour in every figure);
    the legend lists the families shown, STUCK ones marked; cells where several families
    of attractors coexist (``n_structures >= 2``: multistability) carry a dot. With one
    axis the figure stacks the share of *every* family in each cell when ``instances``
    (``structure_family`` and the axis column) are given — coexisting motions side by
    side — else one bar per cell, the dominant family's share.

    Parameters
    ----------
    atlas, axes
        The atlas table and its axes.
    colors
        The study's family colours.
    path
        PNG to write.
    units, context, fixed
        As for :func:`plot_atlas_quantity`.
    instances
        Optional instance rows for the stacked 1-D profile.

    Returns
    -------
    pathlib.Path
    """
    fixed = dict(fixed or {})
    family = _grid(atlas, axes, "dominant_structure")
    keys = np.vectorize(lambda f: colors.key(f) if isinstance(f, str) and f else "", otypes=[object])(family)
    shown = [k for k in [*colors.order, style.OTHER_FAMILY] if k in set(keys.ravel().tolist())]
    code = {k: i for i, k in enumerate(shown)}
    codes = np.vectorize(lambda k: code.get(k, np.nan), otypes=[float])(keys)
    palette = [colors.color(k) for k in shown] or ["#FFFFFF"]
    cmap = ListedColormap(palette).with_extremes(bad=style.EMPTY_CELL_COLOR)
    norm = BoundaryNorm(np.arange(len(palette) + 1) - 0.5, len(palette))
    multi = _grid(atlas, axes, "n_structures") >= 2
    share = _grid(atlas, axes, "dominant_structure_share")
    if len(axes) == 1:
        fig = style.new_figure(8.6, 4.0)
        ax = fig.subplots()
        style.style_axes(ax)
        edges, centres = _edges(axes[0]), _centres(axes[0])
        ok = np.isfinite(codes)
        if instances is not None and axes[0].name in instances:
            stacked = _family_shares(instances, axes[0], colors)
            shown = [k for k in [*colors.order, style.OTHER_FAMILY] if k in stacked.columns]
            bottom = np.zeros(axes[0].bins)
            for key in shown:
                values = stacked[key].to_numpy()
                ax.bar(centres, values, bottom=bottom, width=np.diff(edges), color=colors.color(key),
                       edgecolor="white", linewidth=0.4, zorder=3)
                bottom += values
        else:
            ax.bar(centres[ok], share[ok], width=np.diff(edges)[ok], color=cmap(norm(codes[ok])),
                   edgecolor="white", linewidth=0.4, zorder=3)
        if multi.any():
            ax.plot(centres[multi], np.full(multi.sum(), 1.04), linestyle="none", marker="o", markersize=3,
                    color="#222222", clip_on=False, zorder=4)
        _reference_lines(ax, axes[0], None, fixed)
        _set_axis(ax, axes[0], "x", units)
        ax.set_ylim(0, 1.08)
        ax.set_ylabel("share of the cell's instances", fontsize=style.FONT_LABEL)
        grid = [ax]
    else:
        x, y = axes[0], axes[1]
        panels = [None] if len(axes) == 2 else _slices(axes[2])
        rows, cols = _layout(len(panels))
        fig = style.new_figure(8.4 if len(panels) == 1 else 3.3 * cols + 0.6,
                               6.2 if len(panels) == 1 else 2.9 * rows + 2.0)
        grid = np.atleast_1d(fig.subplots(rows, cols, sharex=True, sharey=True, squeeze=False)).ravel()
        for ax, k in zip(grid, panels):
            style.style_axes(ax)
            ax.grid(False)
            c = codes if k is None else codes[:, :, k]
            m = multi if k is None else multi[:, :, k]
            ax.pcolormesh(_edges(x), _edges(y), np.ma.masked_invalid(c.T), cmap=cmap, norm=norm, shading="flat",
                          edgecolors="white", linewidth=0.2 if c.size <= 900 else 0.0, zorder=1)
            if m.any():
                xi, yi = np.nonzero(m)
                ax.plot(_centres(x)[xi], _centres(y)[yi], linestyle="none", marker="o", markersize=2.2,
                        color="#1A1A1A", alpha=0.8, zorder=4)
            _reference_lines(ax, x, y, fixed)
            _set_axis(ax, x, "x", units)
            _set_axis(ax, y, "y", units)
            if k is not None:
                ax.set_title(_panel_title(axes[2], k, units), fontsize=style.FONT_TICK)
        _finish_panels(grid, len(panels), rows, cols)
    handles = [Patch(facecolor=colors.color(k), edgecolor="none", label=colors.label(k)) for k in shown]
    if multi.any():
        handles.append(Line2D([], [], linestyle="none", marker="o", markersize=4, color="#1A1A1A",
                              label="several attractors coexist"))
    if len(axes) > 1 and (atlas["count"] == 0).any():
        handles.append(Patch(facecolor=style.EMPTY_CELL_COLOR, edgecolor="#CCCCCC", label="no instances"))
    one_axis_stacked = len(axes) == 1 and instances is not None
    if handles:
        fig.legend(handles=handles, loc="outside right center", fontsize=style.FONT_LEGEND, frameon=False,
                   title="structure family" if one_axis_stacked else "dominant structure family",
                   title_fontsize=style.FONT_LEGEND)
    fig.suptitle(("Mapping-structure families along the axis" if one_axis_stacked else
                  "Dominant mapping-structure family") + (f"\n{context}" if context else ""),
                 fontsize=style.FONT_TITLE)
    return style.save_figure(fig, path)


def _family_shares(instances: pd.DataFrame, axis: AtlasAxis, colors: style.FamilyColors) -> pd.DataFrame:
    """Share of each family (colour key) in each bin of ``axis``: bins x keys, rows sum to 1."""
    cell = axis.index(instances[axis.name].to_numpy(float))
    keys = instances["structure_family"].astype(str).map(colors.key)
    table = pd.crosstab(cell, keys).reindex(range(axis.bins), fill_value=0)
    totals = table.sum(axis=1).replace(0, np.nan)
    return table.div(totals, axis=0).fillna(0.0)
