"""Certified event detection (wedgemc.reference.certify): bounds, roots, grazing crossings, grid agreement."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from wedgemc.errors import ConfigError
from wedgemc.model.coefficients import Coefficients, Dynamics
from wedgemc.model.initial import InitialState
from wedgemc.model.params import Parameters
from wedgemc.model.segments import Segment
from wedgemc.reference.certify import certified_step, first_crossing, provable_extent, refine_root
from wedgemc.reference.event_functions import EvaluationCounter, GapFunction, StickFunctions
from wedgemc.reference.integrator import integrate_reference
from wedgemc.reference.roots import first_downward_crossing
from wedgemc.contract.settings import IntegrateSettings

OMEGA = 6.0


@st.composite
def dynamics(draw):
    """Under-, over-, critically damped, undamped, k = 0 and exactly resonant oscillators."""
    case = draw(st.sampled_from(["under", "over", "critical", "undamped", "free_mass", "resonant"]))
    c = draw(st.floats(0.01, 20.0))
    k = draw(st.floats(0.01, 400.0))
    if case == "under":
        k = c * c / 4.0 + k
    elif case == "over":
        k = c * c / 4.0 * draw(st.floats(0.01, 0.99))  # k << c^2 is ill-conditioned in the closed form itself (segments.py)
    elif case == "critical":
        k = c * c / 4.0
    elif case == "undamped":
        c = 0.0
    elif case == "free_mass":
        k = 0.0
    else:
        c, k = 0.0, OMEGA * OMEGA
    return Dynamics(c, k, draw(st.floats(-5.0, 5.0)), draw(st.floats(-20.0, 20.0)))


states = st.tuples(st.floats(-2.0, 2.0), st.floats(-5.0, 5.0))
intervals = st.tuples(st.floats(0.0, 3.0), st.floats(1e-3, 2.0))


def jerk(segment: Segment, d: Dynamics, phase0: float, tau: float) -> float:
    _, v, a = segment.state(tau)
    return -d.Q * OMEGA * math.sin(phase0 + OMEGA * tau) - d.c * a - d.k * v


@settings(max_examples=100, deadline=None)
@given(dynamics(), dynamics(), states, states, st.floats(0.0, 100.0), intervals)
def test_gap_bounds_hold_on_dense_samples(d1, d2, s1, s2, phase0, interval):
    """|F'''| <= M, F >= the Taylor lower bound L and F >= the envelope on the whole interval."""
    b1, b2 = Segment(*d1, OMEGA, phase0, *s1), Segment(*d2, OMEGA, phase0, *s2)
    gap = GapFunction(b1, b2, d1, d2, EvaluationCounter())
    lo, length = interval
    hi = lo + length
    taus = np.linspace(lo, hi, 257)
    third = np.array([jerk(b1, d1, phase0, t) - jerk(b2, d2, phase0, t) for t in taus])
    M = gap.bound(lo, hi)
    scale = 1e-9 * (1.0 + M)
    assert np.all(np.abs(third) <= M + scale)
    F0, F1, F2 = gap.evaluate(lo)
    values = np.array([gap.evaluate(t)[0] for t in taus])
    s = taus - lo
    lower = F0 + F1 * s + 0.5 * F2 * s ** 2 - M * s ** 3 / 6.0
    tolerance = 1e-9 * (1.0 + np.abs(values) + np.abs(lower))
    assert np.all(values >= lower - tolerance)
    assert np.all(values >= gap.envelope(lo, hi) - 1e-9 * (1.0 + np.abs(values)))


@settings(max_examples=100, deadline=None)
@given(dynamics(), states, st.floats(0.0, 100.0), intervals, st.sampled_from([1, -1]),
       st.tuples(*(st.floats(-3.0, 3.0) for _ in range(4))))
def test_stick_bounds_hold_on_dense_samples(d, s0, phase0, interval, direction, separation):
    """Both STICK event functions: |F'''| <= M (F''' by differences of the analytic F'') and the envelope."""
    joined = Segment(*d, OMEGA, phase0, *s0)
    functions = StickFunctions(joined, d, direction, separation, phase0, EvaluationCounter())
    lo, length = interval
    hi = lo + length
    taus = np.linspace(lo, hi, 129)
    step = 1e-5
    for evaluate, bound, envelope in ((functions.evaluate_speed, functions.bound_speed, functions.envelope_speed),
                                      (functions.evaluate_hold, functions.bound_hold, functions.envelope_hold)):
        M = bound(lo, hi)
        third = [(evaluate(t + step)[2] - evaluate(t - step)[2]) / (2 * step) for t in taus[1:-1]]
        assert np.max(np.abs(third)) <= M * (1 + 1e-4) + 1e-6
        values = np.array([evaluate(t)[0] for t in taus])
        assert np.all(values >= envelope(lo, hi) - 1e-9 * (1.0 + np.abs(values)))


@settings(max_examples=200, deadline=None)
@given(st.floats(1e-6, 10.0), st.floats(-10.0, 10.0), st.floats(-100.0, 100.0), st.floats(0.0, 1e3),
       st.floats(1e-3, 5.0))
# Found by hypothesis: with a tiny M the textbook quadratic formula lost the minimum at -F1/F2.
@example(F0=1.0, F1=-3.0, F2=2.0, M=2.2250738585072014e-308, h=3.0)
def test_certified_step_keeps_the_cubic_above_the_threshold(F0, F1, F2, M, h):
    s = certified_step(F0, F1, F2, M, h, 0.0)
    assert 0.0 <= s <= h
    r = np.linspace(0.0, s, 200)
    assert np.all(F0 + F1 * r + 0.5 * F2 * r ** 2 - M * r ** 3 / 6.0 > -1e-12 * (1 + F0))
    if s < h:  # the step is the largest: just beyond it the cubic reaches zero
        beyond = s * (1 + 1e-6) + 1e-12
        assert F0 + F1 * beyond + 0.5 * F2 * beyond ** 2 - M * beyond ** 3 / 6.0 <= 1e-6 * (1 + F0)


@settings(max_examples=300, deadline=None)
@given(st.floats(-1.0, 10.0), st.floats(-10.0, 10.0), st.floats(-100.0, 100.0), st.floats(0.0, 1e3),
       st.floats(1e-3, 5.0))
@example(F0=1.0, F1=-3.0, F2=2.0, M=2.2250738585072014e-308, h=3.0)
@example(F0=1.0, F1=-3.0, F2=2.0, M=0.0, h=3.0)
def test_provable_extent_is_sound_and_agrees_with_certified_step(F0, F1, F2, M, h):
    """A stretch is proven only if the cubic stays above the threshold on all of it, and
    every stretch inside the certified step is proven (the two forms of one bound)."""
    r = np.linspace(0.0, h, 2001)
    cubic = F0 + F1 * r + 0.5 * F2 * r ** 2 - M * r ** 3 / 6.0
    if provable_extent(F0, F1, F2, M, 0.0, h):
        assert np.all(cubic > -1e-9 * (1.0 + abs(F0)))
    s = certified_step(F0, F1, F2, M, h, 0.0)
    if s > 0.0:
        assert provable_extent(F0, F1, F2, M, 0.0, s * (1.0 - 1e-9))


def test_refine_root_reaches_round_off_in_few_evaluations():
    counter = []

    def evaluate(t):
        counter.append(t)
        return math.cos(t) - 0.3, -math.sin(t), -math.cos(t)

    a, b = 0.5, 2.0
    root = refine_root(evaluate, 0, a, b, *evaluate(a)[:1], evaluate(b)[0], evaluate(a)[1], evaluate(b)[1],
                       evaluate(a)[2], evaluate(b)[2], 1.0)
    counter.clear()
    root = refine_root(evaluate, 0, a, b, math.cos(a) - 0.3, math.cos(b) - 0.3, -math.sin(a), -math.sin(b),
                       -math.cos(a), -math.cos(b), 1.0)
    assert abs(root - math.acos(0.3)) < 1e-14
    assert len(counter) <= 3


def test_detection_setting_is_validated():
    assert IntegrateSettings(detection="certified").detection == "certified"
    with pytest.raises(ConfigError, match="integrate.detection.*\"grid\" or \"certified\""):
        IntegrateSettings(detection="exact")
    with pytest.raises(ConfigError, match="integrate.detection"):
        IntegrateSettings.from_mapping({"detection": 3})


# ---------------------------------------------------------------- grazing double crossings
def grazing_start(params: Parameters, step: float, depth: float, rise: float) -> InitialState:
    """A FREE state at t = 0 whose gap dips ``depth`` below zero and back inside ``[0, step]``.

    At the step's middle the gap has slope ``m``, curvature 0 and third derivative ``-kappa``
    (``F' = m - kappa s^2 / 2`` is positive only on ``|s| < sqrt(2 m / kappa)``): F falls, dips,
    rises above zero, falls again, so the slopes at both step ends are negative and the grid
    (which splits a step only where the end slopes differ in sign) sees two positive values.
    The state there is solved from the four gap derivatives, then carried back half a step.
    """
    co = Coefficients.from_params(params)
    omega, mid = params.Omega, 0.5 * step
    phase = omega * mid
    cos_p, sin_p = math.cos(phase), math.sin(phase)
    kappa = 1e3
    m = rise * kappa * step * step

    def derivatives(state):
        x1, v1, x2, v2 = state
        out = []
        for (c, k, b, Q), x, v in ((co.bolster, x1, v1), (co.wedge, x2, v2)):
            a = b + Q * cos_p - c * v - k * x
            out.append((x, v, a, -Q * omega * sin_p - c * a - k * v))
        return np.subtract(out[0], out[1])

    base = derivatives(np.zeros(4))
    matrix = np.column_stack([derivatives(e) - base for e in np.eye(4)])

    def state_for(value):
        return np.linalg.solve(matrix, np.array([value, m, 0.0, -kappa]) - base)

    def gap_minimum(value):
        x1, v1, x2, v2 = state_for(value)
        bolster, wedge = Segment(*co.bolster, omega, phase, x1, v1), Segment(*co.wedge, omega, phase, x2, v2)
        taus = np.linspace(-mid, mid, 4001)
        gaps = bolster.states(taus)[0] - wedge.states(taus)[0]
        return gaps, bolster, wedge

    # Choose the gap value at the middle so that the dip's bottom is -depth.
    gaps, _, _ = gap_minimum(0.0)
    lowest = np.argmin(gaps[: len(gaps) // 2 + 1])
    value = -depth - gaps[lowest]
    gaps, bolster, wedge = gap_minimum(value)
    assert gaps[0] > 0.0 and gaps[-1] > 0.0 and gaps.min() < 0.0
    x1, y1, _ = bolster.state(-mid)
    x2, y2, _ = wedge.state(-mid)
    return InitialState(t0=0.0, x1=float(x1), y1=float(y1), x2=float(x2), y2=float(y2), mode="free")


@pytest.mark.parametrize("rise", [0.07, 0.09, 0.11])
def test_grazing_double_crossing_inside_one_step_is_found_by_certified_only(rise):
    params = Parameters.from_preset("generic", Omega=OMEGA)
    integrate = IntegrateSettings(transient_periods=0, record_periods=2, steps_per_period=8, detection="grid")
    step = integrate_reference(params, InitialState(), integrate).detection_step
    initial = grazing_start(params, step, depth=1e-6, rise=rise)
    grid = integrate_reference(params, initial, integrate)
    certified = integrate_reference(params, initial, dataclasses.replace(integrate, detection="certified"))
    first_grid = grid.events[0].t if grid.events else math.inf
    assert first_grid > step  # the grid steps over the dip
    assert certified.events[0].t < step  # certified detection stops at its first crossing
    assert certified.events[0].kind.name == "IMPACT"


def test_grid_scan_misses_the_dip_that_first_crossing_finds():
    """The same construction at the level of one scan: grid rule on the step vs the certified walk."""
    params = Parameters.from_preset("generic", Omega=OMEGA)
    co = Coefficients.from_params(params)
    step = 0.1
    initial = grazing_start(params, step, depth=1e-6, rise=0.09)
    bolster = Segment(*co.bolster, OMEGA, 0.0, initial.x1, initial.y1)
    wedge = Segment(*co.wedge, OMEGA, 0.0, initial.x2, initial.y2)
    gap = GapFunction(bolster, wedge, co.bolster, co.wedge, EvaluationCounter())
    (F0, F1, F2), (Fh, G1, _) = gap.evaluate(0.0), gap.evaluate(step)
    grid = first_downward_crossing(lambda t: gap.evaluate(t)[0], lambda t: gap.evaluate(t)[1], 0.0, step,
                                   F0, Fh, F1, G1, -1e-12, True)
    assert grid is None
    hit = first_crossing(gap.evaluate, gap.bound, gap.envelope, 0.0, step, F0, F1, F2, F1, -1e-12, step)
    assert 0.0 < hit < step
    assert abs(gap.evaluate(hit)[0]) < 1e-13
    assert gap.evaluate(hit)[1] < 0.0


# ---------------------------------------------------------------- agreement with the grid
from tests.support.golden import assert_matches_golden, load_cases  # noqa: E402
from wedgemc.simulation.api import simulate  # noqa: E402

CASES = load_cases()


@pytest.mark.parametrize("case", CASES, ids=[c.case_id for c in CASES])
def test_certified_reproduces_golden_case_and_grid_events(case):
    results = {}
    for detection in ("grid", "certified"):
        integrate = dataclasses.replace(case.integrate, detection=detection)
        results[detection] = simulate(case.params, case.initial, engine="reference", integrate=integrate,
                                      classify=case.classify)
    certified, grid = results["certified"], results["grid"]
    assert_matches_golden(case, certified.summary, certified.last_period_events())
    if case.row["status"] == "periodic":  # settled: same word, same events
        assert certified.summary["structure"] == grid.summary["structure"]
        a, b = certified.last_period_events(), grid.last_period_events()
        assert list(a["event"]) == list(b["event"])
        np.testing.assert_allclose(a["t"], b["t"], rtol=0, atol=1e-9)


def _both_detections(row: dict) -> tuple[dict, dict]:
    from tests.support.crosscheck import reference_orbit
    out = []
    for detection in ("grid", "certified"):
        out.append(reference_orbit((row, dict(transient_periods=100, record_periods=16, detection=detection))))
    return out[0], out[1]


def test_certified_classifies_random_instances_like_the_grid():
    """~100 random instances of both sets: rows periodic under both detections agree in word and events."""
    import multiprocessing

    from tests.support.crosscheck import random_instances

    rows = random_instances(100, seed=31).drop(columns=["set"]).to_dict(orient="records")
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        pairs = pool.map(_both_detections, rows, chunksize=5)
    settled = 0
    for (grid, grid_t, _), (cert, cert_t, _) in pairs:
        if grid["status"] == cert["status"] == "periodic":
            settled += 1
            assert cert["structure"] == grid["structure"]
            assert cert["period"] == grid["period"]
            np.testing.assert_allclose(cert_t, grid_t, rtol=0, atol=1e-8)
    assert settled >= 30  # 36 of 100 settle in 100 transient periods under both (seed 31)
