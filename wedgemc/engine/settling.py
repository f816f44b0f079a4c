"""Kernel stages of the ``"auto"`` transient: the settling rule, per instance, in fixed buffers.

A transcription of :class:`wedgemc.reference.settling.SettlingTracker` (README, *Settling:
the auto transient*): after every forcing period of the transient the stroboscopic state
and the period's range of ``x1`` (detection-grid and event values) are handed to
:func:`observe_period`, which updates the mismatches ``m_q`` for ``q = 1 .. q_max``, their
runs below the tolerance, the block maxima of the contraction estimate, and decides
whether the instance has settled. Everything lives in per-instance rows of ndarrays
(:data:`wedgemc.contract.records.SETTLING_BUFFERS`), so a chunked run resumes it exactly.

The verdict on the block maxima (contraction, periods still needed) is not computed here:
the host reads the history back (:func:`wedgemc.engine.records.settling_outcomes`).
"""


import taichi as ti

from wedgemc.engine.advance import load_propagator, propagate, rotate, scan_of
from wedgemc.engine.closed_form import make_segment, segment_state
from wedgemc.engine.kernel_state import STUCK

#: ``first`` of a tracker whose window has not opened yet (far beyond any cap).
WINDOW_PENDING = 2**30
# Columns of the per-q buffer: run length, current block maximum, latest m_q, then the history.
Q_RUN, Q_BLOCK, Q_LAST, Q_HISTORY = 0, 1, 2, 3
# Floors of the scales (as wedgemc.reference.settling).
RELATIVE_FLOOR = 1e-12
ABSOLUTE_FLOOR = 2.2250738585072014e-308
MIN_CONFIRMATION = 4
SETTLE_FRACTION = 0.1
DIVISOR_WATCH = 1e4
DIVISOR_BLOCK_DECAY = 0.99
NO_DECAY_BLOCKS = 12
FALL_BLOCKS = 4
NO_DECAY_FALL = 0.97


@ti.dataclass
class SettlingRule:
    """The rule's constants (the same for every instance of a run; ``auto == 0``: fixed transient)."""

    auto: ti.i32
    q_max: ti.i32
    max_periods: ti.i32
    block_length: ti.i32
    history: ti.i32
    tol: ti.f64


@ti.dataclass
class Tracker:
    """The tracker's scalars: latest state index ``n``, completed blocks, settled ``q`` (0: not
    yet), first period of the record window (:data:`WINDOW_PENDING` until it opens) and the
    current period's range of ``x1``."""

    n: ti.i32
    blocks: ti.i32
    period: ti.i32
    first: ti.i32
    low: ti.f64
    high: ti.f64


@ti.func
def load_tracker(ints: ti.types.ndarray(), reals: ti.types.ndarray(), i: ti.i32) -> Tracker:
    return Tracker(n=ints[i, 0], blocks=ints[i, 1], period=ints[i, 2], first=ints[i, 3], low=reals[i, 0],
                   high=reals[i, 1])


@ti.func
def save_tracker(tr: ti.template(), ints: ti.types.ndarray(), reals: ti.types.ndarray(), i: ti.i32):
    ints[i, 0] = tr.n
    ints[i, 1] = tr.blocks
    ints[i, 2] = tr.period
    ints[i, 3] = tr.first
    reals[i, 0] = tr.low
    reals[i, 1] = tr.high


@ti.func
def begin_tracker(rule: ti.template(), first_period: ti.i32, per_q: ti.types.ndarray(), i: ti.i32) -> Tracker:
    """A fresh tracker (its per-q rows cleared); a fixed transient opens its window at ``first_period``."""
    tr = Tracker(n=-1, first=first_period)
    if rule.auto != 0:
        tr.first = WINDOW_PENDING
        for q in range(rule.q_max + 1):
            per_q[i, q, Q_RUN] = 0.0
            per_q[i, q, Q_BLOCK] = 0.0
            per_q[i, q, Q_LAST] = ti.math.nan
            for b in range(rule.history):
                per_q[i, q, Q_HISTORY + b] = ti.math.nan
    return tr


