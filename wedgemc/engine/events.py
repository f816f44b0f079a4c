"""Taichi device functions: exact event location inside one detection step.

The same algorithm as :mod:`wedgemc.reference.roots` (split the step at an extremum
of the event function, then bracket the first downward crossing), with a safeguarded
Newton iteration instead of Brent's method: the kernels know every derivative in
closed form, so Newton converges quadratically and bisection guards the bracket.
"""


import taichi as ti

from wedgemc.engine.closed_form import (
    KIND_GAP, KIND_JERK, Segment, Vec3, event_function, event_of_states, segment_state,
)

NO_ROOT = -1.0
_MAX_ITERATIONS = 100
_RELATIVE_XTOL = 4.0 * 2.220446049250313e-16
#: A positive value that stands for F = 0 at an end where F rises (a bracket's positive end).
_TINY = 1e-300
#: A Newton step this small (relative) leaves an error of order its square: accept the
#: new iterate without spending one more closed-form evaluation to confirm it.
_NEWTON_DONE = 1e-9
#: The same for a Halley step (error of order its cube).
_HALLEY_DONE = 1e-6
#: The closed-form states of a root finder's last evaluation stand for the root's when
#: the two lie within this share of a detection step h: the Taylor steps from one to the
#: other (:func:`state_at`) then err by at most ``(omega |delta|)^4 / 24 < 1e-15`` relative
#: (the acceleration's; the velocity's and position's are smaller), because the step
#: resolves every mode (``omega h <= 2 pi / 16``). Farther off, the closed form is used.
REUSE_SHARE = 1e-3
#: Newton steps on the Hermite cubic at most (no closed form involved; usually 2-3).
HERMITE_ITERATIONS = 12


@ti.func
def hermite_start(lo: ti.f64, hi: ti.f64, f_lo: ti.f64, f_hi: ti.f64, d_lo: ti.f64, d_hi: ti.f64) -> ti.f64:
    """Root in ``[lo, hi]`` of the cubic Hermite interpolant of the end values and slopes
    (error ``O(w^4)`` against ``O(w^2)`` of regula falsi); no closed-form evaluation.

    Newton on the cubic, kept inside its sign-change bracket by bisection, from the root of
    the quadratic with F's value and slope at ``lo`` and its value at ``hi``. That start
    matters where the bracket begins at an extremum of F (zero slope) and the root lies
    close to it, the last flights of a chatter sequence: from the regula-falsi point
    Newton overshoots to the far end there and crawls back.
    """
    w = hi - lo
    a0 = w * d_lo
    a1 = w * d_hi
    t_neg = 0.0  # the cubic's bracket (F(lo), F(hi) differ in sign)
    t_pos = 1.0
    if f_lo > 0.0:
        t_neg = 1.0
        t_pos = 0.0
    t = f_lo / (f_lo - f_hi)
    curvature = f_hi - f_lo - a0  # p(t) = f_lo + a0 t + curvature t^2 through both values
    if curvature != 0.0:
        root = -1.0
        disc = ti.max(0.0, a0 * a0 - 4.0 * curvature * f_lo)
        q = -0.5 * (a0 + ti.sqrt(disc))
        if a0 < 0.0:
            q = -0.5 * (a0 - ti.sqrt(disc))
        if q != 0.0:
            root = q / curvature
            if not (0.0 <= root <= 1.0):
                root = f_lo / q
        if 0.0 <= root <= 1.0:
            t = root
    elif a0 != 0.0 and 0.0 <= -f_lo / a0 <= 1.0:
        t = -f_lo / a0
    for _ in range(HERMITE_ITERATIONS):
        t2 = t * t
        t3 = t2 * t
        p = (2.0 * t3 - 3.0 * t2 + 1.0) * f_lo + (t3 - 2.0 * t2 + t) * a0 + (3.0 * t2 - 2.0 * t3) * f_hi \
            + (t3 - t2) * a1
        dp = (6.0 * t2 - 6.0 * t) * (f_lo - f_hi) + (3.0 * t2 - 4.0 * t + 1.0) * a0 + (3.0 * t2 - 2.0 * t) * a1
        if p < 0.0:
            t_neg = t
        elif p > 0.0:
            t_pos = t
        else:
            break
        t_new = 0.5 * (t_neg + t_pos)
        if dp != 0.0:
            newton = t - p / dp
            if (newton - t_neg) * (newton - t_pos) < 0.0:
                t_new = newton
        done = ti.abs(t_new - t) <= 1e-14
        t = t_new
        if done:
            break
    return lo + t * w


