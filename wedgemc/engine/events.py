"""Taichi device functions: exact event location inside one detection step.

The same algorithm as :mod:`wedgemc.reference.roots` (split the step at an extremum
of the event function, then bracket the first downward crossing), with a safeguarded
Newton iteration instead of Brent's method: the kernels know every derivative in
closed form, so Newton converges quadratically and bisection guards the bracket.
"""


import taichi as ti

from wedgemc.engine.closed_form import KIND_JERK, Segment, Vec2, Vec3, event_function

NO_ROOT = -1.0
_MAX_ITERATIONS = 100
_RELATIVE_XTOL = 4.0 * 2.220446049250313e-16
#: A Newton step this small (relative) leaves an error of order its square: accept the
#: new iterate without spending one more closed-form evaluation to confirm it.
_NEWTON_DONE = 1e-9
#: The same for a Halley step (error of order its cube).
_HALLEY_DONE = 1e-6
#: Newton steps on the Hermite cubic (no closed form involved).
HERMITE_ITERATIONS = 4


@ti.func
def hermite_start(lo: ti.f64, hi: ti.f64, f_lo: ti.f64, f_hi: ti.f64, d_lo: ti.f64, d_hi: ti.f64) -> ti.f64:
    """Root in ``[lo, hi]`` of the cubic Hermite interpolant of the end values and slopes
    (error ``O(w^4)`` against ``O(w^2)`` of regula falsi): Newton on the cubic from the
    regula-falsi point, kept in the bracket; no closed-form evaluation."""
    w = hi - lo
    t = f_lo / (f_lo - f_hi)
    a0 = w * d_lo
    a1 = w * d_hi
    for _ in range(HERMITE_ITERATIONS):
        t2 = t * t
        t3 = t2 * t
        p = (2.0 * t3 - 3.0 * t2 + 1.0) * f_lo + (t3 - 2.0 * t2 + t) * a0 + (3.0 * t2 - 2.0 * t3) * f_hi \
            + (t3 - t2) * a1
        dp = (6.0 * t2 - 6.0 * t) * (f_lo - f_hi) + (3.0 * t2 - 4.0 * t + 1.0) * a0 + (3.0 * t2 - 2.0 * t) * a1
        if dp != 0.0:
            t = ti.min(1.0, ti.max(0.0, t - p / dp))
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


@ti.func
def find_root(kind: ti.i32, order: ti.i32, seg_a: Segment, seg_b: Segment, direction: ti.f64,
              gx: ti.f64, gy: ti.f64, g0: ti.f64, gq: ti.f64, lo: ti.f64, hi: ti.f64,
              f_lo: ti.f64, f_hi: ti.f64, d_lo: ti.f64, d_hi: ti.f64, slopes_known: ti.i32) -> Vec3:
    """Root of F (order 0) or F' (order 1) in ``[lo, hi]`` by safeguarded Newton (rtsafe).

    ``f_lo``, ``f_hi`` are the function's values at the ends (from the grid scan: no
    closed-form evaluation is spent on them); where their slopes ``d_lo``, ``d_hi`` are
    known too (``slopes_known``), Newton starts from the root of the Hermite cubic
    (:func:`hermite_start`, usually within round-off after one evaluation), else from the
    regula-falsi point; bisection keeps it inside the bracket; without a sign change (round-off) the end
    nearer to zero is returned. Returns ``(root, F(root))`` — F itself, whatever the
    order, so the caller learns F at an extremum without another evaluation. One
    evaluation site in one loop: every call site of an inlined Taichi function is
    compiled again, so this keeps the kernel's compile time short.
    """
    result = Vec3(lo, 0.0, 0.0)
    if f_lo == 0.0 or f_hi == 0.0 or f_lo * f_hi > 0.0:
        at = lo
        if f_lo != 0.0 and (f_hi == 0.0 or ti.abs(f_hi) < ti.abs(f_lo)):
            at = hi
        result = Vec3(at, event_function(kind, seg_a, seg_b, direction, gx, gy, g0, gq, at)[0], 1.0)
    else:
        x_neg = lo  # end of the bracket where f < 0
        x_pos = hi
        if f_lo > 0.0:
            x_neg = hi
            x_pos = lo
        x = lo + f_lo * (hi - lo) / (f_lo - f_hi)  # regula falsi: close to the root already
        if slopes_known != 0:
            x = hermite_start(lo, hi, f_lo, f_hi, d_lo, d_hi)
        step_old = hi - lo
        step = step_old
        evaluations = 0.0
        halley = ti.cast(order == 0 and kind != KIND_JERK, ti.i32)  # the jerk's F'' is not evaluated
        for _ in range(_MAX_ITERATIONS):
            value = event_function(kind, seg_a, seg_b, direction, gx, gy, g0, gq, x)
            evaluations += 1.0
            f = value[order]
            df = value[order + 1]
            result = Vec3(x, value[0], evaluations)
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
                    if denominator * df > 0.0:
                        step = 2.0 * f * df / denominator
                        done = _HALLEY_DONE
                x -= step
                if ti.abs(step) <= done * ti.abs(x) + 1e-300:
                    result[0] = x
                    break
            if ti.abs(step) <= _RELATIVE_XTOL * ti.abs(x) + 1e-300:
                result[0] = x
                break
    return result


@ti.func
def first_downward_crossing(kind: ti.i32, seg_a: Segment, seg_b: Segment, direction: ti.f64,
                            gx: ti.f64, gy: ti.f64, g0: ti.f64, gq: ti.f64, lo: ti.f64, hi: ti.f64,
                            f_lo: ti.f64, f_hi: ti.f64, d_lo: ti.f64, d_hi: ti.f64,
                            threshold_at_anchor: ti.f64, at_anchor: ti.i32) -> Vec2:
    """First time in ``[lo, hi]`` at which F falls through zero, or :data:`NO_ROOT`.

    Mirrors ``wedgemc.reference.roots.first_downward_crossing``: F must fall below
    ``threshold_at_anchor`` (= -eps) in the piece that starts at the segment's anchor.
    Stage 0 finds the extremum of F (if F' changes sign) and picks the piece; stage 1
    refines the crossing in it (one call site of :func:`find_root`, see there). Returns
    ``(time, evaluations of the event function)``.
    """
    result = NO_ROOT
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
    if split:
        turn = hermite_turn(lo, hi, f_lo, f_hi, d_lo, d_hi)
        at_turn = event_function(kind, seg_a, seg_b, direction, gx, gy, g0, gq, turn)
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
        found = Vec3(lo, f_lo, 0.0)
        if stage == 1 and pending != 0:
            search = 1
            order = 0
        if search != 0:
            found = find_root(kind, order, seg_a, seg_b, direction, gx, gy, g0, gq, search_lo, search_hi,
                              value_lo, value_hi, slope_lo, slope_hi, ti.cast(order == 0, ti.i32))
            evaluations += found[2]
        if stage == 0 and predicted == 0:
            search = 0
            order = 0
            if split:
                turn = found[0]
                f_turn = found[1]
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
            result = found[0]
    return Vec2(result, evaluations)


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
