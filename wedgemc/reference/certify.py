"""Certified event detection: prove stretches of a segment event-free, locate roots by Hermite + Newton.

Between events every event function ``F`` (gap, velocity, separation force) is a linear
combination of a segment's closed form (``wedgemc.model.segments``): polynomial terms of
degree <= 2, harmonic terms ``(P + tau G) cos(Omega tau) + (R + tau H) sin(Omega tau)`` and
the homogeneous part ``e^{-lam tau} (p C(tau) + q S(tau))``. Its third derivative is again
such a combination (the polynomial part drops out), so ``M >= max |F'''|`` over an interval
follows from the term magnitudes alone (:func:`homogeneous_bound`, :func:`harmonic_bound`).

**The bound.** With ``F0, F1, F2`` the value, slope and curvature at ``a`` and
``M >= max |F'''|`` on ``[a, a + h]``, Taylor's theorem with the Lagrange remainder gives,
for ``0 <= s <= h``::

    F(a + s) >= L(s) = F0 + F1 s + F2 s^2 / 2 - M s^3 / 6
    |F''(a + s) - F2| <= M s

*Proof sketch.* ``F(a+s) = F0 + F1 s + F2 s^2/2 + F'''(xi) s^3/6`` for some ``xi`` in
``(a, a+s)`` and ``|F'''(xi)| <= M``; the same argument one order lower bounds ``F''``.
So ``[a, a + s]`` holds no downward crossing of ``F`` through the threshold while
``L > threshold`` on it (:func:`certified_step`, the first root of the cubic ``L``), and
``F`` has at most one extremum on ``[a, a + h]`` when ``|F2| > M h`` (``F''`` keeps its sign,
so ``F'`` is monotone): then the two end values and slopes decide the interval exactly, as
in the detection-grid scan, but with a proof instead of an assumption
(:func:`unimodal_crossing`). A third, zeroth-order test is the envelope: the polynomial
part's minimum minus the amplitudes of the harmonic and homogeneous terms bounds ``F``
from below on any interval. :func:`first_crossing` walks a segment with these two tests,
jumping as far as ``L`` allows and halving the trial step only where neither test decides;
the floating-point error of the closed forms (~1e-16 of the term sizes) is covered by
inflating ``M`` by :data:`BOUND_MARGIN` and by the event threshold of the caller.

**Roots** are predicted by the cubic Hermite interpolant of the bracket's end values and
slopes and finished by Newton's method on the analytic derivative, kept inside the
bracket (:func:`refine_root`): typically two closed-form evaluations per root.

Everything here is scalar arithmetic with bounded loops and no allocation, so that each
function transcribes one to one into a Taichi ``ti.func``; the closed form itself enters as
the ``evaluate(tau) -> (F, F', F'')``, ``bound(t_lo, t_hi) -> M`` and ``envelope`` callables
(README, *Certified event detection*).
"""

from __future__ import annotations

import math
from collections.abc import Callable

#: Relative inflation of every derivative bound: covers round-off in the bound itself.
BOUND_MARGIN = 1e-6
#: Bisection steps on the model cubic L (no closed-form evaluation involved).
CUBIC_BISECTIONS = 60
#: Newton / bisection steps of one root refinement, at most.
ROOT_ITERATIONS = 60
#: Trial steps of one scan, at most; beyond it :func:`first_crossing` gives up (returns NaN).
MAX_SCAN_STEPS = 100000
#: A certified jump shorter than this fraction of the trial step halves the trial step instead.
ACCEPT_FRACTION = 0.5
#: Safety factor on Halley's error estimate before a step is accepted without a further evaluation.
HALLEY_SAFETY = 100.0
#: Growth of the trial step after a full jump: halving is free of closed-form evaluations, so trial steps are bold.
GROWTH = 4.0
#: Halvings of the trial step below the initial one after which the end values decide anyway.
MAX_HALVINGS = 40