@ti.func
def hermite_turn(lo: ti.f64, hi: ti.f64, f_lo: ti.f64, f_hi: ti.f64, d_lo: ti.f64, d_hi: ti.f64) -> ti.f64:
    """Extremum in ``(lo, hi)`` of the cubic Hermite interpolant when the end slopes differ in
    sign: the zero of its (quadratic) derivative between them, by Newton on the quadratic
    from the slopes' linear interpolation, kept in the bracket; no closed-form evaluation."""
    w = hi - lo
    a0 = w * d_lo
    a1 = w * d_hi
    qa = 6.0 * (f_lo - f_hi) + 3.0 * (a0 + a1)
    qb = -6.0 * (f_lo - f_hi) - 4.0 * a0 - 2.0 * a1
    t = a0 / (a0 - a1)
    for _ in range(HERMITE_ITERATIONS):
        dq = 2.0 * qa * t + qb
        if dq != 0.0:
            t = ti.min(1.0, ti.max(0.0, t - (qa * t * t + qb * t + a0) / dq))
    return lo + t * w


@ti.dataclass
class Crossing:
    """A root finder's answer: ``time`` (NO_ROOT: none), F there (``value``), the evaluations
    spent, and the closed-form states of both bodies (``a``; ``b`` for the gap only) at
    ``at``, the last evaluation's time (NO_ROOT: none kept). ``what`` is for the caller
    (the ``END_*`` code of the event)."""

    time: ti.f64
    value: ti.f64
    evaluations: ti.f64
    at: ti.f64
    what: ti.i32
    xa: ti.f64
    va: ti.f64
    aa: ti.f64
    xb: ti.f64
    vb: ti.f64
    ab: ti.f64


@ti.func
def no_crossing() -> Crossing:
    return Crossing(time=NO_ROOT, at=NO_ROOT)


@ti.func
def evaluated(kind: ti.i32, seg_a: Segment, seg_b: Segment, direction: ti.f64, gx: ti.f64, gy: ti.f64,
              g0: ti.f64, gq: ti.f64, tau: ti.f64) -> Crossing:
    """F, F', F'' at ``tau`` (in ``time``, ``value``, ``evaluations``: read them at once)
    with the states they come from (``at`` = tau)."""
    sa = segment_state(seg_a, tau)
    sb = Vec3(0.0, 0.0, 0.0)
    if kind == KIND_GAP:
        sb = segment_state(seg_b, tau)
    f = event_of_states(kind, seg_a, sa, sb, direction, gx, gy, g0, gq, tau)
    return Crossing(time=f[0], value=f[1], evaluations=f[2], at=tau, xa=sa[0], va=sa[1], aa=sa[2], xb=sb[0],
                    vb=sb[1], ab=sb[2])


@ti.func
def state_at(seg: Segment, c: ti.template(), body: ti.i32) -> Vec3:
    """``(x, v, a)`` of body a (``body`` 0) or b at the crossing's time from the states of its
    last evaluation (the caller checks :func:`states_reusable`): Taylor steps of order 5, 4
    and 3, the higher derivatives from the equation of motion (one cos/sin of the phase)."""
    s = Vec3(c.xa, c.va, c.aa)
    if body != 0:
        s = Vec3(c.xb, c.vb, c.ab)
    delta = c.time - c.at
    out = s
    if delta != 0.0:
        om = seg.om
        phase = seg.phase0 + om * c.at
        sp = ti.sin(phase)
        cp = ti.cos(phase)
        j = -seg.Q * om * sp - seg.c * s[2] - seg.k * s[1]
        snap = -seg.Q * om * om * cp - seg.c * j - seg.k * s[2]
        crackle = seg.Q * om * om * om * sp - seg.c * snap - seg.k * j
        out = Vec3(s[0] + delta * (s[1] + delta / 2.0 * (s[2] + delta / 3.0 * (j + delta / 4.0 * (
                   snap + delta / 5.0 * crackle)))),
                   s[1] + delta * (s[2] + delta / 2.0 * (j + delta / 3.0 * (snap + delta / 4.0 * crackle))),
                   s[2] + delta * (j + delta / 2.0 * (snap + delta / 3.0 * crackle)))
    return out


@ti.func
def states_reusable(c: ti.template(), h: ti.f64) -> ti.i32:
    """The last evaluation lies within ``REUSE_SHARE`` of a detection step ``h`` of the root."""
    return c.time != NO_ROOT and c.at != NO_ROOT and ti.abs(c.time - c.at) <= REUSE_SHARE * h


