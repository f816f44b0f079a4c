"""Taichi device functions: certified jumps over the detection grid (README, *Certified event detection*).

Between events every event function ``F`` (gap, speed, hold) is a fixed combination of a
segment's closed-form terms, so ``M >= max |F'''|`` over the rest of the period follows
from the term magnitudes (:func:`segment_bound`, the bounds of
:mod:`wedgemc.reference.certify` at ``t_lo = 0``). From a grid point with value, slope and
curvature ``F0, F1, F2``, Taylor's theorem with the Lagrange remainder gives
``F(s) >= L(s) = F0 + F1 s + F2 s^2/2 - M s^3/6``; while ``L`` stays above the event
threshold no event can lie in ``[0, s]``. The scan then crosses ``2^m`` grid steps at once
with the precomputed jump propagators (:data:`wedgemc.engine.layout.JUMP_LEVELS`), so a
proven stretch costs one matrix-vector product instead of ``2^m`` steps and no
transcendental call; where no jump can be proven the grid step decides as before. Every
landing point is a grid point, so the events found are the grid's own.
"""


import taichi as ti

from wedgemc.engine.closed_form import KIND_GAP, KIND_HOLD, Segment

#: Relative inflation of every derivative bound: covers round-off in the bound itself
#: (as ``wedgemc.reference.certify.BOUND_MARGIN``).
BOUND_MARGIN = 1e-6


@ti.func
def hypot(a: ti.f64, b: ti.f64) -> ti.f64:
    """``sqrt(a^2 + b^2)`` without overflow (Taichi has no hypot)."""
    m = ti.max(ti.abs(a), ti.abs(b))
    result = 0.0
    if m > 0.0:
        result = m * ti.sqrt((a / m) ** 2 + (b / m) ** 2)
    return result


@ti.func
def homogeneous_bound(lam: ti.f64, disc: ti.f64, root: ti.f64, p: ti.f64, q: ti.f64, t_hi: ti.f64) -> ti.f64:
    """``max |e^{-lam tau} (p C + q S)|`` on ``[0, t_hi]`` (``reference.certify.homogeneous_bound`` at 0)."""
    ap = ti.abs(p)
    aq = ti.abs(q)
    result = 0.0
    if disc < 0.0:
        robust = ap + aq * ti.min(t_hi, 1.0 / root)
        result = ti.min(robust, hypot(p, q / root))
    elif disc > 0.0:
        robust = ap + aq * ti.min(t_hi, 0.5 / root)
        modal = 0.5 * (ti.abs(p + q / root) + ti.abs(p - q / root))
        result = ti.min(robust, modal)
    else:
        result = ap + aq * t_hi
    return result


@ti.func
def harmonic_bound(P: ti.f64, R: ti.f64, G: ti.f64, H: ti.f64, om: ti.f64, order: ti.template(),
                   t_hi: ti.f64) -> ti.f64:
    """``max |d^n/dtau^n [(P + tau G) cos + (R + tau H) sin]|`` on ``[0, t_hi]``."""
    power = 1.0
    lower = 0.0  # order * om^(order - 1)
    for _ in ti.static(range(order)):
        lower = lower * om + power
        power *= om
    return hypot(P, R) * power + hypot(G, H) * (t_hi * power + lower)


@ti.func
def next_derivative(p: ti.f64, q: ti.f64, lam: ti.f64, k: ti.f64) -> ti.types.vector(2, ti.f64):
    """Homogeneous ``(p, q)`` of ``u^(n+1)`` from those of ``u^(n)``."""
    u_next = q - lam * p
    return ti.Vector([u_next, -(lam * u_next + k * p)])


