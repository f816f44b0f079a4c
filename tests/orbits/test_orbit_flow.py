"""The flow map from an arbitrary state (wedgemc.orbits.flow) against the reference integrator."""

from __future__ import annotations

import numpy as np
import pytest

from wedgemc.orbits.flow import FlowState, flow, label_mode, reduced_dimension
from wedgemc.contract.status import Mode


@pytest.mark.parametrize("case_id", ["G01", "G05", "F07", "F10"])
def test_flow_reproduces_the_stroboscopic_states_of_the_integrator(simulated, reference_run, case_id):
    """From the integrator's state at t_ref + n T, one period of flow gives its state at n + 1."""
    case, _ = simulated(case_id)
    run = reference_run(case_id)
    section = case.initial.t0  # every strobe instant has the phase of t0
    scale = np.abs(run.strobe_state).max(axis=0)
    for n in (0, 5, 17):
        mode, state = Mode(int(run.strobe_mode[n])), run.strobe_state[n]
        direction = (1 if state[1] > 0 else -1) if mode == Mode.STICK else 0
        result = flow(case.params, FlowState(mode, direction, *state), 1, section_time=section,
                      settings=case.integrate)
        assert result.ok
        assert result.final.mode == Mode(int(run.strobe_mode[n + 1]))
        np.testing.assert_allclose(result.final.full(), run.strobe_state[n + 1], rtol=0, atol=1e-9 * scale.max())


@pytest.mark.parametrize("case_id", ["G03", "G05", "F08", "F09"])
def test_flow_word_over_the_last_period_is_the_simulated_word(simulated, reference_run, case_id):
    case, result = simulated(case_id)
    run = reference_run(case_id)
    p = int(result.summary["period"])
    R = case.integrate.record_periods
    mode, state = Mode(int(run.strobe_mode[R - p])), run.strobe_state[R - p]
    direction = (1 if state[1] > 0 else -1) if mode == Mode.STICK else 0
    out = flow(case.params, FlowState(mode, direction, *state), p, section_time=case.initial.t0,
               settings=case.integrate)
    assert list(out.word) == list(result.summary["word"])
    # one switch per event record, except that an impact with capture is one switch for two records
    captures = sum(1 for e in out.events if e.kind.name == "CAPTURE")
    assert len(out.switches) == len(out.events) - captures


def test_reduced_coordinates_round_trip():
    free = FlowState(Mode.FREE, 0, 0.1, -0.2, 0.05, 0.3)
    assert np.array_equal(FlowState.from_reduced(Mode.FREE, free.reduced()).full(), free.full())
    stick = FlowState.from_reduced(Mode.STICK, np.array([0.1, -0.4]))
    assert stick.direction == -1 and stick.x2 == stick.x1 and stick.y2 == stick.y1
    assert FlowState.from_reduced(Mode.STICK, np.array([0.1, 0.0]), direction=-1).direction == -1
    stuck = FlowState.from_reduced(Mode.STUCK, np.array([0.3]))
    assert (stuck.y1, stuck.y2, stuck.x2) == (0.0, 0.0, 0.3)
    assert [reduced_dimension(m) for m in Mode] == [4, 2, 1]
    with pytest.raises(ValueError):
        FlowState.from_reduced(Mode.STICK, np.zeros(4))


def test_label_modes_follow_the_mapping_table():
    """README, *Mapping labels*: 0 stuck; 1, 3 up; 2, 6, 7 down; 4, 5 free."""
    assert label_mode(0) == (Mode.STUCK, 0)
    assert {label_mode(k) for k in (1, 3)} == {(Mode.STICK, 1)}
    assert {label_mode(k) for k in (2, 6, 7)} == {(Mode.STICK, -1)}
    assert {label_mode(k) for k in (4, 5)} == {(Mode.FREE, 0)}
    with pytest.raises(ValueError):
        label_mode(8)


def test_flow_rejects_bad_arguments(simulated):
    case, _ = simulated("G00_omega6_P5")
    state = FlowState(Mode.FREE, 0, 0.1, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="periods"):
        flow(case.params, state, 0)
    with pytest.raises(ValueError, match="start_offset"):
        flow(case.params, state, 1, start_offset=case.params.period)
    with pytest.raises(ValueError, match="direction"):
        flow(case.params, FlowState(Mode.STICK, 0, 0.0, 0.0, 0.0, 0.0), 1)
