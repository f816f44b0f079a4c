"""Coefficients of the four linear dynamics, the impact law and the contact forces.

Every mode of the model is a linear oscillator ``x'' + c x' + k x = b + Q cos(Omega t)``
(README, *Forces and modes*): the bolster and the wedges in free flight, and the joined bodies
sticking while moving up (``s = +1``) or down (``s = -1``). This module turns
:class:`~wedgemc.model.params.Parameters` into those coefficients once, so the
integrators only ever evaluate closed forms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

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
    """Everything the integrators need from one parameter set (README, *The model*).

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
        ``(I11, I12, I21, I22)`` of the impact law (README, *Events and transitions*).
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
        """Derive all coefficients of ``p`` (one row of :func:`coefficient_table`)."""
        t = {key: float(value) for key, value in coefficient_table(**p.as_dict()).items()}
        self_locking = bool(t["self_locking"])

        def dynamics(prefix: str) -> Dynamics:
            return Dynamics(t[f"{prefix}_c"], t[f"{prefix}_k"], t[f"{prefix}_b"], t[f"{prefix}_Q"])

        return cls(
            params=p, bolster=dynamics("bolster"), wedge=dynamics("wedge"), stick_up=dynamics("up"),
            stick_down=None if self_locking else dynamics("down"),
            weight_up=t["weight_up"], weight_down=math.inf if self_locking else t["weight_down"],
            impact=(t["I11"], t["I12"], t["I21"], t["I22"]),
            separation=(t["sep_x"], t["sep_y"], t["sep_0"], t["sep_q"]),
            normal_up=t["normal_up"], normal_down=-math.inf if self_locking else t["normal_down"],
            self_locking=self_locking, length_scale=t["length_scale"],
            velocity_scale=t["velocity_scale"], acceleration_scale=t["acceleration_scale"],
            fastest_rate=t["fastest_rate"],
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
        """Bolster-wedge normal force N per wedge in STICK/STUCK (README, *Forces and modes*)."""
        factor = self.normal_up if direction > 0 else self.normal_down
        return factor * self.separation_value(x, y, cos_phase)

    def apply_impact(self, y1: float, y2: float) -> tuple[float, float]:
        """Post-impact velocities ``(y1+, y2+)`` (README, *Events and transitions*)."""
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

        ``m2 a = m2 a2f - N sin(theta) + F`` (README, *Forces and modes*), valid in STICK and STUCK; in
        STICK it equals ``-s mu N cos(theta)``.
        """
        p = self.params
        return p.m2 * (acceleration - self.wedge.acceleration(x, y, cos_phase)) + normal * math.sin(p.theta)


def coefficient_table(m1, m2, r1, r2, k1, k2, A0, B0, mu, theta, e, Omega, g) -> dict[str, np.ndarray]:
    """All derived coefficients, element-wise over parameter arrays (README, *Forces and modes*).

    The single place where the model's formulas turn into numbers: :class:`Coefficients`
    takes one row of it, the Taichi engine takes whole columns. Keys: ``{bolster, wedge,
    up, down}_{c, k, b, Q}`` (the four linear dynamics; ``down_*`` are 0 for self-locking
    rows), ``weight_up/down`` (``w_s``), ``normal_up/down`` (N per unit of ``a1f - a2f``),
    ``I11 I12 I21 I22`` (impact law), ``sep_x sep_y sep_0 sep_q`` (``a1f - a2f`` at a
    common state), ``self_locking`` (``tan theta <= mu``), the problem scales
    ``length_scale velocity_scale acceleration_scale`` and ``fastest_rate``.
    """
    m1, m2, r1, r2, k1, k2, A0, B0, mu, theta, e, Omega, g = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (m1, m2, r1, r2, k1, k2, A0, B0, mu, theta, e, Omega, g)))
    sin_t, cos_t = np.sin(theta), np.cos(theta)
    self_locking = np.tan(theta) <= mu
    out: dict[str, np.ndarray] = {
        "bolster_c": r1 / m1, "bolster_k": 4.0 * k1 / m1, "bolster_b": (B0 - m1 * g) / m1, "bolster_Q": A0 / m1,
        "wedge_c": r2 / m2, "wedge_k": k2 / m2, "wedge_b": -g + 0.0 * m2, "wedge_Q": 0.0 * m2,
    }
    for name, direction in (("up", 1.0), ("down", -1.0)):
        denominator = sin_t + direction * mu * cos_t
        valid = denominator > 0.0
        wedge_factor = np.where(valid, 2.0 * sin_t / np.where(valid, denominator, 1.0), 0.0)  # D_s
        mass = m1 + wedge_factor * m2
        weight = wedge_factor * m2 / mass
        keep = valid if name == "down" else np.ones_like(valid)
        out[f"{name}_c"] = np.where(keep, (r1 + wedge_factor * r2) / mass, 0.0)
        out[f"{name}_k"] = np.where(keep, (4.0 * k1 + wedge_factor * k2) / mass, 0.0)
        out[f"{name}_b"] = np.where(keep, (B0 - mass * g) / mass, 0.0)
        out[f"{name}_Q"] = np.where(keep, A0 / mass, 0.0)
        out[f"weight_{name}"] = np.where(keep, weight, 0.0)
        # N = m1 (a_s - a1f) / (2 sin theta) = -m1 w_s (a1f - a2f) / (2 sin theta)
        out[f"normal_{name}"] = np.where(keep, -m1 * weight / (2.0 * sin_t), 0.0)
    total = m1 + 2.0 * m2
    out.update({
        "I11": (m1 - 2.0 * m2 * e) / total, "I12": 2.0 * (1.0 + e) * m2 / total,
        "I21": (1.0 + e) * m1 / total, "I22": (2.0 * m2 - e * m1) / total,
        "sep_x": -4.0 * k1 / m1 + k2 / m2, "sep_y": -r1 / m1 + r2 / m2,
        "sep_0": B0 / m1,  # the -g of a1f and of a2f cancel
        "sep_q": A0 / m1,
        "self_locking": self_locking,
    })
    rates = [Omega]
    for name in ("bolster", "wedge", "up", "down"):
        rates.append(np.sqrt(out[f"{name}_k"]) + out[f"{name}_c"])
    fastest = np.maximum.reduce(rates)
    length = (np.abs(A0) + np.abs(B0) + (m1 + 2.0 * m2) * np.abs(g)) / (4.0 * k1)
    length = np.where(length == 0.0, 1.0, length)
    out.update({"length_scale": length, "velocity_scale": length * fastest,
                "acceleration_scale": length * fastest * fastest, "fastest_rate": fastest})
    return out
