"""Typed per-instance state of the ensemble kernel, its codes, and the model's small formulas.

:class:`Instance` holds what the kernel reads once per instance from the constant matrix
(:mod:`wedgemc.engine.layout`); :class:`InstanceState` everything that changes while one
instance is integrated — the fields of ``wedgemc.reference.integrator.ReferenceIntegrator``
that are not output arrays. Between two forcing periods the state is fully described by
an :class:`InstanceState` plus the output arrays, which is what a chunked run saves and
restores. Stages receive the state as ``ti.template()`` (passed by reference).
"""


import taichi as ti

from wedgemc.contract import records as R
from wedgemc.contract.status import EventKind, Mode
from wedgemc.contract.tolerances import CLOSING_PERIODS  # noqa: F401 (part of the kernel's face)
from wedgemc.engine import layout as L

# The contract's codes and record columns as plain ints (Taichi folds them into the kernel as
# compile-time constants; written once, in wedgemc.contract).
FREE, STICK, STUCK = int(Mode.FREE), int(Mode.STICK), int(Mode.STUCK)
PENDING = R.KERNEL_LABEL_PENDING  # label of a STICK mapping whose end is not known yet
EV_IMPACT, EV_CAPTURE, EV_ZERO_VELOCITY, EV_RELEASE, EV_SEPARATION = (
    int(EventKind.IMPACT), int(EventKind.CAPTURE), int(EventKind.ZERO_VELOCITY), int(EventKind.RELEASE),
    int(EventKind.SEPARATION))
START_INITIAL, START_IMPACT, START_CAPTURE, START_SEPARATION, START_ZERO_VELOCITY, START_RELEASE = (
    int(R.StartKind.INITIAL), int(R.StartKind.IMPACT), int(R.StartKind.CAPTURE), int(R.StartKind.SEPARATION),
    int(R.StartKind.ZERO_VELOCITY), int(R.StartKind.RELEASE))
# Columns of the flag output.
FLAG_DIVERGED, FLAG_OVERFLOW, FLAG_WINDOW_LABEL, FLAG_MAPPINGS, FLAG_EVENTS, FLAG_EVENTS_LOST = (
    int(R.KernelFlag.DIVERGED), int(R.KernelFlag.OVERFLOW), int(R.KernelFlag.WINDOW_LABEL),
    int(R.KernelFlag.MAPPINGS), int(R.KernelFlag.EVENTS), int(R.KernelFlag.EVENTS_LOST))
FLAG_CLOSED_FORMS = int(R.KernelFlag.CLOSED_FORMS)
N_FLAGS = R.N_FLAGS
# Columns of the per-period accumulators.
ACC_STUCK, ACC_STICK, ACC_IMPACTS, ACC_WORK_UP, ACC_WORK_DOWN = (
    int(R.Accumulator.STUCK), int(R.Accumulator.STICK), int(R.Accumulator.IMPACTS), int(R.Accumulator.WORK_UP),
    int(R.Accumulator.WORK_DOWN))
N_ACC = R.N_ACCUMULATORS
# Columns of an event record.
EVENT_FIELDS = R.EVENT_FIELDS
N_EVENT_FIELDS = R.N_EVENT_FIELDS
# What ends an advance (the transition to apply at the current time); the kernel's own codes.
END_NONE, END_IMPACT, END_ZERO_VELOCITY, END_SEPARATION, END_RELEASE_UP, END_RELEASE_DOWN = 0, 1, 2, 3, 4, 5
END_INITIAL = 6  # the run's first transition: the initial state is read

I = L.INDEX
CB = L.COEFFICIENT_BASE
PB = L.PROPAGATOR_BASE
JB = L.JUMP_BASE


@ti.dataclass
class Instance:
    """Per-instance constants used all along the run (read once from the constant matrix)."""

    omega: ti.f64
    T: ti.f64
    h: ti.f64
    n_steps: ti.i32
    base_phase: ti.f64
    t0: ti.f64
    tol_v: ti.f64
    gx: ti.f64
    gy: ti.f64
    g0: ti.f64
    gq: ti.f64
    self_locking: ti.i32
    cos_step: ti.f64
    sin_step: ti.f64
    bound: ti.f64
    first_period: ti.i32  # the transient: first period of the record window
    end_period: ti.i32  # first period after the window
    record_periods: ti.i32
    max_events: ti.i32