def homogeneous_bound(lam: float, disc: float, root: float, p: float, q: float, t_lo: float, t_hi: float) -> float:
    """``max |e^{-lam tau} (p C(tau) + q S(tau))|`` over ``tau`` in ``[t_lo, t_hi]``, ``0 <= t_lo``, bounded above.

    ``(C, S)`` is ``(cos, sin/root)`` (``disc < 0``), ``(cosh, sinh/root)`` (``disc > 0``) or
    ``(1, tau)`` (``disc = 0``), ``root = sqrt|disc|``, ``lam >= 0``, ``lam^2 - disc >= 0``. Two valid
    bounds are taken and the smaller kept: a robust one (``|C e^{-lam tau}| <= e^{r t_lo}``,
    ``|S e^{-lam tau}| <= min(t_hi, 1/root) e^{r t_lo}`` with the slowest rate ``r``) and the
    modal one (amplitude of each exponential mode times its decay at ``t_lo``), which is sharp
    far from the critical point and lets a heavily damped fast mode drop out of the bound.
    """
    ap, aq = abs(p), abs(q)
    if disc < 0.0:  # under-damped: e^{-lam tau} (p cos + q sin/root), amplitude hypot(p, q/root)
        damp = math.exp(-lam * t_lo)
        robust = ap + aq * min(t_hi, 1.0 / root)
        modal = math.hypot(p, q / root)
        return damp * min(robust, modal)
    if disc > 0.0:  # over-damped: modes e^{r1 tau}, e^{r2 tau}, r1 = root - lam >= r2 = -(lam + root)
        r1 = -(lam * lam - disc) / (lam + root)  # root - lam without cancellation
        r2 = -(lam + root)
        slow = math.exp(r1 * t_lo)
        robust = slow * (ap + aq * min(t_hi, 0.5 / root))
        modal = 0.5 * (abs(p + q / root) * slow + abs(p - q / root) * math.exp(r2 * t_lo))
        return min(robust, modal)
    return math.exp(-lam * t_lo) * (ap + aq * t_hi)  # critical: e^{-lam tau} (p + q tau)


def harmonic_bound(P: float, R: float, G: float, H: float, Omega: float, order: int, t_hi: float) -> float:
    """``max |d^n/dtau^n [(P + tau G) cos(Omega tau) + (R + tau H) sin(Omega tau)]|`` on ``[0, t_hi]``.

    ``d^n [tau f] = tau f^(n) + n f^(n-1)`` and ``|f^(n)| <= hypot(G, H) Omega^n`` for the
    harmonic ``f = G cos + H sin``; ``G = H = 0`` except at exact resonance.
    """
    power = Omega ** order
    return math.hypot(P, R) * power + math.hypot(G, H) * (t_hi * power + order * Omega ** (order - 1))


def quadratic_minimum(c0: float, c1: float, c2: float, t_lo: float, t_hi: float) -> float:
    """``min (c0 + c1 tau + c2 tau^2 / 2)`` over ``[t_lo, t_hi]`` (the polynomial part of an event function)."""
    low = min(c0 + t_lo * (c1 + 0.5 * c2 * t_lo), c0 + t_hi * (c1 + 0.5 * c2 * t_hi))
    if c2 > 0.0 and t_lo < -c1 / c2 < t_hi:
        low = min(low, c0 - 0.5 * c1 * c1 / c2)
    return low


def next_derivative(p: float, q: float, lam: float, k: float) -> tuple[float, float]:
    """``(p, q)`` of ``u^(n+1)`` from those of ``u^(n)`` for ``u'' + 2 lam u' + k u = 0``.

    ``u^(n) = e^{-lam tau} (p C + q S)`` has ``u^(n)(0) = p`` and ``u^(n+1)(0) = q - lam p``;
    the pair of the next derivative is ``(u^(n+1)(0), u^(n+2)(0) + lam u^(n+1)(0))``.
    """
    u_next = q - lam * p
    return u_next, -(lam * u_next + k * p)


def _model(F0: float, F1: float, F2: float, M: float, s: float) -> float:
    return F0 + s * (F1 + s * (0.5 * F2 - s * M / 6.0))


def certified_step(F0: float, F1: float, F2: float, M: float, h: float, threshold: float) -> float:
    """Largest ``s`` in ``[0, h]`` with ``L(r) > threshold`` for every ``r`` in ``[0, s]``.

    ``L(s) = F0 + F1 s + F2 s^2/2 - M s^3/6`` (module docstring). The cubic is split at its
    critical points inside ``(0, h)`` into monotone pieces; on the first piece whose end
    falls to the threshold the crossing is bisected, keeping the side where ``L`` is above.
    Returns 0 when ``F0 <= threshold``.
    """
    G0 = F0 - threshold
    if not G0 > 0.0:
        return 0.0
    # Critical points: roots of L'(s) = F1 + F2 s - (M/2) s^2, in increasing order.
    c1, c2 = h, h
    if M > 0.0:
        d = F2 * F2 + 2.0 * M * F1
        if d >= 0.0:
            # Roots of -(M/2) s^2 + F2 s + F1 in the cancellation-free form: with a tiny M the
            # textbook (F2 - w) / M loses the finite root (-F1 / F2) to round-off.
            w = math.sqrt(d)
            q = -0.5 * (F2 + math.copysign(w, F2))
            if q != 0.0:
                c1, c2 = sorted((-2.0 * q / M, F1 / q))
            else:  # F2 = 0 and d = 0: a double root at 0
                c1 = c2 = 0.0
    elif F2 != 0.0:
        c1 = -F1 / F2
    ends = (min(max(c1, 0.0), h), min(max(c2, 0.0), h), h)
    left = 0.0
    for right in ends:
        if right > left and _model(G0, F1, F2, M, right) <= 0.0:
            lo, hi = left, right  # L(lo) > 0 >= L(hi), L monotone between
            for _ in range(CUBIC_BISECTIONS):
                mid = 0.5 * (lo + hi)
                if mid <= lo or mid >= hi:
                    break
                if _model(G0, F1, F2, M, mid) > 0.0:
                    lo = mid
                else:
                    hi = mid
            return lo
        left = max(left, right)
    return h


