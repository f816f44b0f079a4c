"""One instance in full: :func:`simulate` and the data behind ``wedgemc orbit``.

:func:`simulate` integrates one suspension instance, classifies its attractor and
returns an :class:`OrbitResult` with the summary fields of ``wedgemc orbit --json``,
the switching events of the record window and, on request, a dense time series of
the last forcing periods (both one-sided values at every switching instant), from
which the orbit figures are drawn.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from wedgemc.classify import classify_instance
from wedgemc.classify.verdict import grid_capped_columns, settling_columns
from wedgemc.contract.timing import CLOCK
from wedgemc.model.coefficients import Coefficients
from wedgemc.model.initial import InitialState, static_equilibrium
from wedgemc.model.params import Parameters
from wedgemc.reference.integrator import integrate_reference
from wedgemc.reference.records import ReferenceRun
from wedgemc.contract.settings import ClassifySettings, IntegrateSettings, coerce_settings
from wedgemc.contract.status import EventKind, Mode, Status

#: Columns of ``events.parquet`` (README, *Commands*, ``wedgemc orbit``).
EVENT_COLUMNS = ("t", "phase", "event", "code", "label", "x1", "y1", "x2", "y2", "N", "y1_pre", "y2_pre")
#: Columns of ``timeseries.parquet``.
TIMESERIES_COLUMNS = ("t", "phase", "mode", "x1", "y1", "x2", "y2", "a1", "a2", "N", "friction")
#: Summary fields of ``wedgemc orbit --json`` (besides ``events``).
SUMMARY_FIELDS = (
    "structure", "structure_family", "period", "status", "n_impacts", "stuck_fraction",
    "stick_fraction", "friction_work_up", "friction_work_down", "x1_min", "x1_max",
    "accel1_min", "accel1_max", "stuck_prone", "self_locking", "transient_used", "contraction",
    "status_reason",
)


@dataclass
class OrbitResult:
    """Result of :func:`simulate`.

    Attributes
    ----------
    summary
        The instance columns (``structure``, ``period``, ``status``, fractions, works,
        extremes, ``stuck_prone``, ``self_locking``) and ``word`` (application order).
    events
        Switching events of the record window (:data:`EVENT_COLUMNS`), time ordered.
    mappings
        Labelled mappings that start in the window: ``label``, ``mode``, ``t_start``.
    timeseries
        Dense samples of the last ``periods`` forcing periods (:data:`TIMESERIES_COLUMNS`),
        or ``None`` when not asked for.
    params, initial, integrate, classify
        What was run.
    """

    summary: dict[str, Any]
    events: pd.DataFrame
    mappings: pd.DataFrame
    timeseries: pd.DataFrame | None
    params: Parameters
    initial: InitialState
    integrate: IntegrateSettings
    classify: ClassifySettings
    engine: str = "reference"
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def t_ref(self) -> float:
        """Start of the record window: ``t0 + transient_used T``."""
        return self.initial.t0 + int(self.summary["transient_used"]) * self.params.period

    def last_period_events(self) -> pd.DataFrame:
        """Events of the attractor's last period (p forcing periods; 1 if not periodic)."""
        span = max(int(self.summary["period"]), 1)
        t_end = self.t_ref + self.integrate.record_periods * self.params.period
        start = t_end - span * self.params.period
        return self.events[(self.events["t"] >= start - 1e-12 * abs(start)) & (self.events["t"] < t_end)]

    def to_json_dict(self) -> dict[str, Any]:
        """The object printed by ``wedgemc orbit --json``."""
        out: dict[str, Any] = {key: _plain(self.summary[key]) for key in SUMMARY_FIELDS}
        out["word"] = [int(v) for v in self.summary.get("word", ())]
        out["engine"] = self.engine
        out["parameters"] = self.params.as_dict()
        out["initial"] = self.initial.as_dict()
        out["events"] = [
            {key: _plain(value) for key, value in row.items()}
            for row in self.last_period_events().to_dict(orient="records")
        ]
        out.update({key: _plain(value) for key, value in self.extra.items()})
        return out


