"""Tests of the free-flight closed forms (README, *Forces and modes*) in :mod:`wedgemc.model.segments`."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from wedgemc.model import segments
from wedgemc.model.segments import SERIES_THRESHOLD, Segment, solve_segment


# ----------------------------------------------------------------------------- helpers
def scales(c, k, b, Q, Omega, x0, v0, tau):
    """Conservative magnitudes ``(sx, sv, sa)`` of the *terms* the closed form adds up to ``tau``.

    The splitting ``x = x_b + x_h + u`` has large cancelling terms near resonance and for small
    ``k`` (see the module docstring), so round-off is relative to these, not to ``|x|``. Computed
    here independently of the module: ``|e^{-lam t} C| <= 1`` and ``|e^{-lam t} S| <= t`` (and
    ``<= 1/w`` under-damped).
    """
    lam, disc = c / 2.0, c * c / 4.0 - k
    if k > 0:
        xb, vb, xb0 = abs(b / k), 0.0, abs(b / k)
    elif c > 0:
        xb, vb, xb0 = abs(b / c) * tau, abs(b / c), 0.0
    else:
        xb, vb, xb0 = abs(b) * tau**2 / 2, abs(b) * tau, 0.0
    h = math.hypot(k - Omega**2, c * Omega)
    if h > 0:
        xh = xh0 = abs(Q) / h
        vh = vh0 = Omega * xh
    else:
        xh0, vh0 = 0.0, abs(Q) / (2 * Omega)
        xh, vh = abs(Q) * tau / (2 * Omega), abs(Q) / (2 * Omega) * (1 + Omega * tau)
    u0, u1 = abs(x0) + xb0 + xh0, abs(v0) + (abs(b / c) if k == 0 < c else 0.0) + vh0
    m = min(tau, 1 / math.sqrt(-disc)) if disc < 0 else tau
    sx = xb + xh + u0 + (u1 + lam * u0) * m
    sv = vb + vh + u1 + (lam * u1 + k * u0) * m
    sa = abs(b) + abs(Q) + c * sv + k * sx
    return sx, sv, sa


def reference(c, k, b, Q, Omega, phase0, x0, v0, t):
    """DOP853 solution of the same ODE on the grid ``t`` (rtol 1e-12, atol tiny)."""
    sx, sv, _ = scales(c, k, b, Q, Omega, x0, v0, t[-1])

    def rhs(tau, y):
        return [y[1], b + Q * math.cos(phase0 + Omega * tau) - c * y[1] - k * y[0]]

    sol = solve_ivp(rhs, (0.0, t[-1]), [x0, v0], method="DOP853", t_eval=t, rtol=1e-12,
                    atol=[1e-15 * sx, 1e-15 * sv])
    assert sol.success
    return sol.y


CASES = {
    # name: (c, k, b, Q, Omega, phase0, x0, v0, T)
    "underdamped": (0.3, 4.0, 1.5, 2.0, 1.3, 0.4, 0.5, -1.0, 20.0),
    "overdamped": (5.0, 2.0, -1.0, 3.0, 0.7, 1.1, 0.2, 4.0, 20.0),
    "stiff overdamped": (200.0, 3.0, 2.0, 1.0, 2.0, 0.0, -0.3, 5.0, 5.0),
    "critical": (2.0, 1.0, 0.5, 1.0, 1.7, -0.3, 1.0, 0.0, 20.0),
    "near critical, over": (2.0, 1.0 - 1e-12, 0.5, 1.0, 1.7, -0.3, 1.0, 2.0, 20.0),
    "near critical, under": (2.0, 1.0 + 1e-12, 0.5, 1.0, 1.7, -0.3, 1.0, 2.0, 20.0),
    "k = 0, c > 0": (1.5, 0.0, 0.8, 2.0, 1.1, 0.5, 0.1, -0.4, 20.0),
    "c = k = 0": (0.0, 0.0, -0.5, 2.0, 1.1, 0.5, 0.1, 0.7, 20.0),
    "exact resonance": (0.0, 4.0, 0.3, 1.0, 2.0, 0.2, 0.5, 0.1, 30.0),
    "near resonance, undamped": (0.0, 4.0, 0.3, 1.0, 2.05, 0.2, 0.5, 0.1, 30.0),
    "undamped, no forcing": (0.0, 9.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 10.0),
}


@pytest.mark.parametrize("name", list(CASES))
def test_against_solve_ivp(name):
    *coef, T = CASES[name]
    t = np.linspace(0.0, T, 201)
    x, v, a = Segment(*coef).states(t)
    xr, vr = reference(*coef, t)
    c, k, b, Q, Omega, phase0 = coef[:6]
    np.testing.assert_allclose(x, xr, rtol=0, atol=1e-9 * np.max(np.abs(xr)))
    np.testing.assert_allclose(v, vr, rtol=0, atol=1e-9 * np.max(np.abs(vr)))
    ar = b + Q * np.cos(phase0 + Omega * t) - c * vr - k * xr
    np.testing.assert_allclose(a, ar, rtol=0, atol=1e-9 * np.max(np.abs(ar)))


def test_critical_is_the_limit_of_both_sides():
    """disc = 0 exactly and disc = +-1e-14 lam^2 give the same motion (continuity across disc = 0)."""
    t = np.linspace(0.0, 40.0, 401)
    crit = np.array(Segment(2.0, 1.0, 0.5, 1.0, 1.7, -0.3, 1.0, 2.0).states(t))
    for k in (1.0 - 1e-14, 1.0 + 1e-14, 1.0 - 1e-8, 1.0 + 1e-8):
        near = np.array(Segment(2.0, k, 0.5, 1.0, 1.7, -0.3, 1.0, 2.0).states(t))
        # The motion depends smoothly on k: d/dk is O(t^2) at most here.
        tol = 1e-13 + 10 * abs(k - 1.0) * (1 + t**2)
        assert np.all(np.abs(near - crit) <= tol * np.max(np.abs(crit), axis=1, keepdims=True))


@pytest.mark.parametrize("disc", [1e-6, -1e-6, 0.37, -0.37, 2.5e3, -2.5e3])
def test_series_switch_is_smooth(disc, monkeypatch):
    """Either side of |disc| tau^2 = threshold, and both formulas *at* the threshold, agree."""
    c = 3.0 * math.sqrt(abs(disc)) + 1.0  # keeps k = c^2/4 - disc >= 0
    k = c * c / 4 - disc
    seg = Segment(c, k, 0.7, 1.3, 0.9, 0.25, -0.4, 1.1)
    tau = math.sqrt(SERIES_THRESHOLD / abs(disc))
    sx, sv, sa = scales(c, k, 0.7, 1.3, 0.9, -0.4, 1.1, tau)
    # Just below (series) and just above (closed form): first-order Taylor links the two.
    d = 1e-9 * tau
    lo, hi = seg.state(tau - d), seg.state(tau + d)
    assert abs(hi[0] - (lo[0] + 2 * d * lo[1])) <= 1e-14 * sx
    assert abs(hi[1] - (lo[1] + 2 * d * lo[2])) <= 1e-14 * sv
    assert abs(hi[2] - lo[2]) <= 1e-14 * sa + 2 * d * (c * sa + k * sv)
    # The same tau through both branches, by moving the switch.
    series = seg.state(tau * (1 - 1e-15))
    monkeypatch.setattr(segments, "SERIES_THRESHOLD", 0.0)
    closed = seg.state(tau * (1 - 1e-15))
    for s, f, scale in zip(series, closed, (sx, sv, sa)):
        assert abs(s - f) <= 1e-14 * scale


@pytest.mark.parametrize("c, k", [(1e4, 1.0), (1e4, 2.4e7), (1e4, 0.0), (50.0, 1e-3)])
def test_no_overflow_large_overdamped(c, k):
    b, Q, Omega, phase0, x0, v0 = 2.0, 3.0, 1.3, 0.5, 1.0, -50.0
    tau = np.array([0.0, 1e-3, 1.0, 1e3, 1e5, 1e6])
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        x, v, a = Segment(c, k, b, Q, Omega, phase0, x0, v0).states(tau)
    scalar = np.array([Segment(c, k, b, Q, Omega, phase0, x0, v0).state(t) for t in tau]).T
    assert np.all(np.isfinite(x)) and np.all(np.isfinite(v)) and np.all(np.isfinite(a))
    for j, t in enumerate(tau):
        for i, sc in enumerate(scales(c, k, b, Q, Omega, x0, v0, t)):
            assert abs(np.array([x, v, a])[i, j] - scalar[i, j]) <= 1e-13 * sc
    # At tau = 1e6 every transient is gone (slowest rate k/c >= 1e-4 or none): forced response only.
    phi = phase0 + Omega * tau[-1]
    d, e = k - Omega**2, c * Omega
    xh = Q * (d * math.cos(phi) + e * math.sin(phi)) / (d * d + e * e)
    if k > 0:
        assert x[-1] == pytest.approx(b / k + xh, rel=1e-6, abs=1e-12)
    else:  # constant drift b/c plus the offset left by the transient
        assert v[-1] == pytest.approx(b / c + Omega * Q * (e * math.cos(phi) - d * math.sin(phi))
                                      / (d * d + e * e), rel=1e-6, abs=1e-12)


def test_solve_segment_vectorises_over_coefficients():
    """One call mixing every regime (and series/closed-form elements) matches per-segment calls."""
    rows = [CASES[n][:8] for n in CASES] + [(1e4, 1.0, 2.0, 3.0, 1.3, 0.5, 1.0, -50.0)]
    coef = np.array(rows).T
    tau = np.array([0.0, 1e-7, 0.3, 2.0, 17.0, 1e3])
    out = solve_segment(*(col[:, None] for col in coef), tau[None, :])
    assert all(o.shape == (len(rows), len(tau)) for o in out)
    for i, row in enumerate(rows):
        seg = Segment(*row)
        for j, t in enumerate(tau):
            sx, sv, sa = scales(row[0], row[1], row[2], row[3], row[4], row[6], row[7], t)
            for o, s, scale in zip(out, seg.state(t), (sx, sv, sa)):
                assert abs(o[i, j] - s) <= 1e-13 * scale


# ----------------------------------------------------------------------------- properties
small_or_zero = lambda hi: st.one_of(st.just(0.0), st.floats(1e-6, hi))  # noqa: E731
finite = st.floats(-1e3, 1e3)


@st.composite
def problems(draw, n_tau=1):
    """Random coefficients over the documented ranges, and local times up to 3 natural periods.

    ``c`` and ``k`` are 0 or >= 1e-6: smaller positive values only blow up ``b/k`` and ``b/c``, the
    documented ill-conditioning of the splitting. ``k`` is sometimes put exactly or nearly on
    resonance or on the critical point, which uniform draws would never hit.
    """
    c = draw(small_or_zero(50.0))
    Omega = draw(st.floats(0.01, 100.0))
    k = draw(st.one_of(small_or_zero(1e4),
                       st.sampled_from([Omega * Omega, c * c / 4]),
                       st.floats(-1e-9, 1e-9).map(lambda r: c * c / 4 * (1 + r))))
    assume(0.0 <= k <= 1e4)
    period = 2 * math.pi / max(math.sqrt(k), Omega)
    taus = [draw(st.floats(0.0, 3 * period)) for _ in range(n_tau)]
    rest = [draw(finite) for _ in range(4)]
    b, Q, x0, v0 = rest
    return (c, k, b, Q, Omega, draw(st.floats(-2 * math.pi, 2 * math.pi)), x0, v0), taus


@settings(max_examples=300, deadline=None)
@given(problems())
def test_ode_residual(problem):
    (c, k, b, Q, Omega, phase0, x0, v0), (tau,) = problem
    x, v, a = Segment(c, k, b, Q, Omega, phase0, x0, v0).state(tau)
    sx, sv, sa = scales(c, k, b, Q, Omega, x0, v0, tau)
    assert abs(a - (b + Q * math.cos(phase0 + Omega * tau) - c * v - k * x)) <= 1e-13 * sa


@settings(max_examples=300, deadline=None)
@given(problems())
def test_initial_conditions(problem):
    (c, k, b, Q, Omega, phase0, x0, v0), _ = problem
    x, v, a = Segment(c, k, b, Q, Omega, phase0, x0, v0).state(0.0)
    sx, sv, sa = scales(c, k, b, Q, Omega, x0, v0, 0.0)
    # The absolute floor covers subnormal inputs (e.g. Q = 2.2e-308, found by hypothesis),
    # where intermediate products underflow and a relative bound means nothing.
    floor = 1e-290
    assert abs(x - x0) <= 1e-13 * sx + floor
    assert abs(v - v0) <= 1e-13 * sv + floor
    assert abs(a - (b + Q * math.cos(phase0) - c * v0 - k * x0)) <= 1e-13 * sa + floor


@settings(max_examples=300, deadline=None)
@given(problems(n_tau=2))
def test_semigroup(problem):
    (c, k, b, Q, Omega, phase0, x0, v0), (t1, t2) = problem
    seg = Segment(c, k, b, Q, Omega, phase0, x0, v0)
    x1, v1, _ = seg.state(t1)
    restarted = Segment(c, k, b, Q, Omega, phase0 + Omega * t1, x1, v1).state(t2)
    direct = seg.state(t1 + t2)
    s_direct = scales(c, k, b, Q, Omega, x0, v0, t1 + t2)
    s_restart = scales(c, k, b, Q, Omega, x1, v1, t2)
    for r, d, s1, s2 in zip(restarted, direct, s_direct, s_restart):
        assert abs(r - d) <= 1e-11 * max(s1, s2)


@settings(max_examples=200, deadline=None)
@given(problems(n_tau=5))
def test_scalar_and_vector_paths_agree(problem):
    coef, taus = problem
    seg = Segment(*coef)
    tau = np.array(taus)
    vec = np.array(seg.states(tau))
    free = np.array(solve_segment(*coef, tau))
    for j, t in enumerate(taus):
        scale = scales(*coef[:5], coef[6], coef[7], t)
        for i, (s, sc) in enumerate(zip(seg.state(t), scale)):
            assert abs(vec[i, j] - s) <= 1e-13 * sc
            assert abs(free[i, j] - s) <= 1e-13 * sc


def test_series_matches_cosh_cos_to_rounding():
    """The truncated series is exact to ~1 ulp over the whole range where it is used."""
    for z in np.linspace(-SERIES_THRESHOLD, SERIES_THRESHOLD, 2001):
        c, s = segments._series(float(z))
        r = math.sqrt(abs(z))
        if z > 0:
            exact_c, exact_s = math.cosh(r), math.sinh(r) / r
        elif z < 0:
            exact_c, exact_s = math.cos(r), math.sin(r) / r
        else:
            exact_c, exact_s = 1.0, 1.0
        assert c == pytest.approx(exact_c, rel=4e-16, abs=0)
        assert s == pytest.approx(exact_s, rel=4e-16, abs=0)
