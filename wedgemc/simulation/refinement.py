"""Newton refinement of one simulated instance as plain fields (``--refine``, ``[classify] refine``).

:func:`refine_orbit` turns an :class:`~wedgemc.simulation.orbit.OrbitResult` into the
JSON-ready fields of ``wedgemc orbit --refine``; :func:`refine_instance` does the same from
parameters, and :func:`instance_columns` gives the instance-table columns of a study.
"""

from __future__ import annotations

import math
from typing import Any

from wedgemc.orbits.periodic import RefinedOrbit, refine_simulated

__all__ = ["REFINE_FIELDS", "finite_or_none", "instance_columns", "refine_fields", "refine_instance", "refine_orbit"]

#: The ``--refine`` fields of ``wedgemc orbit --json`` (README, *Commands*), in order.
REFINE_FIELDS = ("refined", "residual", "newton_iterations", "eig_abs_max", "eigenvalues", "stable")


def finite_or_none(value: float) -> float | None:
    """``value`` as a float, ``None`` when missing or not finite (JSON has no NaN)."""
    return float(value) if value is not None and math.isfinite(value) else None


def refine_fields(orbit: RefinedOrbit) -> dict[str, Any]:
    """The ``--refine`` fields of a refined orbit, as JSON-ready Python values.

    Besides :data:`REFINE_FIELDS`: ``refine_reason`` (empty when refined),
    ``eigenvalue_check`` (largest distance between the saltation and finite-difference
    eigenvalues, ``None`` without a check), ``section_mode`` (the reduced coordinates the
    eigenvalues refer to: free 4, stick 2, stuck 1) and ``refined_switching_point`` (the
    first switching event after the section: ``t_mod_T``, ``phase``, ``event``, state).
    """
    refined = bool(orbit.converged and orbit.stability is not None)
    newton = orbit.newton
    eig = orbit.stability.eigenvalues if refined else []
    out: dict[str, Any] = {
        "refined": refined,
        "residual": finite_or_none(newton.residual) if newton is not None else None,
        "newton_iterations": int(newton.iterations) if newton is not None else 0,
        "eig_abs_max": finite_or_none(orbit.eig_abs_max) if refined else None,
        "eigenvalues": [[float(v.real), float(v.imag)] for v in eig],
        "stable": bool(refined and orbit.stable),
        "refine_reason": "" if refined else (orbit.reason or "not refined"),
        "eigenvalue_check": finite_or_none(orbit.eigenvalue_check) if refined else None,
        "section_mode": orbit.state.mode.label if refined else None,
    }
    if refined:
        point = orbit.switching_point()
        out["refined_switching_point"] = {k: (v if isinstance(v, str) else finite_or_none(v)) for k, v in point.items()}
    return out


def refine_orbit(result: Any, *, check: bool = True) -> dict[str, Any]:
    """Newton refinement and stability of a simulated instance (``wedgemc orbit --refine``).

    Parameters
    ----------
    result
        The :class:`~wedgemc.simulation.orbit.OrbitResult` of :func:`wedgemc.simulate` (either engine).
    check
        Also compute the multipliers by finite differences (a few ms to a second) and
        report their distance to the saltation ones as ``eigenvalue_check``.

    Returns
    -------
    dict
        ``refined`` (bool), ``residual`` (scaled max-norm of ``P^p(s) - s``),
        ``newton_iterations``, ``eig_abs_max``, ``eigenvalues`` (list of ``[re, im]``,
        decreasing modulus), ``stable`` (bool: all ``|lambda| < 1``), plus the extras of
        :func:`refine_fields`. A non-periodic attractor, a word that changes during the
        iteration or a Newton failure give ``refined = False`` and ``refine_reason``.
    """
    return refine_fields(refine_simulated(result, check=check))


def refine_instance(params: Any, initial: Any = None, integrate: Any = None, classify: Any = None, *,
                    check: bool = False) -> dict[str, Any]:
    """Refinement fields of one instance given by its parameters (for ``[classify] refine``).

    Integrates the instance with the reference engine (the ensemble engine keeps no events)
    and returns :func:`refine_orbit` of it; :func:`instance_columns` turns the result into
    instance-table columns.
    """
    from wedgemc.simulation.api import simulate

    return refine_orbit(simulate(params, initial, engine="reference", integrate=integrate, classify=classify),
                        check=check)


def instance_columns(fields: dict[str, Any]) -> dict[str, Any]:
    """Instance-table columns of ``[classify] refine = true`` from :func:`refine_orbit` fields.

    ``refined`` (bool), ``residual``, ``newton_iterations``, ``eig_abs_max`` (float, NaN when
    not refined), ``eig_re`` / ``eig_im`` (lists of float, decreasing modulus) and ``stable``.
    """
    nan = math.nan
    return {
        "refined": bool(fields["refined"]),
        "residual": nan if fields["residual"] is None else float(fields["residual"]),
        "newton_iterations": int(fields["newton_iterations"]),
        "eig_abs_max": nan if fields["eig_abs_max"] is None else float(fields["eig_abs_max"]),
        "eig_re": [float(re) for re, _ in fields["eigenvalues"]],
        "eig_im": [float(im) for _, im in fields["eigenvalues"]],
        "stable": bool(fields["stable"]),
    }