def _plain(value: Any) -> Any:
    """JSON-friendly scalar (NaN -> None, NumPy scalars -> Python)."""
    if isinstance(value, (np.generic,)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def simulate_reference(params: Parameters, initial: InitialState, periods: int | str | None,
                       integrate: IntegrateSettings, classify: ClassifySettings,
                       samples_per_period: int = 400) -> OrbitResult:
    """:func:`simulate` on the pure-Python reference integrator."""
    # The window of an auto transient starts where the settling rule says: keep its pieces.
    keep_from = initial.t0 + (0 if integrate.auto_transient else integrate.transient_periods) * params.period
    with CLOCK.measure("kernel"):  # the reference integrator is this engine's kernel
        run = integrate_reference(params, initial, integrate,
                                  keep_pieces_from=None if periods is None else keep_from, classify=classify)
    t_end = run.t_ref + integrate.record_periods * params.period
    with CLOCK.measure("classification"):
        summary = classify_run(run, classify)
    if classify.accelerate and summary["status"] == Status.CONVERGING.label:
        from wedgemc.orbits.accelerate import accelerate_converging

        summary = accelerate_converging(run, summary, classify, classify_run)
    timeseries = None
    if periods is not None:
        span = resolve_periods(periods, summary, integrate)
        timeseries = dense_timeseries(params, initial.t0, run.pieces, t_end - span * params.period, t_end,
                                      samples_per_period)
    return OrbitResult(
        summary=summary, events=events_frame(run), mappings=mappings_frame(run), timeseries=timeseries,
        params=params, initial=initial, integrate=integrate, classify=classify, engine="reference",
    )


def resolve_periods(periods: int | str, summary: Mapping[str, Any], integrate: IntegrateSettings) -> int:
    """Number of forcing periods to sample: ``"auto"`` is two attractor periods (>= 2)."""
    if periods == "auto":
        periods = max(2, 2 * int(summary["period"]))
    if isinstance(periods, bool) or not isinstance(periods, int) or periods < 1:
        from wedgemc.errors import ConfigError

        raise ConfigError("periods", periods, "an integer >= 1 or 'auto'")
    return min(periods, integrate.record_periods)


def classify_run(run: ReferenceRun, classify: ClassifySettings) -> dict[str, Any]:
    """Instance columns of a reference run (the shared classifier, README, *Statuses and structures*).

    With the settling columns of :func:`wedgemc.classify.verdict.settling_columns`
    (``transient_used``, ``contraction``, ``status_reason``; ``converging`` where it applies).
    """
    if run.grid_capped:
        return grid_capped_columns(run.steps_per_period, run.settings.max_steps_per_period, run.params.self_locking)
    summary = classify_instance(
        run.strobe_mode, run.strobe_state, run.window_mapping_labels, run.window_mapping_periods,
        run.stuck_time, run.stick_time, run.impacts, run.friction_work_up, run.friction_work_down,
        run.x1_min, run.x1_max, run.accel1_min, run.accel1_max,
        diverged=run.diverged, event_overflow=run.event_overflow,
        stuck_whole_window=run.stuck_whole_window, max_period=classify.max_period,
        periodicity_tol=classify.periodicity_tol, record_periods=run.settings.record_periods,
        forcing_period=run.period, label_at_window_start=run.label_at_window_start,
    )
    summary["self_locking"] = run.params.self_locking
    outcome = run.settling
    verdict = settling_columns(
        summary["status"], summary["period"], run.transient_used, auto=outcome is not None,
        event_overflow=run.event_overflow, max_period=classify.max_period,
        settled=bool(outcome and outcome.settled),
        contraction=outcome.contraction if outcome is not None else math.nan,
        periods_needed=outcome.periods_needed if outcome is not None else 0)
    if verdict["status"] != summary["status"]:
        summary["structure_family"] = verdict["status"]
    summary.update(verdict)
    return summary


def events_frame(run: ReferenceRun) -> pd.DataFrame:
    """The window's switching events as a DataFrame (:data:`EVENT_COLUMNS`)."""
    labels = [run.mappings[e.mapping_index].label for e in run.events]
    data = {
        "t": [e.t for e in run.events],
        "phase": [e.phase for e in run.events],
        "event": [EventKind(e.kind).label for e in run.events],
        "code": [EventKind(e.kind).code for e in run.events],
        "label": np.array(labels, dtype=np.int32),
        "x1": [e.x1 for e in run.events], "y1": [e.y1 for e in run.events],
        "x2": [e.x2 for e in run.events], "y2": [e.y2 for e in run.events],
        "N": [e.normal_force for e in run.events],
        "y1_pre": [e.y1_pre for e in run.events], "y2_pre": [e.y2_pre for e in run.events],
    }
    frame = pd.DataFrame(data, columns=list(EVENT_COLUMNS))
    return frame.astype({c: float for c in EVENT_COLUMNS if c not in ("event", "code", "label")})


def mappings_frame(run: ReferenceRun) -> pd.DataFrame:
    """Labelled mappings that start in the record window."""
    first = run.transient_used
    rows = [m for m in run.mappings if first <= m.period_index < first + run.settings.record_periods]
    return pd.DataFrame({
        "label": np.array([m.label for m in rows], dtype=np.int32),
        "mode": [Mode(m.mode).name.lower() for m in rows],
        "direction": np.array([m.direction for m in rows], dtype=np.int32),
        "start": [m.start_kind for m in rows],
        "t_start": np.array([m.t_start for m in rows], dtype=float),
    })


def dense_timeseries(params: Parameters, t0: float, pieces: list, t_start: float, t_end: float,
                     samples_per_period: int) -> pd.DataFrame:
    """Sample closed-form pieces on ``[t_start, t_end]`` (both one-sided values at each event).

    ``pieces`` are :class:`~wedgemc.reference.records.Piece` records of a run started at
    ``t0`` (from the reference integrator, or rebuilt from an engine's events).
    """
    co = Coefficients.from_params(params)
    omega = params.Omega
    period = params.period
    base_phase = math.fmod(omega * t0, 2.0 * math.pi)
    spacing = period / samples_per_period
    chunks: list[pd.DataFrame] = []
    for piece in pieces:
        left, right = max(piece.t_start, t_start), min(piece.t_end, t_end)
        if right < left:
            continue
        count = max(2, int(math.ceil((right - left) / spacing)) + 1)
        times = np.linspace(left, right, count)
        taus = times - piece.t_anchor
        # Phase from the period-relative time, as the integrator computes it.
        phases = base_phase + omega * ((times - t0) % period)
        cos_phases = np.cos(phases)
        if piece.mode == Mode.FREE:
            bolster, wedge = piece.segments
            x1, y1, a1 = bolster.states(taus)
            x2, y2, a2 = wedge.states(taus)
            normal = friction = np.zeros_like(times)
        elif piece.mode == Mode.STICK:
            x1, y1, a1 = piece.segments[0].states(taus)
            x2, y2, a2 = x1, y1, a1
            gx, gy, g0, gq = co.separation
            factor = co.normal_up if piece.direction > 0 else co.normal_down
            normal = factor * (gx * x1 + gy * y1 + g0 + gq * cos_phases)
            friction = -piece.direction * params.mu * math.cos(params.theta) * normal
        else:
            x1 = x2 = np.full_like(times, piece.stuck_x)
            y1 = y2 = a1 = a2 = np.zeros_like(times)
            normal = np.array([co.stuck_normal_force(piece.stuck_x, c) for c in cos_phases])
            friction = np.array([co.wall_friction(piece.stuck_x, 0.0, c, 0.0, n) for c, n in zip(cos_phases, normal)])
        chunks.append(pd.DataFrame({
            "t": times, "phase": np.mod(phases, 2.0 * math.pi), "mode": Mode(piece.mode).name.lower(),
            "x1": x1, "y1": y1, "x2": x2, "y2": y2, "a1": a1, "a2": a2, "N": normal, "friction": friction,
        }))
    if not chunks:
        return pd.DataFrame({c: pd.Series(dtype=float) for c in TIMESERIES_COLUMNS})
    return pd.concat(chunks, ignore_index=True)[list(TIMESERIES_COLUMNS)]
