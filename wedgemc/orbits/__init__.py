"""Periodic orbits: exact flow map, Newton refinement, multipliers, continuation.

The dissertation's "analytical prediction": a periodic attractor found by simulation is a
fixed point of the p-fold stroboscopic map ``P^p`` of the exact piecewise solution
(README, *The model*). This package refines it to machine precision, computes its Floquet
multipliers and follows it along a parameter.

Modules
-------
flow
    :func:`flow`: integrate n forcing periods from any (time, mode, state), logging the
    switching events (built on the reference integrator).
stability
    ``D P^p`` from saltation matrices times exact segment transition matrices, and from
    finite differences (the check); eigenvalues.
newton
    :func:`newton_fixed_point`: Newton on ``P^p(s) - s`` that keeps the word; sections.
periodic
    :class:`RefinedOrbit`, :func:`refine_at`, :func:`refine_simulated`.
Natural continuation along a parameter (built on :func:`wedgemc.simulate`) is
:func:`wedgemc.simulation.continuation.continue_orbit`. The commands built on them (``wedgemc orbit --refine``, ``wedgemc continue``) are in
:mod:`wedgemc.commands.continuation`; the branch figure in :mod:`wedgemc.report.branch_figures`.
"""

from wedgemc.orbits.flow import FlowResult, FlowState, flow
from wedgemc.orbits.newton import NewtonResult, newton_fixed_point
from wedgemc.orbits.periodic import RefinedOrbit, refine_at, refine_simulated
from wedgemc.orbits.stability import finite_difference_jacobian, saltation_monodromy

__all__ = [
    "FlowResult",
    "FlowState",
    "NewtonResult",
    "RefinedOrbit",
    "finite_difference_jacobian",
    "flow",
    "newton_fixed_point",
    "refine_at",
    "refine_simulated",
    "saltation_monodromy",
]

