"""Certified detection in the kernel end to end: golden cases, and the grazing dip the grid misses.

The kernel's certified detection (README, *Certified event detection*) jumps proven stretches
of the detection grid and walks the steps the bound cannot prove; the reference integrator's
certified walk is an independent rendering of the same proof. Both must reproduce the golden
events of the grid, and both must find a grazing double crossing inside one detection step
that the grid rule steps over: of the gap (FREE) and of the speed or hold (STICK).
"""

import dataclasses

import pytest

from tests.reference.test_certify import grazing_start
from tests.reference.test_certify_stick import GRAZING_CASES, grazing_setup
from tests.support.golden import assert_matches_golden, load_cases
from wedgemc.contract.settings import IntegrateSettings
from wedgemc.model.initial import InitialState
from wedgemc.model.params import Parameters
from wedgemc.reference.integrator import integrate_reference
from wedgemc.simulation.api import simulate

OMEGA = 6.0
CASES = load_cases()


@pytest.mark.parametrize("detection", ["grid", "certified"])
@pytest.mark.parametrize("case", CASES, ids=[c.case_id for c in CASES])
def test_both_detections_reproduce_golden_events(case, detection):
    """Both detections give the golden summaries and events (certified jumps land on grid
    points only; the default is certified, so this keeps the grid covered too)."""
    integrate = dataclasses.replace(case.integrate, detection=detection)
    result = simulate(case.params, case.initial, engine="taichi", integrate=integrate, classify=case.classify)
    assert_matches_golden(case, result.summary, result.last_period_events())


@pytest.mark.parametrize("rise", [0.07, 0.11])
def test_kernel_grazing_double_crossing_is_found_by_certified_only(rise):
    """A dip of the gap inside one detection step: the grid kernel steps over it, the certified
    kernel stops at its first crossing, where the certified reference does."""
    params = Parameters.from_preset("generic", Omega=OMEGA)
    integrate = IntegrateSettings(transient_periods=0, record_periods=2, steps_per_period=8, detection="grid")
    step = integrate_reference(params, InitialState(), integrate).detection_step
    initial = grazing_start(params, step, depth=1e-6, rise=rise)
    grid = simulate(params, initial, engine="taichi", integrate=integrate).events
    certified_settings = dataclasses.replace(integrate, detection="certified")
    certified = simulate(params, initial, engine="taichi", integrate=certified_settings).events
    reference = integrate_reference(params, initial, certified_settings)
    assert len(grid) == 0 or grid["t"].iloc[0] > step
    assert certified["t"].iloc[0] < step
    assert certified["t"].iloc[0] == pytest.approx(reference.events[0].t, rel=1e-10)


@pytest.mark.parametrize("rise", [0.07, 0.1])
@pytest.mark.parametrize("function,direction,phase_guess", GRAZING_CASES)
def test_kernel_stick_grazing_dip_is_found_by_certified_only(function, direction, phase_guess, rise):
    """A dip of the STICK speed or hold inside one detection step: the grid kernel steps over
    it, the certified kernel stops at its first crossing, where the certified reference does."""
    params, integrate, step, initial = grazing_setup(function, direction, phase_guess, rise)
    grid = simulate(params, initial, engine="taichi", integrate=integrate).events
    certified_settings = dataclasses.replace(integrate, detection="certified")
    certified = simulate(params, initial, engine="taichi", integrate=certified_settings).events
    reference = integrate_reference(params, initial, certified_settings)
    assert len(grid) == 0 or grid["t"].iloc[0] - initial.t0 > step
    assert certified["t"].iloc[0] - initial.t0 < step
    assert certified["event"].iloc[0] == reference.events[0].kind.name.lower()
    assert certified["t"].iloc[0] == pytest.approx(reference.events[0].t, rel=1e-8)
