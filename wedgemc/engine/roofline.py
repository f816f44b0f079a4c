"""Roofline kernels for ``wedgemc bench``: what the engine's detection loop costs at best.

:func:`propagate_instances` does, for the same instances and the same number of
detection steps as the ensemble kernel, only the closed-form propagation of the FREE
mode: per step the precomputed one-step propagators of the bolster and of the wedges
(:mod:`wedgemc.engine.layout`, 20 multiply-adds) and the rotation of the forcing phase,
with no event function, no event search, no statistics. It writes the final state of
every instance, so the loop cannot be optimised away. The ensemble kernel's rate on a
nearly event-free workload, divided by this kernel's rate, says how close the engine
comes to the cost of the propagation alone (README, *Performance*).

:func:`closed_form_instances` evaluates the exact closed form (``segment_state``, with
its ``exp``/``sin``/``cos``) of the bolster and the wedges at every detection point
instead: its cost per evaluation is the unit in which the benchmark expresses the cost
of one event ("a few closed-form evaluations each").

Only :mod:`wedgemc.engine.runtime` starts Taichi: call :func:`roofline_rate` (or
``ensure_taichi``) before importing the kernels directly.
"""

# No ``from __future__ import annotations``: Taichi reads the kernels' annotations as objects.
import time

import numpy as np

from wedgemc.engine.runtime import ensure_taichi


def _kernels():
    """Compile (once, lazily) and return the two roofline kernels."""
    global _KERNELS
    if _KERNELS is not None:
        return _KERNELS
    import taichi as ti

    from wedgemc.engine import layout as L
    from wedgemc.engine.closed_form import make_segment, segment_state

    I = L.INDEX
    PB = L.PROPAGATOR_BASE
    CB = L.COEFFICIENT_BASE

    @ti.kernel
    def propagate_instances(n: ti.i32, periods: ti.i32, consts: ti.types.ndarray(dtype=ti.f64, ndim=2),
                            out: ti.types.ndarray(dtype=ti.f64, ndim=2)):
        """FREE-mode one-step propagation of instances 0..n-1 over ``periods`` periods."""
        for i in range(n):
            n_steps = ti.cast(consts[i, I["n_steps"]], ti.i32)
            cos_step = consts[i, I["cos_step"]]
            sin_step = consts[i, I["sin_step"]]
            base_phase = consts[i, I["base_phase"]]
            a = ti.Vector([consts[i, PB["bolster"] + m] for m in ti.static(range(10))])
            b = ti.Vector([consts[i, PB["wedge"] + m] for m in ti.static(range(10))])
            x1 = consts[i, I["x1_0"]]
            y1 = consts[i, I["y1_0"]]
            x2 = consts[i, I["x2_0"]]
            y2 = consts[i, I["y2_0"]]
            for _ in range(periods):
                # Each period starts at the same forcing phase: re-anchor the rotation.
                c = ti.cos(base_phase)
                s = ti.sin(base_phase)
                for _k in range(n_steps):
                    x1n = a[0] * x1 + a[1] * y1 + a[4] * c + a[5] * s + a[8]
                    y1n = a[2] * x1 + a[3] * y1 + a[6] * c + a[7] * s + a[9]
                    x2n = b[0] * x2 + b[1] * y2 + b[4] * c + b[5] * s + b[8]
                    y2n = b[2] * x2 + b[3] * y2 + b[6] * c + b[7] * s + b[9]
                    cn = c * cos_step - s * sin_step
                    s = s * cos_step + c * sin_step
                    c = cn
                    x1 = x1n
                    y1 = y1n
                    x2 = x2n
                    y2 = y2n
            out[i, 0] = x1
            out[i, 1] = y1
            out[i, 2] = x2
            out[i, 3] = y2

    @ti.kernel
    def closed_form_instances(n: ti.i32, periods: ti.i32, consts: ti.types.ndarray(dtype=ti.f64, ndim=2),
                              out: ti.types.ndarray(dtype=ti.f64, ndim=2)):
        """Exact closed form of bolster and wedges at every detection point (2 evaluations a step)."""
        for i in range(n):
            n_steps = ti.cast(consts[i, I["n_steps"]], ti.i32)
            h = consts[i, I["h"]]
            omega = consts[i, I["Omega"]]
            phase = consts[i, I["base_phase"]]
            x1 = consts[i, I["x1_0"]]
            y1 = consts[i, I["y1_0"]]
            x2 = consts[i, I["x2_0"]]
            y2 = consts[i, I["y2_0"]]
            total = 0.0
            for _ in range(periods):
                bb = CB["bolster"]
                wb = CB["wedge"]
                seg_a = make_segment(consts[i, bb], consts[i, bb + 1], consts[i, bb + 2], consts[i, bb + 3],
                                     omega, phase, x1, y1)
                seg_b = make_segment(consts[i, wb], consts[i, wb + 1], consts[i, wb + 2], consts[i, wb + 3],
                                     omega, phase, x2, y2)
                for k in range(1, n_steps + 1):
                    sa = segment_state(seg_a, k * h)
                    sb = segment_state(seg_b, k * h)
                    total += sa[0] - sb[0]
                    if k == n_steps:
                        x1 = sa[0]
                        y1 = sa[1]
                        x2 = sb[0]
                        y2 = sb[1]
            out[i, 0] = x1
            out[i, 1] = y1
            out[i, 2] = x2
            out[i, 3] = y2 + 0.0 * total

    _KERNELS = (propagate_instances, closed_form_instances)
    return _KERNELS


_KERNELS = None


def _run(which: int, consts: np.ndarray, periods: int, arch: str) -> tuple[float, np.ndarray]:
    ensure_taichi(arch)
    import taichi as ti

    kernel = _kernels()[which]
    consts = np.ascontiguousarray(consts, dtype=np.float64)
    out = np.zeros((max(1, len(consts)), 4))
    kernel(min(len(consts), 2), 1, consts, out)  # compile outside the timing
    ti.sync()
    start = time.perf_counter()
    kernel(len(consts), periods, consts, out)
    ti.sync()
    return time.perf_counter() - start, out[:len(consts)]


def roofline_rate(consts: np.ndarray, periods: int, arch: str = "cpu") -> tuple[float, np.ndarray]:
    """Time the propagation-only kernel on packed instance constants.

    Parameters
    ----------
    consts
        ``(N, layout.N_COLUMNS)`` constants from :func:`wedgemc.engine.layout.pack_instances`.
    periods
        Forcing periods per instance (``transient_periods + record_periods`` of the engine
        run it is compared with); every period has the instance's ``n_steps`` steps.
    arch
        Taichi architecture.

    Returns
    -------
    seconds, final_states
        Wall time of the launch (compilation excluded) and the ``(N, 4)`` final states.
    """
    return _run(0, consts, periods, arch)


def closed_form_rate(consts: np.ndarray, periods: int, arch: str = "cpu") -> tuple[float, np.ndarray]:
    """Time the exact closed form at every detection point (two evaluations per step).

    Same arguments and return value as :func:`roofline_rate`; the time divided by
    ``2 * periods * sum(n_steps)`` is the cost of one closed-form evaluation.
    """
    return _run(1, consts, periods, arch)


__all__ = ["closed_form_rate", "roofline_rate"]
