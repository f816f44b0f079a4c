"""Event location helpers of the reference integrator (README, *Events and transitions*).

Every event of the model is a directed zero crossing of a smooth function along a
closed-form segment. The reference integrator scans a detection grid and hands each
step to :func:`first_downward_crossing`, which splits the step at the extremum of the
function (so grazing contacts inside a step are found, not only sign changes at the
step ends) and then brackets the crossing for Brent's method. Stuck-phase events are
crossings of ``c + q cos(phase)`` and are solved analytically by
:func:`next_cosine_crossing`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from scipy.optimize import brentq

#: Brent's method stopping tolerances in local time (s): far below the 1e-12 s wanted.
ROOT_XTOL = 1e-15
ROOT_RTOL = 8.9e-16  # scipy's floor: 4 * machine epsilon
TWO_PI = 2.0 * math.pi


def first_downward_crossing(
    value: Callable[[float], float],
    slope: Callable[[float], float],
    start: float,
    end: float,
    value_start: float,
    value_end: float,
    slope_start: float,
    slope_end: float,
    threshold_at_anchor: float,
    at_anchor: bool,
) -> float | None:
    """First time in ``[start, end]`` at which ``value`` falls through zero, or ``None``.

    Parameters
    ----------
    value, slope
        The event function F and its derivative F' (scalar callables of local time).
    start, end
        The detection step.
    value_start, value_end, slope_start, slope_end
        F and F' at the step ends (already computed by the grid scan).
    threshold_at_anchor
        ``-eps`` (eps > 0, problem scaled): in the piece that starts at the segment's
        anchor, F must fall below ``-eps`` to count, so round-off just after an event
        (F = 0 there by construction) cannot trigger the same event again.
    at_anchor
        Whether ``start`` is the anchor of the segment (the instant of the last event).

    Returns
    -------
    float or None
        The crossing time, refined to ~1e-15 s, or ``None`` when F stays >= 0.
    """
    pieces = [(start, value_start, end, value_end)]
    if slope_start * slope_end < 0.0:
        # F has an extremum inside the step: split there so that each piece is monotone
        # and a dip below zero between two positive grid values is not missed (grazing).
        # The slope at the start is the one given (see anchor_slope), not re-evaluated.
        def slope_given_at_start(tau: float) -> float:
            return slope_start if tau == start else slope(tau)

        turn = brentq(slope_given_at_start, start, end, xtol=ROOT_XTOL, rtol=ROOT_RTOL)
        value_turn = value(turn)
        pieces = [(start, value_start, turn, value_turn), (turn, value_turn, end, value_end)]
    for index, (left, value_left, right, value_right) in enumerate(pieces):
        threshold = threshold_at_anchor if (at_anchor and index == 0) else 0.0
        if value_right < threshold:
            if value_left <= 0.0:
                return left
            return brentq(value, left, right, xtol=ROOT_XTOL, rtol=ROOT_RTOL)
    return None


def anchor_slope(slope: float, curvature: float, tolerance: float) -> float:
    """The slope of an event function just after the event that anchored its segment.

    An event can leave F = 0 and F' = 0 at once (an impact with zero rebound, e = 0):
    then F' is round-off and its sign says nothing, while F'' says which way F goes. A
    slope within ``tolerance`` of zero takes the sign of the curvature, so that a brief
    rise before a re-contact is split off as an extremum and not mistaken for an
    immediate crossing (which would repeat the same event forever).
    """
    if abs(slope) <= tolerance and curvature != 0.0:
        return math.copysign(tolerance, curvature)
    return slope


def next_cosine_crossing(constant: float, amplitude: float, phase_now: float, omega: float,
                         upward: bool) -> float:
    """Time until ``constant + amplitude cos(phase_now + omega tau)`` next crosses zero.

    ``upward`` selects crossings from below to above (else from above to below). Returns
    0 when the function is already on the far side of zero (the crossing is due now) and
    ``inf`` when it never crosses. Used for the analytic stuck release (README, *Events and transitions*).
    """
    sign = 1.0 if upward else -1.0
    c, q = sign * constant, sign * amplitude  # now always an upward crossing of c + q cos
    if c + q * math.cos(phase_now) > 0.0:
        return 0.0
    if q == 0.0 or abs(c) >= abs(q):
        return math.inf  # c + q cos never rises above zero
    # Upward crossing: derivative -q omega sin(psi) > 0, i.e. q sin(psi) < 0.
    psi = -math.copysign(math.acos(-c / q), q)
    delta = math.fmod(psi - phase_now, TWO_PI)
    if delta < 0.0:
        delta += TWO_PI
    if delta > TWO_PI - 1e-10:
        delta = 0.0  # a root a hair in the past is this instant (round-off in acos)
    return delta / omega
