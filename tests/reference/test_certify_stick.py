"""Certified detection in STICK (reference): a grazing dip of the speed or of the hold inside one step.

The grid decides a step from its end values and slopes; a STICK event function that dips
below zero and back inside one detection step, with negative slopes at both ends, shows
it nothing. Certified detection (README, *Certified event detection*) cannot prove such a
step free and walks it, stopping at the dip's first crossing.
"""

import dataclasses
import math
import warnings

import numpy as np
import pytest
from scipy.optimize import fsolve

from wedgemc.contract.settings import IntegrateSettings
from wedgemc.model.coefficients import Coefficients
from wedgemc.model.initial import InitialState
from wedgemc.model.params import Parameters
from wedgemc.model.segments import Segment
from wedgemc.reference.integrator import integrate_reference

OMEGA = 6.0
#: (event function, STICK direction, phase guess at the step's middle) that give a dip with
#: the other event function positive over the whole step (generic preset, Omega = 6).
GRAZING_CASES = [("speed", -1, math.pi), ("hold", -1, 0.5 * math.pi)]
EXPECTED = {"speed": "ZERO_VELOCITY", "hold": "SEPARATION"}


def _derivatives(co: Coefficients, direction: int, function: str, x: float, y: float, phi: float) -> np.ndarray:
    """``(F, F', F'', F''')`` of the speed ``s y`` or the hold ``-(gx x + gy y + g0 + gq cos)``."""
    c, k, b, Q = co.stick_dynamics(direction)
    a = b + Q * math.cos(phi) - c * y - k * x
    j = -Q * OMEGA * math.sin(phi) - c * a - k * y
    snap = -Q * OMEGA ** 2 * math.cos(phi) - c * j - k * a
    if function == "speed":
        return direction * np.array([y, a, j, snap])
    gx, gy, g0, gq = co.separation
    return -np.array([gx * x + gy * y + g0 + gq * math.cos(phi), gx * y + gy * a - gq * OMEGA * math.sin(phi),
                      gx * a + gy * j - gq * OMEGA ** 2 * math.cos(phi),
                      gx * j + gy * snap + gq * OMEGA ** 3 * math.sin(phi)])


def _values(co: Coefficients, direction: int, function: str, segment: Segment, phi: float,
            taus: np.ndarray) -> np.ndarray:
    xs, vs, _ = segment.states(taus)
    if function == "speed":
        return direction * vs
    gx, gy, g0, gq = co.separation
    return -(gx * xs + gy * vs + g0 + gq * np.cos(phi + OMEGA * taus))


def stick_grazing_start(params: Parameters, step: float, function: str, direction: int, phase_guess: float,
                        depth: float, rise: float) -> InitialState:
    """A STICK state at the start of a period whose ``function`` dips ``depth`` below zero and
    back inside its first detection step ``[0, step]``.

    As for the gap (tests/reference/test_certify.py, ``grazing_start``): at the step's middle
    F has slope ``m = rise kappa step^2``, curvature 0 and third derivative ``-kappa``, so
    it falls, dips, rises above zero and falls again, and both end slopes are negative. The
    unknowns are the joined state and the forcing phase there (the start time ``t0`` sets
    it); the value at the middle is then moved until the dip's bottom is ``-depth``.
    """
    co = Coefficients.from_params(params)
    mid = 0.5 * step
    taus = np.linspace(-mid, mid, 4001)
    value, guess = 0.0, np.array([0.0, 0.0, phase_guess])
    for _ in range(6):
        def equations(u, value=value):
            F = _derivatives(co, direction, function, *u)
            return [F[0] - value, F[1] + rise * F[3] * step * step, F[2] / OMEGA]

        with warnings.catch_warnings():  # fsolve says so once it sits at round-off: the asserts below decide
            warnings.simplefilter("ignore", RuntimeWarning)
            guess = fsolve(equations, guess, xtol=1e-12)
        x, y, phi = guess
        segment = Segment(*co.stick_dynamics(direction), OMEGA, phi, x, y)
        F = _values(co, direction, function, segment, phi, taus)
        value += -depth - F[: len(F) // 2 + 1].min()
    F = _values(co, direction, function, segment, phi, taus)
    other = _values(co, direction, "hold" if function == "speed" else "speed", segment, phi, taus)
    assert F[0] > 0.0 and F[-1] > 0.0 and F.min() == pytest.approx(-depth, rel=1e-3)
    assert other.min() > 0.0  # the other event function stays clear of zero over the step
    ends = _derivatives(co, direction, function, *segment.state(-mid)[:2], phi - OMEGA * mid)
    assert ends[1] < 0.0  # no interior minimum for the grid to see
    x0, y0, _ = segment.state(-mid)
    t0 = math.fmod(phi - OMEGA * mid, 2.0 * math.pi) / OMEGA
    if t0 < 0.0:
        t0 += params.period
    return InitialState(t0=t0, x1=float(x0), y1=float(y0), x2=float(x0), y2=float(y0), mode="stick")


def grazing_setup(function: str, direction: int, phase_guess: float, rise: float):
    """Parameters, grid settings, the detection step and the grazing start of one case."""
    params = Parameters.from_preset("generic", Omega=OMEGA)
    integrate = IntegrateSettings(transient_periods=0, record_periods=2, steps_per_period=8, detection="grid")
    step = integrate_reference(params, InitialState(), integrate).detection_step
    initial = stick_grazing_start(params, step, function, direction, phase_guess, depth=1e-6, rise=rise)
    return params, integrate, step, initial


@pytest.mark.parametrize("rise", [0.07, 0.1])
@pytest.mark.parametrize("function,direction,phase_guess", GRAZING_CASES)
def test_stick_grazing_dip_inside_one_step_is_found_by_certified_only(function, direction, phase_guess, rise):
    params, integrate, step, initial = grazing_setup(function, direction, phase_guess, rise)
    grid = integrate_reference(params, initial, integrate)
    certified = integrate_reference(params, initial, dataclasses.replace(integrate, detection="certified"))
    t_start = initial.t0
    assert grid.events[0].t - t_start > step  # the grid steps over the dip
    first = certified.events[0]
    assert first.t - t_start < step  # certified detection stops at its first crossing
    assert first.kind.name == EXPECTED[function]
    # The dip's first crossing: the event function is zero there and falling.
    co = Coefficients.from_params(params)
    phi_start = OMEGA * initial.t0
    segment = Segment(*co.stick_dynamics(direction), OMEGA, phi_start, initial.x1, initial.y1)
    tau = first.t - t_start
    F = _derivatives(co, direction, function, *segment.state(tau)[:2], phi_start + OMEGA * tau)
    assert abs(F[0]) < 1e-12
    assert F[1] < 0.0
