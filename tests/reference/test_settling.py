"""The settling rule of the auto transient (wedgemc.reference.settling) on synthetic sequences."""

import math

import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st

from wedgemc.reference.settling import (
    HISTORY_BLOCKS, NO_DECAY_BLOCKS, SETTLE_FRACTION, SettlingRule, SettlingTracker, confirmation_periods,
    geometric_decay, mismatch_falls,
)

OMEGA = 2.0


def rule(max_period: int = 8, tol: float = 1e-6, max_periods: int = 400) -> SettlingRule:
    return SettlingRule(max_period, tol, max_periods, OMEGA)


def feed(tracker: SettlingTracker, states, modes=None, x1_range: float = 1.0) -> int:
    """Feed states (rows x1 y1 x2 y2); returns the index at which the tracker settled (-1: never)."""
    for n, s in enumerate(states):
        mode = 0 if modes is None else int(modes[n])
        # The continuous x1 of every period spans [-x1_range, x1_range]: a constant scale.
        if tracker.observe(mode, *map(float, s), -x1_range, x1_range):
            return n
    return -1


def cycle(q: int, n: int, rng: np.random.Generator) -> np.ndarray:
    points = rng.uniform(-1.0, 1.0, (q, 4))
    return points[np.arange(n) % q]


def test_confirmation_window():
    assert [confirmation_periods(q) for q in (1, 2, 3, 5)] == [4, 4, 6, 10]


@given(q=st.integers(1, 8), seed=st.integers(0, 2**32 - 1))
@settings(max_examples=60, deadline=None)
def test_exact_cycle_settles_on_its_period_after_the_confirmation(q, seed):
    rng = np.random.default_rng(seed)
    tracker = SettlingTracker(rule())
    settled_at = feed(tracker, cycle(q, 200, rng))
    # The first comparison at lag q is at n = q; the confirmation needs that many in a row.
    assert settled_at == q + confirmation_periods(q) - 1
    assert tracker.period == q
    outcome = tracker.outcome()
    assert outcome.settled and outcome.period == q and outcome.transient_used == settled_at


def test_period_above_max_period_never_settles():
    tracker = SettlingTracker(rule(max_period=4))
    assert feed(tracker, cycle(5, 300, np.random.default_rng(1))) == -1
    assert not tracker.outcome().settled


def test_mode_change_is_a_mismatch():
    states = np.zeros((50, 4))
    modes = np.arange(50) % 2  # same state, alternating mode: period 2, not 1
    tracker = SettlingTracker(rule())
    feed(tracker, states, modes)
    assert tracker.period == 2


def test_a_single_outlier_restarts_the_confirmation():
    states = np.zeros((40, 4))
    states[3] = 1.0  # one disturbed period, before the confirmation is complete
    tracker = SettlingTracker(rule())
    settled_at = feed(tracker, states)
    # Lag-1 comparisons at n = 3 and 4 touch the outlier; the run restarts at n = 5.
    assert settled_at == 5 + confirmation_periods(1) - 1


@pytest.mark.parametrize("factor", [0.9, 0.97, 0.995])
def test_geometric_approach_that_misses_the_cap_is_decaying_with_its_factor(factor):
    rng = np.random.default_rng(3)
    fixed, direction = rng.uniform(-1, 1, 4), rng.uniform(-1, 1, 4)
    cap = 200
    n = np.arange(cap + 1)[:, None]
    states = fixed + 10.0 * direction * factor ** n  # stays above 1e-6 of the unit range
    tracker = SettlingTracker(rule(max_periods=cap, tol=1e-12))
    assert feed(tracker, states) == -1
    outcome = tracker.outcome()
    assert outcome.decaying and not outcome.settled
    assert outcome.contraction == pytest.approx(factor, rel=1e-9)
    assert outcome.best_period == 1
    # Periods until m_1 = 10 |d| (1 - f) f^n reaches 1e-12, plus the confirmation.
    # Scales: x1 range 2 (feed), velocity scale Omega * 2.
    scaled = np.abs(10.0 * direction * (1 - factor)) / np.array([2.0, 2.0 * OMEGA, 2.0, 2.0 * OMEGA])
    m_now = scaled.max() * factor ** (cap - 1)
    expected = math.log(SETTLE_FRACTION * 1e-12 / m_now) / math.log(factor)
    assert abs(outcome.periods_needed - confirmation_periods(1) - expected) <= tracker.rule.block_length + 1