@ti.func
def mismatch(modes: ti.types.ndarray(), states: ti.types.ndarray(), i: ti.i32, size: ti.i32, n: ti.i32, q: ti.i32,
             pos: ti.f64, vel: ti.f64) -> ti.f64:
    """``m_q(n)`` from the ring (inf if the modes differ or the distance is NaN)."""
    later = n % size
    earlier = (n - q) % size
    m = ti.math.inf
    if modes[i, earlier] == modes[i, later]:
        m = ti.max(ti.abs(states[i, later, 0] - states[i, earlier, 0]) / pos,
                   ti.abs(states[i, later, 2] - states[i, earlier, 2]) / pos,
                   ti.abs(states[i, later, 1] - states[i, earlier, 1]) / vel,
                   ti.abs(states[i, later, 3] - states[i, earlier, 3]) / vel)
        if m != m:
            m = ti.math.inf
    return m


@ti.func
def divisor_contracts(tr: ti.template(), rule: ti.template(), per_q: ti.types.ndarray(), i: ti.i32, n: ti.i32,
                      q: ti.i32) -> ti.i32:
    """Whether a proper divisor of ``q`` still contracts (the reference's ``divisor_contracts``
    and ``block_decays``: the last two completed block maxima of ``m_d`` still fall)."""
    contracts = 0
    last = Q_HISTORY + rule.history - 1
    for d in range(1, q):
        if contracts == 0 and q % d == 0 and n - q - d >= 0:
            if per_q[i, d, Q_LAST] <= DIVISOR_WATCH * rule.tol:
                if tr.blocks < 2 or per_q[i, d, last] < DIVISOR_BLOCK_DECAY * per_q[i, d, last - 1]:
                    contracts = 1
    return contracts


@ti.func
def no_decay(tr: ti.template(), rule: ti.template(), per_q: ti.types.ndarray(), i: ti.i32) -> ti.i32:
    """Whether the block just completed ends the transient for lack of decay (the reference's
    ``stalled``): unsettled, at least ``NO_DECAY_BLOCKS`` blocks, and at no ``q`` the last
    ``FALL_BLOCKS`` block maxima strictly decreasing to at most ``NO_DECAY_FALL`` times the
    first of them (``mismatch_falls``). Evaluated at the head of the period after the block's
    last state (``tr.n`` on a block end), from the kept history only, so a resumed chunk
    decides the same."""
    stalled = 0
    if tr.period == 0 and tr.blocks >= NO_DECAY_BLOCKS and tr.n > 0 and tr.n % rule.block_length == 0:
        stalled = 1
        first = Q_HISTORY + rule.history - FALL_BLOCKS
        for q in range(1, rule.q_max + 1):
            if stalled != 0:
                falls = 1
                for b in range(first, first + FALL_BLOCKS):
                    value = per_q[i, q, b]
                    if value != value:
                        falls = 2  # missing: no verdict, as a fall
                    elif falls == 1 and b > first and not value < per_q[i, q, b - 1]:
                        falls = 0
                if falls == 1 and not per_q[i, q, first + FALL_BLOCKS - 1] <= NO_DECAY_FALL * per_q[i, q, first]:
                    falls = 0
                if falls != 0:
                    stalled = 0
    return stalled


