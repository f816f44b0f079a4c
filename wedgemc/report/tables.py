"""The report's tables (as DataFrames) and the structure-share chart.

* :func:`structure_shares`: instances per structure family, with stuck-proneness;
* :func:`status_table`: instances per status;
* :func:`structure_regions`: the connected regions of the atlas where each family
  dominates (intervals on a 1-D atlas), with their extent along every axis;
* :func:`design_window`: for every cell of the non-theta axes, the theta ranges certified
  stuck-free (verdict ``stuck_free``: the upper bound of the stuck-prone share's interval
  below ``[report] stuck_free_threshold``) and those undetermined — the wedge-angle
  design window (on an atlas without theta, the ranges of its only axis).

Axis values in the tables are display values (theta in degrees), like the figures.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.ticker import PercentFormatter
from scipy import ndimage

from wedgemc.atlas.aggregate import AtlasAxis
from wedgemc.atlas.verdicts import STUCK_FREE, UNDETERMINED
from wedgemc.report.atlas_figures import INDUSTRY_THETA_DEG
from wedgemc.report import style
from wedgemc.contract.status import Status

__all__ = ["design_window", "plot_structure_shares", "status_table", "structure_regions", "structure_shares",
           "format_range", "MAX_REGIONS"]

#: Regions listed at most (largest first); the table says how many were left out.
MAX_REGIONS = 60
#: Families drawn in the structure-share chart at most (the rest summed as "other").
MAX_BARS = 16


def format_range(name: str, low: float, high: float, units: str = "SI") -> str:
    """``"θ 30.0–45.0 deg"``-style text of one axis range (display units)."""
    scale = style.parameter_scale(name)
    unit = style.parameter_unit(name, units)
    unit = "" if unit == "–" else (" °" if unit == "deg" else f" {unit}")
    lo, hi = low * scale, high * scale
    return f"{lo:.4g}–{hi:.4g}{unit}".replace(" °", "°")


# --- shares -------------------------------------------------------------------------------


def structure_shares(instances: pd.DataFrame) -> pd.DataFrame:
    """``family``, ``instances``, ``share``, ``stuck_prone`` (the family has a STUCK phase),
    ``status`` (the most frequent status of its rows), most frequent first."""
    family = instances["structure_family"].astype(str)
    counts = family.value_counts()
    status = instances.groupby(family)["status"].agg(lambda s: s.value_counts().index[0])
    frame = pd.DataFrame({"family": counts.index, "instances": counts.to_numpy()})
    frame["share"] = frame["instances"] / max(len(instances), 1)
    frame["stuck_prone"] = [style.family_is_stuck_prone(f) for f in frame["family"]]
    frame["status"] = [status[f] for f in frame["family"]]
    return frame.sort_values(["instances", "family"], ascending=[False, True], ignore_index=True)


def status_table(instances: pd.DataFrame) -> pd.DataFrame:
    """``status``, ``instances``, ``share``, ``stuck_prone`` (stuck-prone rows of that status)."""
    rows = []
    for status in Status:
        chosen = instances["status"] == status.label
        rows.append({"status": status.label, "instances": int(chosen.sum()),
                     "share": float(chosen.mean()) if len(instances) else np.nan,
                     "stuck_prone": int(instances.loc[chosen, "stuck_prone"].sum())})
    return pd.DataFrame(rows)


def plot_structure_shares(shares: pd.DataFrame, colors: style.FamilyColors, path: str | Path, *,
                          context: str = "") -> Path:
    """Horizontal bars of the share of instances per structure family (commonest on top)."""
    top = shares.head(MAX_BARS)
    rest = shares.iloc[MAX_BARS:]
    labels = [colors.label(f) for f in top["family"]]
    values = top["share"].to_list()
    bar_colors = [colors.color(f) for f in top["family"]]
    if len(rest):
        labels.append(f"{len(rest)} more families")
        values.append(float(rest["share"].sum()))
        bar_colors.append(style.OTHER_FAMILY_COLOR)
    fig = style.new_figure(8.4, 0.36 * len(values) + 1.6)
    ax = fig.subplots()
    style.style_axes(ax)
    y = np.arange(len(values))[::-1]
    ax.barh(y, values, color=bar_colors, height=0.7, zorder=3)
    for yi, v in zip(y, values):
        ax.text(v, yi, f"  {v:.1%}", va="center", fontsize=style.FONT_TICK)
    ax.set_yticks(y, labels, fontsize=style.FONT_TICK)
    ax.set_xlim(0, max(values + [0.01]) * 1.18)
    ax.set_xlabel("share of the instances", fontsize=style.FONT_LABEL)
    ax.xaxis.set_major_formatter(PercentFormatter(1.0))
    ax.grid(axis="y", visible=False)
    fig.suptitle("Which motions occur: mapping-structure families" + (f"\n{context}" if context else ""),
                 fontsize=style.FONT_TITLE)
    return style.save_figure(fig, path)


# --- regions --------------------------------------------------------------------------------


def structure_regions(atlas: pd.DataFrame, axes: Sequence[AtlasAxis], units: str = "SI") -> tuple[pd.DataFrame, int]:
    """Connected regions of cells with the same dominant family (face neighbours).

    Returns
    -------
    regions : pandas.DataFrame
        ``family``, ``stuck_prone``, ``cells``, ``instances``, ``share`` (of all instances),
        and one ``range_<axis>`` text column per axis (the region's extent), largest
        regions first, at most :data:`MAX_REGIONS`.
    left_out : int
        Regions not listed.
    """
    shape = tuple(a.bins for a in axes)
    family = atlas["dominant_structure"].to_numpy(dtype=object).reshape(shape)
    count = atlas["count"].to_numpy().reshape(shape)
    total = max(int(count.sum()), 1)
    edges = [a.edges() for a in axes]
    rows = []
    for name in sorted({f for f in family.ravel() if isinstance(f, str)}):
        labels, n = ndimage.label((family == name) & (count > 0))
        for region, cells in enumerate(ndimage.find_objects(labels), start=1):
            mask = labels[cells] == region
            row = {"family": name, "stuck_prone": style.family_is_stuck_prone(name), "cells": int(mask.sum()),
                   "instances": int(count[cells][mask].sum())}
            row["share"] = row["instances"] / total
            for axis, edge, sl in zip(axes, edges, cells):
                row[f"range_{axis.name}"] = format_range(axis.name, edge[sl.start], edge[sl.stop], units)
            rows.append(row)
    frame = pd.DataFrame(rows)
    if len(frame) == 0:
        return frame, 0
    frame = frame.sort_values(["instances", "family"], ascending=[False, True], ignore_index=True)
    return frame.head(MAX_REGIONS), max(0, len(frame) - MAX_REGIONS)


# --- the design window -------------------------------------------------------------------------


def design_window(atlas: pd.DataFrame, axes: Sequence[AtlasAxis], units: str = "SI") -> tuple[pd.DataFrame, str | None]:
    """Certified stuck-free and undetermined ranges of the window axis for every cell of the other axes.

    The window axis is ``theta`` when it is an atlas axis, else the axis of a 1-D atlas.
    Ranges are runs of neighbouring cells with the same ``verdict``
    (:mod:`wedgemc.atlas.verdicts`); empty cells break them.

    Returns
    -------
    window : pandas.DataFrame
        One row per cell of the other axes: their ranges (``range_<axis>``),
        ``stuck_free`` (the certified ranges as text, ``"none"`` when there is none),
        ``undetermined`` (ranges whose interval contains the threshold, ``"none"``),
        ``widest`` (the widest certified range's width in display units), ``covered``
        (share of the window axis' cells certified stuck-free) and, on a theta axis that
        contains it, ``industry_angle`` (the verdict of the cell at 37.5 deg, ``"no
        instances"`` when empty).
    axis : str or None
        The window axis, ``None`` when the atlas has none (no table then).
    """
    names = [a.name for a in axes]
    if "theta" in names:
        w = names.index("theta")
    elif len(axes) == 1:
        w = 0
    else:
        return pd.DataFrame(), None
    shape = tuple(a.bins for a in axes)
    count = atlas["count"].to_numpy().reshape(shape)
    verdict = np.where(count.ravel() > 0, atlas["verdict"].to_numpy(dtype=object), None).reshape(shape)
    window_axis = axes[w]
    edges = window_axis.edges()
    scale = style.parameter_scale(window_axis.name)
    others = [i for i in range(len(axes)) if i != w]
    industry = None
    if window_axis.name == "theta" and edges[0] <= np.radians(INDUSTRY_THETA_DEG) <= edges[-1]:
        industry = int(window_axis.index(np.array([np.radians(INDUSTRY_THETA_DEG)]))[0])

    def text(runs: list[tuple[int, int]]) -> str:
        return ", ".join(format_range(window_axis.name, edges[a], edges[b], units) for a, b in runs) or "none"

    rows = []
    for cell in itertools.product(*[range(shape[i]) for i in others]):
        index = [slice(None)] * len(axes)
        for i, k in zip(others, cell):
            index[i] = k
        line = verdict[tuple(index)]
        free, undecided = line == STUCK_FREE, line == UNDETERMINED
        ranges = _runs(free)
        row = {f"range_{axes[i].name}": format_range(axes[i].name, axes[i].edges()[k], axes[i].edges()[k + 1], units)
               for i, k in zip(others, cell)}
        row["stuck_free"] = text(ranges)
        row["undetermined"] = text(_runs(undecided))
        row["widest"] = max(((edges[b] - edges[a]) * scale for a, b in ranges), default=0.0)
        row["covered"] = float(free.mean()) if free.size else 0.0
        if industry is not None:
            row["industry_angle"] = (line[industry] or "no instances").replace("_", "-")
        rows.append(row)
    return pd.DataFrame(rows), window_axis.name


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``(first, last + 1)`` of every run of True in a 1-D mask."""
    padded = np.concatenate(([False], mask, [False])).astype(int)
    change = np.flatnonzero(np.diff(padded))
    return list(zip(change[::2].tolist(), change[1::2].tolist()))
