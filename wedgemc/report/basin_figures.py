"""Basin fractions along a 1-D sweep of a ``[basins]`` study (README, *Basins*)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from wedgemc.report import style


def plot_basin_fractions(basins: pd.DataFrame, axis: str, colors: style.FamilyColors, path: str | Path, *,
                         units: str = "SI", context: str = "") -> Path:
    """One line per matched attractor (``global_attractor``): its basin fraction and interval against ``axis``.

    Where a line starts and ends, the attractor appears and disappears; points where
    several lines are above zero are multistable. Colours are the structure families'.
    """
    fig = style.new_figure(8.6, 4.2)
    ax = fig.subplots()
    style.style_axes(ax)
    shown: dict[str, object] = {}
    for label, rows in basins.sort_values(axis).groupby("global_attractor", sort=True):
        family = str(rows["structure_family"].iloc[0])
        x = rows[axis].to_numpy(float)
        x = np.degrees(x) if axis == "theta" else x
        y = rows["basin_fraction"].to_numpy(float)
        err = np.vstack([y - rows["basin_fraction_low"].to_numpy(float),
                         rows["basin_fraction_high"].to_numpy(float) - y])
        line = ax.errorbar(x, y, yerr=err, color=colors.color(family), marker="o", markersize=3.5,
                           linewidth=1.2, capsize=2, zorder=3)
        shown.setdefault(family, line)
    ax.set_ylim(0, 1.05)
    ax.set_xlabel(style.parameter_label(axis, units), fontsize=style.FONT_LABEL)
    ax.set_ylabel("basin fraction (share of initial states)", fontsize=style.FONT_LABEL)
    if shown:
        fig.legend([shown[f] for f in shown], [colors.label(f) for f in shown], loc="outside right center",
                   fontsize=style.FONT_LEGEND, frameon=False, title="attractor family",
                   title_fontsize=style.FONT_LEGEND, ncols=max(1, math.ceil(len(shown) / 16)))
    fig.suptitle("Basins of the coexisting attractors along the sweep" + (f"\n{context}" if context else ""),
                 fontsize=style.FONT_TITLE)
    return style.save_figure(fig, path)


__all__ = ["plot_basin_fractions"]
