"""Coefficients of the four linear dynamics, the impact law and the contact forces.

Every mode of the model is a linear oscillator ``x'' + c x' + k x = b + Q cos(Omega t)``
(MODEL.md §2-§4): the bolster and the wedges in free flight, and the joined bodies
sticking while moving up (``s = +1``) or down (``s = -1``). This module turns
:class:`~wedgemc.model.params.Parameters` into those coefficients once, so the
integrators only ever evaluate closed forms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from wedgemc.model.params import Parameters


class Dynamics(NamedTuple):
    """``x'' + c x' + k x = b + Q cos(Omega t)`` (``Omega`` is the instance's)."""

    c: float
    k: float
    b: float
    Q: float

    def acceleration(self, x: float, v: float, cos_phase: float) -> float:
        """``x''`` at a state, given ``cos(Omega t)``."""
        return self.b + self.Q * cos_phase - self.c * v - self.k * x


@dataclass(frozen=True)
class Coefficients:
    """Everything the integrators need from one parameter set (MODEL.md §2-§5).

    Attributes
    ----------
    bolster, wedge
        Free-flight dynamics of the bolster (``a1f``) and of the wedges (``a2f``).
    stick_up, stick_down
        Joined dynamics ``a_s`` for ``s = +1`` and ``s = -1``; ``stick_down`` is ``None``
        for self-locking wedges (``tan theta <= mu``), which cannot slide down.
    weight_up, weight_down
        ``w_s = D_s m2 / M_s`` so that ``a_s = a1f + w_s (a2f - a1f)``.
    impact
        ``(I11, I12, I21, I22)`` of the impact law (MODEL.md §3).
    separation
        ``(gx, gy, g0, gq)`` with ``a1f - a2f = gx x + gy y + g0 + gq cos(Omega t)`` at a
        common state ``x1 = x2 = x``, ``y1 = y2 = y``; stick holds while it is < 0.
    normal_per_separation
        ``N = normal_per_separation[s] * (a1f - a2f)``: wedge normal force per unit of the
        separation function (negative, so that ``N > 0`` in contact).
    length_scale, velocity_scale, acceleration_scale
        Problem scales used to turn relative tolerances into absolute ones.
    """

    params: Parameters
    bolster: Dynamics
    wedge: Dynamics
    stick_up: Dynamics
    stick_down: Dynamics | None
    weight_up: float
    weight_down: float
    impact: tuple[float, float, float, float]
    separation: tuple[float, float, float, float]
    normal_up: float
    normal_down: float
    self_locking: bool
    length_scale: float
    velocity_scale: float
    acceleration_scale: float
    fastest_rate: float

    @classmethod
    def from_params(cls, p: Parameters) -> "Coefficients":
        """Derive all coefficients of ``p``."""
        sin_t, cos_t = math.sin(p.theta), math.cos(p.theta)
        bolster = Dynamics(p.r1 / p.m1, 4.0 * p.k1 / p.m1, (p.B0 - p.m1 * p.g) / p.m1, p.A0 / p.m1)
        wedge = Dynamics(p.r2 / p.m2, p.k2 / p.m2, -p.g, 0.0)
        self_locking = p.self_locking

        def stick(direction: int) -> tuple[Dynamics, float, float]:
            wedge_factor = 2.0 * sin_t / (sin_t + direction * p.mu * cos_t)  # D_s
            mass = p.m1 + wedge_factor * p.m2
            dynamics = Dynamics(
                (p.r1 + wedge_factor * p.r2) / mass,
                (4.0 * p.k1 + wedge_factor * p.k2) / mass,
                (p.B0 - mass * p.g) / mass,
                p.A0 / mass,
            )
            weight = wedge_factor * p.m2 / mass
            # N = m1 (a_s - a1f) / (2 sin theta) = -m1 w_s (a1f - a2f) / (2 sin theta)
            return dynamics, weight, -p.m1 * weight / (2.0 * sin_t)

        stick_up, weight_up, normal_up = stick(+1)
        if self_locking:
            stick_down, weight_down, normal_down = None, math.inf, -math.inf
        else:
            stick_down, weight_down, normal_down = stick(-1)

        total = p.m1 + 2.0 * p.m2
        impact = (
            (p.m1 - 2.0 * p.m2 * p.e) / total,
            2.0 * (1.0 + p.e) * p.m2 / total,
            (1.0 + p.e) * p.m1 / total,
            (2.0 * p.m2 - p.e * p.m1) / total,
        )
        separation = (
            -4.0 * p.k1 / p.m1 + p.k2 / p.m2,
            -p.r1 / p.m1 + p.r2 / p.m2,
            p.B0 / p.m1,  # the -g of a1f and of a2f cancel
            p.A0 / p.m1,
        )
        rates = [p.Omega]
        for dyn in (bolster, wedge, stick_up, stick_down):
            if dyn is not None:
                rates.append(math.sqrt(dyn.k) + dyn.c)
        fastest = max(rates)
        length = (abs(p.A0) + abs(p.B0) + (p.m1 + 2.0 * p.m2) * abs(p.g)) / (4.0 * p.k1)
        if length == 0.0:
            length = 1.0
        return cls(
            params=p, bolster=bolster, wedge=wedge, stick_up=stick_up, stick_down=stick_down,
            weight_up=weight_up, weight_down=weight_down, impact=impact, separation=separation,
            normal_up=normal_up, normal_down=normal_down, self_locking=self_locking,
            length_scale=length, velocity_scale=length * fastest,
            acceleration_scale=length * fastest * fastest, fastest_rate=fastest,
        )

    # ------------------------------------------------------------------ helpers
    def stick_dynamics(self, direction: int) -> Dynamics:
        """``a_s`` for ``direction`` = +1 (up) or -1 (down)."""
        dynamics = self.stick_up if direction > 0 else self.stick_down
        if dynamics is None:
            raise ValueError("self-locking wedges have no downward stick dynamics")
        return dynamics

    def separation_value(self, x: float, y: float, cos_phase: float) -> float:
        """``a1f - a2f`` at the common state; < 0 means the stick condition holds."""
        gx, gy, g0, gq = self.separation
        return gx * x + gy * y + g0 + gq * cos_phase

    def normal_force(self, direction: int, x: float, y: float, cos_phase: float) -> float:
        """Bolster-wedge normal force N per wedge in STICK/STUCK (MODEL.md §4)."""
        factor = self.normal_up if direction > 0 else self.normal_down
        return factor * self.separation_value(x, y, cos_phase)

    def apply_impact(self, y1: float, y2: float) -> tuple[float, float]:
        """Post-impact velocities ``(y1+, y2+)`` (MODEL.md §3)."""
        i11, i12, i21, i22 = self.impact
        return i11 * y1 + i12 * y2, i21 * y1 + i22 * y2

    def common_velocity(self, y1: float, y2: float) -> float:
        """Momentum-conserving common velocity of the bolster and the two wedges."""
        p = self.params
        return (p.m1 * y1 + 2.0 * p.m2 * y2) / (p.m1 + 2.0 * p.m2)

    def zero_velocity_accelerations(self, x: float, cos_phase: float) -> tuple[float, float]:
        """``(F_up, F_down) = (a_{+1}(x, 0, t), a_{-1}(x, 0, t))``; F_down is +inf when self-locking."""
        f_up = self.stick_up.acceleration(x, 0.0, cos_phase)
        f_down = math.inf if self.stick_down is None else self.stick_down.acceleration(x, 0.0, cos_phase)
        return f_up, f_down

    def stuck_normal_force(self, x: float, cos_phase: float) -> float:
        """N per wedge while STUCK (a = 0, y = 0): ``N = -m1 a1f / (2 sin theta)``."""
        p = self.params
        return -p.m1 * self.bolster.acceleration(x, 0.0, cos_phase) / (2.0 * math.sin(p.theta))

    def wall_friction(self, x: float, y: float, cos_phase: float, acceleration: float,
                      normal: float) -> float:
        """Vertical wall friction force on one wedge (positive up), from the wedge balance.

        ``m2 a = m2 a2f - N sin(theta) + F`` (MODEL.md §4), valid in STICK and STUCK; in
        STICK it equals ``-s mu N cos(theta)``.
        """
        p = self.params
        return p.m2 * (acceleration - self.wedge.acceleration(x, y, cos_phase)) + normal * math.sin(p.theta)
