"""The ensemble kernel: one thread integrates one instance, event-exact (README, *The model*).

It is the reference integrator's algorithm (``wedgemc.reference.integrator``) in Taichi:
time as (forcing period j, local time s); per period the active mode's segment is
anchored at the last event and scanned on the detection grid; candidate steps go to
:func:`~wedgemc.engine.events.first_downward_crossing`; STUCK is analytic. Two things
differ, for speed, without changing any result beyond round-off:

* between grid points the state is advanced by the precomputed exact one-step
  propagators of :mod:`wedgemc.engine.layout` (a few multiply-adds, no exp/sin/cos);
  the exact closed form is used from the anchor to the first grid point, for every
  refinement and at every event and period end (re-anchoring, so nothing accumulates);
* the friction work uses an end-corrected trapezoid rule on each step (4th order,
  from the closed-form derivative), the reference a 6-point Gauss rule.

Kernels never raise: divergence and an exhausted event budget are flags.
"""


import taichi as ti

from wedgemc.engine import layout as L
from wedgemc.engine.closed_form import (
    KIND_GAP, KIND_HOLD, KIND_JERK, KIND_SPEED, KIND_VELOCITY, Segment, Vec2, Vec3, jerk, make_segment,
    segment_state,
)
from wedgemc.engine.events import NO_ROOT, find_root, first_downward_crossing, next_cosine_crossing

FREE, STICK, STUCK = 0, 1, 2
PENDING = 15  # label of a STICK mapping whose end is not known yet
# Event kinds (wedgemc.status.EventKind) and internal "what ended the segment" codes.
EV_IMPACT, EV_CAPTURE, EV_ZERO_VELOCITY, EV_RELEASE, EV_SEPARATION = 0, 1, 2, 3, 4
END_NONE, END_IMPACT, END_ZERO_VELOCITY, END_SEPARATION, END_RELEASE_UP, END_RELEASE_DOWN = 0, 1, 2, 3, 4, 5
START_INITIAL, START_IMPACT, START_CAPTURE, START_SEPARATION, START_ZERO_VELOCITY, START_RELEASE = 0, 1, 2, 3, 4, 5
CLOSING_PERIODS = 2
# Columns of the flag output.
FLAG_DIVERGED, FLAG_OVERFLOW, FLAG_WINDOW_LABEL, FLAG_MAPPINGS, FLAG_EVENTS, FLAG_EVENTS_LOST = 0, 1, 2, 3, 4, 5
N_FLAGS = 6
# Columns of the per-period accumulators.
ACC_STUCK, ACC_STICK, ACC_IMPACTS, ACC_WORK_UP, ACC_WORK_DOWN = 0, 1, 2, 3, 4
N_ACC = 5
# Columns of an event record.
EVENT_FIELDS = ("t", "kind", "label", "x1", "y1", "x2", "y2", "N", "y1_pre", "y2_pre", "period")
N_EVENT_FIELDS = len(EVENT_FIELDS)

I = L.INDEX
CB = L.COEFFICIENT_BASE
PB = L.PROPAGATOR_BASE


@ti.func
def dynamics_segment(consts: ti.types.ndarray(), i: ti.i32, base: ti.i32, phase0: ti.f64,
                     x0: ti.f64, v0: ti.f64) -> Segment:
    return make_segment(consts[i, base], consts[i, base + 1], consts[i, base + 2], consts[i, base + 3],
                        consts[i, I["Omega"]], phase0, x0, v0)


Propagator = ti.types.matrix(2, 5, ti.f64)


@ti.func
def load_propagator(consts: ti.types.ndarray(), i: ti.i32, base: ti.i32) -> Propagator:
    """The one-step map of a dynamics (layout.PROPAGATOR_BLOCK) into registers.

    Loaded once per segment: reading the 10 coefficients from the constant matrix at
    every step would make the scan memory-bound.
    """
    return Propagator([[consts[i, base], consts[i, base + 1], consts[i, base + 4], consts[i, base + 5],
                        consts[i, base + 8]],
                       [consts[i, base + 2], consts[i, base + 3], consts[i, base + 6], consts[i, base + 7],
                        consts[i, base + 9]]])


@ti.func
def propagate(m: Propagator, x: ti.f64, v: ti.f64, cos_phase: ti.f64, sin_phase: ti.f64) -> Vec2:
    """Exact one-step map over h from a grid state."""
    return Vec2(m[0, 0] * x + m[0, 1] * v + m[0, 2] * cos_phase + m[0, 3] * sin_phase + m[0, 4],
                m[1, 0] * x + m[1, 1] * v + m[1, 2] * cos_phase + m[1, 3] * sin_phase + m[1, 4])