@ti.func
def segment_bound(kind: ti.i32, seg_a: Segment, seg_b: Segment, gx: ti.f64, gy: ti.f64, gq: ti.f64,
                  t_hi: ti.f64) -> ti.f64:
    """``M >= max |F'''|`` on ``[0, t_hi]`` of the gap (FREE), the speed or the hold (STICK)
    (``GapFunction.bound``, ``StickFunctions.bound_*`` of the reference), inflated by
    :data:`BOUND_MARGIN`."""
    third = next_derivative(seg_a.p2, seg_a.q2, seg_a.lam, seg_a.k)
    result = 0.0
    if kind == KIND_GAP:
        third_b = next_derivative(seg_b.p2, seg_b.q2, seg_b.lam, seg_b.k)
        result = (homogeneous_bound(seg_a.lam, seg_a.disc, seg_a.root, third[0], third[1], t_hi)
                  + homogeneous_bound(seg_b.lam, seg_b.disc, seg_b.root, third_b[0], third_b[1], t_hi)
                  + harmonic_bound(seg_a.Ph - seg_b.Ph, seg_a.Rh - seg_b.Rh, seg_a.G - seg_b.G, seg_a.H - seg_b.H,
                                   seg_a.om, 3, t_hi))
    else:
        fourth = next_derivative(third[0], third[1], seg_a.lam, seg_a.k)
        if kind == KIND_HOLD:
            result = (homogeneous_bound(seg_a.lam, seg_a.disc, seg_a.root, gx * third[0] + gy * fourth[0],
                                        gx * third[1] + gy * fourth[1], t_hi)
                      + ti.abs(gx) * harmonic_bound(seg_a.Ph, seg_a.Rh, seg_a.G, seg_a.H, seg_a.om, 3, t_hi)
                      + ti.abs(gy) * harmonic_bound(seg_a.Ph, seg_a.Rh, seg_a.G, seg_a.H, seg_a.om, 4, t_hi)
                      + ti.abs(gq) * seg_a.om ** 3)
        else:  # KIND_SPEED
            result = (homogeneous_bound(seg_a.lam, seg_a.disc, seg_a.root, fourth[0], fourth[1], t_hi)
                      + harmonic_bound(seg_a.Ph, seg_a.Rh, seg_a.G, seg_a.H, seg_a.om, 4, t_hi))
    return result * (1.0 + BOUND_MARGIN)


@ti.func
def taylor_floor(F0: ti.f64, F1: ti.f64, F2: ti.f64, M: ti.f64, s: ti.f64) -> ti.f64:
    """``L(s)``: the Lagrange lower bound of ``F`` at ``s`` from the point's F, F', F''."""
    return F0 + s * (F1 + s * (0.5 * F2 - s * M / 6.0))


@ti.func
def provable_extent(F0: ti.f64, F1: ti.f64, F2: ti.f64, M: ti.f64, threshold: ti.f64, s: ti.f64) -> ti.i32:
    """Whether ``L > threshold`` on all of ``[0, s]``.

    ``L`` is a cubic with a negative leading coefficient: on ``[0, inf)`` it falls to its
    local minimum ``x_min`` (the smaller root of ``L'``), rises to the local maximum and then
    falls for good, so ``L > threshold`` on ``[0, s]`` iff it holds at 0, at ``s`` and, when
    ``0 < x_min < s``, at ``x_min``.
    """
    ok = F0 > threshold and taylor_floor(F0, F1, F2, M, s) > threshold
    if ok:
        x_min = -1.0  # the smaller root of L'(x) = F1 + F2 x - (M/2) x^2, if any
        if M > 0.0:
            d = F2 * F2 + 2.0 * M * F1
            if d >= 0.0:
                w = ti.sqrt(d)
                q = -0.5 * (F2 + w)
                if F2 < 0.0:
                    q = -0.5 * (F2 - w)  # cancellation-free (reference.certify.certified_step)
                x_min = 0.0
                if q != 0.0:
                    x_min = ti.min(-2.0 * q / M, F1 / q)
        elif F2 > 0.0:
            x_min = -F1 / F2
        if 0.0 < x_min and x_min < s and not taylor_floor(F0, F1, F2, M, x_min) > threshold:
            ok = False
    return ok


@ti.func
def quick_proven(F0: ti.f64, D0: ti.f64, C0: ti.f64, M: ti.f64, threshold: ti.f64, h: ti.f64) -> ti.i32:
    """A cheap sufficient test of :func:`provable_extent` over ``[0, h]``: ``L`` stays above
    ``F0 - h (|F'| + h (|F''|/2 + h M/6))`` there, so where that floor clears the threshold
    (a function far from zero for one step, the common case) no root or sqrt is needed."""
    return F0 > threshold and F0 - h * (ti.abs(D0) + h * (0.5 * ti.abs(C0) + h * M / 6.0)) > threshold


@ti.func
def step_proven(F0: ti.f64, D0: ti.f64, C0: ti.f64, F1: ti.f64, D1: ti.f64, C1: ti.f64, M: ti.f64,
                threshold: ti.f64, h: ti.f64) -> ti.i32:
    """Whether one step of length ``h`` is proven free of the event from the values, slopes
    and curvatures at both ends: the bound forward from the left end over the whole step, or
    forward over ``q h`` and backward from the right end (``G(u) = F(b - u)``) over the rest,
    for ``q`` = 1/4, 1/2, 3/4 (``reference.certify.step_proven``)."""
    ok = quick_proven(F0, D0, C0, M, threshold, h) or quick_proven(F1, -D1, C1, M, threshold, h)
    if not ok:
        ok = provable_extent(F0, D0, C0, M, threshold, h)
    for q in ti.static([0.5, 0.25, 0.75]):
        if not ok and provable_extent(F0, D0, C0, M, threshold, q * h):
            ok = provable_extent(F1, -D1, C1, M, threshold, (1.0 - q) * h)
    return ok


