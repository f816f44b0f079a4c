"""Twin tests: the kernel's device functions against their independent renderings.

* the Taichi closed form (``engine/closed_form.py``) against ``wedgemc.model.segments``;
* the kernel's event root finder (``engine/events.py``) against the reference's
  (``wedgemc.reference.roots``, Brent's method) on random detection steps;
* the one-step propagators (``engine/layout.py`` + ``engine/advance.py``) against the
  closed form, one step and many steps (with the rotated forcing phase).

Each hypothesis example is a batch of random rows, integrated by one kernel launch.
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from tests.model.test_segments import problems, scales
from wedgemc.engine.closed_form import KIND_GAP, KIND_SPEED
from wedgemc.engine.layout import one_step_propagator
from wedgemc.engine.runtime import ensure_taichi
from wedgemc.model.segments import Segment
from wedgemc.reference.roots import first_downward_crossing

NO_ROOT = -1.0
SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def twins():
    ensure_taichi("cpu")
    from tests.engine import twin_kernels

    return twin_kernels


# ----------------------------------------------------------------------------- closed form
@settings(max_examples=60, **SETTINGS)
@given(st.lists(problems(), min_size=1, max_size=40))
def test_closed_form_matches_model_segments(twins, batch):
    coef = np.array([p[0] for p in batch], dtype=np.float64)
    taus = np.array([p[1][0] for p in batch], dtype=np.float64)
    out = np.zeros((len(batch), 3))
    twins.segment_states(coef, taus, out)
    for row, tau, got in zip(coef, taus, out):
        expected = Segment(*row).state(float(tau))
        sx, sv, sa = scales(row[0], row[1], row[2], row[3], row[4], row[6], row[7], float(tau))
        for g, e, scale in zip(got, expected, (sx, sv, sa)):
            assert abs(g - e) <= 1e-13 * scale + 1e-290, (row.tolist(), float(tau))


# ----------------------------------------------------------------------------- root finder
@st.composite
def dynamics(draw):
    """A lightly or heavily damped oscillator of the model's ranges, and a state."""
    c = draw(st.floats(0.0, 20.0))
    k = draw(st.floats(0.5, 400.0))
    omega = draw(st.floats(0.3, 25.0))
    b, q, x0, v0 = (draw(st.floats(-1.0, 1.0)) for _ in range(4))
    return [c, k, b, q, omega, draw(st.floats(0.0, 2 * math.pi)), x0, v0]


@st.composite
def steps(draw):
    """Two segments with a common forcing, and one detection step of the gap or the speed."""
    a = draw(dynamics())
    b = draw(dynamics())
    b[4], b[5] = a[4], a[5]
    kind = draw(st.sampled_from([KIND_GAP, KIND_SPEED]))
    direction = draw(st.sampled_from([-1.0, 1.0]))
    period = 2 * math.pi / max(a[4], math.sqrt(a[1]))
    lo = draw(st.floats(0.0, 2 * period))
    width = draw(st.floats(1e-3, 0.25)) * period
    return a, b, kind, direction, lo, lo + width, draw(st.booleans())


def event_function(a, b, kind, direction):
    seg_a, seg_b = Segment(*a), Segment(*b)
    if kind == KIND_GAP:
        return (lambda t: seg_a.state(t)[0] - seg_b.state(t)[0]), (lambda t: seg_a.state(t)[1] - seg_b.state(t)[1])
    return (lambda t: direction * seg_a.state(t)[1]), (lambda t: direction * seg_a.state(t)[2])