@ti.dataclass
class InstanceState:
    """The mutable integration state of one instance (the reference integrator's fields)."""

    x1: ti.f64
    y1: ti.f64
    x2: ti.f64
    y2: ti.f64
    s: ti.f64  # local time in the forcing period
    j: ti.i32  # forcing-period index
    mode: ti.i32
    direction: ti.i32
    events_this_period: ti.i32
    closing: ti.i32  # past the window, only to close the last mapping
    running: ti.i32
    at_period_start: ti.i32
    pending: ti.i32  # a transition due before the next advance (reading the initial state, its impact)
    diverged: ti.i32
    overflow: ti.i32
    n_mappings: ti.i32
    n_events: ti.i32
    events_lost: ti.i32
    window_mapping: ti.i32  # index of the mapping in force at the window start
    window_label: ti.i32
    # The mapping in force (the newest entry of the mapping ring).
    cur_label: ti.i32
    cur_start: ti.i32
    cur_direction: ti.i32
    cur_period: ti.i32  # window period index of its start (-1: before the window)
    cur_first_event: ti.i32  # its first event record (patched with its label when it closes)
    closed_forms: ti.i32  # closed-form evaluations so far (one segment at one time; bench statistic)

#: Fields of :class:`InstanceState` in the columns of the state buffers of a chunked run.
REAL_STATE_FIELDS = ('x1', 'y1', 'x2', 'y2', 's')
INT_STATE_FIELDS = ('j', 'mode', 'direction', 'events_this_period', 'closing', 'running', 'at_period_start',
                    'pending', 'diverged', 'overflow', 'n_mappings', 'n_events', 'events_lost', 'window_mapping',
                    'window_label', 'cur_label', 'cur_start', 'cur_direction', 'cur_period', 'cur_first_event',
                    'closed_forms')


@ti.func
def save_state(st: ti.template(), real: ti.types.ndarray(), ints: ti.types.ndarray(), i: ti.i32):
    """Write the state to row ``i`` of the state buffers (exactly: f64 and i32 as they are)."""
    real[i, 0] = st.x1
    real[i, 1] = st.y1
    real[i, 2] = st.x2
    real[i, 3] = st.y2
    real[i, 4] = st.s
    ints[i, 0] = st.j
    ints[i, 1] = st.mode
    ints[i, 2] = st.direction
    ints[i, 3] = st.events_this_period
    ints[i, 4] = st.closing
    ints[i, 5] = st.running
    ints[i, 6] = st.at_period_start
    ints[i, 7] = st.pending
    ints[i, 8] = st.diverged
    ints[i, 9] = st.overflow
    ints[i, 10] = st.n_mappings
    ints[i, 11] = st.n_events
    ints[i, 12] = st.events_lost
    ints[i, 13] = st.window_mapping
    ints[i, 14] = st.window_label
    ints[i, 15] = st.cur_label
    ints[i, 16] = st.cur_start
    ints[i, 17] = st.cur_direction
    ints[i, 18] = st.cur_period
    ints[i, 19] = st.cur_first_event
    ints[i, 20] = st.closed_forms


@ti.func
def load_state(real: ti.types.ndarray(), ints: ti.types.ndarray(), i: ti.i32) -> InstanceState:
    """The state saved by :func:`save_state` in row ``i``."""
    st = InstanceState()
    st.x1 = real[i, 0]
    st.y1 = real[i, 1]
    st.x2 = real[i, 2]
    st.y2 = real[i, 3]
    st.s = real[i, 4]
    st.j = ints[i, 0]
    st.mode = ints[i, 1]
    st.direction = ints[i, 2]
    st.events_this_period = ints[i, 3]
    st.closing = ints[i, 4]
    st.running = ints[i, 5]
    st.at_period_start = ints[i, 6]
    st.pending = ints[i, 7]
    st.diverged = ints[i, 8]
    st.overflow = ints[i, 9]
    st.n_mappings = ints[i, 10]
    st.n_events = ints[i, 11]
    st.events_lost = ints[i, 12]
    st.window_mapping = ints[i, 13]
    st.window_label = ints[i, 14]
    st.cur_label = ints[i, 15]
    st.cur_start = ints[i, 16]
    st.cur_direction = ints[i, 17]
    st.cur_period = ints[i, 18]
    st.cur_first_event = ints[i, 19]
    st.closed_forms = ints[i, 20]
    return st