@ti.func
def acceleration(consts: ti.types.ndarray(), i: ti.i32, base: ti.i32, x: ti.f64, v: ti.f64,
                 cos_phase: ti.f64) -> ti.f64:
    return consts[i, base + 2] + consts[i, base + 3] * cos_phase - consts[i, base] * v - consts[i, base + 1] * x


@ti.func
def anchor_slope(slope: ti.f64, curvature: ti.f64, tolerance: ti.f64) -> ti.f64:
    """Port of ``wedgemc.reference.roots.anchor_slope``: a round-off slope takes the curvature's sign."""
    result = slope
    if ti.abs(slope) <= tolerance and curvature != 0.0:
        result = tolerance
        if curvature < 0.0:
            result = -tolerance
    return result


@ti.func
def zero_velocity_decision(consts: ti.types.ndarray(), i: ti.i32, x: ti.f64, cos_phase: ti.f64) -> ti.i32:
    """+1 up, -1 down, 0 STUCK at a state with y = 0 (README, *Events and transitions*; self-locking: never down)."""
    f_up = acceleration(consts, i, CB["up"], x, 0.0, cos_phase)
    decision = 0
    if f_up > 0.0:
        decision = 1
    elif consts[i, I["self_locking"]] == 0.0:
        if acceleration(consts, i, CB["down"], x, 0.0, cos_phase) < 0.0:
            decision = -1
    return decision


@ti.func
def separation_value(consts: ti.types.ndarray(), i: ti.i32, x: ti.f64, y: ti.f64, cos_phase: ti.f64) -> ti.f64:
    return (consts[i, I["sep_x"]] * x + consts[i, I["sep_y"]] * y + consts[i, I["sep_0"]]
            + consts[i, I["sep_q"]] * cos_phase)


@ti.func
def contact_normal(consts: ti.types.ndarray(), i: ti.i32, mode: ti.i32, direction: ti.i32, x: ti.f64,
                   y: ti.f64, cos_phase: ti.f64) -> ti.f64:
    normal = 0.0
    if mode == STUCK:
        a1f = acceleration(consts, i, CB["bolster"], x, 0.0, cos_phase)
        normal = -consts[i, I["m1"]] * a1f / (2.0 * consts[i, I["sin_theta"]])
    elif mode == STICK:
        factor = consts[i, I["normal_up"]]
        if direction < 0:
            factor = consts[i, I["normal_down"]]
        normal = factor * separation_value(consts, i, x, y, cos_phase)
    return normal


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
def label_current_mapping(mappings: ti.types.ndarray(), histogram: ti.types.ndarray(), events: ti.types.ndarray(),
                          i: ti.i32, n_mappings: ti.i32, cur_period: ti.i32, record_periods: ti.i32,
                          first_event: ti.i32, n_events: ti.i32, label: ti.i32):
    """Give the newest mapping (a STICK one, labelled at its end) its label everywhere:
    the mapping ring, the window histogram and the events that started it."""
    mappings[i, (n_mappings - 1) % mappings.shape[1]] = (cur_period + 1) * 16 + label
    if cur_period >= 0 and cur_period < record_periods:
        histogram[i, label] += 1
    for e in range(first_event, ti.min(n_events, events.shape[1])):
        events[i, e, 2] = label