@ti.func
def find_root(kind: ti.i32, order: ti.i32, seg_a: Segment, seg_b: Segment, direction: ti.f64,
              gx: ti.f64, gy: ti.f64, g0: ti.f64, gq: ti.f64, lo: ti.f64, hi: ti.f64,
              f_lo: ti.f64, f_hi: ti.f64, d_lo: ti.f64, d_hi: ti.f64, slopes_known: ti.i32) -> Crossing:
    """Root of F (order 0) or F' (order 1) in ``[lo, hi]`` by safeguarded Newton (rtsafe).

    ``f_lo``, ``f_hi`` are the function's values at the ends (from the grid scan: no
    closed-form evaluation is spent on them); where their slopes ``d_lo``, ``d_hi`` are
    known too (``slopes_known``), Newton starts from the root of the Hermite cubic
    (:func:`hermite_start`, usually within round-off after one evaluation), else from the
    regula-falsi point; bisection keeps it inside the bracket; without a sign change (round-off) the end
    nearer to zero is returned. Returns the root with F there (F itself, whatever the
    order, so the caller learns F at an extremum without another evaluation) and the
    states of the last evaluation (:class:`Crossing`). One evaluation site in one loop:
    every call site of an inlined Taichi function is compiled again, so this keeps the
    kernel's compile time short.
    """
    result = no_crossing()
    x_neg = lo  # end of the bracket where f < 0
    x_pos = hi
    if f_lo > 0.0:
        x_neg = hi
        x_pos = lo
    degenerate = f_lo == 0.0 or f_hi == 0.0 or f_lo * f_hi > 0.0
    x = lo
    if degenerate:  # one evaluation at the end nearer to zero
        if f_lo != 0.0 and (f_hi == 0.0 or ti.abs(f_hi) < ti.abs(f_lo)):
            x = hi
    else:
        x = lo + f_lo * (hi - lo) / (f_lo - f_hi)  # regula falsi: close to the root already
        if slopes_known != 0:
            x = hermite_start(lo, hi, f_lo, f_hi, d_lo, d_hi)
    step_old = hi - lo
    step = step_old
    evaluations = 0.0
    halley = ti.cast(order == 0 and kind != KIND_JERK, ti.i32)  # the jerk's F'' is not evaluated
    for _ in range(_MAX_ITERATIONS):
        point = evaluated(kind, seg_a, seg_b, direction, gx, gy, g0, gq, x)
        value = Vec3(point.time, point.value, point.evaluations)
        evaluations += 1.0
        result = point
        result.time = x
        result.value = value[0]
        result.evaluations = evaluations
        if degenerate:
            break
        f = value[order]
        df = value[order + 1]
        if f < 0.0:
            x_neg = x
        elif f > 0.0:
            x_pos = x
        else:
            break
        if (((x - x_pos) * df - f) * ((x - x_neg) * df - f) > 0.0) or (
                ti.abs(2.0 * f) > ti.abs(step_old * df)):
            step_old = step
            step = 0.5 * (x_pos - x_neg)
            x = x_neg + step
        else:
            step_old = step
            step = f / df
            done = _NEWTON_DONE
            if halley != 0:
                # Halley's correction from F'' (known in closed form): cubic convergence, so
                # a step below 1e-6 of x leaves an error of order its cube.
                denominator = 2.0 * df * df - f * value[2]
                if denominator > 0.0:  # the same direction as the Newton step
                    step = 2.0 * f * df / denominator
                    done = _HALLEY_DONE
            x -= step
            if ti.abs(step) <= done * ti.abs(x) + 1e-300:
                result.time = x
                break
        if ti.abs(step) <= _RELATIVE_XTOL * ti.abs(x) + 1e-300:
            result.time = x
            break
    return result


