"""The auto transient end to end on the reference engine: settling, converging, acceleration."""

import math

import numpy as np
import pandas as pd
import pytest

from tests.support.golden import assert_matches_golden, load_cases
from wedgemc.simulation.ensemble import RESULT_COLUMNS, integrate_ensemble
from wedgemc.errors import ConfigError
from wedgemc.model.initial import InitialState
from wedgemc.model.params import PRESETS, Parameters
from wedgemc.simulation.api import simulate
from wedgemc.contract.settings import ClassifySettings, IntegrateSettings
from wedgemc.reference.settling import NO_DECAY_BLOCKS, SettlingRule

AUTO = {"transient_periods": "auto"}
OMEGA6 = Parameters(**{**PRESETS["generic"], "Omega": 6.0})


def random_free_states(n: int, seed: int) -> list[InitialState]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        x1 = rng.uniform(-0.5, 0.5)
        out.append(InitialState(t0=rng.uniform(0, OMEGA6.period), x1=x1, y1=rng.uniform(-2, 2),
                                x2=x1 - rng.uniform(0, 0.5), y2=rng.uniform(-2, 2), mode="free"))
    return out


def test_settings_accept_auto_and_validate_max_periods():
    assert IntegrateSettings(transient_periods="auto").auto_transient
    assert IntegrateSettings().auto_transient  # the default
    assert not IntegrateSettings(transient_periods=200).auto_transient
    assert IntegrateSettings().max_periods == 5000
    for bad in ("Auto", -1, 2.5, True):
        with pytest.raises(ConfigError, match="integrate.transient_periods"):
            IntegrateSettings(transient_periods=bad)
    with pytest.raises(ConfigError, match="integrate.max_periods"):
        IntegrateSettings(max_periods=0)
    with pytest.raises(ConfigError, match="classify.accelerate"):
        ClassifySettings(accelerate="yes")


def test_p5_orbit_at_omega6_from_random_states_settles_on_p5():
    """The lightly damped P5 orbit (multiplier 0.956) needs ~300 periods: auto finds them."""
    for initial in random_free_states(4, seed=11):
        summary = simulate(OMEGA6, initial, integrate=AUTO, engine="reference").summary
        fixed = simulate(OMEGA6, initial, integrate={"transient_periods": 2000}, engine="reference").summary
        assert (summary["status"], summary["period"], summary["structure_family"]) == (
            fixed["status"], fixed["period"], fixed["structure_family"])
        assert summary["status"] == "periodic"
        assert 150 < summary["transient_used"] < 600
        assert summary["status_reason"] == (f"settled on period {summary['period']} after "
                                            f"{summary['transient_used']} periods")
    p5 = simulate(OMEGA6, random_free_states(1, seed=11)[0], integrate=AUTO, engine="reference").summary
    assert (p5["period"], p5["structure_family"]) == (1, "P_{5}")


def test_window_starts_where_the_rule_settled():
    result = simulate(OMEGA6, random_free_states(1, seed=11)[0], integrate=AUTO, periods=2, engine="reference")
    used = result.summary["transient_used"]
    t_ref = result.initial.t0 + used * OMEGA6.period
    assert result.t_ref == pytest.approx(t_ref)
    assert result.events["t"].min() >= t_ref
    assert result.timeseries["t"].min() == pytest.approx(t_ref + 30 * OMEGA6.period)


def test_stuck_prone_instance_settles_within_a_few_tens_of_periods():
    params = Parameters(**{**PRESETS["generic"], "Omega": 1.0, "mu": 0.6})
    summary = simulate(params, None, integrate=AUTO, engine="reference").summary
    fixed = simulate(params, None, engine="reference").summary
    assert summary["status"] == fixed["status"] == "periodic"
    assert summary["structure"] == fixed["structure"]
    assert summary["stuck_prone"]
    assert summary["transient_used"] < 40


