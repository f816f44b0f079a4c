"""The reference integrator against the validation cases of tests/data (tests/data/README.md)."""

import pytest

from tests.support.golden import assert_matches_golden, load_cases
from wedgemc.simulation.api import simulate

CASES = load_cases()


@pytest.mark.parametrize("case", CASES, ids=[c.case_id for c in CASES])
def test_reference_reproduces_golden_case(case):
    result = simulate(case.params, case.initial, engine="reference", integrate=case.integrate,
                      classify=case.classify)
    assert_matches_golden(case, result.summary, result.last_period_events())


def test_dissertation_switching_point_lies_on_the_attractor():
    """Case G00 (the dissertation's Sec. 5.5 orbit): the converged impact repeats the published point to ~1e-8."""
    case = next(c for c in CASES if c.case_id == "G00_omega6_P5")
    result = simulate(case.params, case.initial, engine="reference", integrate=case.integrate)
    impact = result.last_period_events().iloc[0]
    period = case.params.period
    assert abs((impact["t"] % period) - 0.5487984658) < 1e-9
    assert abs(impact["x1"] - 0.3097066427) < 1e-9
    assert abs(impact["y1"] - 0.2690070754) < 1e-9
    assert abs(impact["y2"] - (-1.5163608894)) < 1e-9
