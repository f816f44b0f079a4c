"""The event functions of one segment as ``(F, F', F'')`` evaluators with ``|F'''|`` bounds.

:mod:`wedgemc.reference.certify` needs, for every event function, its value, slope and
curvature at a time and a bound of its third derivative over an interval. Each event
function is a fixed linear combination of a segment's closed form (README, *Certified
event detection*), so the bound combines the homogeneous and harmonic term magnitudes of
the segments involved:

* FREE, impact: the gap ``x1 - x2`` (two segments);
* STICK, zero velocity: ``direction * y`` (``F''' = direction * x''''``);
* STICK, separation: ``-(gx x + gy y + g0 + gq cos(phase))``, the sign that makes the
  separation a downward crossing (as in ``wedgemc.reference.integrator``).

Each evaluation adds the number of segments it evaluates to a shared
:class:`EvaluationCounter`, so the integrator can report closed-form evaluations per event.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from wedgemc.model.coefficients import Dynamics
from wedgemc.model.segments import Segment
from wedgemc.reference.certify import harmonic_bound, homogeneous_bound, next_derivative, quadratic_minimum


@dataclass
class EvaluationCounter:
    """Closed-form evaluations (one segment at one time) spent by event detection."""

    count: int = 0


def _derivative_pairs(segment: Segment, k: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """Homogeneous ``(p, q)`` of ``u'''`` and ``u''''`` of a segment."""
    co = segment.coefficients
    third = next_derivative(co.p2, co.q2, co.lam, k)
    return third, next_derivative(*third, co.lam, k)


class GapFunction:
    """FREE impact function ``F = x1 - x2`` of a bolster and a wedge segment."""

    def __init__(self, bolster: Segment, wedge: Segment, bolster_dynamics: Dynamics, wedge_dynamics: Dynamics,
                 counter: EvaluationCounter) -> None:
        self.bolster, self.wedge, self.counter = bolster, wedge, counter
        self.third1 = _derivative_pairs(bolster, bolster_dynamics.k)[0]
        self.third2 = _derivative_pairs(wedge, wedge_dynamics.k)[0]
        c1, c2 = bolster.coefficients, wedge.coefficients
        # Same Omega and forcing phase: the harmonic parts subtract term by term.
        self.harmonic = (c1.Ph - c2.Ph, c1.Rh - c2.Rh, c1.G - c2.G, c1.H - c2.H, c1.Omega)

    def evaluate(self, tau: float) -> tuple[float, float, float]:
        self.counter.count += 2
        x1, v1, a1 = self.bolster.state(tau)
        x2, v2, a2 = self.wedge.state(tau)
        return x1 - x2, v1 - v2, a1 - a2

    def envelope(self, t_lo: float, t_hi: float) -> float:
        c1, c2 = self.bolster.coefficients, self.wedge.coefficients
        P, R, G, H, Omega = self.harmonic
        return (quadratic_minimum(c1.beta0 - c2.beta0, c1.beta1 - c2.beta1, c1.beta2 - c2.beta2, t_lo, t_hi)
                - harmonic_bound(P, R, G, H, Omega, 0, t_hi)
                - homogeneous_bound(c1.lam, c1.disc, c1.root, c1.p0, c1.q0, t_lo, t_hi)
                - homogeneous_bound(c2.lam, c2.disc, c2.root, c2.p0, c2.q0, t_lo, t_hi))

    def bound(self, t_lo: float, t_hi: float) -> float:
        c1, c2 = self.bolster.coefficients, self.wedge.coefficients
        P, R, G, H, Omega = self.harmonic
        return (homogeneous_bound(c1.lam, c1.disc, c1.root, *self.third1, t_lo, t_hi)
                + homogeneous_bound(c2.lam, c2.disc, c2.root, *self.third2, t_lo, t_hi)
                + harmonic_bound(P, R, G, H, Omega, 3, t_hi))


