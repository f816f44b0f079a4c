"""Transition rules of README, *Events and transitions* in the reference integrator, and its robustness."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wedgemc.model.coefficients import Coefficients
from wedgemc.model.initial import InitialState, static_equilibrium
from wedgemc.model.params import Parameters
from wedgemc.simulation.api import simulate
from wedgemc.reference import integrator as integrator_module
from wedgemc.reference.integrator import integrate_reference
from wedgemc.contract.settings import IntegrateSettings

SHORT = IntegrateSettings(transient_periods=30, record_periods=8)


def test_impact_law_conserves_momentum_and_reverses_relative_velocity():
    p = Parameters.from_preset("generic", e=0.37, m1=2.5, m2=0.7)
    co = Coefficients.from_params(p)
    y1, y2 = -0.8, 0.3
    y1p, y2p = co.apply_impact(y1, y2)
    assert p.m1 * y1 + 2 * p.m2 * y2 == pytest.approx(p.m1 * y1p + 2 * p.m2 * y2p, rel=1e-14)
    assert y1p - y2p == pytest.approx(-p.e * (y1 - y2), rel=1e-14)


def test_recorded_impacts_obey_the_impact_law():
    p = Parameters.from_preset("generic", Omega=1.35)
    result = simulate(p, engine="reference", integrate=SHORT)
    impacts = result.events[result.events["event"] == "impact"]
    assert len(impacts) > 20
    momentum_pre = p.m1 * impacts["y1_pre"] + 2 * p.m2 * impacts["y2_pre"]
    momentum_post = p.m1 * impacts["y1"] + 2 * p.m2 * impacts["y2"]
    assert np.allclose(momentum_pre, momentum_post, rtol=1e-12, atol=1e-15)
    assert np.allclose(impacts["y1"] - impacts["y2"], -p.e * (impacts["y1_pre"] - impacts["y2_pre"]),
                       rtol=1e-12, atol=1e-15)
    assert (impacts["y1_pre"] < impacts["y2_pre"]).all()  # bodies approach before an impact
    assert np.allclose(impacts["x1"], impacts["x2"], atol=0)


def test_capture_carries_the_common_velocity_and_stuck_events_have_zero_velocity():
    p = Parameters.from_preset("generic", Omega=1.35)
    events = simulate(p, engine="reference", integrate=SHORT).events
    captures = events[events["event"] == "capture"]
    assert len(captures) >= 8 and (captures["y1"] == captures["y2"]).all()
    stuck_onsets = events[(events["event"] == "zero_velocity") & (events["label"] == 0)]
    assert len(stuck_onsets) >= 8
    assert (stuck_onsets["y1"] == 0).all() and (stuck_onsets["N"] > 0).all()
    releases = events[events["event"] == "release"]
    assert (releases["y1"] == 0).all() and set(releases["label"]) <= {1, 2, 3, 7}


def test_self_locking_wedges_never_slide_down():
    """tan(theta) <= mu: any downward stick becomes STUCK at once (README, *Events and transitions*)."""
    p = Parameters.from_preset("generic", Omega=1.35, theta=0.3, mu=0.5)
    assert p.self_locking and math.tan(p.theta) <= p.mu
    result = simulate(p, engine="reference", integrate=SHORT)
    assert result.summary["self_locking"] is True
    assert not set(result.mappings["label"]) & {2, 6, 7}
    assert (result.mappings[result.mappings["mode"] == "stick"]["direction"] > 0).all()


def test_a_state_held_by_friction_for_the_whole_window_is_no_motion():
    """Field set, tiny excitation: the static contact state never moves (the dissertation's NM)."""
    p = Parameters.from_preset("field", A0=1.0)
    result = simulate(p, engine="reference", integrate=SHORT)
    assert result.summary["status"] == "no_motion"
    assert result.summary["structure"] == "NM" and result.summary["stuck_prone"]
    assert result.summary["stuck_fraction"] == 1.0


def test_event_budget_overflow_is_a_status_not_a_hang():
    p = Parameters.from_preset("generic", Omega=1.35)
    result = simulate(p, engine="reference", integrate=IntegrateSettings(transient_periods=5, record_periods=4,
                                                                         max_events_per_period=5))
    assert result.summary["status"] == "unconverged"


def test_divergence_is_a_status(monkeypatch):
    monkeypatch.setattr(integrator_module, "DIVERGENCE_BOUND", 0.5)  # |x| > 0.5 length scales
    p = Parameters.from_preset("generic", Omega=6.0)
    result = simulate(p, engine="reference", integrate=SHORT)
    assert result.summary["status"] == "diverged"


def test_initial_impact_state_is_resolved_first():
    """z = 0 with v < 0 at t0: the impact law acts before anything else (README, *Initial states*)."""
    p = Parameters.from_preset("generic")
    state = InitialState(t0=0.0, x1=0.1, y1=-1.0, x2=0.1, y2=0.5)
    run = integrate_reference(p, state, IntegrateSettings(transient_periods=0, record_periods=2))
    first = run.events[0]
    assert first.kind.label == "impact" and first.t == 0.0
    assert first.y1 - first.y2 == pytest.approx(-p.e * (-1.5))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(theta=st.floats(0.1, 1.5), mu=st.floats(0.0, 0.7), e=st.floats(0.0, 1.0), omega=st.floats(0.3, 25.0),
       field=st.booleans())
def test_random_instances_finish_with_consistent_statistics(theta, mu, e, omega, field):
    p = Parameters.from_preset("field" if field else "generic", theta=theta, mu=mu, e=e, Omega=omega)
    summary = simulate(p, static_equilibrium(p), engine="reference",
                       integrate=IntegrateSettings(transient_periods=10, record_periods=4)).summary
    assert summary["status"] in {"periodic", "aperiodic", "no_motion", "diverged", "unconverged"}
    assert 0.0 <= summary["stuck_fraction"] <= summary["stick_fraction"] <= 1.0
    assert summary["friction_work_up"] <= 0.0 and summary["friction_work_down"] <= 0.0
    assert summary["n_impacts"] >= 0.0
    assert summary["x1_min"] <= summary["x1_max"]
    if summary["status"] == "periodic":
        has_stuck = 0 in summary["word"]
    else:
        has_stuck = summary["structure"].startswith("{0:") or summary["status"] == "no_motion"
    assert summary["stuck_prone"] == has_stuck


@pytest.mark.parametrize("engine", ["reference", "taichi"])
def test_zero_rebound_impact_with_tensile_contact_does_not_repeat_forever(engine):
    """e = 0 leaves z = 0 and z' = 0 at an impact; with a tensile contact force the bodies
    part briefly and meet again. The anchor slope takes the curvature's sign
    (roots.anchor_slope), so the re-contact is found instead of the same impact repeating
    until the event budget runs out (found by hypothesis)."""
    p = Parameters.from_preset("generic", theta=1.484375, mu=0.25, e=0.0, Omega=0.3)
    summary = simulate(p, engine=engine, integrate=IntegrateSettings(transient_periods=10, record_periods=4)).summary
    assert summary["status"] != "unconverged"
    assert summary["n_impacts"] == 2.0
