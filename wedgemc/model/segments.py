"""Exact closed form of one free-flight segment ``x'' + c x' + k x = b + Q cos(phase0 + Omega tau)``.

Between events every body follows a linear oscillator with constant and harmonic forcing
(README, *Forces and modes*: integration is exact between events). This module evaluates that solution from
``x(0) = x0``, ``x'(0) = v0`` in *local* time ``tau >= 0``; the caller keeps the absolute time and
passes the forcing phase ``phase0 = Omega t0``, so short segments late in a long run keep full precision.

The solution is split as ``x = x_b + x_h + u``:

* ``x_b`` answers the constant ``b``: ``b/k`` (``k > 0``), ``(b/c) tau`` (``k = 0 < c``) or
  ``b tau^2 / 2`` (``c = k = 0``), all written as ``beta0 + beta1 tau + beta2 tau^2 / 2``;
* ``x_h`` answers the harmonic forcing: ``P cos(phi) + R sin(phi)``, ``phi = phase0 + Omega tau``,
  or ``Q tau sin(phi) / (2 Omega)`` at exact resonance (``c = 0``, ``k = Omega^2``);
* ``u = exp(-lam tau) [u0 C(tau) + (u0' + lam u0) S(tau)]``, ``lam = c/2``, the homogeneous part
  that restores the initial conditions, with ``C, S`` the cos/sin (under-damped), cosh/sinh
  (over-damped) or ``1, tau`` (critical) pair.

Conditioning: near resonance (``c = 0``, ``k ~ Omega^2``) ``P`` is large and cancels against ``u``, and
for ``0 < k << c^2`` so does ``b/k``; absolute errors are then ``~eps`` times those large terms. Both
are properties of this splitting; the parameter sets of README, *State and parameters* (``k`` of order 10, and ``|P|``
bounded by ``|Q| / (c Omega)`` with ``c > 0``) stay far from them.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

SERIES_THRESHOLD = 0.1
"""``|disc| tau^2`` below which ``C`` and ``S`` come from their Taylor series in ``z = disc tau^2``.
Seven terms (``n = 0..6``) leave a truncation error below ``0.1^7 / 14! ~ 1e-18``."""


def _series(z):
    """``(C, S/tau)`` as Horner forms of ``sum z^n/(2n)!`` and ``sum z^n/(2n+1)!`` (floats or arrays).

    They equal ``cosh(r), sinh(r)/r`` with ``r = sqrt z`` for ``z > 0`` and ``cos(r), sin(r)/r`` with
    ``r = sqrt(-z)`` for ``z < 0``, so one
    expression covers the critical point and both sides of it without dividing by ``sqrt(disc)``.
    """
    c = 1.0 + z / 2.0 * (1.0 + z / 12.0 * (1.0 + z / 30.0 * (1.0 + z / 56.0 * (1.0 + z / 90.0 * (1.0 + z / 132.0)))))
    s = 1.0 + z / 6.0 * (1.0 + z / 20.0 * (1.0 + z / 42.0 * (1.0 + z / 72.0 * (1.0 + z / 110.0 * (1.0 + z / 156.0)))))
    return c, s


class _Coefficients(NamedTuple):
    """Everything the evaluation needs; floats (``Segment``) or broadcastable arrays (``solve_segment``).

    ``root`` is ``sqrt|disc|`` and ``mu1 = -k/(lam + root)`` the slow over-damped rate, written without
    the cancellation of ``root - lam``. ``(p_i, q_i)`` give ``u^(i) = e^{-lam tau} (p_i C + q_i S)``:
    the derivative of a homogeneous solution is again one, started from the next derivative.
    """

    lam: float
    disc: float
    root: float
    mu1: float
    Omega: float
    beta0: float
    beta1: float
    beta2: float
    Ph: float
    Rh: float
    G: float
    H: float
    p0: float
    q0: float
    p1: float
    q1: float
    p2: float
    q2: float


def _finish(lam, disc, root, mu1, c, k, Omega, x0, v0, beta0, beta1, beta2, Ph, Rh, G, H) -> _Coefficients:
    """Homogeneous coefficients from the initial state minus the particular solution at ``tau = 0``."""
    u0 = x0 - (beta0 + Ph)
    u1 = v0 - (beta1 + G + Omega * Rh)
    u2 = -c * u1 - k * u0  # u'' and u''' from the homogeneous ODE at tau = 0
    u3 = -c * u2 - k * u1
    # q_i = u^(i+1) + lam u^(i); the forms -(lam u' + k u) avoid adding c u' and subtracting lam u'.
    return _Coefficients(lam, disc, root, mu1, Omega, beta0, beta1, beta2, Ph, Rh, G, H,
                         u0, u1 + lam * u0, u1, -(lam * u1 + k * u0), u2, -(lam * u2 + k * u1))


def _coefficients_scalar(c, k, b, Q, Omega, phase0, x0, v0) -> _Coefficients:
    """Precompute with ``math`` for one segment (README, *Forces and modes*)."""
    lam = 0.5 * c
    disc = lam * lam - k
    root = math.sqrt(abs(disc))
    mu1 = -k / (lam + root) if disc > 0.0 else 0.0
    beta0 = b / k if k > 0.0 else 0.0
    beta1 = b / c if k == 0.0 and c > 0.0 else 0.0
    beta2 = b if k == 0.0 and c == 0.0 else 0.0
    # Rotate the harmonic coefficients by phase0 once, so evaluation needs cos/sin of Omega*tau only:
    # the sum phase0 + Omega*tau would round away ~eps*|phase0| of the (possibly huge) phase.
    cp, sp = math.cos(phase0), math.sin(phase0)
    d, e = k - Omega * Omega, c * Omega
    h = math.hypot(d, e)
    if h > 0.0:
        P, R = Q * (d / h) / h, Q * (e / h) / h  # hypot scaling: no overflow of d^2 + e^2
        Ph, Rh, G, H = P * cp + R * sp, R * cp - P * sp, 0.0, 0.0
    else:  # exact resonance: tau (G cos + H sin)(Omega tau) = Q tau sin(phi) / (2 Omega)
        Ph, Rh, G, H = 0.0, 0.0, Q * sp / (2.0 * Omega), Q * cp / (2.0 * Omega)
    return _finish(lam, disc, root, mu1, c, k, Omega, x0, v0, beta0, beta1, beta2, Ph, Rh, G, H)


def _coefficients_array(c, k, b, Q, Omega, phase0, x0, v0) -> _Coefficients:
    """The same precomputation as :func:`_coefficients_scalar`, element-wise with NumPy."""
    def div(num, den, mask):  # num/den where mask, 0 elsewhere, without division warnings
        return np.divide(num, den, out=np.zeros(np.broadcast(num, den, mask).shape), where=mask)

    lam = 0.5 * c
    disc = lam * lam - k
    root = np.sqrt(np.abs(disc))
    mu1 = div(-k, lam + root, disc > 0.0)
    beta0 = div(b, k, k > 0.0)
    beta1 = div(b, c, (k == 0.0) & (c > 0.0))
    beta2 = np.where((k == 0.0) & (c == 0.0), b, 0.0)
    cp, sp = np.cos(phase0), np.sin(phase0)
    d, e = k - Omega * Omega, c * Omega
    h = np.hypot(d, e)
    P, R = Q * div(div(d, h, h > 0.0), h, h > 0.0), Q * div(div(e, h, h > 0.0), h, h > 0.0)
    resonant = h == 0.0
    G = np.where(resonant, Q * sp / (2.0 * Omega), 0.0)
    H = np.where(resonant, Q * cp / (2.0 * Omega), 0.0)
    return _finish(lam, disc, root, mu1, c, k, Omega, x0, v0, beta0, beta1, beta2,
                   P * cp + R * sp, R * cp - P * sp, G, H)


def _basis(co: _Coefficients, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(e^{-lam tau} C, e^{-lam tau} S)`` element-wise; each element takes its own branch."""
    lam, disc, root, mu1, tau = np.broadcast_arrays(co.lam, co.disc, co.root, co.mu1, tau)
    ec, es = np.empty(tau.shape), np.empty(tau.shape)
    z = disc * tau * tau
    near = np.abs(z) < SERIES_THRESHOLD
    m = near
    if m.any():
        damp = np.exp(-lam[m] * tau[m])
        cs, ss = _series(z[m])
        ec[m], es[m] = damp * cs, damp * ss * tau[m]
    m = ~near & (disc < 0.0)
    if m.any():
        damp, arg = np.exp(-lam[m] * tau[m]), root[m] * tau[m]
        ec[m], es[m] = damp * np.cos(arg), damp * np.sin(arg) / root[m]
    m = ~near & (disc > 0.0)
    if m.any():
        slow, fast = np.exp(mu1[m] * tau[m]), np.expm1(-2.0 * root[m] * tau[m])
        ec[m], es[m] = slow * (1.0 + 0.5 * fast), -slow * fast / (2.0 * root[m])
    return ec, es