def provable_extent(F0: float, F1: float, F2: float, M: float, threshold: float, s: float) -> bool:
    """Whether ``L > threshold`` on all of ``[0, s]`` (the kernel's test before a jump or a step).

    ``L`` is a cubic with a negative leading coefficient: on ``[0, inf)`` it falls to its
    local minimum ``x_min`` (the smaller root of ``L'``), rises to its local maximum and then
    falls for good, so ``L > threshold`` on ``[0, s]`` iff it holds at 0, at ``s`` and, when
    ``0 < x_min < s``, at ``x_min``. (:func:`certified_step` finds the extent itself; this
    yes/no form is what a scan over fixed grid steps needs, at a few flops a test.)
    """
    if not (F0 > threshold and _model(F0, F1, F2, M, s) > threshold):
        return False
    x_min = math.inf  # the smaller root of L'(x) = F1 + F2 x - (M/2) x^2, if any
    if M > 0.0:
        d = F2 * F2 + 2.0 * M * F1
        if d >= 0.0:
            q = -0.5 * (F2 + math.copysign(math.sqrt(d), F2))  # cancellation-free, as in certified_step
            x_min = min(-2.0 * q / M, F1 / q) if q != 0.0 else 0.0
    elif F2 > 0.0:
        x_min = -F1 / F2
    return not (0.0 < x_min < s and not _model(F0, F1, F2, M, x_min) > threshold)


def step_proven(F0: float, D0: float, C0: float, F1: float, D1: float, C1: float, M: float,
                threshold: float, h: float) -> bool:
    """Whether one step of length ``h`` is proven free of a crossing from both ends' values,
    slopes and curvatures: :func:`provable_extent` forward from the left end over the whole
    step, or forward over ``q h`` and backward from the right end (``G(u) = F(b - u)``, so
    ``G' = -F'``) over the rest, for ``q`` = 1/2, 1/4, 3/4 (the kernel's test, same order)."""
    if provable_extent(F0, D0, C0, M, threshold, h):
        return True
    return any(provable_extent(F0, D0, C0, M, threshold, q * h)
               and provable_extent(F1, -D1, C1, M, threshold, (1.0 - q) * h) for q in (0.5, 0.25, 0.75))


def curvature_keeps_sign(F2: float, M: float, h: float) -> bool:
    """``F''`` cannot change sign on ``[a, a + h]`` (so ``F`` has at most one extremum there)."""
    return abs(F2) > M * h


def hermite_root(a: float, b: float, ga: float, gb: float, dga: float, dgb: float,
                 d2ga: float, d2gb: float, quintic: bool) -> float:
    """Root in ``(a, b)`` of the Hermite interpolant of ``g`` (``ga`` and ``gb`` of opposite sign).

    The quintic matches value, slope and curvature at both ends (``quintic``), the cubic
    value and slope. Newton on the polynomial from the secant point, kept inside the
    bracket by bisection; no evaluation of ``g`` itself.
    """
    h = b - a
    dy, m0, m1 = gb - ga, dga * h, dgb * h
    # p(u) = ga + m0 u + c2 u^2 + c3 u^3 + c4 u^4 + c5 u^5 with u = (tau - a)/h.
    if quintic:
        k0, k1 = d2ga * h * h, d2gb * h * h
        c2 = 0.5 * k0
        c3 = 10.0 * dy - 6.0 * m0 - 4.0 * m1 - 1.5 * k0 + 0.5 * k1
        c4 = -15.0 * dy + 8.0 * m0 + 7.0 * m1 + 1.5 * k0 - k1
        c5 = 6.0 * dy - 3.0 * m0 - 3.0 * m1 - 0.5 * k0 + 0.5 * k1
    else:
        c2, c3, c4, c5 = 3.0 * dy - 2.0 * m0 - m1, -2.0 * dy + m0 + m1, 0.0, 0.0
    lo, hi, sign_lo = 0.0, 1.0, ga > 0.0
    u = ga / (ga - gb)
    for _ in range(40):
        pu = ga + u * (m0 + u * (c2 + u * (c3 + u * (c4 + u * c5))))
        if (pu > 0.0) == sign_lo:
            lo = u
        else:
            hi = u
        dpu = m0 + u * (2.0 * c2 + u * (3.0 * c3 + u * (4.0 * c4 + u * 5.0 * c5)))
        nxt = u - pu / dpu if dpu != 0.0 else 0.5 * (lo + hi)
        if not (lo < nxt < hi):
            nxt = 0.5 * (lo + hi)
        if abs(nxt - u) <= 1e-14:
            u = nxt
            break
        u = nxt
    return a + h * u


