"""Newton refinement of periodic orbits (wedgemc.orbits.newton / periodic / commands)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.orbits.conftest import CASES, PERIODIC
from wedgemc.model.params import Parameters
from wedgemc.simulation.api import simulate
from wedgemc.commands.continuation import REFINE_FIELDS, format_refinement, refine_orbit
from wedgemc.orbits.flow import FlowState
from wedgemc.orbits.newton import choose_section, cyclic_equal, newton_fixed_point
from wedgemc.orbits.periodic import refine_at, refine_simulated


def test_newton_converges_quadratically_on_the_validation_orbit(simulated, refined):
    """Validation case G00 (generic set, Omega = 6, P_5) from a point 3 % off the orbit."""
    case, _ = simulated("G00_omega6_P5")
    orbit = refined("G00_omega6_P5")
    scales = np.array([0.25, 1.5, 0.25, 1.5])
    start = orbit.state.reduced() + 0.03 * scales * np.array([1.0, -1.0, 0.5, 1.0])
    result = newton_fixed_point(case.params, FlowState.from_reduced(orbit.state.mode, start), 1,
                                section_time=orbit.section_time, settings=case.integrate)
    assert result.converged and result.residual <= 1e-12 and result.reason == ""
    r = np.array(result.residuals)
    assert r[0] > 1e-2 and result.iterations == len(r) - 1 <= 5
    # Quadratic: r[k+1] <= C r[k]^2 with a moderate C while above the round-off floor, so the
    # ratio r[k+1]/r[k] itself falls by orders of magnitude from step to step.
    above = [k for k in range(len(r) - 1) if r[k + 1] > 1e-13]
    assert len(above) >= 2
    for k in above:
        assert r[k + 1] <= 1.0 * r[k] ** 2
    ratios = r[1:] / r[:-1]
    assert ratios[1] < 1e-2 * ratios[0] or ratios[1] < 1e-4
    np.testing.assert_allclose(result.state.reduced(), orbit.state.reduced(), atol=1e-12)


def test_refined_validation_orbit_reproduces_the_switching_point(refined):
    """The impact of the refined P_5: t mod T, x1 = x2, y1+, y2+ of validation case G00 (tests/data/README.md)."""
    orbit = refined("G00_omega6_P5")
    point = orbit.switching_point()
    assert point["event"] == "impact"
    assert abs(point["t_mod_T"] - 0.5487984658) < 1e-9
    assert abs(point["x1"] - 0.3097066427) < 1e-9 and point["x2"] == point["x1"]
    assert abs(point["y1"] - 0.2690070754) < 1e-9
    assert abs(point["y2"] - (-1.5163608894)) < 1e-9
    assert orbit.newton.residual <= 1e-12
    assert orbit.stable and 0.95 < orbit.eig_abs_max < 0.96  # slowly attracting: |lambda| = 0.956


@pytest.mark.parametrize("case_id", PERIODIC)
def test_every_periodic_validation_orbit_refines(simulated, refined, case_id):
    case, result = simulated(case_id)
    orbit = refined(case_id)
    assert orbit.converged, orbit.reason
    assert orbit.newton.residual <= 1e-11
    assert cyclic_equal(orbit.word, tuple(result.summary["word"]))
    assert orbit.structure == case.row["structure"]
    assert orbit.stable  # they are attractors
    # Refined events agree with the simulated last period (tests/data/README.md: 1e-7 s).
    refined_times = np.sort(orbit.events_frame()["t_mod_T"].to_numpy())
    simulated_times = np.sort(np.mod(result.last_period_events()["t"].to_numpy(), case.params.period))
    distance = np.abs(refined_times[:, None] - simulated_times[None, :]).min(axis=1)
    assert distance.max() < 1e-7


def test_a_word_change_during_newton_is_refused():
    """Generic set: the P_5^3 orbit ends near Omega = 3.495; Newton at 3.499 from the fixed
    point at 3.49375 has the right word at the start but an iterate leaves it."""
    params = Parameters.from_preset("generic", Omega=3.4)
    fixed = {"transient_periods": 200}  # not about settling: the start of the published case
    orbit = refine_simulated(simulate(params, integrate=fixed, engine="reference"), check=False)
    for omega in (3.45, 3.475, 3.4875, 3.49375):
        orbit = refine_at(params.replace(Omega=omega), orbit.state, 1, section_time=orbit.section_time,
                          word=orbit.word)
        assert orbit.converged
    assert orbit.word == (5, 5, 5)
    failed = refine_at(params.replace(Omega=3.499), orbit.state, 1, section_time=orbit.section_time,
                       word=orbit.word)
    assert not failed.converged and failed.stability is None
    assert failed.newton.word_changed and failed.newton.new_word == (5, 5)
    assert failed.reason.startswith("refused at Newton step") and "word changed" in failed.reason


def test_a_guess_with_another_word_is_refused(simulated, refined):
    case, _ = simulated("G02")
    orbit = refined("G02")
    result = newton_fixed_point(case.params, orbit.state, 2, section_time=orbit.section_time,
                                settings=case.integrate, word=(5, 5, 5))
    assert not result.converged and result.word_changed and result.new_word == (5, 5)
    assert "initial guess" in result.reason


def test_a_non_periodic_orbit_is_not_refined(simulated):
    """G06 is aperiodic: refined = False with a reason, and nothing else claimed."""
    _, result = simulated("G06")
    fields = refine_orbit(result)
    assert fields["refined"] is False and fields["stable"] is False
    assert "aperiodic" in fields["refine_reason"]
    assert fields["eigenvalues"] == [] and fields["eig_abs_max"] is None
    assert "not refined" in format_refinement(fields)[0]


def test_refine_orbit_gives_the_interface_fields(simulated):
    _, result = simulated("F09")
    fields = refine_orbit(result)
    assert list(fields)[: len(REFINE_FIELDS)] == list(REFINE_FIELDS)
    assert fields["refined"] is True and isinstance(fields["stable"], bool) and fields["stable"]
    assert isinstance(fields["newton_iterations"], int) and fields["residual"] <= 1e-11
    assert all(len(pair) == 2 and all(isinstance(v, float) for v in pair) for pair in fields["eigenvalues"])
    moduli = [abs(complex(*pair)) for pair in fields["eigenvalues"]]
    assert moduli == sorted(moduli, reverse=True) and fields["eig_abs_max"] == pytest.approx(moduli[0])
    assert fields["eigenvalue_check"] < 1e-6
    result.extra.update(fields)  # how the CLI wires --refine into --json
    payload = result.to_json_dict()
    assert all(key in payload for key in REFINE_FIELDS)
    assert any("multipliers" in line for line in format_refinement(fields))


def test_section_goes_in_the_middle_of_the_largest_gap():
    T = 2.0
    # offsets 0.1, 0.5, 1.9 after t0 = 10: the largest gap is (0.5, 1.9)
    assert choose_section(np.array([10.1, 10.5, 11.9]), 10.0, T) == pytest.approx(1.2)
    # events of several periods fold onto one; the largest gap may wrap around T
    assert choose_section(np.array([10.9, 13.1, 14.9]), 10.0, T) == pytest.approx(0.0, abs=1e-12)
    assert choose_section(np.array([]), 10.0, T) == 0.0


def test_recentering_moves_the_section_away_from_the_events(simulated, refined):
    """A section just after the impact (2 % of T) is moved to the middle of the gap; the
    orbit, its switching point and its multipliers stay the same."""
    from wedgemc.orbits.flow import flow
    from wedgemc.orbits.periodic import recenter

    case, _ = simulated("G00_omega6_P5")
    orbit = refined("G00_omega6_P5")
    T = case.params.period
    event = orbit.flow.switches[0].local_time  # after the section
    shift = event + 0.02 * T
    near = flow(case.params, orbit.state, 1, section_time=orbit.section_time + shift, start_offset=T - shift,
                settings=case.integrate).final
    close = refine_at(case.params, near, 1, section_time=orbit.section_time + shift, settings=case.integrate)
    assert close.converged and close.section_margin() < 0.03
    moved = recenter(close, case.integrate)
    assert moved.converged and moved.section_margin() > 0.49
    assert abs(moved.switching_point()["t_mod_T"] - orbit.switching_point()["t_mod_T"]) < 1e-12
    np.testing.assert_allclose(np.sort_complex(moved.stability.eigenvalues),
                               np.sort_complex(orbit.stability.eigenvalues), atol=1e-9)
    assert recenter(moved, case.integrate) is moved  # already centred


def test_instance_columns_of_a_refined_instance():
    from wedgemc.commands.continuation import instance_columns, refine_instance

    case = CASES["G02"]
    columns = instance_columns(refine_instance(case.params, case.initial, case.integrate, case.classify))
    assert columns["refined"] and columns["stable"] and len(columns["eig_re"]) == len(columns["eig_im"]) == 4
    assert columns["eig_abs_max"] == pytest.approx(max(abs(complex(a, b)) for a, b in
                                                       zip(columns["eig_re"], columns["eig_im"])))