@ti.kernel
def integrate_instances(
    n: ti.i32,
    first_period: ti.i32,
    record_periods: ti.i32,
    max_events_per_period: ti.i32,
    consts: ti.types.ndarray(dtype=ti.f64, ndim=2),
    strobe_mode: ti.types.ndarray(dtype=ti.i32, ndim=2),
    strobe_state: ti.types.ndarray(dtype=ti.f64, ndim=3),
    accumulators: ti.types.ndarray(dtype=ti.f64, ndim=3),
    extremes: ti.types.ndarray(dtype=ti.f64, ndim=2),
    flags: ti.types.ndarray(dtype=ti.i32, ndim=2),
    mappings: ti.types.ndarray(dtype=ti.i32, ndim=2),
    histogram: ti.types.ndarray(dtype=ti.i32, ndim=2),
    events: ti.types.ndarray(dtype=ti.f64, ndim=3),
):
    """Integrate instances 0..n-1 (arrays are batch-sized; see engine/ensemble.py for shapes)."""
    mapping_capacity = mappings.shape[1]
    event_capacity = events.shape[1]
    for i in range(n):
        omega = consts[i, I["Omega"]]
        period = consts[i, I["T"]]
        h = consts[i, I["h"]]
        n_steps = ti.cast(consts[i, I["n_steps"]], ti.i32)
        base_phase = consts[i, I["base_phase"]]
        t0 = consts[i, I["t0"]]
        tol_v = consts[i, I["tol_v"]]
        gx = consts[i, I["sep_x"]]
        gy = consts[i, I["sep_y"]]
        g0 = consts[i, I["sep_0"]]
        gq = consts[i, I["sep_q"]]
        self_locking = consts[i, I["self_locking"]] != 0.0
        cos_step = consts[i, I["cos_step"]]
        sin_step = consts[i, I["sin_step"]]
        end_period = first_period + record_periods

        x1 = consts[i, I["x1_0"]]
        y1 = consts[i, I["y1_0"]]
        x2 = consts[i, I["x2_0"]]
        y2 = consts[i, I["y2_0"]]
        mode = FREE
        direction = 0
        j = 0
        s = 0.0
        events_this_period = 0
        diverged = 0
        overflow = 0
        closing = 0
        n_mappings = 0
        n_events = 0
        events_lost = 0
        window_label = -1
        window_mapping = -1
        # The mapping in force (always the newest entry of the ring `mappings`).
        cur_label = PENDING
        cur_start = START_INITIAL
        cur_direction = 0
        cur_period = -1  # window period index of its start (-1: before the window)
        cur_first_event = 0  # its first event record (events starting it are patched at close)
        for k in range(8):
            histogram[i, k] = 0
        for k in range(record_periods):
            for m in range(N_ACC):
                accumulators[i, k, m] = 0.0
        extremes[i, 0] = 1e300
        extremes[i, 1] = -1e300
        extremes[i, 2] = 1e300
        extremes[i, 3] = -1e300

        # ------------------------------------------- initial state (README, *Initial states*)
        # Read here, applied by the main loop's first iterations (setup = 1, then 2 for an
        # impact at t0), through the same transition block as every later event.
        initial_mode = ti.cast(consts[i, I["initial_mode"]], ti.i32)
        in_contact = ti.abs(x1 - x2) <= consts[i, I["contact_tol"]]
        if initial_mode == 2 or (initial_mode == 0 and in_contact):
            x2 = x1
        total_mass = consts[i, I["m1"]] + 2.0 * consts[i, I["m2"]]
        common = (consts[i, I["m1"]] * y1 + 2.0 * consts[i, I["m2"]] * y2) / total_mass
        cos0 = ti.cos(base_phase)
        sticks = separation_value(consts, i, x1, common, cos0) < 0.0
        start_in_contact = initial_mode == 2 or (
            initial_mode == 0 and in_contact and ti.abs(y1 - y2) < tol_v and sticks)
        start_impact = (not start_in_contact) and initial_mode == 0 and in_contact and (y1 - y2) <= -tol_v

        # The main loop handles one thing per iteration: the initial set-up, or advancing
        # the current mode to its next event or to the period end, then that transition.
        setup = 1
        started = 0
        running = 1
        at_period_start = 0  # set after the initial state is read
        while running != 0:
            if at_period_start != 0:
                at_period_start = 0
                if j == first_period and closing == 0:
                    strobe_mode[i, 0] = mode
                    strobe_state[i, 0, 0] = x1
                    strobe_state[i, 0, 1] = y1
                    strobe_state[i, 0, 2] = x2
                    strobe_state[i, 0, 3] = y2
                    window_mapping = n_mappings - 1
                    window_label = cur_label
                if j >= end_period:
                    closing = 1
                    if cur_label != PENDING or j >= end_period + CLOSING_PERIODS:
                        running = 0
                events_this_period = 0
                s = 0.0
            if running == 0:
                break
            in_window = (j >= first_period) and (j < end_period) and (closing == 0)
            window_index = j - first_period
            phase_now = base_phase + omega * s
            cos_now = ti.cos(phase_now)

            # ------------------------------------------------ 1. advance or set up
            # After this block: `transition` says what happens at time s (END_* codes),
            # with the state (x1, y1, x2, y2) at that instant.
            transition = END_NONE
            new_mapping = 0  # 1: a FREE mapping starts from the initial state
            if setup == 2:
                setup = 0
                transition = END_IMPACT  # z = 0, v < 0 at t0: the impact happens first (README, *Initial states*)
            elif setup == 1:
                setup = 0
                if start_in_contact:
                    transition = -1  # enter contact with velocity `common` (start kind initial)
                else:
                    new_mapping = 1
                    if start_impact:
                        setup = 2
            elif mode == STUCK:
                x = x1
                tau = next_cosine_crossing(consts[i, CB["up"] + 2] - consts[i, CB["up"] + 1] * x,
                                           consts[i, CB["up"] + 3], phase_now, omega, 1)
                what = END_RELEASE_UP
                if not self_locking:
                    tau_down = next_cosine_crossing(
                        consts[i, CB["down"] + 2] - consts[i, CB["down"] + 1] * x,
                        consts[i, CB["down"] + 3], phase_now, omega, 0)
                    if tau_down < tau:
                        tau = tau_down
                        what = END_RELEASE_DOWN
                tau_sep = next_cosine_crossing(gx * x + g0, gq, phase_now, omega, 1)
                if tau_sep < tau:
                    tau = tau_sep
                    what = END_SEPARATION
                remaining = period - s
                duration = remaining
                if tau < remaining:
                    duration = tau
                if in_window:
                    accumulators[i, window_index, ACC_STUCK] += duration
                    accumulators[i, window_index, ACC_STICK] += duration
                    extremes[i, 0] = ti.min(extremes[i, 0], x)
                    extremes[i, 1] = ti.max(extremes[i, 1], x)
                    extremes[i, 2] = ti.min(extremes[i, 2], 0.0)
                    extremes[i, 3] = ti.max(extremes[i, 3], 0.0)
                if tau < remaining:
                    s = s + tau
                    transition = what
                else:
                    s = period
            else:
                # FREE or STICK: anchor the segment(s) at s and scan the detection grid.
                free = mode == FREE
                base_a = CB["bolster"]
                prop_a = PB["bolster"]
                if not free:
                    base_a = CB["up"]
                    prop_a = PB["up"]
                    if direction < 0:
                        base_a = CB["down"]
                        prop_a = PB["down"]
                fdir = ti.cast(direction, ti.f64)
                seg_a = dynamics_segment(consts, i, base_a, phase_now, x1, y1)
                seg_b = dynamics_segment(consts, i, CB["wedge"], phase_now, x2, y2)
                kind_1 = KIND_GAP
                if not free:
                    kind_1 = KIND_SPEED
                # Values at the previous scan point (tau = 0: the anchor).
                tau_prev = 0.0
                xa = x1
                va = y1
                xb = x2
                vb = y2
                cos_p = cos_now
                sin_p = ti.sin(phase_now)
                # Coefficients of the scanned dynamics, in registers for the step loop.
                c_a = consts[i, base_a]
                k_a = consts[i, base_a + 1]
                b_a = consts[i, base_a + 2]
                q_a = consts[i, base_a + 3]
                m_a = load_propagator(consts, i, prop_a)
                m_b = load_propagator(consts, i, PB["wedge"])
                eps_z = consts[i, I["eps_z"]]
                eps_v = consts[i, I["eps_v"]]
                eps_g = consts[i, I["eps_g"]]
                aa = b_a + q_a * cos_p - c_a * va - k_a * xa
                ja = -q_a * omega * sin_p - c_a * aa - k_a * va
                # Curvatures of the event functions at the anchor (see anchor_slope).
                curvature_1 = fdir * ja
                if free:
                    curvature_1 = aa - acceleration(consts, i, CB["wedge"], xb, vb, cos_p)
                curvature_2 = -(gx * aa + gy * ja - gq * omega * omega * cos_p)
                f1_prev = xa - xb
                d1_prev = anchor_slope(va - vb, curvature_1, eps_v)
                if not free:
                    f1_prev = fdir * va
                    d1_prev = anchor_slope(fdir * aa, curvature_1, eps_g)
                f2_prev = -(gx * xa + gy * va + g0 + gq * cos_p)
                d2_prev = anchor_slope(-(gx * va + gy * aa - gq * omega * sin_p), curvature_2, consts[i, I["eps_j"]])
                k = ti.cast(ti.floor(s / h), ti.i32) + 1
                event_tau = NO_ROOT
                event_what = END_NONE
                tau_end = period - s
                first_step = 1
                while True:
                    if first_step == 0 and (free or not in_window):
                        # Fast scan: outside the record window there is nothing to gather
                        # per step, so advance whole steps with the propagators alone while
                        # no event function can have crossed zero (a negative value or an
                        # interior minimum); the general step below then redoes the step
                        # that holds a candidate, and the last one (to T exactly).
                        k_start = k
                        if free:
                            # In the window FREE steps also feed the bolster extremes: grid
                            # values here, and a step where the velocity or the jerk changes
                            # sign goes to the general step, which locates the extremum.
                            while k < n_steps:
                                pa = propagate(m_a, xa, va, cos_p, sin_p)
                                pb = propagate(m_b, xb, vb, cos_p, sin_p)
                                f1_f = pa[0] - pb[0]
                                d1_f = pa[1] - pb[1]
                                if f1_f < 0.0 or (d1_prev < 0.0 and d1_f > 0.0):
                                    break
                                cos_f = cos_p * cos_step - sin_p * sin_step
                                sin_f = sin_p * cos_step + cos_p * sin_step
                                if in_window:
                                    aa_f = b_a + q_a * cos_f - c_a * pa[1] - k_a * pa[0]
                                    ja_f = -q_a * omega * sin_f - c_a * aa_f - k_a * pa[1]
                                    if va * pa[1] < 0.0 or ja * ja_f < 0.0:
                                        break
                                    extremes[i, 0] = ti.min(extremes[i, 0], pa[0])
                                    extremes[i, 1] = ti.max(extremes[i, 1], pa[0])
                                    extremes[i, 2] = ti.min(extremes[i, 2], aa_f)
                                    extremes[i, 3] = ti.max(extremes[i, 3], aa_f)
                                    aa = aa_f
                                    ja = ja_f
                                sin_p = sin_f
                                cos_p = cos_f
                                xa = pa[0]
                                va = pa[1]
                                xb = pb[0]
                                vb = pb[1]
                                f1_prev = f1_f
                                d1_prev = d1_f
                                k += 1
                        else:
                            while k < n_steps:
                                pa = propagate(m_a, xa, va, cos_p, sin_p)
                                cos_f = cos_p * cos_step - sin_p * sin_step
                                sin_f = sin_p * cos_step + cos_p * sin_step
                                aa_f = b_a + q_a * cos_f - c_a * pa[1] - k_a * pa[0]
                                f1_f = fdir * pa[1]
                                d1_f = fdir * aa_f
                                f2_f = -(gx * pa[0] + gy * pa[1] + g0 + gq * cos_f)
                                d2_f = -(gx * pa[1] + gy * aa_f - gq * omega * sin_f)
                                if (f1_f < 0.0 or (d1_prev < 0.0 and d1_f > 0.0) or f2_f < 0.0
                                        or (d2_prev < 0.0 and d2_f > 0.0)):
                                    break
                                xa = pa[0]
                                va = pa[1]
                                cos_p = cos_f
                                sin_p = sin_f
                                f1_prev = f1_f
                                d1_prev = d1_f
                                f2_prev = f2_f
                                d2_prev = d2_f
                                k += 1
                        if k > k_start:
                            tau_prev = (k - 1) * h - s
                    # Next grid point (local time in the period), the last one is T exactly.
                    s_next = period
                    if k < n_steps:
                        s_next = k * h
                    if s_next <= s and k < n_steps:
                        k += 1
                        continue
                    tau_next = s_next - s
                    xa_n = 0.0
                    va_n = 0.0
                    xb_n = xb
                    vb_n = vb
                    cos_n = 0.0
                    sin_n = 0.0
                    if first_step != 0:
                        st_a = segment_state(seg_a, tau_next)
                        st_b = segment_state(seg_b, tau_next)
                        xa_n = st_a[0]
                        va_n = st_a[1]
                        xb_n = st_b[0]
                        vb_n = st_b[1]
                        phase_next = base_phase + omega * s_next
                        cos_n = ti.cos(phase_next)
                        sin_n = ti.sin(phase_next)
                    else:
                        pa = propagate(m_a, xa, va, cos_p, sin_p)
                        xa_n = pa[0]
                        va_n = pa[1]
                        if free:
                            pb = propagate(m_b, xb, vb, cos_p, sin_p)
                            xb_n = pb[0]
                            vb_n = pb[1]
                        cos_n = cos_p * cos_step - sin_p * sin_step
                        sin_n = sin_p * cos_step + cos_p * sin_step
                    aa_n = b_a + q_a * cos_n - c_a * va_n - k_a * xa_n
                    f1 = 0.0
                    d1 = 0.0
                    f2 = 0.0
                    d2 = 0.0
                    if free:
                        f1 = xa_n - xb_n
                        d1 = va_n - vb_n
                    else:
                        f1 = fdir * va_n
                        d1 = fdir * aa_n
                        f2 = -(gx * xa_n + gy * va_n + g0 + gq * cos_n)
                        d2 = -(gx * va_n + gy * aa_n - gq * omega * sin_n)
                    # Event search in (tau_prev, tau_next]: impact (FREE) or zero velocity
                    # (STICK) first, then separation (STICK); one call site (compile time).
                    root = NO_ROOT
                    for which in range(2):
                        kind_w = kind_1
                        fp = f1_prev
                        fn = f1
                        dp = d1_prev
                        dn = d1
                        eps_w = eps_v
                        if free:
                            eps_w = eps_z
                        if which == 1:
                            kind_w = KIND_HOLD
                            fp = f2_prev
                            fn = f2
                            dp = d2_prev
                            dn = d2
                            eps_w = eps_g
                        # Only a negative end or an interior minimum (F' from - to +) can hold
                        # a downward crossing; a maximum with F >= 0 at the end cannot.
                        if (which == 0 or not free) and (fn < 0.0 or (dp < 0.0 and dn > 0.0)):
                            found = first_downward_crossing(kind_w, seg_a, seg_b, fdir, gx, gy, g0, gq,
                                                            tau_prev, tau_next, fp, fn, dp, dn, -eps_w,
                                                            first_step)
                            if found != NO_ROOT and (root == NO_ROOT or found < root or (which == 1 and found == root)):
                                root = found
                                event_what = END_IMPACT
                                if which == 1:
                                    event_what = END_SEPARATION
                                elif not free:
                                    event_what = END_ZERO_VELOCITY
                    step_end = tau_next
                    if root != NO_ROOT:
                        step_end = root
                    if in_window:
                        # Window statistics over [tau_prev, step_end] (one-sided ends included).
                        x_end = xa_n
                        v_end = va_n
                        a_end = aa_n
                        cos_e = cos_n
                        sin_e = sin_n
                        if root != NO_ROOT:
                            st = segment_state(seg_a, step_end)
                            x_end = st[0]
                            v_end = st[1]
                            a_end = st[2]
                            cos_e = ti.cos(phase_now + omega * step_end)
                            sin_e = ti.sin(phase_now + omega * step_end)
                        j_end = -q_a * omega * sin_e - c_a * a_end - k_a * v_end
                        a_obs_prev = aa
                        a_obs_end = a_end
                        extremes[i, 0] = ti.min(extremes[i, 0], ti.min(xa, x_end))
                        extremes[i, 1] = ti.max(extremes[i, 1], ti.max(xa, x_end))
                        extremes[i, 2] = ti.min(extremes[i, 2], ti.min(a_obs_prev, a_obs_end))
                        extremes[i, 3] = ti.max(extremes[i, 3], ti.max(a_obs_prev, a_obs_end))
                        for which in range(2):  # interior extremes of x1 (v = 0) and a1 (jerk = 0)
                            changes = va * v_end < 0.0
                            kind_x = KIND_VELOCITY
                            left = va
                            right = v_end
                            if which == 1:
                                changes = ja * j_end < 0.0
                                kind_x = KIND_JERK
                                left = ja
                                right = j_end
                            if changes:
                                tx = find_root(kind_x, 0, seg_a, seg_b, fdir, gx, gy, g0, gq, tau_prev, step_end,
                                               left, right)[0]
                                sx = segment_state(seg_a, tx)
                                extremes[i, 0] = ti.min(extremes[i, 0], sx[0])
                                extremes[i, 1] = ti.max(extremes[i, 1], sx[0])
                                extremes[i, 2] = ti.min(extremes[i, 2], sx[2])
                                extremes[i, 3] = ti.max(extremes[i, 3], sx[2])
                        if not free:
                            # Friction work per wedge: -mu cos(theta) int N |y| dt, N = n_s (a1f - a2f),
                            # by the end-corrected trapezoid rule (exact for cubics).
                            width = step_end - tau_prev
                            factor = consts[i, I["normal_up"]]
                            if direction < 0:
                                factor = consts[i, I["normal_down"]]
                            sep_prev = -f2_prev
                            dsep_prev = -d2_prev
                            sep_end = gx * x_end + gy * v_end + g0 + gq * cos_e
                            dsep_end = gx * v_end + gy * a_end - gq * omega * sin_e
                            rate_prev = factor * sep_prev * fdir * va
                            rate_end = factor * sep_end * fdir * v_end
                            drate_prev = factor * fdir * (dsep_prev * va + sep_prev * aa)
                            drate_end = factor * fdir * (dsep_end * v_end + sep_end * a_end)
                            integral = 0.5 * width * (rate_prev + rate_end) \
                                + width * width / 12.0 * (drate_prev - drate_end)
                            work = -consts[i, I["friction_factor"]] * integral
                            if direction > 0:
                                accumulators[i, window_index, ACC_WORK_UP] += work
                            else:
                                accumulators[i, window_index, ACC_WORK_DOWN] += work
                            accumulators[i, window_index, ACC_STICK] += width
                        ja = j_end
                    if root != NO_ROOT:
                        event_tau = root
                        break
                    if k >= n_steps:
                        break
                    # Shift: the new point becomes the previous one.
                    tau_prev = tau_next
                    xa = xa_n
                    va = va_n
                    xb = xb_n
                    vb = vb_n
                    aa = aa_n
                    cos_p = cos_n
                    sin_p = sin_n
                    f1_prev = f1
                    d1_prev = d1
                    f2_prev = f2
                    d2_prev = d2
                    first_step = 0
                    k += 1
                if event_tau != NO_ROOT:
                    tau_end = event_tau
                    transition = event_what
                # Re-anchor: the exact state at the end of the segment.
                end_a = segment_state(seg_a, tau_end)
                if free:
                    end_b = segment_state(seg_b, tau_end)
                    x1 = end_a[0]
                    y1 = end_a[1]
                    x2 = end_b[0]
                    y2 = end_b[1]
                    if transition == END_IMPACT:
                        x2 = x1
                else:
                    x1 = end_a[0]
                    y1 = end_a[1]
                    x2 = x1
                    y2 = y1
                if transition == END_NONE:
                    s = period
                else:
                    s = s + tau_end

            # ----------------------------------------------- 2. apply a transition
            if transition != END_NONE or new_mapping != 0:
                phase_t = base_phase + omega * s
                cos_t = ti.cos(phase_t)
                t_abs = t0 + j * period + s
                # (a) close the STICK mapping that ends here
                if mode == STICK and cur_label == PENDING and (
                        transition == END_ZERO_VELOCITY or transition == END_SEPARATION):
                    label = stick_label(cur_direction, cur_start, transition)
                    cur_label = label
                    label_current_mapping(mappings, histogram, events, i, n_mappings, cur_period, record_periods,
                                          cur_first_event, n_events, label)
                    if n_mappings - 1 == window_mapping:
                        window_label = label
                    if closing != 0:
                        running = 0
                # (b) the new mode, velocity and mapping
                enter_contact = 0
                contact_velocity = 0.0
                start_kind = START_INITIAL
                record_kind = -1
                impact_kind = 0
                y1_pre = 0.0
                y2_pre = 0.0
                new_label = PENDING
                if new_mapping != 0:
                    mode = FREE
                    direction = 0
                    new_label = 4
                    start_kind = START_INITIAL
                if transition == -1:
                    enter_contact = 1
                    contact_velocity = common
                    start_kind = START_INITIAL
                elif transition == END_IMPACT:
                    y1_pre = y1
                    y2_pre = y2
                    y1p = consts[i, I["I11"]] * y1 + consts[i, I["I12"]] * y2
                    y2p = consts[i, I["I21"]] * y1 + consts[i, I["I22"]] * y2
                    joined = (consts[i, I["m1"]] * y1p + 2.0 * consts[i, I["m2"]] * y2p) / total_mass
                    y1 = y1p
                    y2 = y2p
                    impact_kind = 1
                    if ti.abs(y1p - y2p) < tol_v and separation_value(consts, i, x1, joined, cos_t) < 0.0:
                        enter_contact = 1
                        contact_velocity = joined
                        start_kind = START_CAPTURE
                    else:
                        mode = FREE
                        direction = 0
                        new_label = 5
                        start_kind = START_IMPACT
                elif transition == END_SEPARATION:
                    mode = FREE
                    direction = 0
                    new_label = 4
                    start_kind = START_SEPARATION
                    record_kind = EV_SEPARATION
                elif transition == END_ZERO_VELOCITY:
                    enter_contact = 1
                    contact_velocity = 0.0
                    start_kind = START_ZERO_VELOCITY
                    record_kind = EV_ZERO_VELOCITY
                elif transition == END_RELEASE_UP or transition == END_RELEASE_DOWN:
                    mode = STICK
                    direction = 1
                    if transition == END_RELEASE_DOWN:
                        direction = -1
                    y1 = 0.0
                    y2 = 0.0
                    new_label = PENDING
                    start_kind = START_RELEASE
                    record_kind = EV_RELEASE
                if enter_contact != 0:
                    decision = 0
                    y_new = contact_velocity
                    if ti.abs(contact_velocity) < tol_v or (contact_velocity < 0.0 and self_locking):
                        decision = zero_velocity_decision(consts, i, x1, cos_t)
                        y_new = 0.0
                    elif contact_velocity > 0.0:
                        decision = 1
                    else:
                        decision = -1
                    if decision == 0:
                        mode = STUCK
                        direction = 0
                        new_label = 0
                    else:
                        mode = STICK
                        direction = decision
                        new_label = PENDING
                    x2 = x1
                    if impact_kind == 0:
                        y1 = y_new
                        y2 = y_new
                    contact_velocity = y_new
                # (c) push the new mapping (not while closing: only the last label is wanted)
                if closing == 0:
                    n_mappings += 1
                    cur_label = new_label
                    cur_start = start_kind
                    cur_direction = direction
                    cur_period = -1
                    if j >= first_period:
                        cur_period = j - first_period
                    cur_first_event = n_events
                    mappings[i, (n_mappings - 1) % mapping_capacity] = (cur_period + 1) * 16 + new_label
                    if new_label != PENDING and cur_period >= 0 and cur_period < record_periods:
                        histogram[i, new_label] += 1
                # (d) record the events
                n_new = 0
                if impact_kind != 0:
                    n_new = 1
                    if enter_contact != 0:
                        n_new = 2
                elif record_kind >= 0:
                    n_new = 1
                for r in range(n_new):
                    events_this_period += 1
                    if events_this_period > max_events_per_period:
                        overflow = 1
                    kind_r = record_kind
                    ry1 = y1
                    ry2 = y2
                    normal = contact_normal(consts, i, mode, direction, x1, contact_velocity, cos_t)
                    if impact_kind != 0 and r == 0:
                        kind_r = EV_IMPACT
                        normal = 0.0
                        if in_window:
                            accumulators[i, window_index, ACC_IMPACTS] += 1.0
                    elif impact_kind != 0:
                        kind_r = EV_CAPTURE
                        ry1 = contact_velocity
                        ry2 = contact_velocity
                    if kind_r == EV_SEPARATION:
                        normal = 0.0
                    if in_window:
                        if n_events < event_capacity:
                            events[i, n_events, 0] = t_abs
                            events[i, n_events, 1] = kind_r
                            events[i, n_events, 2] = cur_label
                            events[i, n_events, 3] = x1
                            events[i, n_events, 4] = ry1
                            events[i, n_events, 5] = x2
                            events[i, n_events, 6] = ry2
                            events[i, n_events, 7] = normal
                            events[i, n_events, 8] = ti.select(kind_r == EV_IMPACT, y1_pre, ti.math.nan)
                            events[i, n_events, 9] = ti.select(kind_r == EV_IMPACT, y2_pre, ti.math.nan)
                            events[i, n_events, 10] = window_index
                        else:
                            events_lost = 1
                        n_events += 1
                if impact_kind != 0 and enter_contact != 0:
                    y1 = contact_velocity
                    y2 = contact_velocity
                # divergence
                if not (ti.abs(x1) <= consts[i, I["bound"]] and ti.abs(x2) <= consts[i, I["bound"]]
                        and ti.abs(y1) < 1e300 and ti.abs(y2) < 1e300):
                    diverged = 1
            elif not (ti.abs(x1) <= consts[i, I["bound"]] and ti.abs(x2) <= consts[i, I["bound"]]
                      and ti.abs(y1) < 1e300 and ti.abs(y2) < 1e300):
                diverged = 1
            if diverged != 0 or overflow != 0:
                running = 0
            if setup == 0 and started == 0:  # the initial state is read: period 0 begins
                started = 1
                at_period_start = 1
            # ----------------------------------------------------- 3. period end
            if running != 0 and s >= period:
                j += 1
                at_period_start = 1
                if j > first_period and j <= end_period and closing == 0:
                    strobe_mode[i, j - first_period] = mode
                    strobe_state[i, j - first_period, 0] = x1
                    strobe_state[i, j - first_period, 1] = y1
                    strobe_state[i, j - first_period, 2] = x2
                    strobe_state[i, j - first_period, 3] = y2
        # Never-ended STICK mapping: name it by its motion, as the reference does.
        if cur_label == PENDING:
            label = stick_label(cur_direction, cur_start, END_ZERO_VELOCITY)
            label_current_mapping(mappings, histogram, events, i, n_mappings, cur_period, record_periods,
                                  cur_first_event, n_events, label)
            if n_mappings - 1 == window_mapping:
                window_label = label
        flags[i, FLAG_DIVERGED] = diverged
        flags[i, FLAG_OVERFLOW] = overflow
        flags[i, FLAG_WINDOW_LABEL] = window_label
        flags[i, FLAG_MAPPINGS] = n_mappings
        flags[i, FLAG_EVENTS] = n_events
        flags[i, FLAG_EVENTS_LOST] = events_lost