def refine_root(evaluate: Callable[[float], tuple[float, float, float]], order: int, a: float, b: float,
                ga: float, gb: float, dga: float, dgb: float, d2ga: float, d2gb: float, M: float = math.inf) -> float:
    """Root of ``g = F^(order)`` (``order`` 0 or 1) in ``[a, b]``, ``g(a)`` and ``g(b)`` of opposite sign.

    Hermite prediction (:func:`hermite_root`: quintic for ``F`` itself, whose curvature the
    closed form gives for free; cubic for ``F'``), then Halley's (``order`` 0) or Newton's
    (``order`` 1) method on the analytic derivatives; a step that leaves the current bracket
    is replaced by bisection. Stops when a step falls below ~1e-15 (absolute, plus 4 ulp
    relative) or stops shrinking (the function's round-off is reached); for ``F`` itself also
    when Halley's error estimate ``K d^3`` of the step ``d`` is below that tolerance, with
    ``K = F''^2 / (4 F'^2) + M / (6 |F'|)`` from ``M >= |F'''|``, so that a good Hermite
    prediction costs a single evaluation.
    """
    lo, hi, sign_lo = a, b, ga > 0.0
    x = hermite_root(a, b, ga, gb, dga, dgb, d2ga, d2gb, order == 0)
    previous = math.inf
    for _ in range(ROOT_ITERATIONS):
        values = evaluate(x)
        g, dg = values[order], values[order + 1]
        if g == 0.0:
            return x
        if (g > 0.0) == sign_lo:
            lo = x
        else:
            hi = x
        if order == 0:  # Halley: F'' comes with every evaluation
            den = 2.0 * dg * dg - g * values[2]
            nxt = x - 2.0 * g * dg / den if den != 0.0 else 0.5 * (lo + hi)
        else:
            nxt = x - g / dg if dg != 0.0 else 0.5 * (lo + hi)
        if not (lo <= nxt <= hi):
            nxt = 0.5 * (lo + hi)
        step = abs(nxt - x)
        tol = 1e-15 + 8.9e-16 * abs(x)
        if step <= tol or hi - lo <= tol or step > 0.5 * previous:
            return nxt
        if order == 0 and dg != 0.0:
            K = 0.25 * (values[2] / dg) ** 2 + M / (6.0 * abs(dg))
            if HALLEY_SAFETY * K * step ** 3 <= tol:
                return nxt
        previous, x = step, nxt
    return x