@settings(max_examples=60, **SETTINGS)
@given(st.lists(steps(), min_size=1, max_size=30))
def test_root_finder_matches_reference(twins, batch):
    rows, expected, scales_f = [], [], []
    for a, b, kind, direction, lo, hi, at_anchor in batch:
        value, slope = event_function(a, b, kind, direction)
        f_lo, f_hi, d_lo, d_hi = value(lo), value(hi), slope(lo), slope(hi)
        scale = max(abs(f_lo), abs(f_hi)) + (hi - lo) * max(abs(d_lo), abs(d_hi)) + 1e-300
        threshold = -1e-12 * scale
        if d_lo * d_hi < 0.0:  # a near-tangency decides the branch by round-off: not comparable
            from scipy.optimize import brentq

            f_turn = value(brentq(slope, lo, hi, xtol=1e-15, rtol=8.9e-16))
            assume(abs(f_turn) > 1e-9 * scale and abs(f_turn - threshold) > 1e-9 * scale)
        root = first_downward_crossing(value, slope, lo, hi, f_lo, f_hi, d_lo, d_hi, threshold, at_anchor)
        expected.append(NO_ROOT if root is None else root)
        scales_f.append((value, scale, hi - lo))
        rows.append((a, b, kind, [lo, hi, f_lo, f_hi, d_lo, d_hi, threshold, float(at_anchor), direction]))
    out = _kernel_crossings(twins, rows)
    for (got, _, *state), want, (value, scale, width), row in zip(out, expected, scales_f, rows):
        assert (got == NO_ROOT) == (want == NO_ROOT), (got, want)
        if want != NO_ROOT:
            # Same crossing: equal times, or (ill-conditioned grazing) both where F is ~0.
            assert abs(got - want) <= 1e-10 * width or abs(value(got)) <= 1e-12 * scale, (got, want)
        if not np.isnan(state[0]):
            # The states handed on to re-anchoring equal the closed form at the root.
            exact = Segment(*row[0]).state(got)
            sx, sv, sa = scales(*row[0][:5], row[0][6], row[0][7], got)
            for g, e, tol in zip(state, exact, (sx, sv, sa)):
                assert abs(g - e) <= 1e-12 * tol + 1e-290, (state, exact)


def _kernel_crossings(twins, rows):
    """(time, evaluations, x1, v1, a1) per row of the kernel's first_downward_crossing."""
    out = np.zeros((len(rows), 5))
    for kind in (KIND_GAP, KIND_SPEED):  # one launch per kind
        picked = [n for n, r in enumerate(rows) if r[2] == kind]
        if not picked:
            continue
        got = np.zeros((len(picked), 5))
        twins.downward_crossings(kind, np.array([rows[n][0] for n in picked]), np.array([rows[n][1] for n in picked]),
                                 np.array([rows[n][3] for n in picked]), got)
        out[picked] = got
    return out


