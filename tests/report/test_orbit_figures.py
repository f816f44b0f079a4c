"""Tests of the orbit figures (wedgemc.report.orbit_figures) and their style helpers."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.image import imread

from wedgemc.report import orbit_figures as of
from wedgemc.report import style

M1, M2, E_RESTITUTION = 3.0, 1.0, 0.6
MU, THETA = 0.4, np.radians(37.5)
TS_COLUMNS = ["t", "phase", "mode", "x1", "y1", "x2", "y2", "a1", "a2", "N", "friction"]
EV_COLUMNS = ["t", "phase", "event", "label", "x1", "y1", "x2", "y2", "N", "y1_pre", "y2_pre"]


# --- a synthetic but physically shaped orbit ---------------------------------------------


def _impact(y1, y2):
    """Post-impact velocities (README, *Events and transitions*)."""
    d = M1 + 2 * M2
    y1p = ((M1 - 2 * M2 * E_RESTITUTION) * y1 + 2 * (1 + E_RESTITUTION) * M2 * y2) / d
    y2p = ((1 + E_RESTITUTION) * M1 * y1 + (2 * M2 - E_RESTITUTION * M1) * y2) / d
    return y1p, y2p


class _Builder:
    """Appends polynomial pieces (in local time s) and the events between them."""

    def __init__(self):
        self.t = 0.0
        self.pieces: list[pd.DataFrame] = []
        self.events: list[dict] = []

    def piece(self, mode, duration, p1, p2=None, n_force=None, friction_sign=0.0, n=120):
        s = np.linspace(0.0, duration, n)
        p1 = np.polynomial.Polynomial(p1)
        p2 = p1 if p2 is None else np.polynomial.Polynomial(p2)
        normal = np.zeros(n) if n_force is None else n_force(s / duration)
        if callable(friction_sign):
            sign = friction_sign(s / duration)
        else:
            sign = friction_sign
        frame = pd.DataFrame(
            {
                "t": self.t + s,
                "mode": mode,
                "x1": p1(s), "y1": p1.deriv()(s), "x2": p2(s), "y2": p2.deriv()(s),
                "a1": p1.deriv(2)(s), "a2": p2.deriv(2)(s),
                "N": normal, "friction": sign * MU * np.cos(THETA) * normal,
            }
        )
        if mode == "stuck":
            frame[["y1", "y2", "a1", "a2"]] = 0.0
        self.pieces.append(frame)
        self.t += duration
        return frame.iloc[-1]

    def event(self, kind, label, row, **extra):
        self.events.append({"t": self.t, "event": kind, "label": label,
                            **{k: row[k] for k in ("x1", "y1", "x2", "y2", "N")},
                            "y1_pre": np.nan, "y2_pre": np.nan, **extra})


def synthetic_orbit(periods: int = 2):
    """A periodic orbit shaped like P_{65^3 430}: separation, free flight, chatter of
    impacts, capture moving down, stuck, stick moving up to separation."""
    b = _Builder()
    x_sep, v_sep = 0.02, 0.35
    for _ in range(periods):
        # 4: free flight from separation; the wedge falls behind and the gap closes again
        c1, c2, d4 = 1.6, 3.2, 0.9
        beta = 0.5 * (c2 - c1) / d4
        end = b.piece("free", d4, [x_sep, v_sep, -0.5 * c1], [x_sep, v_sep, -0.5 * c2, beta])
        x, y1, y2 = end["x1"], end["y1"], end["y2"]
        # 5^3: chatter, each impact followed by a short arc
        for k in range(3):
            y1p, y2p = _impact(y1, y2)
            b.event("impact", 5, {"x1": x, "y1": y1p, "x2": x, "y2": y2p, "N": 0.0},
                    y1_pre=y1, y2_pre=y2)
            a1c, a2c = -6.0, 2.0
            dur = 2 * (y1p - y2p) / (a2c - a1c)
            end = b.piece("free", dur, [x, y1p, 0.5 * a1c], [x, y2p, 0.5 * a2c], n=40)
            x, y1, y2 = end["x1"], end["y1"], end["y2"]
        # impact + capture: 6, stick moving down to zero velocity
        y1p, y2p = _impact(y1, y2)
        b.event("impact", 6, {"x1": x, "y1": y1p, "x2": x, "y2": y2p, "N": 0.0},
                y1_pre=y1, y2_pre=y2)
        yc = (M1 * y1p + 2 * M2 * y2p) / (M1 + 2 * M2)
        ac = 2.5
        d6 = -yc / ac
        n6 = lambda u: 4.0 + 6.0 * u  # noqa: E731
        b.event("capture", 6, {"x1": x, "y1": yc, "x2": x, "y2": yc, "N": n6(0.0)})
        end = b.piece("stick", d6, [x, yc, 0.5 * ac], n_force=n6, friction_sign=1.0)
        # 0: stuck, the holding friction reverses
        b.event("zero_velocity", 0, end)
        xz = end["x1"]
        end = b.piece("stuck", 0.8, [xz], n_force=lambda u: 10.0 - 4.0 * u,
                      friction_sign=lambda u: 1.0 - 2.0 * u)
        # 3: stick up from rest to separation at (x_sep, v_sep), cubic Hermite
        b.event("release", 3, end)
        du = 0.5
        dx = x_sep - xz
        c2h = (3 * dx - v_sep * du) / du**2
        c3h = (v_sep * du - 2 * dx) / du**3
        b.piece("stick", du, [xz, 0.0, c2h, c3h], n_force=lambda u: 6.0 * (1 - u**2),
                friction_sign=-1.0)
        b.event("separation", 4, {"x1": x_sep, "y1": v_sep, "x2": x_sep, "y2": v_sep,
                                  "N": 0.0})
    ts = pd.concat(b.pieces, ignore_index=True)
    period = b.t / periods
    omega = 2 * np.pi / period
    ts["phase"] = np.mod(omega * ts["t"], 2 * np.pi)
    ev = pd.DataFrame(b.events)
    ev["phase"] = np.mod(omega * ev["t"], 2 * np.pi)
    return ts[TS_COLUMNS], ev[EV_COLUMNS]


INFO = {"title": "P_{65^3 430}  period 1  periodic", "units": "SI"}


@pytest.fixture(scope="module")
def orbit():
    return synthetic_orbit()


def _assert_png(path: Path, min_std: float = 0.02) -> None:
    assert path.is_file() and path.suffix == ".png"
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    image = imread(path)
    assert image.ndim == 3 and image.shape[0] > 400 and image.shape[1] > 400
    assert float(np.std(image[..., :3])) > min_std, "figure looks blank"


# --- the synthetic orbit is what the figures expect ----------------------------------------


def test_synthetic_orbit_is_shaped_like_the_integrator_output(orbit):
    ts, ev = orbit
    assert list(ts.columns) == TS_COLUMNS and list(ev.columns) == EV_COLUMNS
    assert set(ts["mode"]) == {"free", "stick", "stuck"}
    assert (ts["x1"] - ts["x2"] >= -1e-12).all()
    assert (np.diff(ts["t"]) >= 0).all() and (np.diff(ts["t"]) == 0).any()
    assert set(ev["event"]) == {"impact", "capture", "zero_velocity", "release", "separation"}


# --- files -----------------------------------------------------------------------------------


def test_write_orbit_figures_writes_three_pngs(orbit, tmp_path):
    ts, ev = orbit
    paths = of.write_orbit_figures(ts, ev, INFO, tmp_path / "out")
    assert [p.name for p in paths] == ["histories.png", "phase_planes.png", "friction_loop.png"]
    for p in paths:
        _assert_png(p)


@pytest.mark.parametrize("function", ["plot_histories", "plot_phase_planes"])
def test_accepts_empty_events(orbit, tmp_path, function):
    ts, ev = orbit
    for i, events in enumerate([ev.iloc[0:0], pd.DataFrame(), None]):
        path = getattr(of, function)(ts, events, INFO, tmp_path / f"{function}{i}.png")
        _assert_png(path)


def test_single_mode_timeseries(tmp_path):
    t = np.linspace(0.0, 6.0, 800)
    ts = pd.DataFrame({
        "t": t, "phase": np.mod(2.0 * t, 2 * np.pi), "mode": "free",
        "x1": 0.1 + 0.05 * np.sin(2 * t), "y1": 0.1 * np.cos(2 * t),
        "a1": -0.2 * np.sin(2 * t), "x2": 0.02 * np.sin(3 * t), "y2": 0.06 * np.cos(3 * t),
        "a2": -0.18 * np.sin(3 * t), "N": 0.0, "friction": 0.0,
    })
    empty = pd.DataFrame(columns=EV_COLUMNS)
    info = {"title": "aperiodic", "units": "dimensionless"}
    for p in of.write_orbit_figures(ts, empty, info, tmp_path):
        _assert_png(p)


def test_stuck_only_timeseries(tmp_path):
    t = np.linspace(0.0, 3.0, 300)
    ts = pd.DataFrame({
        "t": t, "phase": np.mod(2.0 * t, 2 * np.pi), "mode": "stuck",
        "x1": -0.3, "y1": 0.0, "x2": -0.3, "y2": 0.0, "a1": 0.0, "a2": 0.0,
        "N": 5.0 + np.cos(2 * t), "friction": 2.0 * np.cos(2 * t),
    })
    for p in of.write_orbit_figures(ts, None, {"title": "NM", "units": "SI"}, tmp_path):
        _assert_png(p, min_std=0.01)


def test_empty_timeseries_still_writes_figures(tmp_path):
    ts = pd.DataFrame(columns=TS_COLUMNS)
    for p in of.write_orbit_figures(ts, None, {}, tmp_path):
        _assert_png(p, min_std=0.005)


def test_missing_column_is_a_clear_error(orbit, tmp_path):
    ts, ev = orbit
    with pytest.raises(ValueError, match="friction"):
        of.plot_friction_loop(ts.drop(columns="friction"), INFO, tmp_path / "f.png")
    with pytest.raises(ValueError, match="units"):
        of.plot_histories(ts, ev, {"units": "imperial"}, tmp_path / "h.png")


def test_figures_can_be_drawn_from_threads(orbit, tmp_path):
    ts, ev = orbit
    errors: list[BaseException] = []

    def work(i):
        try:
            of.plot_phase_planes(ts, ev, INFO, tmp_path / f"p{i}.png")
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(3)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors
    for i in range(3):
        _assert_png(tmp_path / f"p{i}.png")


# --- helpers ------------------------------------------------------------------------------


def test_mode_runs_split_at_one_sided_samples():
    t = np.array([0.0, 1.0, 1.0, 2.0, 2.0, 3.0])
    mode = np.array(["free", "free", "stick", "stick", "stuck", "stuck"])
    assert of._mode_runs(t, mode) == [("free", 0.0, 1.0), ("stick", 1.0, 2.0),
                                      ("stuck", 2.0, 3.0)]


def test_period_starts_found_from_phase_wraps():
    t = np.linspace(0.0, 10.0, 1001)
    omega = 2.0
    starts = of._period_starts(t, np.mod(omega * t, 2 * np.pi))
    np.testing.assert_allclose(starts, 2 * np.pi / omega * np.arange(1, 4), atol=1e-9)


@pytest.mark.parametrize(
    ("structure", "expected"),
    [
        ("P_{5}", "$P_{5}$"),
        ("P_{5^6}", "$P_{5^{6}}$"),
        ("P_{65^20 430}", r"$P_{65^{20}\,430}$"),
        ("P_{65^n 43020}", r"$P_{65^{n}\,43020}$"),
        ("P_{210}", "$P_{210}$"),
        ("P_{5^3 4^2 0}", r"$P_{5^{3}\,4^{2}\,0}$"),
        ("NM", "NM"),
        ("{4:3, 5:199}", "{4:3, 5:199}"),
        ("aperiodic", "aperiodic"),
        ("P_{x$y}", r"P_{x\$y}"),
    ],
)
def test_structure_mathtext(structure, expected):
    assert style.structure_mathtext(structure) == expected


def test_structure_mathtext_renders():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    samples = ["P_{5}", "P_{5^6}", "P_{65^20 430}", "P_{65^n 43020}", "NM",
               "{4:3, 5:199}", "aperiodic", "P_{65^20 430}  period 1  periodic"]
    fig = Figure()
    canvas = FigureCanvasAgg(fig)
    for i, s in enumerate(samples):
        fig.text(0.05, 0.9 - 0.1 * i, style.title_mathtext(s))
    canvas.draw()  # raises ValueError on invalid mathtext


def test_title_mathtext_keeps_plain_text():
    assert (style.title_mathtext("P_{65^20 430}  period 1  periodic")
            == r"$P_{65^{20}\,430}$  period 1  periodic")
    assert style.title_mathtext("cost $5") == r"cost \$5"


def test_axis_label_units():
    assert style.axis_label("x", "velocity", "SI") == "x (m/s)"
    assert style.axis_label("x", "velocity", "dimensionless") == "x (–)"
    assert style.mode_color("STICK") == style.MODE_COLORS["stick"]
