"""Acceleration of slow transients: a ``converging`` instance finished by Newton's method.

README, *Settling: the auto transient* (``[classify] accelerate = true``). An ``"auto"``
instance that reached ``max_periods`` while its stroboscopic mismatch still decayed at the
best period ``q`` (``converging``) is close to a stable periodic orbit it has not reached to
``periodicity_tol``. :func:`accelerate_converging` refines it (:func:`~wedgemc.orbits.periodic.refine_at`
on a section away from the switching events, started from the last event of the record
window, as :func:`~wedgemc.orbits.periodic.refine_simulated` does) and accepts the orbit only if

1. Newton converged keeping the word, and that word is (up to rotation) the labels of the
   mappings that start in the last ``q`` periods of the simulated window;
2. every multiplier lies inside the unit circle (the orbit attracts);
3. one attractor period integrated from the refined state closes to ``periodicity_tol``
   with the classifier's scales of the simulated window.

The row's statistics then come from a record window integrated from the refined orbit and
classified by the shared classifier; ``transient_used`` and ``contraction`` stay those of
the simulation, and ``status_reason`` says what was done. A refusal keeps the row
``converging`` and says why in ``status_reason``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from wedgemc.classify.attractors import state_scales
from wedgemc.orbits.flow import FlowIntegrator, FlowState, flow
from wedgemc.orbits.newton import choose_section, cyclic_equal, guess_from_event
from wedgemc.orbits.periodic import RefinedOrbit, refine_at
from wedgemc.reference.integrator import ReferenceIntegrator
from wedgemc.reference.records import ReferenceRun
from wedgemc.contract.settings import ClassifySettings
from wedgemc.contract.status import Status

__all__ = ["accelerate_converging"]


class _WindowFromState(FlowIntegrator):
    """A record window (with its statistics) started from a state given on a section."""

    track_extremes = ReferenceIntegrator.track_extremes
    accumulate_stick = ReferenceIntegrator.accumulate_stick


def _refine(run: ReferenceRun, period: int) -> tuple[RefinedOrbit | None, tuple[int, ...], str]:
    """Refined orbit, the simulated word of the last ``period`` window periods, and why not (or '')."""
    params, settings = run.params, run.settings
    T, R = params.period, settings.record_periods
    t0 = run.t_ref - run.transient_used * T
    starts = run.window_mapping_periods
    word = tuple(int(v) for v in run.window_mapping_labels[starts >= R - period])
    t_end = run.t_ref + R * T
    last = [e for e in run.events if e.t >= t_end - period * T - 1e-12 * abs(t_end)]
    if not last or not word:
        return None, word, "no switching event in the last period to start from"
    offset = choose_section(np.array([e.t for e in last]), t0, T)
    event = last[-1]
    guess, _ = guess_from_event(params, {"t": event.t, "label": run.mappings[event.mapping_index].label,
                                         "x1": event.x1, "y1": event.y1, "x2": event.x2, "y2": event.y2},
                                t0, offset, settings)
    orbit = refine_at(params, guess, period, section_time=t0 + offset, settings=settings)
    return orbit, word, ""


def _closes(orbit: RefinedOrbit, run: ReferenceRun, tol: float) -> bool:
    """One attractor period from the refined state returns to it within ``tol`` (classifier scales)."""
    params = run.params
    x1_range = run.x1_max - run.x1_min
    pos, vel = state_scales(run.strobe_state, pos_range=x1_range if math.isfinite(x1_range) else 0.0,
                            vel_range=params.Omega * x1_range if math.isfinite(x1_range) else 0.0)
    start = orbit.state
    end = flow(params, start, orbit.period, section_time=orbit.section_time, settings=run.settings)
    if not end.ok or not end.strobe_modes_match:
        return False
    diff = np.abs(end.final.full() - start.full()) / np.array([pos, vel, pos, vel])
    return bool(np.all(diff <= tol))


def accelerate_converging(run: ReferenceRun, summary: dict[str, Any], classify: ClassifySettings,
                          classify_run: Callable[[ReferenceRun, ClassifySettings], dict[str, Any]]) -> dict[str, Any]:
    """The row of a ``converging`` run, turned ``periodic`` when its orbit refines (module docstring).

    Parameters
    ----------
    run
        The reference run (``"auto"`` transient, ended at ``max_periods``).
    summary
        Its instance columns (status ``converging``).
    classify
        ``[classify]`` settings (``periodicity_tol``).
    classify_run
        The instance columns of a reference run
        (:func:`wedgemc.simulation.orbit.classify_run`, passed in by the simulation layer).

    Returns
    -------
    dict
        A new summary: ``periodic`` from the refined orbit's window, or ``summary`` with the
        refusal appended to ``status_reason``.
    """

    outcome = run.settling
    period = outcome.best_period if outcome is not None else 0

    def refused(why: str) -> dict[str, Any]:
        return {**summary, "status_reason": f"{summary['status_reason']}; acceleration refused: {why}"}

    if period < 1:
        return refused("no decaying period")
    orbit, word, why = _refine(run, period)
    if orbit is None:
        return refused(why)
    if not orbit.converged:
        return refused(f"Newton did not converge ({orbit.reason})")
    if not cyclic_equal(orbit.word, word):
        return refused(f"the refined orbit has the word {list(orbit.word)}, the simulation {list(word)}")
    if not orbit.stable:
        return refused(f"the refined orbit is not stable (largest multiplier {orbit.eig_abs_max:.4g})")
    if not _closes(orbit, run, classify.periodicity_tol):
        return refused("one period from the refined orbit does not close to the tolerance")
    state: FlowState = orbit.state
    window = _WindowFromState(run.params, state, run.settings.record_periods, run.settings, orbit.section_time, 0.0)
    refined = classify_run(ReferenceIntegrator.integrate(window), classify)
    if refined["status"] != Status.PERIODIC.label:
        return refused(f"the window from the refined orbit is {refined['status']}")
    contraction = summary["contraction"]
    refined.update(
        transient_used=summary["transient_used"], contraction=contraction,
        status_reason=(f"periodic by Newton refinement after {summary['transient_used']} periods "
                       f"(mismatch was decaying x{contraction:.4g}/period; largest multiplier "
                       f"{orbit.eig_abs_max:.3g})"),
    )
    return refined