def test_too_small_cap_gives_converging_and_acceleration_makes_it_periodic():
    initial = random_free_states(1, seed=11)[0]
    integrate = {**AUTO, "max_periods": 150}
    slow = simulate(OMEGA6, initial, integrate=integrate, engine="reference").summary
    assert slow["status"] == slow["structure_family"] == "converging"
    assert slow["transient_used"] == 150
    assert slow["contraction"] == pytest.approx(0.956, abs=0.01)
    assert slow["status_reason"].startswith("mismatch decaying x0.95")
    assert "more periods needed" in slow["status_reason"]
    fast = simulate(OMEGA6, initial, integrate=integrate, classify={"accelerate": True}, engine="reference").summary
    settled = simulate(OMEGA6, initial, integrate=AUTO, engine="reference").summary
    assert fast["status"] == "periodic"
    assert (fast["period"], fast["structure"]) == (settled["period"], settled["structure"])
    assert fast["transient_used"] == 150
    assert fast["status_reason"].startswith("periodic by Newton refinement after 150 periods")
    for key in ("n_impacts", "stick_fraction"):
        assert fast[key] == pytest.approx(settled[key], abs=1e-9)
    for key in ("x1_min", "x1_max"):
        assert fast[key] == pytest.approx(settled[key], abs=1e-5)


def test_chaos_like_instance_is_aperiodic_with_no_decay():
    """A golden aperiodic case stays aperiodic: its mismatch never decays, so the transient
    ends at the first block end the no-decay rule allows, long before the cap."""
    cases = [c for c in load_cases() if c.row["status"] == "aperiodic"]
    if not cases:
        pytest.skip("no aperiodic validation case")
    case = cases[0]
    integrate = IntegrateSettings(transient_periods="auto", max_periods=600,
                                  record_periods=case.integrate.record_periods)
    summary = simulate(case.params, case.initial, integrate=integrate, classify=case.classify, engine="reference").summary
    assert summary["status"] == "aperiodic"
    assert math.isnan(summary["contraction"])
    rule = SettlingRule.for_instance(case.classify.max_period, integrate.record_periods,
                                     case.classify.periodicity_tol, integrate.max_periods, case.params.Omega)
    stop = NO_DECAY_BLOCKS * rule.block_length
    assert stop < integrate.max_periods
    assert summary["status_reason"] == f"no decay within {stop} periods"


@pytest.mark.parametrize("case", [c for c in load_cases() if c.row["status"] == "periodic"],
                         ids=lambda c: c.case_id)
def test_golden_periodic_cases_with_auto(case):
    integrate = IntegrateSettings(transient_periods="auto", record_periods=case.integrate.record_periods,
                                  v_stick_tol=case.integrate.v_stick_tol)
    result = simulate(case.params, case.initial, integrate=integrate, classify=case.classify, engine="reference")
    # The window starts as soon as the states repeat to periodicity_tol (1e-6), so the window
    # extremes are those of the attractor to ~1e-6 of its range (the golden values, from a
    # transient converged to round-off, are compared at 1e-7): checked here at 1e-5.
    summary = dict(result.summary)
    for pair in (("x1_min", "x1_max"), ("accel1_min", "accel1_max")):
        scale = float(case.row[pair[1]]) - float(case.row[pair[0]])
        for key in pair:
            assert abs(summary[key] - float(case.row[key])) <= 1e-5 * scale, key
            summary[key] = float(case.row[key])
    assert_matches_golden(case, summary, None)
    # The same switching points, shifted by the whole periods the window moved (cyclically:
    # the last attractor period may start at another of its events).
    got, expected = result.last_period_events(), case.events
    span = int(result.summary["period"]) * case.params.period
    assert len(got) == len(expected)
    got_phase = np.sort(np.mod(got["t"].to_numpy() - case.initial.t0, span))
    expected_phase = np.sort(np.mod(expected["t"].to_numpy() - case.initial.t0, span))
    assert np.abs(got_phase - expected_phase).max() <= 1e-6
    assert result.summary["transient_used"] <= case.integrate.transient_periods + 300


def test_fixed_transient_columns():
    summary = simulate(OMEGA6, random_free_states(1, seed=11)[0], integrate={"transient_periods": 400}, engine="reference").summary
    assert summary["status"] == "periodic"
    assert summary["transient_used"] == 400
    assert math.isnan(summary["contraction"])
    assert summary["status_reason"] == f"period {summary['period']} after a fixed transient of 400 periods"


def test_ensemble_reference_has_the_new_columns_and_taichi_agrees():
    table = pd.DataFrame({"Omega": [1.0, 6.0]})
    out = integrate_ensemble(table, integrate=AUTO, engine="reference")
    assert {"transient_used", "contraction", "status_reason"} <= set(RESULT_COLUMNS) <= set(out.columns)
    assert out["transient_used"].dtype == np.int32
    assert (out["status"] == "periodic").all()
    kernel = integrate_ensemble(table, integrate=AUTO, engine="taichi")
    for column in ("status", "period", "structure", "transient_used", "status_reason"):
        assert kernel[column].tolist() == out[column].tolist(), column
