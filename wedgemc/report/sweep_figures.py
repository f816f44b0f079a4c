"""Bifurcation diagram of a 1-D sweep: how the motion changes along one parameter.

As in the dissertation's bifurcation scenario (Omega swept over the generic set), every
switching point of the last forcing periods of each instance's record window is plotted
against the swept parameter: its forcing phase ``mod(Omega t, 2 pi)`` (top) and the
bolster displacement ``x1`` there (bottom), coloured and shaped by event kind. A periodic
attractor of period p gives a few points per parameter value, a chaotic one a cloud, and
coexisting attractors (different initial states) several branches. A strip above the
panels shows the dominant structure family of every atlas cell; intervals of one family
are separated by dashed lines and labelled where they are wide enough.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle

from wedgemc.atlas.aggregate import AtlasAxis
from wedgemc.report import style

__all__ = ["plot_bifurcation", "structure_intervals", "MAX_POINTS"]

#: Switching points drawn at most (thinned evenly per event kind beyond that).
MAX_POINTS = 400_000
#: Share of the axis an interval needs for its family to be written into the strip.
LABEL_MIN_WIDTH = 0.07
#: Up to this many intervals, dashed lines carry their boundaries across the panels
#: (more would hide the points; the strip still shows every boundary).
MAX_BOUNDARY_LINES = 12
#: Families listed in the legend at most (the commonest; the intervals table has all).
MAX_LEGEND_FAMILIES = 10


def structure_intervals(atlas: pd.DataFrame, axis: AtlasAxis) -> pd.DataFrame:
    """Runs of atlas cells along one axis with the same dominant family.

    Returns
    -------
    pandas.DataFrame
        ``family``, ``low``, ``high`` (axis units of the instance column), ``cells``,
        ``instances``, in axis order; empty cells end a run.
    """
    family = atlas["dominant_structure"].to_numpy(dtype=object)
    count = atlas["count"].to_numpy()
    edges = axis.edges()
    rows: list[dict] = []
    for i in range(axis.bins):
        f = family[i] if count[i] > 0 and isinstance(family[i], str) else None
        if f is None:
            continue
        if rows and rows[-1]["family"] == f and rows[-1]["_last"] == i - 1:
            rows[-1].update(high=edges[i + 1], cells=rows[-1]["cells"] + 1,
                            instances=rows[-1]["instances"] + int(count[i]), _last=i)
        else:
            rows.append({"family": f, "low": edges[i], "high": edges[i + 1], "cells": 1,
                         "instances": int(count[i]), "_last": i})
    frame = pd.DataFrame(rows, columns=["family", "low", "high", "cells", "instances", "_last"])
    return frame.drop(columns="_last")


def _thin(points: pd.DataFrame, limit: int) -> pd.DataFrame:
    if len(points) <= limit:
        return points
    step = int(np.ceil(len(points) / limit))
    return points.iloc[::step]


def plot_bifurcation(events: pd.DataFrame, instances: pd.DataFrame, atlas: pd.DataFrame, axis: AtlasAxis,
                     colors: style.FamilyColors, path: str | Path, *, units: str = "SI", context: str = "",
                     last_periods: int | None = None) -> Path:
    """Switching phase and displacement against the swept parameter.

    Parameters
    ----------
    events
        Switching points (``instance_id``, ``event``, ``phase``, ``x1``), e.g. of the last
        periods of every window (:func:`wedgemc.study.switching.read_switching`).
    instances
        ``instance_id`` and the swept parameter column.
    atlas, axis
        The 1-D atlas over the swept parameter (dominant families of the intervals).
    colors
        The study's family colours.
    path
        PNG to write.
    units, context
        Axis units; a line under the title.
    last_periods
        How many forcing periods per window the events cover (for the caption).

    Returns
    -------
    pathlib.Path
    """
    name = axis.name
    scale = style.parameter_scale(name)
    joined = events.merge(instances[["instance_id", name]], on="instance_id", how="inner")
    fig = style.new_figure(10.0, 7.6)
    strip, top, bottom = fig.subplots(3, 1, sharex=True, gridspec_kw={"height_ratios": [0.09, 1.0, 1.0]})
    for ax in (top, bottom):
        style.style_axes(ax)
    present = []
    for kind in style.EVENT_ORDER:
        rows = _thin(joined[joined["event"] == kind], MAX_POINTS // len(style.EVENT_ORDER))
        if len(rows) == 0:
            continue
        present.append(kind)
        st = style.EVENT_STYLES[kind]
        x = rows[name].to_numpy(float) * scale
        for ax, column in ((top, "phase"), (bottom, "x1")):
            ax.scatter(x, rows[column].to_numpy(float), s=7, marker=st["marker"], c=st["color"],
                       linewidths=0, alpha=0.75, rasterized=True, zorder=3)
    intervals = structure_intervals(atlas, axis)
    _draw_strip(strip, intervals, colors, axis)
    if len(intervals) <= MAX_BOUNDARY_LINES:
        for low in intervals["low"].to_numpy()[1:] * scale:
            for ax in (top, bottom):
                ax.axvline(low, color="#9A9A9A", linewidth=0.7, linestyle="--", zorder=2)
    top.set_ylim(0.0, 2 * np.pi)
    top.set_yticks([0, np.pi / 2, np.pi, 3 * np.pi / 2, 2 * np.pi], ["0", r"$\pi/2$", r"$\pi$", r"$3\pi/2$",
                                                                      r"$2\pi$"])
    top.set_ylabel(r"switching phase $\Omega t$ mod $2\pi$", fontsize=style.FONT_LABEL)
    bottom.set_ylabel(style.axis_label("bolster displacement $x_1$ at the switch", "displacement", units),
                      fontsize=style.FONT_LABEL)
    if axis.log:
        bottom.set_xscale("log")
    lo, hi = axis.edges()[[0, -1]] * scale
    if hi > lo:
        bottom.set_xlim(lo, hi)
    bottom.set_xlabel(style.parameter_label(name, units), fontsize=style.FONT_LABEL)
    if not present:
        for ax in (top, bottom):
            ax.text(0.5, 0.5, "no switching points recorded", transform=ax.transAxes, ha="center",
                    va="center", color="#777777", fontsize=style.FONT_LABEL)
    handles = [Line2D([], [], linestyle="none", marker=style.EVENT_STYLES[k]["marker"], markersize=6,
                      markerfacecolor=style.EVENT_STYLES[k]["color"], markeredgecolor="none",
                      label=style.EVENT_STYLES[k]["label"]) for k in present]
    weight = intervals.assign(key=intervals["family"].map(colors.key)).groupby("key")["instances"].sum()
    families = weight.sort_values(ascending=False, kind="stable").index.tolist()
    handles += [Patch(facecolor=colors.color(k), label=colors.label(k)) for k in families[:MAX_LEGEND_FAMILIES]]
    if len(families) > MAX_LEGEND_FAMILIES:
        handles.append(Patch(facecolor="white", edgecolor="#BBBBBB",
                             label=f"{len(families) - MAX_LEGEND_FAMILIES} more (intervals table)"))
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 5),
                   fontsize=style.FONT_LEGEND, frameon=False)
    span = f"last {last_periods} forcing periods of each record window" if last_periods else "record window"
    fig.suptitle(f"Bifurcation diagram: switching points against {style.parameter_plain(name)}"
                 f"\n({span}; strip: dominant structure family)" + (f"\n{context}" if context else ""),
                 fontsize=style.FONT_TITLE)
    return style.save_figure(fig, path)


def _draw_strip(ax, intervals: pd.DataFrame, colors: style.FamilyColors, axis: AtlasAxis) -> None:
    scale = style.parameter_scale(axis.name)
    ax.set_ylim(0, 1)
    ax.set_yticks([])
    for side in ("top", "right", "left"):
        ax.spines[side].set_visible(False)
    ax.tick_params(bottom=False, labelbottom=False)
    lo, hi = axis.edges()[[0, -1]] * scale
    total = hi - lo if hi > lo else 1.0
    for row in intervals.itertuples(index=False):
        a, b = row.low * scale, row.high * scale
        ax.add_patch(Rectangle((a, 0), b - a, 1, facecolor=colors.color(row.family), edgecolor="white",
                               linewidth=0.6))
        if (b - a) / total >= LABEL_MIN_WIDTH:
            text = style.structure_mathtext(row.family) if row.family != "NM" else "NM"
            ax.text(0.5 * (a + b), 0.5, text, ha="center", va="center", fontsize=7.5,
                    color=style.text_color_on(colors.color(row.family)), clip_on=True)