@ti.func
def first_downward_crossing(kind: ti.i32, seg_a: Segment, seg_b: Segment, direction: ti.f64,
                            gx: ti.f64, gy: ti.f64, g0: ti.f64, gq: ti.f64, lo: ti.f64, hi: ti.f64,
                            f_lo: ti.f64, f_hi: ti.f64, d_lo: ti.f64, d_hi: ti.f64,
                            threshold_at_anchor: ti.f64, at_anchor: ti.i32) -> Crossing:
    """First time in ``[lo, hi]`` at which F falls through zero, or :data:`NO_ROOT`.

    Mirrors ``wedgemc.reference.roots.first_downward_crossing``: F must fall below
    ``threshold_at_anchor`` (= -eps) in the piece that starts at the segment's anchor.
    Stage 0 finds the extremum of F (if F' changes sign) and picks the piece; stage 1
    refines the crossing in it (one call site of :func:`find_root`, see there). Returns
    the time, the evaluations of the event function and, where a search ended at the
    returned time, the states of its last evaluation (:class:`Crossing`).
    """
    result = NO_ROOT
    kept = no_crossing()  # the search that ended at `result`, with its states
    first_threshold = 0.0
    if at_anchor != 0:
        first_threshold = threshold_at_anchor
    split = d_lo * d_hi < 0.0
    search = 0
    if split:
        search = 1
    order = 1
    search_lo = lo
    search_hi = hi
    value_lo = d_lo
    value_hi = d_hi
    slope_lo = 0.0  # slopes of the crossing's piece: F' at its ends (0 at an extremum)
    slope_hi = 0.0
    evaluations = 0.0
    # A split step: one evaluation at the Hermite interpolant's extremum usually brackets the
    # crossing already (a minimum below the threshold, or a maximum above zero before a
    # negative end), which saves the exact extremum search; else that search decides.
    predicted = 0
    pending = 0  # the predicted bracket still needs its crossing refined
    if split and d_lo > 0.0 and f_lo >= 0.0 and f_hi < 0.0:
        # F rises from a value >= 0 to its maximum and falls through zero before hi: the
        # crossing beyond the maximum (the rule's answer) is the step's only one, so the
        # root is searched in the whole step and the maximum is never evaluated. F(lo) = 0
        # (an anchor at contact) counts as positive: F rises from it.
        predicted = 1
        pending = 1
        result = lo
        value_lo = ti.max(f_lo, _TINY)
        value_hi = f_hi
        slope_lo = d_lo
        slope_hi = d_hi
        search = 0
    elif split:
        turn = hermite_turn(lo, hi, f_lo, f_hi, d_lo, d_hi)
        at_turn = event_function(kind, seg_a, seg_b, direction, gx, gy, g0, gq, turn)  # no states kept
        evaluations += 1.0
        if d_lo < 0.0 and at_turn[0] < first_threshold:
            predicted = 1
            result = lo
            if f_lo > 0.0:
                pending = 1
                search_lo = lo
                search_hi = turn
                value_lo = f_lo
                value_hi = at_turn[0]
                slope_lo = d_lo
                slope_hi = at_turn[1]
        elif d_lo > 0.0 and at_turn[0] > 0.0 and at_turn[0] >= first_threshold and f_hi < 0.0:
            predicted = 1
            pending = 1
            result = turn
            search_lo = turn
            search_hi = hi
            value_lo = at_turn[0]
            value_hi = f_hi
            slope_lo = at_turn[1]
            slope_hi = d_hi
        if predicted != 0:
            search = 0
    for stage in range(2):
        found = no_crossing()
        found.time = lo
        found.value = f_lo
        if stage == 1 and pending != 0:
            search = 1
            order = 0
        if search != 0:
            found = find_root(kind, order, seg_a, seg_b, direction, gx, gy, g0, gq, search_lo, search_hi,
                              value_lo, value_hi, slope_lo, slope_hi, ti.cast(order == 0, ti.i32))
            evaluations += found.evaluations
        if stage == 0 and predicted == 0:
            search = 0
            order = 0
            if split:
                turn = found.time
                f_turn = found.value
                if f_turn < first_threshold:
                    result = lo
                    if f_lo > 0.0:
                        search = 1
                        search_lo = lo
                        search_hi = turn
                        value_lo = f_lo
                        value_hi = f_turn
                        slope_lo = d_lo
                elif f_hi < 0.0:
                    result = turn
                    kept = found
                    if f_turn > 0.0:
                        search = 1
                        search_lo = turn
                        search_hi = hi
                        value_lo = f_turn
                        value_hi = f_hi
                        slope_hi = d_hi
            elif f_hi < first_threshold:
                result = lo
                if f_lo > 0.0:
                    search = 1
                    search_lo = lo
                    search_hi = hi
                    value_lo = f_lo
                    value_hi = f_hi
                    slope_lo = d_lo
                    slope_hi = d_hi
        elif search != 0:
            result = found.time
            kept = found
    kept.time = result
    kept.evaluations = evaluations
    if result == NO_ROOT or result == lo:
        kept.at = NO_ROOT  # no search ended there (lo: the scan's point)
    return kept


@ti.func
def next_cosine_crossing(constant: ti.f64, amplitude: ti.f64, phase_now: ti.f64, om: ti.f64,
                         upward: ti.i32) -> ti.f64:
    """Time until ``constant + amplitude cos(phase_now + om tau)`` crosses zero (analytic stuck release).

    Port of ``wedgemc.reference.roots.next_cosine_crossing``; ``inf`` is returned as 1e300.
    """
    sign = 1.0
    if upward == 0:
        sign = -1.0
    c = sign * constant
    q = sign * amplitude
    two_pi = 6.283185307179586
    result = 1e300
    if c + q * ti.cos(phase_now) > 0.0:
        result = 0.0
    elif q != 0.0 and ti.abs(c) < ti.abs(q):
        angle = ti.acos(-c / q)
        psi = -angle
        if q < 0.0:
            psi = angle
        delta = ti.math.mod(psi - phase_now, two_pi)
        if delta < 0.0:
            delta += two_pi
        if delta > two_pi - 1e-10:
            delta = 0.0
        result = delta / om
    return result