def test_reused_states_keep_the_acceleration(twins):
    """Found by hypothesis: a stiff oscillator (k = 299) whose velocity's root the last Halley
    step moved by ~1e-7; a Taylor step of the acceleration to first order only missed the
    closed form by 1.2e-12 of its scale (the states handed on now carry the snap and crackle)."""
    a = [0.0, 299.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0]
    b = [0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    value, slope = event_function(a, b, KIND_SPEED, 1.0)
    lo, hi = 0.34375, 0.3664603742715803
    row = (a, b, KIND_SPEED, [lo, hi, value(lo), value(hi), slope(lo), slope(hi), 0.0, 0.0, 1.0])
    got, _, *state = _kernel_crossings(twins, [row])[0]
    assert abs(got - 2.0 * math.pi / math.sqrt(299.0)) <= 1e-12
    exact = Segment(*a).state(got)
    for g, e, tol in zip(state, exact, scales(*a[:5], a[6], a[7], got)):
        assert abs(g - e) <= 1e-12 * tol, (state, exact)


@pytest.mark.parametrize("flight", [2e-5, 1e-4, 1e-3])
def test_a_short_flight_costs_two_evaluations(twins, flight):
    """The last flights of a chatter sequence: the gap leaves zero at the anchor with a small
    rate and falls back long before the step ends. The step's only crossing is searched at
    once (no evaluation at the maximum), from the Hermite start (by way of the quadratic)
    with Halley's steps: one or two evaluations. From a regula-falsi start, with Newton
    stalled by round-off, it took ~10."""
    bolster = [2.0, 40.0, -1.0, 0.3, 1.35, 0.4, 0.01, 0.0]
    wedge = [0.0, 0.0, 5.0, 0.0, 1.35, 0.4, 0.01, 0.0]  # pressed up: the gap's curvature is negative
    rate = -0.5 * flight * (Segment(*bolster).state(0.0)[2] - 5.0)  # z = rate t + z'' t^2 / 2: root ~flight
    bolster[7] = rate
    value, slope = event_function(bolster, wedge, KIND_GAP, 1.0)
    lo, hi = 0.0, 7e-3
    row = (bolster, wedge, KIND_GAP, [lo, hi, value(lo), value(hi), slope(lo), slope(hi), -1e-14, 1.0, 1.0])
    want = first_downward_crossing(value, slope, lo, hi, value(lo), value(hi), slope(lo), slope(hi), -1e-14, True)
    got, evaluations, *state = _kernel_crossings(twins, [row])[0]
    assert want is not None and abs(got - want) <= 1e-10 * hi  # the gap's round-off: ~1e-14
    assert abs(got - flight) <= 0.05 * flight
    assert evaluations <= 2, evaluations
    assert not np.isnan(state[0])


# ----------------------------------------------------------------------------- propagator
@settings(max_examples=40, **SETTINGS)
@given(st.lists(dynamics(), min_size=1, max_size=30), st.integers(8, 64))
def test_propagator_matches_closed_form(twins, batch, per_period):
    coef = np.array(batch)
    c, k, b, q, omega = (coef[:, m] for m in range(5))
    h = 2 * math.pi / omega / per_period
    blocks = np.column_stack(one_step_propagator(c, k, b, q, omega, h) + (np.cos(omega * h), np.sin(omega * h)))
    start = np.column_stack([coef[:, 6], coef[:, 7], coef[:, 5]])
    n_steps = 2 * per_period
    out = np.zeros((len(batch), n_steps, 4))
    twins.propagate_steps(np.ascontiguousarray(blocks), np.ascontiguousarray(start), n_steps, out)
    for r, row in enumerate(coef):
        seg = Segment(*row)
        for n in (0, per_period - 1, n_steps - 1):
            tau = (n + 1) * h[r]
            x, v, _ = seg.state(tau)
            sx, sv, _ = scales(row[0], row[1], row[2], row[3], row[4], row[6], row[7], tau)
            # One step is exact to round-off; n steps add ~n roundings.
            tol = 1e-13 * (n + 1)
            assert abs(out[r, n, 0] - x) <= tol * sx, (row.tolist(), n)
            assert abs(out[r, n, 1] - v) <= tol * sv, (row.tolist(), n)
            phase = row[5] + row[4] * tau
            assert abs(out[r, n, 2] - math.cos(phase)) <= tol + 1e-15
            assert abs(out[r, n, 3] - math.sin(phase)) <= tol + 1e-15


@settings(max_examples=60, deadline=None)
@given(st.lists(dynamics(), min_size=1, max_size=20), st.integers(128, 1024))
def test_jump_propagators_match_the_closed_form(batch, per_period):
    """The certified scan's maps over 2^m steps (composed on the host) are the exact solution
    over 2^m h to round-off, from any phase: a jump lands where the closed form does."""
    from wedgemc.engine.layout import JUMP_LEVELS, jump_propagators

    coef = np.array(batch)
    c, k, b, q, omega = (coef[:, m] for m in range(5))
    h = 2 * math.pi / omega / per_period
    levels = jump_propagators(one_step_propagator(c, k, b, q, omega, h), omega * h)
    assert len(levels) == JUMP_LEVELS
    for m, level in enumerate(levels, start=1):
        pxx, pxv, pvx, pvv, gxc, gxs, gvc, gvs, kx, kv = level
        for r, row in enumerate(coef):
            x0, v0, phase0 = row[6], row[7], row[5]
            tau = 2 ** m * h[r]
            x, v, _ = Segment(*row).state(tau)
            cp, sp = math.cos(phase0), math.sin(phase0)
            got_x = pxx[r] * x0 + pxv[r] * v0 + gxc[r] * cp + gxs[r] * sp + kx[r]
            got_v = pvx[r] * x0 + pvv[r] * v0 + gvc[r] * cp + gvs[r] * sp + kv[r]
            sx, sv, _ = scales(row[0], row[1], row[2], row[3], row[4], row[6], row[7], tau)
            # m compositions: ~2^m roundings at worst, far fewer in practice.
            assert abs(got_x - x) <= 1e-13 * 2 ** m * sx, (row.tolist(), m)
            assert abs(got_v - v) <= 1e-13 * 2 ** m * sv, (row.tolist(), m)
