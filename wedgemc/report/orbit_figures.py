"""Figures of one orbit (`wedgemc orbit`, README, *Commands*): histories, phase planes,
friction loop.

Inputs are the integrator's tables:

``timeseries``
    dense samples with columns ``t``, ``phase``, ``mode`` (``free`` / ``stick`` /
    ``stuck``), ``x1 y1 x2 y2``, ``a1 a2``, ``N`` and ``friction``. At an event instant
    there are two rows with the same ``t`` holding the one-sided values, so jumps
    (impacts, acceleration switches) are drawn as jumps.
``events``
    one row per switching event: ``t``, ``phase``, ``event`` (``impact``, ``capture``,
    ``zero_velocity``, ``release``, ``separation``), ``label``, ``x1 y1 x2 y2``, ``N``,
    ``y1_pre``, ``y2_pre`` (README, *Conventions*). May be empty.
``info``
    ``{"title": str, "units": "SI" | "dimensionless"}``.

Each function draws on its own Agg figure (:mod:`wedgemc.report.style`), writes a PNG
and returns its path.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.collections import LineCollection
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from wedgemc.report import style

__all__ = [
    "plot_histories",
    "plot_phase_planes",
    "plot_friction_loop",
    "write_orbit_figures",
]

_HISTORY_COLUMNS = ("t", "mode", "x1", "y1", "x2", "y2", "a1", "a2", "N")
_PHASE_COLUMNS = ("t", "mode", "x1", "y1", "x2", "y2")
_FRICTION_COLUMNS = ("t", "mode", "x1", "friction")
_EVENT_COLUMNS = ("t", "event", "x1", "y1", "x2", "y2")
_JUMP = "jump"


# --- input handling ------------------------------------------------------------------


def _require(frame: pd.DataFrame, columns: Sequence[str], name: str) -> None:
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise ValueError(
            f"`{name}` lacks the column(s) {', '.join(missing)}; "
            f"it has {', '.join(map(str, frame.columns)) or 'none'}."
        )


def _samples(timeseries: pd.DataFrame, columns: Sequence[str]) -> pd.DataFrame:
    """Timeseries with the needed columns, modes lower-case, sorted stably by t."""
    _require(timeseries, columns, "timeseries")
    frame = timeseries.loc[:, list(columns)].copy()
    frame["mode"] = frame["mode"].astype(str).str.lower()
    # stable sort keeps the two one-sided rows of an event in their order
    return frame.sort_values("t", kind="stable").reset_index(drop=True)


def _event_rows(events: pd.DataFrame | None) -> pd.DataFrame:
    """Events with the needed columns (an empty frame when there are none)."""
    if events is None or len(events) == 0:
        return pd.DataFrame({c: pd.Series(dtype=float) for c in _EVENT_COLUMNS})
    _require(events, _EVENT_COLUMNS, "events")
    frame = events.copy()
    frame["event"] = frame["event"].astype(str).str.lower()
    return frame


def _info(info: Mapping[str, object] | None) -> tuple[str, str]:
    info = dict(info or {})
    title = style.title_mathtext(str(info.get("title", "")))
    units = style.check_units(str(info.get("units", "SI")))
    return title, units


# --- geometry helpers ----------------------------------------------------------------


def _mode_runs(t: np.ndarray, mode: np.ndarray) -> list[tuple[str, float, float]]:
    """Contiguous runs of one mode as ``(mode, t_start, t_end)``.

    A run ends at the time of its last sample; with one-sided samples at events
    that is the switching instant, where the next run starts.
    """
    if len(t) == 0:
        return []
    change = np.flatnonzero(mode[1:] != mode[:-1]) + 1
    starts = np.concatenate(([0], change))
    ends = np.concatenate((change - 1, [len(t) - 1]))
    runs = []
    for i0, i1 in zip(starts, ends):
        t1 = t[i1]
        if i1 + 1 < len(t) and t[i1 + 1] > t1:
            # sparse samples without a one-sided row: close the gap halfway
            t1 = 0.5 * (t1 + t[i1 + 1])
        t0 = t[i0]
        if i0 > 0 and t[i0 - 1] < t0:
            t0 = 0.5 * (t0 + t[i0 - 1])
        runs.append((str(mode[i0]), float(t0), float(t1)))
    return runs


def _period_starts(t: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """Times where the forcing phase wraps from 2 pi to 0 (start of a forcing period)."""
    if len(t) < 3:
        return np.empty(0)
    dt, dphase = np.diff(t), np.diff(phase)
    steady = (dt > 0) & (dphase > 0)
    if not steady.any():
        return np.empty(0)
    omega = float(np.median(dphase[steady] / dt[steady]))
    wraps = np.flatnonzero(dphase < -np.pi) + 1
    return t[wraps] - phase[wraps] / omega


def _segments(
    x: np.ndarray, y: np.ndarray, t: np.ndarray, mode: np.ndarray
) -> dict[str, np.ndarray]:
    """Line segments between consecutive samples, grouped by mode.

    A segment between two samples at the same time is an instantaneous jump (an
    impact, or the two one-sided values of a switch) and goes to the ``"jump"`` group.
    """
    if len(x) < 2:
        return {}
    points = np.column_stack((x, y))
    segs = np.stack((points[:-1], points[1:]), axis=1)
    kind = mode[:-1].astype(object)
    kind[t[1:] <= t[:-1]] = _JUMP
    finite = np.isfinite(segs).all(axis=(1, 2))
    moved = np.any(segs[:, 0] != segs[:, 1], axis=1)
    groups = {}
    for k in pd.unique(kind):
        chosen = (kind == k) & finite & ((kind != _JUMP) | moved)
        if chosen.any():
            groups[str(k)] = segs[chosen]
    return groups


def _draw_segments(ax, groups: Mapping[str, np.ndarray], linewidth: float = 1.5) -> None:
    for kind, segs in groups.items():
        if kind == _JUMP:
            lc = LineCollection(segs, **style.JUMP_STYLE, zorder=2)
        else:
            lc = LineCollection(
                segs, colors=style.mode_color(kind), linewidths=linewidth, zorder=3,
                capstyle="round", joinstyle="round",
            )
        ax.add_collection(lc)
    ax.autoscale_view()


def _mode_handles(modes, stuck_dot: bool = False) -> list:
    """Legend lines of the modes present; ``stuck_dot`` adds the STUCK point marker."""
    present = [m for m in style.MODE_COLORS if m in set(modes)]
    return [
        Line2D([], [], color=style.mode_color(m), linewidth=2.2, label=style.MODE_NAMES[m],
               marker="o" if (stuck_dot and m == "stuck") else None, markersize=8)
        for m in present
    ]


def _event_handles(kinds) -> list:
    return [
        Line2D(
            [], [], linestyle="none", marker=style.EVENT_STYLES[k]["marker"],
            markerfacecolor=style.EVENT_STYLES[k]["color"], markeredgecolor="white",
            markersize=7, label=style.EVENT_STYLES[k]["label"],
        )
        for k in style.EVENT_ORDER
        if k in set(kinds)
    ]


def _no_data(ax) -> None:
    ax.text(0.5, 0.5, "no samples", transform=ax.transAxes, ha="center", va="center",
            fontsize=style.FONT_LABEL, color="#777777")


def _title(fig, title: str, what: str) -> None:
    text = f"{title}  —  {what}" if title else what
    fig.suptitle(text, fontsize=style.FONT_TITLE)


# --- figures ---------------------------------------------------------------------------


def plot_histories(
    timeseries: pd.DataFrame,
    events: pd.DataFrame | None,
    info: Mapping[str, object] | None,
    path: str | Path,
) -> Path:
    """Time histories of displacement, velocity, acceleration and normal force.

    Four stacked panels sharing the time axis: ``x1`` and ``x2``; ``y1`` and ``y2``;
    ``a1`` and ``a2``; the bolster-wedge normal force ``N`` per wedge (README,
    *The model*, Forces and modes). STICK and STUCK intervals (contiguous runs of ``mode``) are shaded in their
    mode colours, impacts are marked on the displacement curve and as ticks along the
    bottom of every panel, thin vertical lines mark the start of each forcing period.

    Parameters
    ----------
    timeseries
        Dense samples of the orbit (columns ``t mode x1 y1 x2 y2 a1 a2 N``, optionally
        ``phase``).
    events
        Switching events (columns ``t event x1 y1 x2 y2``), may be empty or None.
    info
        ``title`` (structure strings such as ``P_{65^20 430}`` are typeset) and
        ``units`` (``"SI"`` or ``"dimensionless"``).
    path
        PNG file to write.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    title, units = _info(info)
    columns = _HISTORY_COLUMNS + (("phase",) if "phase" in timeseries.columns else ())
    ts = _samples(timeseries, columns)
    ev = _event_rows(events)
    t, mode = ts["t"].to_numpy(float), ts["mode"].to_numpy(str)

    fig = style.new_figure(9.0, 9.6)
    axes = fig.subplots(4, 1, sharex=True)
    panels = [
        ("displacement", ("x1", "x2"), "displacement"),
        ("velocity", ("y1", "y2"), "velocity"),
        ("acceleration", ("a1", "a2"), "acceleration"),
        ("normal force $N$ per wedge", ("N",), "force"),
    ]
    runs = _mode_runs(t, mode)
    periods = _period_starts(t, ts["phase"].to_numpy(float)) if "phase" in ts else []
    impacts = ev.loc[ev["event"] == "impact"]

    for ax, (name, cols, quantity) in zip(axes, panels):
        style.style_axes(ax)
        for run_mode, t0, t1 in runs:
            if run_mode in ("stick", "stuck"):
                ax.axvspan(t0, t1, color=style.mode_color(run_mode),
                           alpha=style.MODE_SHADE_ALPHA, linewidth=0, zorder=0)
        for tp in periods:
            ax.axvline(tp, **style.PERIOD_STYLE, zorder=1)
        if len(ts) == 0:
            _no_data(ax)
        for col, body in zip(cols, ("bolster", "wedge")):
            body_style = dict(style.BODY_STYLES[body])
            if col == "N":
                body_style["color"] = style.NORMAL_FORCE_COLOR
            ax.plot(t, ts[col].to_numpy(float), **body_style, zorder=3)
        if len(impacts):
            ax.plot(impacts["t"].to_numpy(float), np.zeros(len(impacts)), linestyle="none",
                    marker="|", markersize=9, markeredgewidth=1.4,
                    color=style.EVENT_STYLES["impact"]["color"],
                    transform=ax.get_xaxis_transform(), clip_on=False, zorder=4)
        ax.set_ylabel(style.axis_label(name, quantity, units), fontsize=style.FONT_LABEL)
        ax.margins(x=0)
    if len(impacts):
        axes[0].plot(impacts["t"].to_numpy(float), impacts["x1"].to_numpy(float),
                     linestyle="none", marker=style.EVENT_STYLES["impact"]["marker"],
                     markersize=4.5, markerfacecolor=style.EVENT_STYLES["impact"]["color"],
                     markeredgecolor="white", markeredgewidth=0.5, zorder=5)
    if len(ts) == 0:
        axes[-1].set_xlim(0.0, 1.0)
    axes[-1].set_xlabel(style.axis_label("time $t$", "time", units),
                        fontsize=style.FONT_LABEL)

    handles = [
        Line2D([], [], **style.BODY_STYLES["bolster"], label="bolster $x_1, y_1, a_1$"),
        Line2D([], [], **style.BODY_STYLES["wedge"], label="wedge $x_2, y_2, a_2$"),
    ]
    handles += [
        Patch(facecolor=style.mode_color(m), alpha=style.MODE_SHADE_ALPHA + 0.15,
              label=style.MODE_NAMES[m])
        for m in ("stick", "stuck")
        if m in set(mode)
    ]
    if len(impacts):
        handles.append(Line2D([], [], linestyle="none", marker="|", markersize=9,
                              markeredgewidth=1.4, color=style.EVENT_STYLES["impact"]["color"],
                              label="impact"))
    if len(periods):
        handles.append(Line2D([], [], **style.PERIOD_STYLE, label="forcing period start"))
    # below the axes: constrained layout does not stack a top legend under suptitle
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles),
               fontsize=style.FONT_LEGEND, frameon=False, handlelength=1.8,
               columnspacing=1.2)
    _title(fig, title, "time histories")
    return style.save_figure(fig, path)