class StickFunctions:
    """STICK zero-velocity and separation functions of the joined segment."""

    def __init__(self, joined: Segment, dynamics: Dynamics, direction: int, separation: tuple[float, ...],
                 phase0: float, counter: EvaluationCounter) -> None:
        self.joined, self.dynamics, self.direction = joined, dynamics, direction
        self.gx, self.gy, self.g0, self.gq = separation
        self.phase0, self.counter = phase0, counter
        self.third, self.fourth = _derivative_pairs(joined, dynamics.k)

    def _state(self, tau: float) -> tuple[float, float, float, float, float]:
        self.counter.count += 1
        x, v, a = self.joined.state(tau)
        co, d = self.joined.coefficients, self.dynamics
        phase = self.phase0 + co.Omega * tau
        jerk = -d.Q * co.Omega * math.sin(phase) - d.c * a - d.k * v
        return x, v, a, jerk, phase

    def evaluate_speed(self, tau: float) -> tuple[float, float, float]:
        _, v, a, jerk, _ = self._state(tau)
        s = self.direction
        return s * v, s * a, s * jerk

    def evaluate_hold(self, tau: float) -> tuple[float, float, float]:
        x, v, a, jerk, phase = self._state(tau)
        gx, gy, gq, omega = self.gx, self.gy, self.gq, self.joined.coefficients.Omega
        return (-(gx * x + gy * v + self.g0 + gq * math.cos(phase)),
                -(gx * v + gy * a - gq * omega * math.sin(phase)),
                -(gx * a + gy * jerk - gq * omega * omega * math.cos(phase)))

    def envelope_speed(self, t_lo: float, t_hi: float) -> float:
        co, s = self.joined.coefficients, self.direction
        return (quadratic_minimum(s * co.beta1, s * co.beta2, 0.0, t_lo, t_hi)
                - harmonic_bound(co.Ph, co.Rh, co.G, co.H, co.Omega, 1, t_hi)
                - homogeneous_bound(co.lam, co.disc, co.root, co.p1, co.q1, t_lo, t_hi))

    def envelope_hold(self, t_lo: float, t_hi: float) -> float:
        co, gx, gy = self.joined.coefficients, self.gx, self.gy
        return (quadratic_minimum(-(gx * co.beta0 + gy * co.beta1 + self.g0), -(gx * co.beta1 + gy * co.beta2),
                                  -gx * co.beta2, t_lo, t_hi)
                - abs(gx) * harmonic_bound(co.Ph, co.Rh, co.G, co.H, co.Omega, 0, t_hi)
                - abs(gy) * harmonic_bound(co.Ph, co.Rh, co.G, co.H, co.Omega, 1, t_hi)
                - abs(self.gq)
                - homogeneous_bound(co.lam, co.disc, co.root, gx * co.p0 + gy * co.p1, gx * co.q0 + gy * co.q1,
                                    t_lo, t_hi))

    def bound_speed(self, t_lo: float, t_hi: float) -> float:
        co = self.joined.coefficients
        return (homogeneous_bound(co.lam, co.disc, co.root, *self.fourth, t_lo, t_hi)
                + harmonic_bound(co.Ph, co.Rh, co.G, co.H, co.Omega, 4, t_hi))

    def bound_hold(self, t_lo: float, t_hi: float) -> float:
        co, gx, gy = self.joined.coefficients, self.gx, self.gy
        p = gx * self.third[0] + gy * self.fourth[0]
        q = gx * self.third[1] + gy * self.fourth[1]
        return (homogeneous_bound(co.lam, co.disc, co.root, p, q, t_lo, t_hi)
                + abs(gx) * harmonic_bound(co.Ph, co.Rh, co.G, co.H, co.Omega, 3, t_hi)
                + abs(gy) * harmonic_bound(co.Ph, co.Rh, co.G, co.H, co.Omega, 4, t_hi)
                + abs(self.gq) * co.Omega ** 3)
