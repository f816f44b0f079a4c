"""A refined periodic orbit: Newton fixed point + multipliers, from a simulation or a guess.

:func:`refine_at` refines a guess on a given section (Newton, :mod:`wedgemc.orbits.newton`)
and computes its multipliers from the saltation products (and, with ``check=True``,
from finite differences as the independent check, :mod:`wedgemc.orbits.stability`).
:func:`refine_simulated` starts from a simulated attractor (an
:class:`~wedgemc.simulation.orbit.OrbitResult`): it picks a section away from the switching events,
brings the last simulated event onto it and refines there, requiring the word of the
simulation (cyclically: the section only rotates it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from wedgemc.classify.words import canonical_structure, structure_family
from wedgemc.model.params import Parameters
from wedgemc.orbits.flow import FlowResult, FlowState, flow
from wedgemc.orbits.newton import NewtonResult, choose_section, cyclic_equal, guess_from_event, newton_fixed_point
from wedgemc.orbits.stability import (
    NonSmoothError, StabilityResult, eigenvalues, finite_difference_jacobian, match_eigenvalues,
)
from wedgemc.contract.settings import IntegrateSettings
from wedgemc.contract.status import EventKind, Mode

__all__ = ["RefinedOrbit", "refine_at", "refine_simulated", "recenter"]

#: Sections closer than this fraction of T to an event are moved (continuation).
SECTION_MARGIN = 0.1


@dataclass
class RefinedOrbit:
    """A periodic orbit refined by Newton's method, with its multipliers.

    Attributes
    ----------
    params
        Parameters of the orbit.
    period
        ``p`` (forcing periods).
    converged
        Newton converged with the word kept (the ``refined`` field of ``wedgemc orbit --refine``).
    reason
        Why not, when not converged (empty otherwise).
    newton
        The Newton run (residual history, fixed point, flow at it); ``None`` if not run.
    stability
        Multipliers from the saltation products (finite differences when the saltation
        matrices are not defined, see ``jacobian_method``); ``None`` unless converged.
    check
        Multipliers from finite differences (``check=True``), else ``None``.
    eigenvalue_check
        Largest distance between the two eigenvalue lists (``nan`` without a check).
    section_time
        Time of the section (its phase matters).
    jacobian_method
        ``"saltation"`` or ``"finite_difference"``.
    """

    params: Parameters
    period: int
    converged: bool
    reason: str
    newton: NewtonResult | None = None
    stability: StabilityResult | None = None
    check: StabilityResult | None = None
    eigenvalue_check: float = math.nan
    section_time: float = 0.0
    jacobian_method: str = "saltation"
    extra: dict[str, Any] = field(default_factory=dict)

    # ------------------------------------------------------------- views
    @property
    def state(self) -> FlowState | None:
        """The fixed point on the section (last iterate when not converged)."""
        return None if self.newton is None else self.newton.state

    @property
    def word(self) -> tuple[int, ...]:
        """The word from the section, in application order."""
        return () if self.newton is None else tuple(self.newton.word)

    @property
    def structure(self) -> str:
        """Canonical structure string of the word (README, *Statuses and structures*)."""
        return canonical_structure(self.word) if self.word else ""

    @property
    def family(self) -> str:
        return structure_family(self.word) if self.word else ""

    @property
    def flow(self) -> FlowResult | None:
        return None if self.newton is None else self.newton.flow

    @property
    def eig_abs_max(self) -> float:
        return self.stability.eig_abs_max if self.stability is not None else math.nan

    @property
    def stable(self) -> bool:
        return bool(self.converged and self.stability is not None and self.stability.stable)

    def events_frame(self) -> pd.DataFrame:
        """Switching events of one period of the refined orbit (``t mod T`` in ``t_mod_T``)."""
        fr = self.flow
        rows = []
        for event in (fr.events if fr is not None else []):
            rows.append({
                "t_mod_T": float(np.mod(event.t, self.params.period)),
                "phase": event.phase, "event": EventKind(event.kind).label,
                "x1": event.x1, "y1": event.y1, "x2": event.x2, "y2": event.y2,
                "y1_pre": event.y1_pre, "y2_pre": event.y2_pre,
            })
        return pd.DataFrame(rows, columns=["t_mod_T", "phase", "event", "x1", "y1", "x2", "y2", "y1_pre", "y2_pre"])

    def switching_point(self) -> dict[str, Any]:
        """The first switching event after the section: ``t_mod_T``, ``phase``, ``event``, state.

        ``phase`` is ``mod(Omega t, 2 pi)`` as in the event tables (README, *Commands*). All
        values are NaN (event ``""``) when the orbit has no event.
        """
        frame = self.events_frame()
        if frame.empty:
            return {"t_mod_T": math.nan, "phase": math.nan, "event": "", "x1": math.nan, "y1": math.nan,
                    "x2": math.nan, "y2": math.nan}
        row = frame.iloc[0]
        return {key: (str(row[key]) if key == "event" else float(row[key]))
                for key in ("t_mod_T", "phase", "event", "x1", "y1", "x2", "y2")}

    def section_margin(self) -> float:
        """Smallest distance, as a fraction of T, between the section and a folded event time."""
        fr = self.flow
        if fr is None or not fr.switches:
            return 0.5
        T = self.params.period
        local = np.array([s.local_time for s in fr.switches])
        distance = np.minimum(np.mod(local, T), T - np.mod(local, T))
        return float(distance.min() / T)


def refine_at(params: Parameters, guess: FlowState, period: int, *, section_time: float,
              settings: IntegrateSettings | None = None, word: tuple[int, ...] | None = None,
              check: bool = False, tol: float | None = None) -> RefinedOrbit:
    """Newton refinement on the section ``section_time`` and the multipliers of the result.

    Parameters
    ----------
    params, guess, period, section_time, settings, word
        As for :func:`~wedgemc.orbits.newton.newton_fixed_point`.
    check
        Also compute the Jacobian by finite differences and compare the eigenvalues.
    tol
        Newton tolerance (default :data:`~wedgemc.orbits.newton.NEWTON_TOL`).

    Returns
    -------
    RefinedOrbit
    """
    options = {} if tol is None else {"tol": tol}
    method = "saltation"
    try:
        newton = newton_fixed_point(params, guess, period, section_time=section_time, settings=settings,
                                    word=word, **options)
    except NonSmoothError:
        # A grazing event on the way: the saltation matrix is undefined there, the finite
        # differences of the flow are not (they are just less accurate).
        method = "finite_difference"
        newton = newton_fixed_point(params, guess, period, section_time=section_time, settings=settings,
                                    word=word, jacobian=method, **options)
    orbit = RefinedOrbit(params, period, newton.converged, newton.reason, newton, section_time=section_time,
                         jacobian_method=method)
    if not newton.converged or newton.jacobian is None:
        return orbit
    orbit.stability = eigenvalues(newton.jacobian, method)
    if check:
        jac, consistent = finite_difference_jacobian(params, newton.state, period, section_time=section_time,
                                                     settings=settings)
        orbit.check = eigenvalues(jac, "finite_difference")
        orbit.eigenvalue_check = match_eigenvalues(orbit.stability.eigenvalues, orbit.check.eigenvalues)
        orbit.extra["check_consistent"] = consistent
    return orbit


def recenter(orbit: RefinedOrbit, settings: IntegrateSettings | None = None, check: bool = False) -> RefinedOrbit:
    """The same orbit on a section in the middle of its longest event-free stretch.

    Used by continuation when events drift towards the section. The fixed point is carried
    along the (exact) orbit to the new section and refined there again (0-1 Newton steps).
    """
    fr = orbit.flow
    if not orbit.converged or fr is None or not fr.switches:
        return orbit
    T = orbit.params.period
    local = np.array([s.period_index * T + s.local_time for s in fr.switches])
    offset = choose_section(local, 0.0, T)  # after the old section
    if min(offset, T - offset) <= 1e-9 * T:  # already in the middle of the largest gap
        return orbit
    moved = flow(orbit.params, orbit.state, 1, section_time=orbit.section_time + offset,
                 start_offset=T - offset, settings=settings)
    new_section = math.fmod(orbit.section_time + offset, T)
    return refine_at(orbit.params, moved.final, orbit.period, section_time=new_section, settings=settings,
                     check=check)


def refine_simulated(result: Any, *, check: bool = True, tol: float | None = None) -> RefinedOrbit:
    """Refine the periodic attractor of a simulated instance (:class:`~wedgemc.simulation.orbit.OrbitResult`).

    The section is put in the middle of the longest event-free stretch of the last
    attractor period (:func:`~wedgemc.orbits.newton.choose_section`); the starting point is
    the state after the last event of the record window, carried to the section by the
    exact flow. The flow from it must have the simulated word (up to rotation), otherwise
    nothing is claimed.

    Parameters
    ----------
    result
        What :func:`wedgemc.simulate` returns (any engine: only the summary and the events
        are used; without events the reference integrator is run again).
    check
        Finite-difference check of the multipliers.
    tol
        Newton tolerance.

    Returns
    -------
    RefinedOrbit
        ``converged`` False with a ``reason`` for a non-periodic attractor, a word mismatch
        or a Newton failure.
    """
    params, summary = result.params, result.summary
    status, period = summary["status"], int(summary["period"])
    if status != "periodic" or period < 1:
        return RefinedOrbit(params, period, False, f"status is {status!r}: only periodic attractors are refined")
    settings = result.integrate
    t0, T = result.initial.t0, params.period
    events = result.events
    if len(events):
        offset = choose_section(result.last_period_events()["t"].to_numpy(), t0, T)
        guess, _ = guess_from_event(params, events.iloc[-1].to_dict(), t0, offset, settings)
    else:  # no event in the window: take the simulated stroboscopic state itself
        from wedgemc.reference.integrator import integrate_reference

        run = integrate_reference(params, result.initial, settings)
        mode, state = Mode(int(run.strobe_mode[-1])), run.strobe_state[-1]
        direction = (1 if state[1] >= 0 else -1) if mode == Mode.STICK else 0
        guess, offset = FlowState(mode, direction, *map(float, state)), 0.0
    section_time = t0 + offset
    orbit = refine_at(params, guess, period, section_time=section_time, settings=settings, check=check, tol=tol)
    simulated = tuple(int(v) for v in summary.get("word", ()))
    if simulated and orbit.word and not cyclic_equal(orbit.word, simulated):
        orbit.converged = False
        orbit.reason = (f"the flow from the simulated state has the word {list(orbit.word)}, not the simulated "
                        f"{list(simulated)}")
        orbit.stability = orbit.check = None
    return orbit
