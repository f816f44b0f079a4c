"""Shared fixtures of the periodic-orbit tests: golden cases simulated once per session."""

from __future__ import annotations

import pytest

from tests.support.golden import load_cases
from wedgemc.simulation.orbit import OrbitResult, classify_run, events_frame, mappings_frame
from wedgemc.reference.integrator import integrate_reference

CASES = {case.case_id: case for case in load_cases()}
PERIODIC = [cid for cid, case in CASES.items() if case.row["status"] == "periodic"]


def _integrate(case_id: str):
    """One reference integration per case, shared by the OrbitResult and the raw run."""
    case = CASES[case_id]
    run = integrate_reference(case.params, case.initial, case.integrate)
    result = OrbitResult(summary=classify_run(run, case.classify), events=events_frame(run),
                         mappings=mappings_frame(run), timeseries=None, params=case.params, initial=case.initial,
                         integrate=case.integrate, classify=case.classify)
    return case, result, run


@pytest.fixture(scope="session")
def _integrated():
    cache = {}

    def get(case_id: str):
        if case_id not in cache:
            cache[case_id] = _integrate(case_id)
        return cache[case_id]

    return get


@pytest.fixture(scope="session")
def simulated(_integrated):
    """``simulated(case_id)`` -> (case, OrbitResult), as :func:`wedgemc.simulate` gives it."""
    return lambda case_id: _integrated(case_id)[:2]


@pytest.fixture(scope="session")
def reference_run(_integrated):
    """``reference_run(case_id)`` -> the ReferenceRun (stroboscopic states)."""
    return lambda case_id: _integrated(case_id)[2]


@pytest.fixture(scope="session")
def refined(simulated):
    """``refined(case_id)`` -> RefinedOrbit (with the finite-difference check), cached."""
    from wedgemc.orbits.periodic import refine_simulated

    cache = {}

    def get(case_id: str):
        if case_id not in cache:
            cache[case_id] = refine_simulated(simulated(case_id)[1], check=True)
        return cache[case_id]

    return get
