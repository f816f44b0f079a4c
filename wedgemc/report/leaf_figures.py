"""The refined boundary of an ``[adaptive]`` study: its leaf cells at their true bounds, by verdict.

Reads the leaf table (``atlas/leaves.parquet``, README, *Adaptive refinement*). A map
(2 axes) draws every leaf as a rectangle from ``<axis>_low`` to ``<axis>_high``, coloured
by verdict (:data:`wedgemc.report.atlas_figures.VERDICT_COLORS`), with thin edges, so the
fine leaves show where the refinement went: along the stuck-free boundary and into the
undetermined cells. Three axes give one panel per root bin of the third axis (the leaves
that contain the bin's centre); one axis draws each leaf as a bar of its stuck-prone share
over its extent.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.collections import PatchCollection
from matplotlib.patches import Patch, Rectangle

from wedgemc.atlas.aggregate import AtlasAxis
from wedgemc.atlas.verdicts import VERDICTS
from wedgemc.report import style
from wedgemc.report.atlas_figures import VERDICT_COLORS

__all__ = ["plot_leaf_verdicts"]

_LABELS = {"stuck_free": "certified stuck-free", "undetermined": "undetermined", "stuck_prone": "stuck-prone"}


def _color(verdict: object) -> str:
    return VERDICT_COLORS.get(verdict, style.EMPTY_CELL_COLOR) if isinstance(verdict, str) else style.EMPTY_CELL_COLOR


def _scaled(leaves: pd.DataFrame, axis: AtlasAxis, column: str) -> np.ndarray:
    return leaves[column].to_numpy(float) * style.parameter_scale(axis.name)


def _draw(ax, leaves: pd.DataFrame, x: AtlasAxis, y: AtlasAxis | None, units: str) -> None:
    style.style_axes(ax)
    ax.grid(False)
    x0, x1 = _scaled(leaves, x, f"{x.name}_low"), _scaled(leaves, x, f"{x.name}_high")
    if y is None:
        share = np.nan_to_num(leaves["stuck_prone_fraction"].to_numpy(float))
        patches = [Rectangle((a, 0.0), b - a, s) for a, b, s in zip(x0, x1, share)]
        ax.set_ylim(0, 1)
        ax.set_ylabel("stuck-prone share", fontsize=style.FONT_LABEL)
    else:
        y0, y1 = _scaled(leaves, y, f"{y.name}_low"), _scaled(leaves, y, f"{y.name}_high")
        patches = [Rectangle((a, c), b - a, d - c) for a, b, c, d in zip(x0, x1, y0, y1)]
        ax.set_ylabel(style.parameter_label(y.name, units), fontsize=style.FONT_LABEL)
        ax.set_ylim(y.low * style.parameter_scale(y.name), y.high * style.parameter_scale(y.name))
        if y.log:
            ax.set_yscale("log")
    colors = [_color(v) for v in leaves["verdict"]]
    ax.add_collection(PatchCollection(patches, facecolors=colors, edgecolors="white",
                                      linewidths=0.25 if len(patches) > 400 else 0.5, zorder=1))
    ax.set_xlim(x.low * style.parameter_scale(x.name), x.high * style.parameter_scale(x.name))
    ax.set_xlabel(style.parameter_label(x.name, units), fontsize=style.FONT_LABEL)
    if x.log:
        ax.set_xscale("log")


def plot_leaf_verdicts(leaves: pd.DataFrame, axes: tuple[AtlasAxis, ...], path: str | Path, *, threshold: float,
                       confidence: float = 0.95, units: str = "SI", context: str = "") -> Path:
    """The leaves of an adaptive atlas coloured by verdict at their true bounds (module docstring).

    Parameters
    ----------
    leaves
        The leaf table (``depth``, ``<axis>_low``/``<axis>_high``, ``verdict``, ``count``, ...).
    axes
        The root axes (the ``[atlas]`` bins), 1 to 3.
    path
        PNG to write.
    threshold, confidence
        The levels of the verdicts (for the title).
    units, context
        Unit system of the axis labels; a line under the title.
    """
    panels: list[tuple[pd.DataFrame, str]] = [(leaves, "")]
    if len(axes) == 3:
        z = axes[2]
        panels = []
        for centre in z.centres()[: min(z.bins, 12)]:
            inside = (leaves[f"{z.name}_low"] <= centre) & (leaves[f"{z.name}_high"] > centre)
            label = f"{style.parameter_plain(z.name)} = {centre * style.parameter_scale(z.name):.3g}"
            panels.append((leaves[inside], label))
    cols = min(len(panels), 4)
    rows = -(-len(panels) // cols)
    fig = style.new_figure(7.6 if cols == 1 else 3.3 * cols + 0.6, 6.6 if rows == 1 and cols == 1 else 2.9 * rows + 2)
    grid = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    for ax, (subset, label) in zip(grid, panels):
        _draw(ax, subset, axes[0], axes[1] if len(axes) > 1 else None, units)
        if label:
            ax.set_title(label, fontsize=style.FONT_TICK)
    for ax in grid[len(panels):]:
        ax.set_visible(False)
    verdicts = leaves["verdict"].to_numpy(dtype=object)
    handles = [Patch(facecolor=VERDICT_COLORS[v], label=f"{_LABELS[v]}: {int(np.sum(verdicts == v))} leaves")
               for v in VERDICTS]
    empty = int(sum(1 for v in verdicts if not isinstance(v, str)))
    if empty:
        handles.append(Patch(facecolor=style.EMPTY_CELL_COLOR, edgecolor="#BBBBBB", label=f"no instances: {empty}"))
    depth = leaves["depth"].to_numpy()
    fig.legend(handles=handles, loc="outside lower center", ncol=2, fontsize=style.FONT_LEGEND, frameon=False,
               title=f"{len(leaves)} leaves, depth {depth.min()}..{depth.max()}, {int(leaves['count'].sum())} "
                     "instances", title_fontsize=style.FONT_LEGEND)
    fig.suptitle(f"Refined boundary: leaf cells by verdict at {confidence:.0%} confidence (threshold "
                 f"{threshold:.0%})" + (f"\n{context}" if context else ""), fontsize=style.FONT_TITLE)
    return style.save_figure(fig, path)
