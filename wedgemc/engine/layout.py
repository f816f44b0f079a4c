"""Host-side packing of instance constants for the kernels (NumPy only, no Taichi).

Each instance is one row of a float64 matrix whose columns are named here; the
kernels read them by these compile-time indices. Everything that can be derived once
per instance is derived here, vectorised: the coefficients of the four dynamics
(:func:`wedgemc.model.coefficients.coefficient_table`), tolerances, the detection step,
and the one-step propagators of every dynamics, so the kernels' detection loop needs
no transcendental call per step.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from wedgemc.model.coefficients import coefficient_table
from wedgemc.model.params import PARAMETER_NAMES
from wedgemc.model.segments import solve_segment
from wedgemc.contract.settings import IntegrateSettings
from wedgemc.contract.tolerances import CONTACT_TOL, DIVERGENCE_BOUND, EVENT_EPS

#: Dynamics in the order of their coefficient blocks: bolster, wedge, stick up, stick down.
DYNAMICS = ("bolster", "wedge", "up", "down")
#: Per-dynamics coefficient block: c, k, b, Q.
COEFFICIENT_BLOCK = ("c", "k", "b", "Q")
#: Per-dynamics propagator block over one detection step h, acting on (x, v) at a grid point
#: with forcing phase phi there: [x', v'] = Phi [x, v] + Gamma [cos phi, sin phi] + kappa.
PROPAGATOR_BLOCK = ("Pxx", "Pxv", "Pvx", "Pvv", "Gxc", "Gxs", "Gvc", "Gvs", "Kx", "Kv")
#: Certified jumps: propagators over ``2^m`` detection steps, ``m = 1 .. JUMP_LEVELS`` (README,
#: *Certified event detection*), so a proven event-free stretch is crossed without a
#: transcendental call; 2^10 steps cover a whole period at ``steps_per_period <= 1024``.
JUMP_LEVELS = 10

SCALARS = (
    "I11", "I12", "I21", "I22", "sep_x", "sep_y", "sep_0", "sep_q", "normal_up", "normal_down",
    "self_locking", "eps_z", "eps_v", "eps_g", "eps_j", "bound", "Omega", "T", "h", "n_steps", "base_phase",
    "tol_v", "friction_factor", "m1", "m2", "sin_theta", "t0", "x1_0", "y1_0", "x2_0", "y2_0",
    "initial_mode", "cos_step", "sin_step", "contact_tol", "certified",
)
#: cos and sin of the forcing phase advance over each jump level.
JUMP_ROTATION = tuple(f"jump_{trig}_{m}" for m in range(1, JUMP_LEVELS + 1) for trig in ("cos", "sin"))

COLUMNS: tuple[str, ...] = (
    tuple(f"{d}_{name}" for d in DYNAMICS for name in COEFFICIENT_BLOCK)
    + SCALARS
    + tuple(f"{d}_{name}" for d in DYNAMICS for name in PROPAGATOR_BLOCK)
    + JUMP_ROTATION
    + tuple(f"{d}_jump{m}_{name}" for d in DYNAMICS for m in range(1, JUMP_LEVELS + 1) for name in PROPAGATOR_BLOCK)
)
INDEX: dict[str, int] = {name: i for i, name in enumerate(COLUMNS)}
N_COLUMNS = len(COLUMNS)

#: Start of each dynamics' coefficient block and propagator block.
COEFFICIENT_BASE = {d: INDEX[f"{d}_c"] for d in DYNAMICS}
PROPAGATOR_BASE = {d: INDEX[f"{d}_Pxx"] for d in DYNAMICS}
#: Start of each dynamics' jump propagators (level m at ``JUMP_BASE[d] + (m - 1) * len(PROPAGATOR_BLOCK)``).
JUMP_BASE = {d: INDEX[f"{d}_jump1_Pxx"] for d in DYNAMICS}

#: Codes of ``[initial] mode``.
INITIAL_MODE_CODES = {"auto": 0, "free": 1, "stick": 2}



def detection_steps(period: np.ndarray, fastest_rate: np.ndarray, steps_per_period: int) -> np.ndarray:
    """Steps per period: ``steps_per_period`` times the integer refinement of the reference."""
    limit = 2.0 * math.pi / (16.0 * fastest_rate)
    factor = np.maximum(1, np.ceil((period / steps_per_period) / limit))
    return steps_per_period * factor


def grid_steps(prepared: pd.DataFrame, settings: IntegrateSettings) -> np.ndarray:
    """Detection steps per period of every row (:func:`detection_steps`), as ``pack_instances`` uses them;
    rows over ``settings.max_steps_per_period`` are not launched (README, *Configuration*, ``[integrate]``)."""
    params = {name: prepared[name].to_numpy(np.float64) for name in PARAMETER_NAMES}
    fastest = coefficient_table(**params)["fastest_rate"]
    return detection_steps(2.0 * np.pi / params["Omega"], fastest, settings.steps_per_period)


def pack_instances(prepared: pd.DataFrame, settings: IntegrateSettings,
                   initial_mode: str = "auto") -> np.ndarray:
    """The ``(N, N_COLUMNS)`` constant matrix of a prepared instance table."""
    n = len(prepared)
    params = {name: prepared[name].to_numpy(np.float64) for name in PARAMETER_NAMES}
    table = coefficient_table(**params)
    out = np.zeros((n, N_COLUMNS), dtype=np.float64)

    def put(name: str, values) -> None:
        out[:, INDEX[name]] = values

    for d in DYNAMICS:
        for name in COEFFICIENT_BLOCK:
            put(f"{d}_{name}", table[f"{d}_{name}"])
    for name in ("I11", "I12", "I21", "I22", "sep_x", "sep_y", "sep_0", "sep_q", "normal_up", "normal_down"):
        put(name, table[name])
    put("self_locking", table["self_locking"].astype(float))
    put("eps_z", EVENT_EPS * table["length_scale"])
    put("eps_v", EVENT_EPS * table["velocity_scale"])
    put("eps_g", EVENT_EPS * table["acceleration_scale"])
    put("eps_j", EVENT_EPS * table["acceleration_scale"] * table["fastest_rate"])
    put("bound", DIVERGENCE_BOUND * table["length_scale"])
    put("contact_tol", CONTACT_TOL * table["length_scale"])
    omega = params["Omega"]
    period = 2.0 * np.pi / omega
    steps = detection_steps(period, table["fastest_rate"], settings.steps_per_period)
    h = period / steps
    t0 = prepared["t0"].to_numpy(np.float64)
    put("Omega", omega)
    put("T", period)
    put("h", h)
    put("n_steps", steps)
    put("base_phase", np.fmod(omega * t0, 2.0 * np.pi))
    put("tol_v", settings.v_stick_tol)
    put("friction_factor", params["mu"] * np.cos(params["theta"]))
    put("m1", params["m1"])
    put("m2", params["m2"])
    put("sin_theta", np.sin(params["theta"]))
    put("t0", t0)
    for name in ("x1_0", "y1_0", "x2_0", "y2_0"):
        put(name, prepared[name].to_numpy(np.float64))
    put("initial_mode", INITIAL_MODE_CODES[initial_mode])
    put("cos_step", np.cos(omega * h))
    put("sin_step", np.sin(omega * h))
    put("certified", 1.0 if settings.detection == "certified" else 0.0)
    for m in range(1, JUMP_LEVELS + 1):
        put(f"jump_cos_{m}", np.cos(omega * h * 2 ** m))
        put(f"jump_sin_{m}", np.sin(omega * h * 2 ** m))
    for d in DYNAMICS:
        block = one_step_propagator(table[f"{d}_c"], table[f"{d}_k"], table[f"{d}_b"], table[f"{d}_Q"], omega, h)
        for name, values in zip(PROPAGATOR_BLOCK, block):
            put(f"{d}_{name}", values)
        for m, level in enumerate(jump_propagators(block, omega * h), start=1):
            for name, values in zip(PROPAGATOR_BLOCK, level):
                put(f"{d}_jump{m}_{name}", values)
    return out


def jump_propagators(block: tuple[np.ndarray, ...], phase_step: np.ndarray) -> list[tuple[np.ndarray, ...]]:
    """The maps over ``2^m`` steps, ``m = 1 .. JUMP_LEVELS``, by repeated composition of a
    one-step block (:data:`PROPAGATOR_BLOCK`) with itself.

    Two steps of length L from phase phi: ``y1 = Phi y + Gamma c(phi) + kappa`` and the
    second step starts at phase ``phi + Omega L``, where ``c(phi + Omega L) = R c(phi)``
    (``R`` the rotation by ``Omega L``), so ``Phi' = Phi^2``, ``Gamma' = Phi Gamma + Gamma R``,
    ``kappa' = Phi kappa + kappa``. Ten compositions cost a few hundred vector operations
    (the closed form per level would cost ten times the whole packing) and add round-off of
    order 1e-15 relative (``tests/engine/test_twins.py`` holds them to the closed form).
    """
    pxx, pxv, pvx, pvv, gxc, gxs, gvc, gvs, kx, kv = block
    out = []
    angle = np.asarray(phase_step, dtype=np.float64)
    for _ in range(JUMP_LEVELS):
        cos_a, sin_a = np.cos(angle), np.sin(angle)
        # Gamma R, with R = [[cos, -sin], [sin, cos]] acting on (cos phi, sin phi).
        rxc, rxs = gxc * cos_a + gxs * sin_a, -gxc * sin_a + gxs * cos_a
        rvc, rvs = gvc * cos_a + gvs * sin_a, -gvc * sin_a + gvs * cos_a
        gxc, gxs, gvc, gvs = (pxx * gxc + pxv * gvc + rxc, pxx * gxs + pxv * gvs + rxs,
                              pvx * gxc + pvv * gvc + rvc, pvx * gxs + pvv * gvs + rvs)
        kx, kv = pxx * kx + pxv * kv + kx, pvx * kx + pvv * kv + kv
        pxx, pxv, pvx, pvv = (pxx * pxx + pxv * pvx, pxx * pxv + pxv * pvv,
                              pvx * pxx + pvv * pvx, pvx * pxv + pvv * pvv)
        out.append((pxx, pxv, pvx, pvv, gxc, gxs, gvc, gvs, kx, kv))
        angle = 2.0 * angle
    return out


def one_step_propagator(c, k, b, Q, omega, h) -> tuple[np.ndarray, ...]:
    """Columns of the exact one-step map of ``x'' + c x' + k x = b + Q cos(phi)`` over ``h``.

    Linearity: the state after h is the response to each initial datum separately —
    unit x, unit v, the harmonic forcing started at phase 0 (the ``cos phi`` part) and
    at phase pi/2 (the ``sin phi`` part, since ``cos(phi + w t) = cos phi cos w t -
    sin phi sin w t``), and the constant b — each from the tested closed form.
    """
    zero = np.zeros_like(c)
    unit_x = solve_segment(c, k, zero, zero, omega, zero, 1.0, 0.0, h)
    unit_v = solve_segment(c, k, zero, zero, omega, zero, 0.0, 1.0, h)
    cos_part = solve_segment(c, k, zero, Q, omega, zero, 0.0, 0.0, h)
    sin_part = solve_segment(c, k, zero, Q, omega, zero + np.pi / 2.0, 0.0, 0.0, h)
    constant = solve_segment(c, k, b, zero, omega, zero, 0.0, 0.0, h)
    return (unit_x[0], unit_v[0], unit_x[1], unit_v[1],
            cos_part[0], sin_part[0], cos_part[1], sin_part[1],
            constant[0], constant[1])