def plot_phase_planes(
    timeseries: pd.DataFrame,
    events: pd.DataFrame | None,
    info: Mapping[str, object] | None,
    path: str | Path,
) -> Path:
    """Phase planes of the bolster ``(x1, y1)`` and of the wedge ``(x2, y2)``.

    The trajectory is coloured by mode (FREE / STICK / STUCK); velocity jumps at
    impacts are dotted; switching events are marked by kind at their (post-impact)
    state, as listed in ``events``.

    Parameters
    ----------
    timeseries
        Dense samples (columns ``t mode x1 y1 x2 y2``).
    events
        Switching events (columns ``t event x1 y1 x2 y2``), may be empty or None.
    info
        ``title`` and ``units`` (see :func:`plot_histories`).
    path
        PNG file to write.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    title, units = _info(info)
    ts = _samples(timeseries, _PHASE_COLUMNS)
    ev = _event_rows(events)
    t, mode = ts["t"].to_numpy(float), ts["mode"].to_numpy(str)

    fig = style.new_figure(10.5, 4.9)
    axes = fig.subplots(1, 2)
    bodies = [("bolster", "x1", "y1", "1"), ("wedge", "x2", "y2", "2")]
    for ax, (body, xc, yc, k) in zip(axes, bodies):
        style.style_axes(ax)
        ax.axhline(0.0, color="#BBBBBB", linewidth=0.7, zorder=1)
        xs, ys = ts[xc].to_numpy(float), ts[yc].to_numpy(float)
        _draw_segments(ax, _segments(xs, ys, t, mode))
        # a STUCK interval is a single point of the phase plane: draw it as a dot
        stuck = mode == "stuck"
        if stuck.any():
            ax.plot(xs[stuck], ys[stuck], linestyle="none", marker="o", markersize=11,
                    color=style.mode_color("stuck"), alpha=0.85, zorder=4)
        if len(ts) == 0:
            _no_data(ax)
        for kind in style.EVENT_ORDER:
            rows = ev.loc[ev["event"] == kind]
            if len(rows) == 0:
                continue
            st = style.EVENT_STYLES[kind]
            ax.plot(rows[xc].to_numpy(float), rows[yc].to_numpy(float), linestyle="none",
                    marker=st["marker"], markersize=6, markerfacecolor=st["color"],
                    markeredgecolor="white", markeredgewidth=0.6, zorder=5)
        ax.set_title(body, fontsize=style.FONT_LABEL + 1)
        ax.set_xlabel(style.axis_label(f"{body} displacement $x_{k}$", "displacement", units),
                      fontsize=style.FONT_LABEL)
        ax.set_ylabel(style.axis_label(f"{body} velocity $y_{k}$", "velocity", units),
                      fontsize=style.FONT_LABEL)
        ax.margins(0.05)

    handles = _mode_handles(mode, stuck_dot=True) + _event_handles(ev["event"])
    if (t[1:] <= t[:-1]).any():
        handles.append(Line2D([], [], **style.JUMP_STYLE, label="velocity jump"))
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncol=len(handles),
                   fontsize=style.FONT_LEGEND, frameon=False, handlelength=1.8,
                   columnspacing=1.2)
    _title(fig, title, "phase planes")
    return style.save_figure(fig, path)


def plot_friction_loop(
    timeseries: pd.DataFrame,
    info: Mapping[str, object] | None,
    path: str | Path,
) -> Path:
    """Wall friction force on one wedge against bolster displacement (hysteresis loop).

    The curve is coloured by mode; friction is zero in FREE flight, follows
    ``mu N cos(theta)`` opposing the motion in STICK and is the holding force in
    STUCK (README, *Forces and modes*). Arrows on each run show the direction of travel.

    Parameters
    ----------
    timeseries
        Dense samples (columns ``t mode x1 friction``).
    info
        ``title`` and ``units`` (see :func:`plot_histories`).
    path
        PNG file to write.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    title, units = _info(info)
    ts = _samples(timeseries, _FRICTION_COLUMNS)
    t, mode = ts["t"].to_numpy(float), ts["mode"].to_numpy(str)
    x, f = ts["x1"].to_numpy(float), ts["friction"].to_numpy(float)

    fig = style.new_figure(6.8, 5.0)
    ax = fig.subplots()
    style.style_axes(ax)
    ax.axhline(0.0, color="#BBBBBB", linewidth=0.7, zorder=1)
    _draw_segments(ax, _segments(x, f, t, mode), linewidth=1.8)
    _direction_arrows(ax, x, f, t, mode)
    if len(ts) == 0:
        _no_data(ax)
    ax.set_xlabel(style.axis_label("bolster displacement $x_1$", "displacement", units),
                  fontsize=style.FONT_LABEL)
    ax.set_ylabel(style.axis_label("wall friction force on one wedge $F$", "force", units),
                  fontsize=style.FONT_LABEL)
    ax.margins(0.06)
    handles = _mode_handles(mode)
    if handles:
        ax.legend(handles=handles, loc="best", fontsize=style.FONT_LEGEND, frameon=True,
                  framealpha=0.9, edgecolor="#DDDDDD")
    _title(fig, title, "friction loop")
    return style.save_figure(fig, path)


