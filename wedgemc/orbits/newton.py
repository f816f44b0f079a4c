"""Newton refinement of a periodic orbit: fixed point of the p-fold stroboscopic map.

A periodic attractor of period ``p`` with word ``W`` (README, *Statuses and structures*) is a fixed point of
``P^p``, the map that takes a state on the section ``t_s + n T`` to the state ``p`` forcing
periods later (:func:`~wedgemc.orbits.flow.flow`). :func:`newton_fixed_point` solves

    G(s) = P^p(s) - s = 0

in the reduced coordinates of the section's mode (FREE 4, STICK 2, STUCK 1: contact
collapses dimensions), with the exact Jacobian ``D P^p`` from the saltation products
(:func:`~wedgemc.orbits.stability.saltation_monodromy`; one flow evaluation per iteration
gives both ``G`` and its Jacobian) or, on request, from finite differences. The map is
smooth only while the sequence of events stays the same, so every iterate must reproduce
the word (and the section mode) of the starting point exactly: an iterate that changes it
stops the iteration, and convergence is refused with the old and new words reported.

Residual. ``max_i |G_i| / scale_i`` with the problem scales of
:func:`~wedgemc.orbits.stability.state_scales` (length and velocity scales of README, *State and parameters*
sets): a dimensionless relative residual. Converged when it is <= ``tol`` (default
``1e-12``); the event times are located to ~1e-15 s, so long chatter sequences can leave a
noise floor a little above that, which is accepted (``converged``, with the residual
reported) once Newton stops making progress below ``floor_tol``.

Section. Where the section lies is free; a section through an event would make ``P^p``
non-smooth (an event time near ``t_s`` moves across it), so :func:`choose_section` puts it
in the middle of the longest event-free stretch of the orbit (folded mod T).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from wedgemc.model.coefficients import Coefficients
from wedgemc.model.params import Parameters
from wedgemc.orbits.flow import FlowResult, FlowState, flow, label_mode
from wedgemc.orbits.stability import finite_difference_jacobian, saltation_monodromy, state_scales
from wedgemc.contract.settings import IntegrateSettings
from wedgemc.contract.status import Mode

__all__ = ["NewtonResult", "choose_section", "cyclic_equal", "guess_from_event", "newton_fixed_point"]

#: Default convergence tolerance of the scaled residual.
NEWTON_TOL = 1e-12
#: A residual below this at which Newton stops improving is the round-off floor: converged.
FLOOR_TOL = 1e-9
#: Iteration limit.
MAX_ITERATIONS = 25
#: Step halvings tried when a full Newton step increases the residual.
MAX_BACKTRACKS = 4


@dataclass
class NewtonResult:
    """Outcome of :func:`newton_fixed_point`.

    Attributes
    ----------
    converged
        The residual reached ``tol`` (or the round-off floor below ``floor_tol``) with the
        word unchanged at every iterate.
    state
        The last accepted iterate (the fixed point when converged).
    residual
        Scaled residual at ``state``.
    iterations
        Newton steps taken.
    residuals
        Residual of every accepted iterate, starting with the initial guess (its ratios
        show the convergence rate: ``r[k+1] ~ C r[k]^2``).
    word
        The word every iterate had to keep (application order, from the section).
    reason
        Empty when converged; otherwise why not, in words.
    word_changed
        Whether the iteration stopped because an iterate had another word / section mode.
    new_word
        The word of that iterate, when ``word_changed``.
    flow
        The flow from ``state`` (its events are the refined switching points).
    jacobian
        ``D P^p`` at ``state`` (saltation products, or finite differences when asked).
    """

    converged: bool
    state: FlowState
    residual: float
    iterations: int
    residuals: list[float]
    word: tuple[int, ...]
    reason: str
    flow: FlowResult | None
    jacobian: np.ndarray | None = None
    word_changed: bool = False
    new_word: tuple[int, ...] | None = None
    section_time: float = 0.0
    period: int = 1
    extra: dict = field(default_factory=dict)


def cyclic_equal(a: tuple[int, ...], b: tuple[int, ...]) -> bool:
    """Whether two words are rotations of each other (words are cyclic, README, *Statuses and structures*)."""
    a, b = tuple(a), tuple(b)
    if len(a) != len(b):
        return False
    return not a or any(a[i:] + a[:i] == b for i in range(len(a)))


def _mismatch(result: FlowResult, start: FlowState, word: tuple[int, ...]) -> str:
    """Why a flow is not an iterate of the same smooth branch of ``P^p`` ('' if it is)."""
    if result.diverged:
        return "the flow diverged"
    if result.event_overflow:
        return "the event budget per forcing period was exceeded"
    if not result.strobe_modes_match:
        return (f"the flow ends in {result.final.mode.label} (direction {result.final.direction}) but "
                f"starts in {start.mode.label} (direction {start.direction})")
    if result.word != tuple(word):
        return f"the word changed from {list(word)} to {list(result.word)}"
    return ""


def _leaves_branch(problem: str) -> bool:
    """Whether a :func:`_mismatch` message is a change of word or section mode (not a failure)."""
    return problem.startswith(("the word changed", "the flow ends in"))


def _residual(result: FlowResult, state: FlowState, scales: np.ndarray) -> tuple[np.ndarray, float]:
    g = result.final.reduced() - state.reduced()
    return g, float(np.max(np.abs(g) / scales))


def newton_fixed_point(params: Parameters, guess: FlowState, period: int, *, section_time: float,
                       settings: IntegrateSettings | None = None, word: tuple[int, ...] | None = None,
                       tol: float = NEWTON_TOL, floor_tol: float = FLOOR_TOL,
                       max_iterations: int = MAX_ITERATIONS, jacobian: str = "saltation") -> NewtonResult:
    """Solve ``P^p(s) = s`` by Newton's method, keeping the word.

    Parameters
    ----------
    params
        Model parameters.
    guess
        Starting state on the section (its mode fixes the reduced coordinates).
    period
        ``p``, in forcing periods.
    section_time
        Time of the section (phase ``Omega t_s``), see :func:`~wedgemc.orbits.flow.flow`.
    settings
        ``[integrate]`` settings (detection step, ``v_stick_tol``, event budget).
    word
        The word every iterate must have (application order, starting at the section);
        default: the word of the flow from ``guess``.
    tol, floor_tol, max_iterations
        Convergence control (module docstring).
    jacobian
        ``"saltation"`` (exact, one flow per iteration) or ``"finite_difference"``.

    Returns
    -------
    NewtonResult
    """
    if jacobian not in ("saltation", "finite_difference"):
        raise ValueError(f"`jacobian` = {jacobian!r} is not allowed: expected 'saltation' or 'finite_difference'.")
    co = Coefficients.from_params(params)
    scales = state_scales(co, guess.mode)

    def evaluate(state: FlowState) -> FlowResult:
        return flow(params, state, period, section_time=section_time, settings=settings)

    def derivative(state: FlowState, result: FlowResult) -> np.ndarray:
        if jacobian == "saltation":
            return saltation_monodromy(params, result, co)
        return finite_difference_jacobian(params, state, period, section_time=section_time, settings=settings)[0]

    state, current = guess, evaluate(guess)
    required = tuple(word) if word is not None else current.word
    history: list[float] = []
    rejected: list[tuple[int, ...]] = []  # words of trial steps that left the branch (backtracked)

    def finish(converged: bool, reason: str, iterations: int, r: float, **more) -> NewtonResult:
        extra = {"rejected_words": list(rejected), **more.pop("extra", {})}
        return NewtonResult(converged=converged, state=state, residual=r, iterations=iterations,
                            residuals=list(history), word=required, reason=reason, flow=current,
                            section_time=section_time, period=period, extra=extra, **more)

    problem = _mismatch(current, guess, required)
    if problem:
        return finish(False, f"initial guess: {problem}", 0, math.nan, word_changed=_leaves_branch(problem),
                      new_word=current.word)
    g, r = _residual(current, state, scales)
    history.append(r)
    for iteration in range(max_iterations + 1):
        if r <= tol:
            return finish(True, "", iteration, r, jacobian=derivative(state, current))
        if iteration == max_iterations:
            break
        try:
            step = np.linalg.solve(derivative(state, current) - np.eye(g.size), -g)
        except np.linalg.LinAlgError:
            return finish(False, "singular Newton matrix: a multiplier is exactly 1", iteration, r)
        # Backtracking: a full step that does not lower the residual (or leaves the branch)
        # is halved. Far from the solution only: near it the full step always wins, so the
        # convergence stays quadratic.
        for halving in range(MAX_BACKTRACKS + 1):
            trial_state = FlowState.from_reduced(state.mode, state.reduced() + step, state.direction)
            trial = evaluate(trial_state)
            problem = _mismatch(trial, trial_state, required)
            if problem:
                if _leaves_branch(problem):
                    rejected.append(tuple(trial.word))
                if halving < MAX_BACKTRACKS and r > floor_tol:
                    step = step / 2.0
                    continue
                return finish(False, f"refused at Newton step {iteration + 1}: {problem}", iteration, r,
                              jacobian=derivative(state, current), word_changed=_leaves_branch(problem),
                              new_word=trial.word)
            trial_g, trial_r = _residual(trial, trial_state, scales)
            if trial_r < r or halving == MAX_BACKTRACKS or r <= floor_tol:
                break
            step = step / 2.0
        if trial_r >= r and r <= floor_tol:
            # No progress below the floor: round-off of the event times; accept.
            return finish(True, "", iteration, r, jacobian=derivative(state, current), extra={"floor": True})
        state, current, g, r = trial_state, trial, trial_g, trial_r
        history.append(r)
    return finish(False, f"no convergence in {max_iterations} Newton steps (residual {r:.3g})", max_iterations, r,
                  jacobian=derivative(state, current))


# ----------------------------------------------------------------- sections
def choose_section(event_times: np.ndarray, t0: float, T: float) -> float:
    """Offset ``u`` in ``[0, T)`` after ``t0`` of a section far from every event.

    The events of one attractor period, folded mod T (a section at ``t0 + u`` meets the
    orbit at ``t0 + u + n T`` for every n), leave gaps; the section goes in the middle of
    the largest one. Without events any section will do (``u = 0``).
    """
    times = np.asarray(event_times, dtype=float)
    if times.size == 0:
        return 0.0
    folded = np.sort(np.mod(times - t0, T))
    gaps = np.diff(np.append(folded, folded[0] + T))
    k = int(np.argmax(gaps))
    return float(math.fmod(folded[k] + 0.5 * gaps[k], T))


def guess_from_event(params: Parameters, event: dict, t0: float, section_offset: float,
                     settings: IntegrateSettings | None = None) -> tuple[FlowState, FlowResult]:
    """State on the section ``t0 + section_offset`` reached from a switching event.

    Parameters
    ----------
    event
        One row of an events table (fields ``t, label, x1, y1, x2, y2`` of README, *Commands*): the
        state just after the event, whose mode follows from the label (README, *Mapping labels*).
    t0
        The time origin the section offset refers to (the instance's ``t0``).

    Returns
    -------
    state : FlowState
        The state at the first section instant after the event.
    result : FlowResult
        The flow that took it there.
    """
    T = params.period
    mode, direction = label_mode(int(event["label"]))
    x1, y1 = float(event["x1"]), float(event["y1"])
    if mode == Mode.FREE:
        start = FlowState(mode, 0, x1, y1, float(event["x2"]), float(event["y2"]))
    elif mode == Mode.STICK:  # the label, not the sign of y, gives the direction (y = 0 at Z and L)
        start = FlowState(mode, direction, x1, y1, x1, y1)
    else:
        start = FlowState(mode, 0, x1, 0.0, x1, 0.0)
    folded = math.fmod(math.fmod(float(event["t"]) - t0, T) + T, T)
    delay = math.fmod(section_offset - folded + 2.0 * T, T)
    if delay == 0.0:
        delay = T
    offset = T - delay
    result = flow(params, start, 1, section_time=t0 + section_offset, start_offset=max(offset, 0.0),
                  settings=settings)
    return result.final, result