def test_spiral_into_period_one_settles_on_one_not_on_the_rotation():
    """Complex multipliers turning by 2 pi / 5: lag 5 repeats first, but the period is 1."""
    n = np.arange(600)
    radius, angle = 0.95 ** n, 2 * np.pi * n / 5 + 0.01 * n
    states = np.stack([radius * np.cos(angle), radius * np.sin(angle), 0.5 + 0 * n, 0 * n], axis=1)
    tracker = SettlingTracker(rule(tol=1e-6))
    assert feed(tracker, states) > 0
    assert tracker.period == 1


def random_outcome(seed: int) -> tuple[SettlingTracker, object]:
    tracker = SettlingTracker(rule(max_periods=300))
    assert feed(tracker, np.random.default_rng(seed).uniform(-1, 1, (301, 4))) == -1
    return tracker, tracker.outcome()


@given(seed=st.integers(0, 2**32 - 1))
@example(seed=1957754)  # its last six block maxima at q = 6 fall 0.935 .. 0.517 by chance
@settings(max_examples=40, deadline=None)
def test_random_sequences_never_settle_and_decay_only_on_a_chance_falling_run(seed):
    """The decay test sees only the last HISTORY_BLOCKS block maxima: independent random states
    make them strictly falling (and geometric enough) now and then, about 1 in 1000 sequences
    (next test); such a run is all a "decaying" verdict on random states may rest on."""
    tracker, outcome = random_outcome(seed)
    assert not outcome.settled
    if outcome.decaying:
        maxima = tracker.history[outcome.best_period]
        assert np.all(np.diff(maxima) < 0.0) and math.isfinite(geometric_decay(maxima))
    else:
        assert math.isnan(outcome.contraction)


def test_random_sequences_rarely_decay():
    """Seeds 0 .. 499 (fixed, so the count is reproducible): 2 decay by chance (338, 489; the rate
    is ~1e-3, 4 of seeds 0 .. 3999); a laxer decay test would show here as more."""
    assert sum(random_outcome(seed)[1].decaying for seed in range(500)) <= 2


def test_geometric_decay_rejects_stalls_and_rises():
    assert geometric_decay([1.0, 0.5, 0.25, 0.125]) == pytest.approx(0.5)
    assert math.isnan(geometric_decay([1.0, 0.5]))  # too few blocks
    assert math.isnan(geometric_decay([1.0, 0.5, 0.6]))  # not monotone
    assert math.isnan(geometric_decay([1.0, 0.99, 0.98, 0.97]))  # under 10 % overall
    assert math.isnan(geometric_decay([1.0, 0.1, 0.099, 0.098]))  # fast, then stalling: not geometric
    assert math.isnan(geometric_decay([1.0, math.inf, 0.1]))


def test_rule_validation():
    with pytest.raises(ValueError, match="max_period"):
        SettlingRule(0, 1e-6, 100, 1.0)
    assert SettlingRule.for_instance(16, 20, 1e-6, 100, 1.0).max_period == 10


def feed_until_done(tracker: SettlingTracker, states) -> int:
    """Feed states until the transient would end (settled or no decay); returns that index (-1: never)."""
    for n, s in enumerate(states):
        tracker.observe(0, *map(float, s), -1.0, 1.0)
        if tracker.done:
            return n
    return -1