@ti.func
def jump_level(F0: ti.f64, F1: ti.f64, F2: ti.f64, M: ti.f64, threshold: ti.f64, h: ti.f64,
               top: ti.i32) -> ti.i32:
    """The largest ``m <= top`` such that ``2^m`` grid steps are proven free of the event
    (0: not even two steps)."""
    m = top
    while m > 0 and not provable_extent(F0, F1, F2, M, threshold, h * (1 << m)):
        m -= 1
    return m


@ti.func
def bolster_bounds(seg: Segment, t_hi: ti.f64) -> ti.types.vector(2, ti.f64):
    """``M >= max |x^(4)|`` and ``M >= max |x^(6)|`` on ``[0, t_hi]``: the third derivatives of the
    velocity and of the jerk, whose sign changes are the extremes the record window tracks."""
    third = next_derivative(seg.p2, seg.q2, seg.lam, seg.k)
    fourth = next_derivative(third[0], third[1], seg.lam, seg.k)
    fifth = next_derivative(fourth[0], fourth[1], seg.lam, seg.k)
    sixth = next_derivative(fifth[0], fifth[1], seg.lam, seg.k)
    velocity = (homogeneous_bound(seg.lam, seg.disc, seg.root, fourth[0], fourth[1], t_hi)
                + harmonic_bound(seg.Ph, seg.Rh, seg.G, seg.H, seg.om, 4, t_hi))
    jerk = (homogeneous_bound(seg.lam, seg.disc, seg.root, sixth[0], sixth[1], t_hi)
            + harmonic_bound(seg.Ph, seg.Rh, seg.G, seg.H, seg.om, 6, t_hi))
    return ti.Vector([velocity, jerk]) * (1.0 + BOUND_MARGIN)


@ti.func
def sign_kept_level(F0: ti.f64, F1: ti.f64, F2: ti.f64, M: ti.f64, h: ti.f64, top: ti.i32) -> ti.i32:
    """The largest ``m <= top`` such that ``F`` provably keeps the sign of ``F0`` over ``2^m``
    steps (0 where ``F0 = 0``)."""
    level = 0
    if F0 > 0.0:
        level = jump_level(F0, F1, F2, M, 0.0, h, top)
    elif F0 < 0.0:
        level = jump_level(-F0, -F1, -F2, M, 0.0, h, top)
    return level


@ti.func
def flight_end_bracket(F1: ti.f64, F2: ti.f64, M: ti.f64, width: ti.f64) -> ti.types.vector(3, ti.f64):
    """A gap that leaves contact (``F(0) = 0``) rising (``F1 > 0``) and curving down (``F2 < 0``),
    with ``|F'''| <= M``: ``(s, U, D)`` such that the gap's first crossing is its only one in
    ``(0, s]``, ``s < width``, ``F(s) <= U < 0`` and ``F'(s) <= D < 0``; ``s = -1`` where the
    bound cannot prove it (a flight that outlasts ``width``, or too strong a third derivative).

    The proof: ``F >= L(t) = F1 t + F2 t^2/2 - M t^3/6 > 0`` before ``L``'s first root, the slope
    ``F' <= F1 + F2 t + M t^2/2 < 0`` (convex: checked at both ends) from just before that
    root to ``s``, and ``F(s) <= F1 s + F2 s^2/2 + M s^3/6 < 0`` just beyond the upper bound's
    first root. So a flight shorter than a detection step needs no grid value at all.
    """
    result = ti.Vector([-1.0, 0.0, 0.0])
    if F1 > 0.0 and F2 < 0.0 and M >= 0.0:
        rising = 2.0 * F1 / (-0.5 * F2 + ti.sqrt(0.25 * F2 * F2 + 2.0 * M * F1 / 3.0))  # L's first root
        disc = 0.25 * F2 * F2 - 2.0 * M * F1 / 3.0
        if disc > 0.0:
            falling = 2.0 * F1 / (-0.5 * F2 + ti.sqrt(disc))  # the upper bound's first root
            lo = rising * (1.0 - 1e-6)
            hi = falling * (1.0 + 1e-6)
            floor_lo = lo * (F1 + lo * (0.5 * F2 - lo * M / 6.0))
            ceiling_hi = hi * (F1 + hi * (0.5 * F2 + hi * M / 6.0))
            slope_lo = F1 + lo * (F2 + 0.5 * M * lo)
            slope_hi = F1 + hi * (F2 + 0.5 * M * hi)
            if hi < width and floor_lo > 0.0 and ceiling_hi < 0.0 and slope_lo < 0.0 and slope_hi < 0.0:
                result = ti.Vector([hi, ceiling_hi, slope_hi])
    return result