def _direction_arrows(ax, x, y, t, mode, min_points: int = 8) -> None:
    """One arrowhead in the middle of every run of one mode that moves visibly."""
    if len(x) < 2:
        return
    span = max(np.ptp(x[np.isfinite(x)]) if np.isfinite(x).any() else 0.0,
               np.ptp(y[np.isfinite(y)]) if np.isfinite(y).any() else 0.0)
    if span == 0.0:
        return
    breaks = np.flatnonzero((mode[1:] != mode[:-1]) | (t[1:] <= t[:-1])) + 1
    bounds = np.concatenate(([0], breaks, [len(x)]))
    for i0, i1 in zip(bounds[:-1], bounds[1:]):
        if i1 - i0 < min_points:
            continue
        mid = (i0 + i1) // 2
        step = max(1, (i1 - i0) // 25)
        j = min(mid + step, i1 - 1)
        p0, p1 = (x[mid], y[mid]), (x[j], y[j])
        if not np.all(np.isfinite(p0 + p1)) or p0 == p1:
            continue
        ax.annotate("", xy=p1, xytext=p0, zorder=4,
                    arrowprops={"arrowstyle": "-|>", "color": style.mode_color(mode[mid]),
                                "lw": 0, "mutation_scale": 14, "shrinkA": 0, "shrinkB": 0})


def write_orbit_figures(
    timeseries: pd.DataFrame,
    events: pd.DataFrame | None,
    info: Mapping[str, object] | None,
    folder: str | Path,
) -> list[Path]:
    """Write the three orbit figures of `wedgemc orbit` into ``folder``.

    Parameters
    ----------
    timeseries, events, info
        As for :func:`plot_histories`.
    folder
        Output folder (created if missing).

    Returns
    -------
    list of pathlib.Path
        ``histories.png``, ``phase_planes.png``, ``friction_loop.png`` in ``folder``.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    return [
        plot_histories(timeseries, events, info, folder / "histories.png"),
        plot_phase_planes(timeseries, events, info, folder / "phase_planes.png"),
        plot_friction_loop(timeseries, info, folder / "friction_loop.png"),
    ]