@ti.func
def observe_period(tr: ti.template(), rule: ti.template(), omega: ti.f64, mode: ti.i32, x1: ti.f64, y1: ti.f64,
                   x2: ti.f64, y2: ti.f64, modes: ti.types.ndarray(), states: ti.types.ndarray(),
                   ranges: ti.types.ndarray(), per_q: ti.types.ndarray(), i: ti.i32):
    """Add the state at the end of period ``n`` (the reference's ``SettlingTracker.observe``);
    ``tr.low, tr.high`` bound ``x1`` over the period just ended."""
    q_max = rule.q_max
    size = 2 * q_max + 1
    tr.n += 1
    n = tr.n
    slot = n % size
    modes[i, slot] = mode
    states[i, slot, 0] = x1
    states[i, slot, 1] = y1
    states[i, slot, 2] = x2
    states[i, slot, 3] = y2
    ranges[i, n % q_max, 0] = tr.low
    ranges[i, n % q_max, 1] = tr.high
    kept = ti.min(n + 1, q_max)
    low = ranges[i, 0, 0]
    high = ranges[i, 0, 1]
    for k in range(1, kept):
        low = ti.min(low, ranges[i, k, 0])
        high = ti.max(high, ranges[i, k, 1])
    x1_range = high - low
    pos = ti.max(x1_range, RELATIVE_FLOOR * ti.max(ti.abs(x1), ti.abs(x2)), ABSOLUTE_FLOOR)
    vel = ti.max(omega * x1_range, RELATIVE_FLOOR * ti.max(ti.abs(y1), ti.abs(y2)), ABSOLUTE_FLOOR)
    for q in range(1, ti.min(n, q_max) + 1):
        m = mismatch(modes, states, i, size, n, q, pos, vel)
        per_q[i, q, Q_LAST] = m
        run = 0.0
        if m <= SETTLE_FRACTION * rule.tol:
            run = per_q[i, q, Q_RUN] + 1.0
        per_q[i, q, Q_RUN] = run
        per_q[i, q, Q_BLOCK] = ti.max(per_q[i, q, Q_BLOCK], m)
        if tr.period == 0 and run >= ti.max(2 * q, MIN_CONFIRMATION):
            if divisor_contracts(tr, rule, per_q, i, n, q) == 0:
                tr.period = q
    if n > 0 and n % rule.block_length == 0:
        for q in range(q_max + 1):
            for b in range(rule.history - 1):
                per_q[i, q, Q_HISTORY + b] = per_q[i, q, Q_HISTORY + b + 1]
            per_q[i, q, Q_HISTORY + rule.history - 1] = per_q[i, q, Q_BLOCK]
            per_q[i, q, Q_BLOCK] = 0.0
        tr.blocks += 1


@ti.func
def note_segment_x1(tr: ti.template(), st: ti.template(), inst: ti.template(), consts: ti.types.ndarray(),
                    i: ti.i32, x1_0: ti.f64, y1_0: ti.f64, s_0: ti.f64):
    """Widen the period's ``x1`` range by the segment just advanced from ``(x1_0, y1_0)`` at
    local time ``s_0`` to ``st``: its values on the detection grid and at its end (the
    reference's ``note_x1``). The first grid point by the closed form, then one-step
    propagators, as the scan moves. Call before the transition (``st.mode`` still the
    segment's mode)."""
    tr.low = ti.min(tr.low, st.x1)
    tr.high = ti.max(tr.high, st.x1)
    if st.mode != STUCK:
        sc = scan_of(st, consts, i)
        phase_0 = inst.base_phase + inst.omega * s_0
        seg = make_segment(sc.c, sc.k, sc.b, sc.q, inst.omega, phase_0, x1_0, y1_0)
        k = ti.cast(ti.floor(s_0 / inst.h), ti.i32) + 1
        s_next = inst.T
        if k < inst.n_steps:
            s_next = k * inst.h
        while s_next <= s_0 and k < inst.n_steps:
            k += 1
            s_next = inst.T
            if k < inst.n_steps:
                s_next = k * inst.h
        if s_next <= st.s:
            first = segment_state(seg, s_next - s_0)
            st.closed_forms += 1
            x = first[0]
            v = first[1]
            phase_next = inst.base_phase + inst.omega * s_next
            c = ti.cos(phase_next)
            s = ti.sin(phase_next)
            m = load_propagator(consts, i, sc.prop)
            tr.low = ti.min(tr.low, x)
            tr.high = ti.max(tr.high, x)
            k += 1
            while k <= inst.n_steps:
                s_next = inst.T
                if k < inst.n_steps:
                    s_next = k * inst.h
                if s_next > st.s:
                    break
                p = propagate(m, x, v, c, s)
                rot = rotate(inst, c, s)
                x = p[0]
                v = p[1]
                c = rot[0]
                s = rot[1]
                tr.low = ti.min(tr.low, x)
                tr.high = ti.max(tr.high, x)
                k += 1
