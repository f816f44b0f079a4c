"""Plain records produced by the reference integrator: events, mappings, pieces, run."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from wedgemc.model.params import Parameters
from wedgemc.contract.records import LABEL_PENDING, MappingLabel
from wedgemc.contract.settings import IntegrateSettings
from wedgemc.contract.status import EventKind, Mode
from wedgemc.reference.settling import SettlingOutcome



@dataclass
class MappingRecord:
    """One mapping (segment between two events, README, *Mapping labels*).

    ``label`` is set when the mapping starts (FREE: 4 or 5; STUCK: 0) or, for STICK,
    when it ends (1/3 up; 2/6/7 down), since the label depends on how it ends.
    """

    label: int
    mode: Mode
    direction: int
    start_kind: str  # initial | impact | capture | separation | zero_velocity | release
    t_start: float
    period_index: int  # global forcing-period index j of the start (t0 + j T <= t_start)


@dataclass
class EventRecord:
    """One switching event. Velocities at an impact are post-impact (pre-impact beside)."""

    t: float
    period_index: int
    phase: float
    kind: EventKind
    mapping_index: int  # the mapping that starts at this event (its label is the event's label)
    x1: float
    y1: float
    x2: float
    y2: float
    normal_force: float
    y1_pre: float = math.nan
    y2_pre: float = math.nan


@dataclass
class Piece:
    """The closed-form flow between two consecutive instants, kept for dense output.

    ``segments`` holds (bolster, wedge) segments in FREE, the common segment in STICK,
    nothing in STUCK (``stuck_x`` is the position then). Local times are relative to
    ``t_anchor`` (the absolute time at which the segments were anchored).
    """

    mode: Mode
    direction: int
    t_anchor: float
    t_start: float
    t_end: float
    segments: tuple
    stuck_x: float = 0.0


@dataclass
class ReferenceRun:
    """Everything the reference integrator records for one instance.

    The arrays follow the classifier's inputs (``wedgemc.classify``): stroboscopic
    states at ``t_ref + n T`` (n = 0..R) and per-forcing-period accumulators of the
    record window (index n covers ``[t_ref + n T, t_ref + (n+1) T)``).
    """

    params: Parameters
    settings: IntegrateSettings
    period: float
    t_ref: float
    detection_step: float
    strobe_mode: np.ndarray
    strobe_state: np.ndarray
    stuck_time: np.ndarray
    stick_time: np.ndarray
    impacts: np.ndarray
    friction_work_up: np.ndarray
    friction_work_down: np.ndarray
    x1_min: float = math.inf
    x1_max: float = -math.inf
    accel1_min: float = math.inf
    accel1_max: float = -math.inf
    diverged: bool = False
    event_overflow: bool = False
    label_at_window_start: int = LABEL_PENDING
    mappings: list[MappingRecord] = field(default_factory=list)
    events: list[EventRecord] = field(default_factory=list)
    pieces: list[Piece] = field(default_factory=list)
    total_events: int = 0
    #: Forcing periods integrated before the record window (``t_ref = t0 + transient_used T``).
    transient_used: int = 0
    #: The settling rule's verdict (``"auto"`` transient only, else ``None``).
    settling: SettlingOutcome | None = None
    #: Closed-form evaluations (one segment at one time) spent locating events, whole run.
    closed_form_evaluations: int = 0
    #: Detection steps per forcing period of the refined grid (needed, whether used or not).
    steps_per_period: int = 0
    #: The grid exceeds ``[integrate] max_steps_per_period``: nothing was integrated.
    grid_capped: bool = False

    @property
    def window_mapping_labels(self) -> np.ndarray:
        """Labels of the mappings that start in the record window, in order."""
        return np.array([m.label for m in self._window_mappings()], dtype=np.int64)

    @property
    def window_mapping_periods(self) -> np.ndarray:
        """Window period index n (0..R-1) in which each window mapping starts."""
        first = self.transient_used
        return np.array([m.period_index - first for m in self._window_mappings()], dtype=np.int64)

    def _window_mappings(self) -> list[MappingRecord]:
        first = self.transient_used
        last = first + self.settings.record_periods
        return [m for m in self.mappings if first <= m.period_index < last]

    @property
    def stuck_whole_window(self) -> bool:
        """STUCK at t_ref and no event in the window (``no_motion``, README, *Statuses and structures*)."""
        return (
            int(self.strobe_mode[0]) == Mode.STUCK
            and len(self._window_mappings()) == 0
            and self.label_at_window_start == MappingLabel.STUCK
        )
