"""Sensitivity figures: which parameters drive the outputs, and which ranges are stuck-prone.

* :func:`plot_sensitivity_indices`: one panel per output, one group of horizontal bars per
  parameter (largest influence on top) with the bootstrap 95 % intervals as error bars —
  Sobol' ``S1`` (the parameter alone) beside ``ST`` (with all its interactions), or
  Morris ``mu_star`` beside ``sigma`` (non-linearity / interactions).
* :func:`plot_regional`: Monte-Carlo filtering of the stuck-prone indicator, one panel
  per parameter (strongest separation first): the stuck-prone share in each range of the
  parameter, against the study's overall share, with the Kolmogorov-Smirnov distance
  between the stuck-prone and stuck-free instances in the panel title.

Inputs are the tidy tables of :mod:`wedgemc.sensitivity`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib import colormaps
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import PercentFormatter

from wedgemc.report import style

__all__ = ["plot_sensitivity_indices", "plot_regional", "OUTPUT_LABELS"]

#: Display names of the analysed outputs (instance columns).
OUTPUT_LABELS: dict[str, str] = {
    "stuck_fraction": "stuck fraction of the period", "stick_fraction": "stick + stuck fraction",
    "n_impacts": "impacts per forcing period", "friction_work_up": "friction work, upward stroke",
    "friction_work_down": "friction work, downward stroke", "accel1_min": "lowest bolster acceleration",
    "accel1_max": "highest bolster acceleration", "x1_min": "lowest bolster displacement",
    "x1_max": "highest bolster displacement", "stuck_prone": "stuck-prone (0/1)",
}
_PAIRS = {"sobol": (("S1", "S1_conf", "first order $S_1$", "#9ECAE1"), ("ST", "ST_conf", "total $S_T$", "#08519C")),
          "morris": (("mu_star", "mu_star_conf", r"$\mu^*$ (mean |effect|)", "#08519C"),
                     ("sigma", None, r"$\sigma$ (spread of effects)", "#FDAE6B"))}


def plot_sensitivity_indices(indices: pd.DataFrame, path: str | Path, *, context: str = "") -> Path:
    """Bar charts of Sobol' or Morris indices with their confidence intervals.

    Parameters
    ----------
    indices
        ``sensitivity/indices.parquet`` (rows of ``method`` sobol or morris are drawn).
    path
        PNG to write.
    context
        A line under the title.

    Returns
    -------
    pathlib.Path
    """
    rows = indices[indices["method"].isin(["sobol", "morris"]) & indices["parameter_2"].isna()]
    method = str(rows["method"].iloc[0]) if len(rows) else "sobol"
    outputs = list(dict.fromkeys(rows["output"]))
    n = max(len(outputs), 1)
    cols = min(n, 3)
    nrows = math.ceil(n / cols)
    n_par = rows["parameter"].nunique() if len(rows) else 1
    fig = style.new_figure(4.3 * cols + 0.6, max(2.8, 0.5 * n_par + 1.4) * nrows + 1.1)
    axes = np.atleast_1d(fig.subplots(nrows, cols, squeeze=False)).ravel()
    first, second = _PAIRS[method]
    for ax, output in zip(axes, outputs):
        style.style_axes(ax)
        part = rows[rows["output"] == output].sort_values(second[0] if method == "sobol" else first[0])
        y = np.arange(len(part))
        reach = 0.0
        for offset, (key, conf, _, color) in zip((0.2, -0.2), (first, second)):
            values = part[key].to_numpy(float)
            err = part[conf].to_numpy(float) if conf else None
            if err is not None and not np.isfinite(err).any():
                err = None
            ax.barh(y + offset, values, height=0.38, color=color, xerr=err, zorder=3,
                    error_kw={"ecolor": "#333333", "elinewidth": 1.0, "capsize": 2.5})
            ends = values + (np.nan_to_num(err) if err is not None else 0.0)
            reach = max(reach, float(np.nanmax(ends)) if np.isfinite(ends).any() else 0.0)
            for yi, v, end in zip(y + offset, values, ends):
                if np.isfinite(v):
                    ax.text(max(end, v, 0.0), yi, f" {v:.2f}", va="center", fontsize=7.5, color="#333333")
        ax.set_yticks(y, [style.parameter_label(p, with_unit=False) for p in part["parameter"]],
                      fontsize=style.FONT_TICK)
        title = OUTPUT_LABELS.get(output, output)
        if len(part) and float(part["output_std"].iloc[0]) == 0.0:
            title += "\n(constant over the design: no influence measurable)"
        ax.set_title(title, fontsize=style.FONT_LABEL)
        if method == "sobol":
            ax.set_xlim(0, max(1.0, reach) * 1.15)
            ax.set_xlabel("share of the output variance", fontsize=style.FONT_LABEL)
        else:
            ax.set_xlim(0, max(reach, 1e-12) * 1.2)
            ax.set_xlabel("effect per full parameter range", fontsize=style.FONT_LABEL)
        ax.axvline(0, color="#555555", linewidth=0.7)
    for ax in axes[len(outputs):]:
        ax.set_visible(False)
    handles = [Patch(facecolor=c, label=label) for _, _, label, c in (first, second)]
    fig.legend(handles=handles, loc="outside lower center", ncol=2, fontsize=style.FONT_LEGEND, frameon=False)
    name = "Sobol' indices" if method == "sobol" else "Morris elementary effects"
    fig.suptitle(f"Which parameters drive the motion: {name} (bars: 95 % bootstrap intervals)"
                 + (f"\n{context}" if context else ""), fontsize=style.FONT_TITLE)
    return style.save_figure(fig, path)


def plot_regional(regional: pd.DataFrame, overall_share: float, path: str | Path, *, units: str = "SI",
                  context: str = "") -> Path:
    """Stuck-prone share per parameter range (Monte-Carlo filtering), one panel per parameter.

    Parameters
    ----------
    regional
        ``sensitivity/regional.parquet``.
    overall_share
        Stuck-prone share of the whole study (the dashed reference line).
    path
        PNG to write.
    units, context
        Axis units; a line under the title.

    Returns
    -------
    pathlib.Path
    """
    order = (regional.groupby("parameter", sort=False)["ks"].first().fillna(-1.0)
             .sort_values(ascending=False).index.tolist())
    n = max(len(order), 1)
    cols = min(n, 3)
    nrows = math.ceil(n / cols)
    fig = style.new_figure(4.2 * cols + 0.4, 3.1 * nrows + 1.2)
    axes = np.atleast_1d(fig.subplots(nrows, cols, squeeze=False)).ravel()
    cmap = colormaps["YlOrRd"]
    for ax, name in zip(axes, order):
        style.style_axes(ax)
        part = regional[regional["parameter"] == name]
        scale = style.parameter_scale(name)
        low, high = part["low"].to_numpy(float) * scale, part["high"].to_numpy(float) * scale
        centre = part["centre"].to_numpy(float) * scale
        share = part["stuck_prone_share"].to_numpy(float)
        width = np.where(high > low, high - low, np.nan)
        if not np.isfinite(width).any():  # discrete values: bars of a fraction of the spacing
            spacing = np.diff(np.unique(centre)).min() if len(np.unique(centre)) > 1 else 1.0
            width = np.full(len(centre), 0.7 * spacing)
        ok = np.isfinite(share)
        ax.bar(centre[ok], share[ok], width=width[ok], color=cmap(share[ok]), edgecolor="white", linewidth=0.4,
               zorder=3)
        # Ranges with instances but no stuck-prone one are drawn as outlines: 0 %, not "no data".
        ax.bar(centre[ok], np.full(ok.sum(), 1.0), width=width[ok], fill=False, edgecolor="#E3E3E3",
               linewidth=0.6, zorder=2)
        if np.isfinite(overall_share):
            ax.axhline(overall_share, color="#2166AC", linewidth=1.1, linestyle="--", zorder=4)
        ax.set_ylim(0, 1.02)
        ax.yaxis.set_major_formatter(PercentFormatter(1.0))
        ks = part["ks"].iloc[0] if len(part) else math.nan
        ax.set_title(f"KS = {ks:.2f}" if np.isfinite(ks) else "KS = –", fontsize=style.FONT_LABEL)
        ax.set_xlabel(style.parameter_label(name, units), fontsize=style.FONT_LABEL)
        ax.set_ylabel("stuck-prone share", fontsize=style.FONT_LABEL)
    for ax in axes[len(order):]:
        ax.set_visible(False)
    fig.legend(handles=[Line2D([], [], color="#2166AC", linewidth=1.1, linestyle="--",
                               label=f"whole study: {overall_share:.0%} stuck-prone"),
                        Patch(facecolor="none", edgecolor="#C8C8C8", label="range with instances")],
               loc="outside lower center", ncol=2, fontsize=style.FONT_LEGEND, frameon=False)
    fig.suptitle("Which parameter ranges are stuck-prone (regional sensitivity, Monte-Carlo filtering)\n"
                 "KS: separation of stuck-prone from stuck-free instances, 0 none – 1 complete"
                 + (f"\n{context}" if context else ""), fontsize=style.FONT_TITLE)
    return style.save_figure(fig, path)