def test_mismatch_falls_only_on_a_sustained_drop():
    assert not mismatch_falls([1.0, 0.95, 1.05, 0.98, 1.02, 1.0])  # fluctuating, no decay
    assert not mismatch_falls([1.0, 1.0, 1.0, 0.99, 0.985, 0.98])  # decreasing, but by 2 % only
    assert not mismatch_falls([1.0, 0.9, 0.8, 0.7, 0.75, 0.5])  # a rise among the last four
    assert mismatch_falls([1.2, 1.3, 1.0, 0.99, 0.97, 0.95])  # the last four fall by 4 %
    assert not mismatch_falls([math.inf] * 6)  # modes keep differing
    assert mismatch_falls([math.inf] * 3 + [1.0, 0.9, 0.8])  # modes agree again and the mismatch falls
    assert mismatch_falls([math.nan] * 3 + [1.0] * 3)  # history incomplete: no verdict


def test_every_geometric_decay_falls():
    rng = np.random.default_rng(5)
    accepted = 0
    for _ in range(2000):
        maxima = np.cumprod(rng.uniform(0.7, 1.0, HISTORY_BLOCKS))
        if math.isfinite(geometric_decay(maxima)):
            accepted += 1
            assert mismatch_falls(maxima)
    assert accepted > 50


def test_quasi_periodic_mismatch_ends_the_transient_after_the_no_decay_blocks():
    """An irrational rotation never repeats and its mismatch does not decay: the transient
    ends at the first block end allowed, far before the cap."""
    cap = 4000
    n = np.arange(cap + 1)
    angle = 2 * np.pi * n * (math.sqrt(5) - 1) / 2
    states = np.stack([np.cos(angle), np.sin(angle), 0.3 * np.cos(2 * angle), 0 * n], axis=1)
    tracker = SettlingTracker(rule(max_periods=cap))
    block = tracker.rule.block_length
    assert feed_until_done(tracker, states) == NO_DECAY_BLOCKS * block < cap
    assert tracker.stalled and not tracker.settled
    assert not tracker.outcome().decaying


def test_mode_switching_without_repetition_ends_the_transient_early():
    cap = 4000
    rng = np.random.default_rng(11)
    tracker = SettlingTracker(rule(max_periods=cap))
    for n in range(cap + 1):
        tracker.observe(int(rng.integers(0, 2)), *rng.uniform(-1, 1, 4), -1.0, 1.0)
        if tracker.done:
            break
    assert tracker.stalled and NO_DECAY_BLOCKS * tracker.rule.block_length <= n < cap


@pytest.mark.parametrize("rotation", [0.0, 2 * np.pi / 5])
def test_slow_decay_is_run_to_the_cap_and_stays_converging(rotation):
    """A transient decaying by 0.999 a period (with complex multipliers when rotating) is not
    stopped: its block maxima fall by about 0.9 every block."""
    cap = 4000
    n = np.arange(cap + 1)
    radius, angle = 0.999 ** n, rotation * n
    states = np.stack([0.2 + radius * np.cos(angle), radius * np.sin(angle), 0.5 + 0 * n, 0 * n], axis=1)
    tracker = SettlingTracker(rule(max_periods=cap, tol=1e-12))
    assert feed_until_done(tracker, states) == -1
    assert not tracker.stalled and tracker.blocks > NO_DECAY_BLOCKS + HISTORY_BLOCKS
    outcome = tracker.outcome()
    assert outcome.decaying and outcome.contraction == pytest.approx(0.999, rel=1e-3)


def test_kernel_uses_the_same_no_decay_constants():
    from wedgemc.engine import settling as kernel_rule
    from wedgemc.reference import settling as reference_rule

    assert kernel_rule.NO_DECAY_BLOCKS == reference_rule.NO_DECAY_BLOCKS
    assert kernel_rule.FALL_BLOCKS == reference_rule.FALL_BLOCKS
    assert kernel_rule.NO_DECAY_FALL == reference_rule.NO_DECAY_FALL