def _evaluate(co: _Coefficients, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(x, v, a)`` on arrays; the NumPy twin of :meth:`Segment.state`."""
    Om = co.Omega
    cw, sw = np.cos(Om * tau), np.sin(Om * tau)
    A, B = co.Ph + tau * co.G, co.Rh + tau * co.H
    xh = A * cw + B * sw
    vh = co.G * cw + co.H * sw + Om * (B * cw - A * sw)
    ah = 2.0 * Om * (co.H * cw - co.G * sw) - Om * Om * xh
    ec, es = _basis(co, tau)
    x = co.beta0 + tau * (co.beta1 + 0.5 * tau * co.beta2) + xh + (co.p0 * ec + co.q0 * es)
    v = co.beta1 + tau * co.beta2 + vh + (co.p1 * ec + co.q1 * es)
    a = co.beta2 + ah + (co.p2 * ec + co.q2 * es)
    return x, v, a


class Segment:
    """Closed form of one free-flight segment (README, *Forces and modes*).

    Precomputes everything at construction so that each evaluation is cheap.

    Parameters
    ----------
    c, k : float
        Damping and stiffness per unit mass, ``c >= 0``, ``k >= 0``.
    b, Q, Omega, phase0 : float
        Constant force, harmonic amplitude, frequency (``> 0``) and forcing phase at ``tau = 0``.
    x0, v0 : float
        State at ``tau = 0``.
    """

    __slots__ = ("_co",)

    def __init__(self, c: float, k: float, b: float, Q: float, Omega: float, phase0: float,
                 x0: float, v0: float) -> None:
        args = (c, k, b, Q, Omega, phase0, x0, v0)
        self._co = _coefficients_scalar(*(float(a) for a in args))

    def state(self, tau: float) -> tuple[float, float, float]:
        """``(x, v, a)`` at local time ``tau`` (scalar fast path, ``math`` only).

        Four transcendental calls: cos/sin of ``Omega tau`` and two for the homogeneous basis.
        The series of :func:`_series` is inlined to save a function call on this hot path.
        """
        co = self._co
        Om = co.Omega
        cw, sw = math.cos(Om * tau), math.sin(Om * tau)
        G, H = co.G, co.H
        A, B = co.Ph + tau * G, co.Rh + tau * H
        xh = A * cw + B * sw
        vh = G * cw + H * sw + Om * (B * cw - A * sw)
        ah = 2.0 * Om * (H * cw - G * sw) - Om * Om * xh
        disc = co.disc
        z = disc * tau * tau
        if -SERIES_THRESHOLD < z < SERIES_THRESHOLD:
            damp = math.exp(-co.lam * tau)
            ec = damp * (1.0 + z / 2.0 * (1.0 + z / 12.0 * (1.0 + z / 30.0 * (1.0 + z / 56.0 * (
                1.0 + z / 90.0 * (1.0 + z / 132.0))))))
            es = damp * tau * (1.0 + z / 6.0 * (1.0 + z / 20.0 * (1.0 + z / 42.0 * (1.0 + z / 72.0 * (
                1.0 + z / 110.0 * (1.0 + z / 156.0))))))
        elif disc < 0.0:
            damp, arg = math.exp(-co.lam * tau), co.root * tau
            ec, es = damp * math.cos(arg), damp * math.sin(arg) / co.root
        else:
            # e^{-lam tau} cosh(s tau) = e^{mu1 tau} (1 + e^{-2 s tau}) / 2 with mu1 = -(lam - s) <= 0:
            # never overflows, and expm1 keeps sinh(s tau)/s accurate when s tau is moderate.
            slow, fast = math.exp(co.mu1 * tau), math.expm1(-2.0 * co.root * tau)
            ec, es = slow * (1.0 + 0.5 * fast), -slow * fast / (2.0 * co.root)
        b1, b2 = co.beta1, co.beta2
        return (co.beta0 + tau * (b1 + 0.5 * tau * b2) + xh + (co.p0 * ec + co.q0 * es),
                b1 + tau * b2 + vh + (co.p1 * ec + co.q1 * es),
                b2 + ah + (co.p2 * ec + co.q2 * es))

    def states(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x, v, a)`` vectorised over an array of local times ``tau``."""
        return _evaluate(self._co, np.asarray(tau, dtype=np.float64))

    @property
    def coefficients(self) -> _Coefficients:
        """The precomputed terms (rates, harmonic and homogeneous coefficients), read-only.

        Derivative bounds of the closed form are built from them
        (``wedgemc.reference.certify``).
        """
        return self._co


def solve_segment(c, k, b, Q, Omega, phase0, x0, v0, tau) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(x, v, a)`` of ``x'' + c x' + k x = b + Q cos(phase0 + Omega tau)`` (README, *Forces and modes*).

    All arguments broadcast as float64 arrays, so coefficient arrays (many segments at once) are
    vectorised as well as ``tau``. Agrees with :meth:`Segment.state` element by element.
    """
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (c, k, b, Q, Omega, phase0, x0, v0, tau)))
    return _evaluate(_coefficients_array(*arrays[:8]), arrays[8])
