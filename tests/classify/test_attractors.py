"""Period detection, status precedence and window statistics on synthetic records (README, *Statuses and structures*)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wedgemc.classify import (
    INSTANCE_COLUMNS,
    attractor_status,
    classify_instance,
    detect_period,
    is_still_converging,
    state_scales,
)
from wedgemc.contract.status import EventKind, Mode, Status, status_label

R = 32
OMEGA = 2.0
T = 2 * math.pi / OMEGA
TOL = 1e-6


def periodic_states(period, n_states=R + 1, noise=0.0, seed=0):
    """States of an exact period-``period`` sequence, optionally with relative noise."""
    rng = np.random.default_rng(seed)
    base = rng.uniform(-1.0, 1.0, size=(period, 4))
    states = base[np.arange(n_states) % period]
    # Noise relative to the range of the motion (about 2 here).
    return states + noise * 2.0 * rng.standard_normal(states.shape)


def modes(n_states=R + 1, mode=Mode.FREE):
    return np.full(n_states, int(mode), dtype=np.int8)


def record(states, strobe_mode=None, *, labels=None, starts=None, per_period=None, **kw):
    """Call classify_instance with neutral accumulators unless given."""
    n_rec = states.shape[0] - 1
    acc = {
        "stuck_time": np.zeros(n_rec),
        "stick_time": np.zeros(n_rec),
        "impacts": np.ones(n_rec),
        "friction_work_up": np.zeros(n_rec),
        "friction_work_down": np.zeros(n_rec),
    }
    acc.update(per_period or {})
    args = {
        "strobe_mode": modes(n_rec + 1) if strobe_mode is None else strobe_mode,
        "strobe_state": states,
        "mapping_labels": np.array([5] * n_rec if labels is None else labels, dtype=np.int64),
        "mapping_start_period": np.array(list(range(n_rec)) if starts is None else starts, dtype=np.int64),
        "x1_min": -1.0,
        "x1_max": 1.0,
        "accel1_min": -3.0,
        "accel1_max": 4.0,
        "max_period": 16,
        "periodicity_tol": TOL,
        "record_periods": n_rec,
        "forcing_period": T,
        **acc,
    }
    args.update(kw)
    return classify_instance(**args)


# --- status codes -------------------------------------------------------------------


def test_status_codes():
    assert [int(s) for s in Status] == [0, 1, 2, 3, 4, 5]
    assert [s.label for s in Status] == ["periodic", "aperiodic", "no_motion", "diverged", "unconverged",
                                         "converging"]
    assert status_label(2) == "no_motion"
    assert status_label(np.int32(4)) == "unconverged"
    with pytest.raises(ValueError):
        status_label(9)
    assert (Mode.FREE, Mode.STICK, Mode.STUCK) == (0, 1, 2)
    assert [k.label for k in EventKind] == ["impact", "capture", "zero_velocity", "release", "separation"]
    assert [k.code for k in EventKind] == ["I", "C", "Z", "L", "S"]
    assert [int(k) for k in EventKind] == [0, 1, 2, 3, 4]


# --- period detection ---------------------------------------------------------------


@pytest.mark.parametrize("period", [1, 2, 3])
def test_exact_periods_with_tiny_noise(period):
    states = periodic_states(period, noise=1e-9)
    assert detect_period(modes(), states, 16, TOL, pos_scale=2.0, vel_scale=2.0) == period
    out = record(states)
    assert out["status"] == "periodic"
    assert out["period"] == period


def test_period_one_needs_continuous_scales():
    # Strobe samples of a period-1 orbit are one point: their own range is rounding
    # noise, so the window range passed by classify_instance is what makes it periodic.
    states = periodic_states(1, noise=1e-12)
    assert detect_period(modes(), states, 16, TOL) == 0
    assert record(states)["period"] == 1


def test_smallest_period_is_chosen():
    states = periodic_states(2, noise=1e-9)
    # Period 2 is also period 4, 6, ...; the smallest wins.
    assert detect_period(modes(), states, 16, TOL, pos_scale=2.0, vel_scale=2.0) == 2
    assert detect_period(modes(), periodic_states(6), 16, TOL, pos_scale=2.0, vel_scale=2.0) == 6


def test_period_limits():
    s = dict(pos_scale=2.0, vel_scale=2.0)
    assert detect_period(modes(), periodic_states(5), 4, TOL, **s) == 0  # above max_period
    assert detect_period(modes(), periodic_states(16), 16, TOL, **s) == 16  # R // 2
    assert detect_period(modes(), periodic_states(17), 32, TOL, **s) == 0  # beyond R // 2
    assert detect_period(modes(2), periodic_states(1, n_states=2), 16, TOL, **s) == 0  # R = 1


def test_noise_1e3_is_aperiodic():
    states = periodic_states(1, noise=1e-3, seed=3)
    assert detect_period(modes(), states, 16, TOL, pos_scale=2.0, vel_scale=2.0) == 0
    out = record(states)
    assert out["status"] == "aperiodic"
    assert out["period"] == 0
    assert out["structure"] == "{5:32}"
    assert out["structure_family"] == "aperiodic"
    assert out["word"] == ()


def test_geometric_convergence_is_unconverged():
    n = np.arange(R + 1)[:, None]
    states = np.array([0.3, -0.2, 0.1, 0.4]) + 0.5 * 0.5**n * np.array([1.0, -1.0, 0.5, 2.0])
    assert detect_period(modes(), states, 16, TOL, pos_scale=2.0, vel_scale=2.0) == 0
    assert is_still_converging(modes(), states, 16, TOL, pos_scale=2.0, vel_scale=2.0)
    out = record(states)
    assert out["status"] == "unconverged"
    assert out["structure_family"] == "unconverged"
    assert out["structure"] == "{5:32}"


def test_mode_change_breaks_periodicity():
    states = np.tile([0.1, 0.2, 0.1, -0.3], (R + 1, 1))
    mixed = modes()
    mixed[R // 2] = Mode.STICK
    assert detect_period(mixed, states, 16, TOL, pos_scale=2.0, vel_scale=2.0) == 0
    last = modes()
    last[-1] = Mode.STICK
    assert detect_period(last, states, 16, TOL, pos_scale=2.0, vel_scale=2.0) == 0
    assert not is_still_converging(last, states, 16, TOL, pos_scale=2.0, vel_scale=2.0)
    assert record(states, last)["status"] == "aperiodic"


def test_constant_state_is_period_one():
    # Exactly constant coordinates (zero ranges): the scale floor keeps 0 <= tol * scale.
    states = np.tile([0.0, 0.0, 0.0, 0.0], (R + 1, 1))
    assert detect_period(modes(mode=Mode.STUCK), states, 16, TOL) == 1
    states = np.tile([1e-3, 0.0, 1e-3, 0.0], (R + 1, 1))
    out = record(states, modes(mode=Mode.STUCK), x1_min=1e-3, x1_max=1e-3)
    assert out["period"] == 1


def test_state_scales_floor():
    states = np.tile([2.0, 0.0, 2.0, 0.0], (5, 1))
    pos, vel = state_scales(states)
    assert pos == pytest.approx(2e-12)
    assert 0.0 < vel < 1e-300
    assert state_scales(states, pos_range=3.0, vel_range=5.0) == (3.0, 5.0)


def test_non_finite_states():
    states = periodic_states(1)
    states[4, 1] = np.nan
    assert detect_period(modes(), states, 16, TOL) == 0
    assert not is_still_converging(modes(), states, 16, TOL)
    out = record(states)
    assert out["status"] == "diverged"
    assert out["structure_family"] == "diverged"


# --- status precedence ----------------------------------------------------------------


def test_precedence():
    states = periodic_states(1)
    s = dict(max_period=16, tol=TOL, pos_scale=2.0, vel_scale=2.0)
    assert attractor_status(modes(), states, **s) == (Status.PERIODIC, 1)
    assert attractor_status(modes(), states, diverged=True, event_overflow=True, **s)[0] is Status.DIVERGED
    assert attractor_status(modes(), states, event_overflow=True, stuck_whole_window=True, **s)[0] is Status.UNCONVERGED
    assert attractor_status(modes(), states, stuck_whole_window=True, **s) == (Status.NO_MOTION, 0)


def test_diverged_flag():
    out = record(periodic_states(1), diverged=True)
    assert out["status"] == "diverged"
    assert out["period"] == 0
    assert out["structure"] == "{5:32}"
    assert out["structure_family"] == "diverged"


def test_event_overflow_is_unconverged():
    out = record(periodic_states(1), event_overflow=True)
    assert out["status"] == "unconverged"
    assert out["period"] == 0
    assert out["structure_family"] == "unconverged"


def test_no_motion():
    states = np.tile([-0.01, 0.0, -0.01, 0.0], (R + 1, 1))
    out = record(
        states,
        modes(mode=Mode.STUCK),
        labels=[],
        starts=[],
        per_period={"impacts": np.zeros(R), "stuck_time": np.full(R, T), "stick_time": np.full(R, T)},
        stuck_whole_window=True,
        label_at_window_start=0,
        x1_min=-0.01,
        x1_max=-0.01,
        accel1_min=0.0,
        accel1_max=0.0,
    )
    assert out["status"] == "no_motion"
    assert out["period"] == 0
    assert out["structure"] == out["structure_family"] == "NM"
    assert out["stuck_fraction"] == out["stick_fraction"] == 1.0
    assert out["n_impacts"] == 0.0
    assert out["stuck_prone"] is True
    assert out["word"] == ()
    assert out["x1_min"] == -0.01


# --- words and statistics of periodic rows ---------------------------------------------

# A period-3 orbit: mappings started in forcing periods n % 3 == 0, 1, 2.
P3_LABELS = {0: [5, 5, 6], 1: [0, 3], 2: [4]}


def period3_mappings(n_rec=R):
    labels, starts = [], []
    for n in range(n_rec):
        labels += P3_LABELS[n % 3]
        starts += [n] * len(P3_LABELS[n % 3])
    return labels, starts


def test_period3_word_and_statistics_over_30_periods():
    labels, starts = period3_mappings()
    n = np.arange(R)
    # Each accumulator repeats with period 3, but the first two forcing periods (the ones
    # outside the last floor(32 / 3) * 3 = 30) carry very different values.
    impacts = np.array([2.0, 0.0, 1.0])[n % 3]
    stuck = np.array([0.0, 0.3, 0.0])[n % 3] * T
    stick = np.array([0.2, 0.6, 0.0])[n % 3] * T
    w_up = np.array([0.0, -0.5, 0.0])[n % 3]
    w_down = np.array([-0.25, 0.0, 0.0])[n % 3]
    for acc, junk in ((impacts, 100.0), (stuck, 0.9 * T), (stick, T), (w_up, -50.0), (w_down, -70.0)):
        acc[:2] = junk
    out = record(
        periodic_states(3, noise=1e-10),
        labels=labels,
        starts=starts,
        per_period={
            "impacts": impacts,
            "stuck_time": stuck,
            "stick_time": stick,
            "friction_work_up": w_up,
            "friction_work_down": w_down,
        },
    )
    assert out["status"] == "periodic" and out["period"] == 3
    # Periods 29, 30, 31 have residues 2, 0, 1.
    assert out["word"] == (4, 5, 5, 6, 0, 3)
    assert out["structure"] == "P_{65^2 430}"
    assert out["structure_family"] == "P_{65^n 430}"
    assert out["stuck_prone"] is True
    assert out["n_impacts"] == pytest.approx(1.0, abs=1e-15)
    assert out["stuck_fraction"] == pytest.approx(0.1, abs=1e-15)
    assert out["stick_fraction"] == pytest.approx(0.8 / 3, abs=1e-15)
    assert out["friction_work_up"] == pytest.approx(-0.5 / 3, abs=1e-15)
    assert out["friction_work_down"] == pytest.approx(-0.25 / 3, abs=1e-15)


def test_period_one_statistics_over_whole_window():
    impacts = np.ones(R)
    impacts[0] = 33.0  # p = 1 averages over all 32 periods
    out = record(periodic_states(1), per_period={"impacts": impacts})
    assert out["period"] == 1
    assert out["word"] == (5,)
    assert out["structure"] == "P_{5}"
    assert out["n_impacts"] == pytest.approx(2.0)
    assert out["stuck_prone"] is False


def test_word_excludes_starts_at_window_end():
    # A mapping stamped with period R (an event exactly at t_ref + R T) is outside the window.
    out = record(periodic_states(1), labels=[5] * R + [5], starts=list(range(R)) + [R])
    assert out["word"] == (5,)


def test_event_free_periodic_motion_uses_mapping_in_force():
    # FREE motion that never impacts: no mapping starts in the window.
    out = record(periodic_states(1), labels=[], starts=[], label_at_window_start=4)
    assert out["word"] == (4,)
    assert out["structure"] == out["structure_family"] == "P_{4}"
    # A mapping that started earlier in the window is the one in force.
    out = record(periodic_states(2), labels=[4], starts=[0], label_at_window_start=5)
    assert out["word"] == (4,)
    # Unknown label in force: empty word.
    assert record(periodic_states(1), labels=[], starts=[])["structure"] == "P_{}"


def test_stuck_prone_rules():
    assert record(periodic_states(1), labels=[2, 0, 1] * R, starts=np.repeat(np.arange(R), 3))["stuck_prone"]
    assert not record(periodic_states(1), labels=[2, 1] * R, starts=np.repeat(np.arange(R), 2))["stuck_prone"]
    noisy = periodic_states(1, noise=1e-2)
    out = record(noisy, labels=[5] * R + [0], starts=list(range(R)) + [R - 1])
    assert out["status"] == "aperiodic" and out["stuck_prone"] is True
    assert out["structure"] == "{0:1, 5:32}"
    assert record(noisy)["stuck_prone"] is False


def test_output_columns_and_types():
    out = record(periodic_states(2))
    assert tuple(out) == INSTANCE_COLUMNS
    assert type(out["period"]) is int
    assert type(out["stuck_prone"]) is bool
    for key in ("n_impacts", "stuck_fraction", "x1_min", "accel1_max", "friction_work_up"):
        assert type(out[key]) is float
    assert all(type(v) is int for v in out["word"])
    assert (out["accel1_min"], out["accel1_max"]) == (-3.0, 4.0)


def test_record_periods_checked():
    with pytest.raises(ValueError, match="record_periods"):
        record(periodic_states(1), record_periods=R + 1)


@settings(max_examples=60, deadline=None)
@given(
    st.integers(min_value=1, max_value=5),
    st.lists(st.floats(0.0, 1.0), min_size=R, max_size=R),
    st.lists(st.floats(0.0, 1.0), min_size=R, max_size=R),
    st.booleans(),
)
def test_fractions_in_unit_interval(period, a, b, noisy):
    # stick = STICK + STUCK time, stuck <= stick <= T; a rounding excess over T is allowed.
    stick = np.array(a) * T * (1 + 1e-15)
    stuck = stick * np.array(b)
    states = periodic_states(period, noise=1e-2 if noisy else 0.0)
    out = record(states, per_period={"stuck_time": stuck, "stick_time": stick})
    assert 0.0 <= out["stuck_fraction"] <= out["stick_fraction"] <= 1.0
