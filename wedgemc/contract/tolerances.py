"""Tolerances shared by both renderings of the model (reference integrator and kernel).

Every one is relative: it is multiplied by the instance's own scale (length, velocity or
acceleration, :class:`wedgemc.model.coefficients.Coefficients`) where it is used.
"""

from __future__ import annotations

#: Event detection: a gap, velocity, normal force or jerk this small (times its scale) is zero.
EVENT_EPS = 1e-12
#: A state beyond this many length scales has diverged.
DIVERGENCE_BOUND = 1e6
#: A gap within this many length scales of zero counts as contact (initial states, samples).
CONTACT_TOL = 1e-12
#: Extra forcing periods integrated after the window to label a STICK mapping still open there.
CLOSING_PERIODS = 2

__all__ = ["CLOSING_PERIODS", "CONTACT_TOL", "DIVERGENCE_BOUND", "EVENT_EPS"]
