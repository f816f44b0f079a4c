"""Exact flow map from an arbitrary state: the building block of refinement and stability.

:func:`flow` integrates the model (README, *The model*) from a state given in any mode --
FREE ``(x1, y1, x2, y2)``, STICK ``(x, y)`` with its direction, STUCK ``(x)`` -- at any
time, for a whole number of forcing periods, and returns the final state, the mapping
labels traversed (the word, README, *Statuses and structures*) and a log of every switching event with the
states just before and just after it (the input of the saltation matrices of
:mod:`wedgemc.orbits.stability`).

It drives :class:`~wedgemc.reference.integrator.ReferenceIntegrator` unchanged: a subclass
replaces only how the run starts (the state is taken as given, never re-read as a
switching point, README, *Initial states*), how the periods are looped (no transient, no record
window bookkeeping that is not needed) and wraps the four transition methods to log the
switches. Window statistics (extremes, friction work) are switched off: a flow
evaluation is done many times per Newton iteration and needs none of them.

Time. A flow is anchored at a *section time* ``t_s``; the integrator keeps time as
(period index j, local time s) with ``t = t_s + j T + s``, so the forcing phase is
``Omega t_s + Omega s`` whatever j. A flow starts at local time ``start_offset`` of period
0 and ends at ``t_s + periods T`` -- on the section again, which is what the stroboscopic
map ``P^p`` needs (README, *Statuses and structures*: states at ``t_ref + n T``).

Reduced coordinates. Contact collapses dimensions (the dissertation's structural zeros):
a STICK state is ``(x, y)`` with ``x1 = x2 = x``, ``y1 = y2 = y``, a STUCK state is ``(x)``
with ``y = 0``. :meth:`FlowState.reduced` and :meth:`FlowState.from_reduced` convert.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from wedgemc.model.initial import InitialState
from wedgemc.model.params import Parameters
from wedgemc.reference.integrator import CLOSING_PERIODS, ReferenceIntegrator
from wedgemc.reference.records import LABEL_PENDING, EventRecord
from wedgemc.contract.records import MAPPING_LABELS, MappingLabel
from wedgemc.contract.settings import IntegrateSettings
from wedgemc.contract.status import EventKind, Mode

__all__ = ["FlowResult", "FlowState", "Switch", "flow", "label_mode", "reduced_dimension"]

#: Dimension of the reduced state in each mode (FREE 4, STICK 2, STUCK 1).
_DIMENSION = {Mode.FREE: 4, Mode.STICK: 2, Mode.STUCK: 1}


def reduced_dimension(mode: Mode) -> int:
    """Number of independent coordinates of a state in ``mode`` (4, 2 or 1)."""
    return _DIMENSION[Mode(mode)]


def label_mode(label: int) -> tuple[Mode, int]:
    """Mode and direction of the mapping with ``label`` (README, *Mapping labels* table).

    0 is STUCK; 1 and 3 are STICK moving up; 2, 6 and 7 STICK moving down; 4 and 5 FREE.
    """
    if label in MAPPING_LABELS:
        mapping = MappingLabel(label)
        return mapping.mode, mapping.direction
    raise ValueError(f"`label` = {label!r} is not allowed: expected a mapping label 0..7.")


@dataclass(frozen=True)
class FlowState:
    """A state of the model in one mode (README, *State and parameters*).

    Attributes
    ----------
    mode
        FREE, STICK or STUCK.
    direction
        STICK: +1 (moving up) or -1 (down); 0 in the other modes.
    x1, y1, x2, y2
        Full state; in STICK ``x2 = x1``, ``y2 = y1``; in STUCK also ``y1 = y2 = 0``.
    """

    mode: Mode
    direction: int
    x1: float
    y1: float
    x2: float
    y2: float

    def reduced(self) -> np.ndarray:
        """Independent coordinates: FREE ``(x1, y1, x2, y2)``, STICK ``(x, y)``, STUCK ``(x,)``."""
        if self.mode == Mode.FREE:
            return np.array([self.x1, self.y1, self.x2, self.y2])
        if self.mode == Mode.STICK:
            return np.array([self.x1, self.y1])
        return np.array([self.x1])

    @classmethod
    def from_reduced(cls, mode: Mode, values: np.ndarray, direction: int = 0) -> "FlowState":
        """Inverse of :meth:`reduced`.

        In STICK the direction is the sign of ``y``; ``direction`` is used only when
        ``y == 0`` (a state at zero velocity, whose direction the label decides).
        """
        v = [float(a) for a in np.asarray(values, dtype=float).ravel()]
        mode = Mode(mode)
        if len(v) != reduced_dimension(mode):
            raise ValueError(f"`values` has {len(v)} entries: a {mode.label} state has {reduced_dimension(mode)}.")
        if mode == Mode.FREE:
            return cls(mode, 0, v[0], v[1], v[2], v[3])
        if mode == Mode.STICK:
            sign = (1 if v[1] > 0 else -1) if v[1] != 0.0 else (direction or 1)
            return cls(mode, sign, v[0], v[1], v[0], v[1])
        return cls(mode, 0, v[0], 0.0, v[0], 0.0)

    def full(self) -> np.ndarray:
        """``(x1, y1, x2, y2)``."""
        return np.array([self.x1, self.y1, self.x2, self.y2])


@dataclass(frozen=True)
class Switch:
    """One switching event of a flow, with the states on both sides (README, *Events and transitions*).

    ``before`` carries the pre-impact velocities at an impact; an impact that ends in a
    capture is *one* switch from FREE to STICK/STUCK (the impact law and the joining are
    one reset). ``period_index`` and ``local_time`` locate it (``t = t_s + j T + s``);
    ``phase`` is ``Omega t`` (not reduced mod 2 pi).
    """

    kind: EventKind
    period_index: int
    local_time: float
    phase: float
    before: FlowState
    after: FlowState
    mapping_index: int


@dataclass
class FlowResult:
    """What :func:`flow` returns.

    Attributes
    ----------
    start, final
        State at the start and at ``t_s + periods T``.
    word
        Labels of the mappings that start at events during the flow, in application
        order (the mapping in force at the start is not counted: it started before).
        When no event happens at all, the label of the mapping in force (as
        :mod:`wedgemc.classify` does for an event-free periodic motion).
    switches
        Every switching event in time order (:class:`Switch`).
    events
        The integrator's event records (the event fields of README, *Commands*, `wedgemc orbit`; impact velocities
        post-impact, with ``y1_pre``/``y2_pre``).
    section_time, start_offset, periods
        The arguments of :func:`flow`.
    diverged, event_overflow
        Integrator flags; when either is set the final state is not meaningful.
    """

    start: FlowState
    final: FlowState
    word: tuple[int, ...]
    switches: list[Switch]
    events: list[EventRecord]
    section_time: float
    start_offset: float
    periods: int
    diverged: bool = False
    event_overflow: bool = False
    extra: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """Neither diverged nor out of event budget."""
        return not (self.diverged or self.event_overflow)

    @property
    def strobe_modes_match(self) -> bool:
        """The flow ends in the mode (and STICK direction) it started in."""
        return self.final.mode == self.start.mode and (
            self.start.mode != Mode.STICK or self.final.direction == self.start.direction)


class FlowIntegrator(ReferenceIntegrator):
    """:class:`ReferenceIntegrator` started from a given state and logging its switches.

    Only :meth:`start` (take the state as given), the period loop (:meth:`run_flow`), the
    statistics (off) and thin wrappers around the transitions (to log the switches) are
    replaced; event location and every transition rule are the reference integrator's.
    """

    def __init__(self, params: Parameters, state: FlowState, periods: int, settings: IntegrateSettings,
                 section_time: float, start_offset: float) -> None:
        # No transient; a window of `periods` (>= 2, IntegrateSettings' own minimum) so
        # that the integrator records the events of the whole flow.
        flow_settings = replace(settings, transient_periods=0, record_periods=max(int(periods), 2))
        anchor = InitialState(t0=section_time, x1=state.x1, y1=state.y1, x2=state.x2, y2=state.y2,
                              mode="free")
        super().__init__(params, anchor, flow_settings)
        self.start_state = state
        self.periods = int(periods)
        self.start_offset = float(start_offset)
        self.switches: list[Switch] = []
        self.logging = True

    # -- start from the state as given (not read as in README, *Initial states*) -----------------
    def start(self) -> None:
        st = self.start_state
        self.mode, self.direction = Mode(st.mode), int(st.direction)
        self.x1, self.y1, self.x2, self.y2 = st.x1, st.y1, st.x2, st.y2
        if self.mode != Mode.FREE:  # contact: one body, exactly
            self.x2, self.y2 = self.x1, self.y1
        if self.mode == Mode.STUCK:
            self.y1 = self.y2 = 0.0
        label = {Mode.FREE: 4, Mode.STUCK: 0}.get(self.mode, LABEL_PENDING)
        self.start_mapping(label, "initial")

    # -- statistics are not needed by a flow map ---------------------------------
    def track_extremes(self, *args, **kwargs) -> None:  # noqa: D102 - statistics off
        return None

    def accumulate_stick(self, *args, **kwargs) -> None:  # noqa: D102 - statistics off
        return None

    # -- switch log ----------------------------------------------------------------
    def _snapshot(self) -> FlowState:
        return FlowState(Mode(self.mode), int(self.direction), self.x1, self.y1, self.x2, self.y2)

    def _logged(self, kind: EventKind, transition, *args) -> None:
        if not self.logging or self.closing:
            transition(*args)
            return
        before = self._snapshot()
        s, j, phase = self.s, self.j, self.phase()
        transition(*args)
        self.switches.append(Switch(kind, j, s, phase, before, self._snapshot(), len(self.run.mappings) - 1))

    def impact(self) -> None:
        self._logged(EventKind.IMPACT, super().impact)

    def separate(self) -> None:
        self._logged(EventKind.SEPARATION, super().separate)

    def zero_velocity(self) -> None:
        self._logged(EventKind.ZERO_VELOCITY, super().zero_velocity)

    def release(self, direction: int) -> None:
        self._logged(EventKind.RELEASE, super().release, direction)

    # -- main loop -----------------------------------------------------------------
    def run_flow(self) -> FlowResult:
        self.start()
        run = self.run
        for j in range(self.periods):
            self.j, self.events_this_period = j, 0
            self.s = self.start_offset if j == 0 else 0.0
            self.integrate_period()
            if run.diverged or run.event_overflow:
                break
        final = self._snapshot()
        # The mapping in force at the end may be a STICK one whose label depends on how it
        # ends: integrate on (nothing recorded) until it ends, as the integrator does.
        if not (run.diverged or run.event_overflow) and self.current_mapping().label == LABEL_PENDING:
            self.closing = True
            for extra in range(CLOSING_PERIODS):
                self.j, self.s, self.events_this_period = self.periods + extra, 0.0, 0
                self.integrate_period()
                if self.current_mapping().label != LABEL_PENDING or run.diverged or run.event_overflow:
                    break
        self.resolve_pending_labels()
        labels = tuple(int(m.label) for m in run.mappings[1:])
        if not labels:  # no event at all: the word is the mapping in force (classify does the same)
            labels = (int(run.mappings[0].label),)
        return FlowResult(
            start=self.start_state, final=final, word=labels, switches=self.switches, events=list(run.events),
            section_time=self.initial.t0, start_offset=self.start_offset, periods=self.periods,
            diverged=run.diverged, event_overflow=run.event_overflow,
        )


def flow(params: Parameters, state: FlowState, periods: int = 1, *, section_time: float = 0.0,
         start_offset: float = 0.0, settings: IntegrateSettings | None = None) -> FlowResult:
    """Integrate from ``state`` at ``section_time + start_offset`` to ``section_time + periods T``.

    Parameters
    ----------
    params
        Model parameters (README, *State and parameters*).
    state
        The state at the start, in its mode (a STICK state needs its direction; it must
        satisfy the stick condition, README, *Forces and modes*, as a state on an orbit does).
    periods
        Forcing periods (>= 1); with ``start_offset = 0`` the flow lasts ``periods T``: it
        is the ``periods``-fold stroboscopic map of the section ``section_time + n T``.
    section_time
        Any time with the phase of the section (only ``Omega t_s mod 2 pi`` matters).
    start_offset
        Local time in ``[0, T)`` of the start after ``section_time`` (to bring a state
        from an event onto the section).
    settings
        ``[integrate]`` settings: the detection step, ``v_stick_tol`` and the event
        budget are used; transient and record lengths are ignored.

    Returns
    -------
    FlowResult
        Final state, word, switches and events.
    """
    if isinstance(periods, bool) or int(periods) != periods or periods < 1:
        raise ValueError(f"`periods` = {periods!r} is not allowed: expected an integer >= 1.")
    T = params.period
    if not 0.0 <= start_offset < T:
        raise ValueError(f"`start_offset` = {start_offset!r} is not allowed: expected a time in [0, T = {T!r}).")
    if state.mode == Mode.STICK and state.direction not in (-1, 1):
        raise ValueError(f"`state.direction` = {state.direction!r}: a STICK state needs +1 or -1.")
    integrator = FlowIntegrator(params, state, int(periods), settings or IntegrateSettings(), float(section_time),
                                float(start_offset))
    return integrator.run_flow()