def unimodal_crossing(evaluate: Callable[[float], tuple[float, float, float]], a: float, b: float,
                      Fa: float, Fb: float, dFa: float, dFb: float, ddFa: float, ddFb: float,
                      threshold_first: float, M: float = math.inf) -> float:
    """First downward crossing of zero in ``[a, b]`` when ``F`` has at most one extremum there; NaN if none.

    The rule of the detection-grid scan (``wedgemc.reference.roots.first_downward_crossing``):
    split at the extremum, and a piece holds a crossing when it ends below its threshold
    (``threshold_first`` for the first piece, 0 after the extremum). The extremum is located
    only where the end values leave the answer open: with ``F(a) > 0`` and ``F(b)`` below
    the piece's threshold the root in ``[a, b]`` is unique (after a maximum ``F`` falls once;
    a minimum below ``F(b) < 0`` is followed by a rise that stays below zero).
    """
    if dFa * dFb >= 0.0:  # monotone
        if Fb < threshold_first:
            return a if Fa <= 0.0 else refine_root(evaluate, 0, a, b, Fa, Fb, dFa, dFb, ddFa, ddFb, M)
        return math.nan
    if dFa > 0.0:  # a maximum: only the falling piece (threshold 0) can cross
        if not Fb < 0.0:
            return math.nan
        if Fa > 0.0:
            return refine_root(evaluate, 0, a, b, Fa, Fb, dFa, dFb, ddFa, ddFb, M)
        turn = refine_root(evaluate, 1, a, b, dFa, dFb, ddFa, ddFb, 0.0, 0.0)
        value_turn, slope_turn, curvature_turn = evaluate(turn)
        if value_turn <= 0.0:
            return turn
        return refine_root(evaluate, 0, turn, b, value_turn, Fb, slope_turn, dFb, curvature_turn, ddFb, M)
    # a minimum: the falling piece crosses if the minimum is below the first threshold
    if Fb < threshold_first:
        return a if Fa <= 0.0 else refine_root(evaluate, 0, a, b, Fa, Fb, dFa, dFb, ddFa, ddFb, M)
    turn = refine_root(evaluate, 1, a, b, dFa, dFb, ddFa, ddFb, 0.0, 0.0)
    value_turn, slope_turn, curvature_turn = evaluate(turn)
    if value_turn < threshold_first:
        if Fa <= 0.0:
            return a
        return refine_root(evaluate, 0, a, turn, Fa, value_turn, dFa, slope_turn, ddFa, curvature_turn, M)
    if Fb < 0.0:  # the minimum lies in [threshold, 0): the rising piece ends below zero
        if value_turn <= 0.0:
            return turn
        return refine_root(evaluate, 0, turn, b, value_turn, Fb, slope_turn, dFb, curvature_turn, ddFb, M)
    return math.nan


def first_crossing(evaluate: Callable[[float], tuple[float, float, float]],
                   bound: Callable[[float, float], float], envelope: Callable[[float, float], float],
                   start: float, end: float,
                   F0: float, F1: float, F2: float, slope_given: float, threshold_at_anchor: float,
                   initial_step: float) -> float:
    """First time in ``[start, end]`` at which ``F`` falls through zero; ``inf`` if none, NaN if undecided.

    Parameters
    ----------
    evaluate
        ``tau -> (F, F', F'')`` from the closed form.
    bound
        ``(t_lo, t_hi) -> M >= max |F'''|`` on ``[t_lo, t_hi]``.
    envelope
        ``(t_lo, t_hi) ->`` a lower bound of ``F`` on ``[t_lo, t_hi]`` (polynomial part minus
        the amplitudes of the other terms): far from zero it proves long stretches at once.
    start, end
        The stretch to scan (the segment's anchor and the end of the forcing period).
    F0, F1, F2
        ``F, F', F''`` at ``start``; ``slope_given`` is the slope the crossing rule uses there
        (``wedgemc.reference.roots.anchor_slope``: round-off slopes take the curvature's sign).
    threshold_at_anchor
        ``-eps``: right after the anchoring event ``F`` must fall below it to count.
    initial_step
        First trial step (the detection grid's step is a good one); it doubles after every
        full certified jump and halves where neither test decides.
    """
    a, Fa, dFa, ddFa, slope_a = start, F0, F1, F2, slope_given
    threshold = threshold_at_anchor
    h = initial_step
    halvings = 0
    for _ in range(MAX_SCAN_STEPS):
        if a >= end:
            return math.inf
        if Fa <= threshold:
            return a
        h = min(h, end - a)
        if envelope(a, end) > threshold:  # proven free up to the end of the stretch
            return math.inf
        b = a + h
        M = bound(a, b) * (1.0 + BOUND_MARGIN)
        s = certified_step(Fa, dFa, ddFa, M, h, threshold)
        if s >= ACCEPT_FRACTION * h:  # jump: proven free of a crossing on [a, a + s]
            a = b if s >= h else a + s
            Fa, dFa, ddFa = evaluate(a)
            slope_a, threshold, halvings = dFa, 0.0, 0
            h = GROWTH * h if s >= h else h
            continue
        if curvature_keeps_sign(ddFa, M, h) or halvings >= MAX_HALVINGS:
            Fb, dFb, ddFb = evaluate(b)
            # The same bound expanded backwards from b: F(b - r) >= Fb - F'(b) r + F''(b) r^2/2 - M r^3/6.
            covered = s + certified_step(Fb, -dFb, ddFb, M, h, 0.0) >= h
            hit = math.nan if covered else unimodal_crossing(evaluate, a, b, Fa, Fb, slope_a, dFb, ddFa, ddFb,
                                                             threshold, M)
            if not math.isnan(hit):
                return hit
            a, Fa, dFa, ddFa, slope_a, threshold, halvings = b, Fb, dFb, ddFb, dFb, 0.0, 0
            h = GROWTH * h
            continue
        h *= 0.5
        halvings += 1
    return math.nan