@ti.func
def load_instance(consts: ti.types.ndarray(), i: ti.i32, first_period: ti.i32, record_periods: ti.i32,
                  max_events: ti.i32) -> Instance:
    return Instance(
        omega=consts[i, I["Omega"]], T=consts[i, I["T"]], h=consts[i, I["h"]],
        n_steps=ti.cast(consts[i, I["n_steps"]], ti.i32), base_phase=consts[i, I["base_phase"]],
        t0=consts[i, I["t0"]], tol_v=consts[i, I["tol_v"]], gx=consts[i, I["sep_x"]], gy=consts[i, I["sep_y"]],
        g0=consts[i, I["sep_0"]], gq=consts[i, I["sep_q"]],
        self_locking=ti.cast(consts[i, I["self_locking"]] != 0.0, ti.i32),
        cos_step=consts[i, I["cos_step"]], sin_step=consts[i, I["sin_step"]], bound=consts[i, I["bound"]],
        first_period=first_period, end_period=first_period + record_periods, record_periods=record_periods,
        max_events=max_events)


@ti.func
def in_window(st: ti.template(), inst: ti.template()) -> ti.i32:
    """The reference's ``in_window and not closing``."""
    return (st.j >= inst.first_period) and (st.j < inst.end_period) and (st.closing == 0)


@ti.func
def phase(st: ti.template(), inst: ti.template()) -> ti.f64:
    return inst.base_phase + inst.omega * st.s


# ------------------------------------------------------------ the model's formulas
@ti.func
def accel(c: ti.f64, k: ti.f64, b: ti.f64, q: ti.f64, x: ti.f64, v: ti.f64, cos_phase: ti.f64) -> ti.f64:
    """Acceleration of ``x'' + c x' + k x = b + q cos(phase)``."""
    return b + q * cos_phase - c * v - k * x


@ti.func
def jerk_of(c: ti.f64, k: ti.f64, q: ti.f64, om: ti.f64, sin_phase: ti.f64, v: ti.f64, a: ti.f64) -> ti.f64:
    """Time derivative of :func:`accel` along a trajectory."""
    return -q * om * sin_phase - c * a - k * v


@ti.func
def acceleration(consts: ti.types.ndarray(), i: ti.i32, base: ti.i32, x: ti.f64, v: ti.f64,
                 cos_phase: ti.f64) -> ti.f64:
    """:func:`accel` of the dynamics whose coefficient block starts at column ``base``."""
    return accel(consts[i, base], consts[i, base + 1], consts[i, base + 2], consts[i, base + 3], x, v, cos_phase)


@ti.func
def separation_of(inst: ti.template(), x: ti.f64, y: ti.f64, cos_phase: ti.f64) -> ti.f64:
    """``a1f - a2f`` in contact (negative: the bodies keep pressing), ``Coefficients.separation_value``."""
    return inst.gx * x + inst.gy * y + inst.g0 + inst.gq * cos_phase


@ti.func
def separation_rate(inst: ti.template(), v: ti.f64, a: ti.f64, sin_phase: ti.f64) -> ti.f64:
    return inst.gx * v + inst.gy * a - inst.gq * inst.omega * sin_phase


@ti.func
def stick_label(direction: ti.i32, start_kind: ti.i32, ended_by: ti.i32) -> ti.i32:
    """Label of a STICK mapping from its direction, start and end (README, *Mapping labels*)."""
    label = 0
    if direction > 0:
        label = 1
        if ended_by == END_SEPARATION:
            label = 3
    else:
        if ended_by == END_SEPARATION:
            label = 7
        elif start_kind == START_CAPTURE:
            label = 6
        else:
            label = 2
    return label


@ti.func
def observe(extremes: ti.types.ndarray(), i: ti.i32, x_lo: ti.f64, x_hi: ti.f64, a_lo: ti.f64, a_hi: ti.f64):
    """Window extremes of the bolster displacement and acceleration (the reference's ``observe``)."""
    extremes[i, 0] = ti.min(extremes[i, 0], x_lo)
    extremes[i, 1] = ti.max(extremes[i, 1], x_hi)
    extremes[i, 2] = ti.min(extremes[i, 2], a_lo)
    extremes[i, 3] = ti.max(extremes[i, 3], a_hi)
