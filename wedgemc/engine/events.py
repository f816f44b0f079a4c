"""Taichi device functions: exact event location inside one detection step.

The same algorithm as :mod:`wedgemc.reference.roots` (split the step at an extremum
of the event function, then bracket the first downward crossing), with a safeguarded
Newton iteration instead of Brent's method: the kernels know every derivative in
closed form, so Newton converges quadratically and bisection guards the bracket.
"""


import taichi as ti

from wedgemc.engine.closed_form import Segment, Vec2, event_function

NO_ROOT = -1.0
_MAX_ITERATIONS = 100
_RELATIVE_XTOL = 4.0 * 2.220446049250313e-16
#: A Newton step this small (relative) leaves an error of order its square: accept the
#: new iterate without spending one more closed-form evaluation to confirm it.
_NEWTON_DONE = 1e-9


@ti.func
def find_root(kind: ti.i32, order: ti.i32, seg_a: Segment, seg_b: Segment, direction: ti.f64,
              gx: ti.f64, gy: ti.f64, g0: ti.f64, gq: ti.f64, lo: ti.f64, hi: ti.f64,
              f_lo: ti.f64, f_hi: ti.f64) -> Vec2:
    """Root of F (order 0) or F' (order 1) in ``[lo, hi]`` by safeguarded Newton (rtsafe).

    ``f_lo``, ``f_hi`` are the function's values at the ends (from the grid scan: no
    closed-form evaluation is spent on them). Newton starts from the regula-falsi point
    and bisection keeps it inside the bracket; without a sign change (round-off) the end
    nearer to zero is returned. Returns ``(root, F(root))`` — F itself, whatever the
    order, so the caller learns F at an extremum without another evaluation. One
    evaluation site in one loop: every call site of an inlined Taichi function is
    compiled again, so this keeps the kernel's compile time short.
    """
    result = Vec2(lo, 0.0)
    if f_lo == 0.0 or f_hi == 0.0 or f_lo * f_hi > 0.0:
        at = lo
        if f_lo != 0.0 and (f_hi == 0.0 or ti.abs(f_hi) < ti.abs(f_lo)):
            at = hi
        result = Vec2(at, event_function(kind, seg_a, seg_b, direction, gx, gy, g0, gq, at)[0])
    else:
        x_neg = lo  # end of the bracket where f < 0
        x_pos = hi
        if f_lo > 0.0:
            x_neg = hi
            x_pos = lo
        x = lo + f_lo * (hi - lo) / (f_lo - f_hi)  # regula falsi: close to the root already
        step_old = hi - lo
        step = step_old
        for _ in range(_MAX_ITERATIONS):
            value = event_function(kind, seg_a, seg_b, direction, gx, gy, g0, gq, x)
            f = value[order]
            df = value[order + 1]
            result = Vec2(x, value[0])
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
                x -= step
                if ti.abs(step) <= _NEWTON_DONE * ti.abs(x) + 1e-300:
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
                            threshold_at_anchor: ti.f64, at_anchor: ti.i32) -> ti.f64:
    """First time in ``[lo, hi]`` at which F falls through zero, or :data:`NO_ROOT`.

    Mirrors ``wedgemc.reference.roots.first_downward_crossing``: F must fall below
    ``threshold_at_anchor`` (= -eps) in the piece that starts at the segment's anchor.
    Stage 0 finds the extremum of F (if F' changes sign) and picks the piece; stage 1
    refines the crossing in it (one call site of :func:`find_root`, see there).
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
    for stage in range(2):
        found = Vec2(lo, f_lo)
        if search != 0:
            found = find_root(kind, order, seg_a, seg_b, direction, gx, gy, g0, gq, search_lo, search_hi,
                              value_lo, value_hi)
        if stage == 0:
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
                elif f_hi < 0.0:
                    result = turn
                    if f_turn > 0.0:
                        search = 1
                        search_lo = turn
                        search_hi = hi
                        value_lo = f_turn
                        value_hi = f_hi
            elif f_hi < first_threshold:
                result = lo
                if f_lo > 0.0:
                    search = 1
                    search_lo = lo
                    search_hi = hi
                    value_lo = f_lo
                    value_hi = f_hi
        elif search != 0:
            result = found[0]
    return result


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
