"""Small Taichi kernels that expose the engine's device functions to the twin tests.

Import only after :func:`wedgemc.engine.runtime.ensure_taichi` (the ``twins`` fixture of
``test_twins.py`` does); one instance (row) per parallel iteration.
"""

import taichi as ti

from wedgemc.engine.advance import load_propagator, propagate, rotate
from wedgemc.engine.closed_form import make_segment, segment_state
from wedgemc.engine.events import NO_ROOT, first_downward_crossing, state_at
from wedgemc.engine.kernel_state import Instance


@ti.kernel
def segment_states(coef: ti.types.ndarray(dtype=ti.f64, ndim=2), taus: ti.types.ndarray(dtype=ti.f64, ndim=1),
                   out: ti.types.ndarray(dtype=ti.f64, ndim=2)):
    """``out[r] = (x, v, a)`` of the closed form ``coef[r] = (c, k, b, Q, Omega, phase0, x0, v0)`` at ``taus[r]``."""
    for r in range(taus.shape[0]):
        seg = make_segment(coef[r, 0], coef[r, 1], coef[r, 2], coef[r, 3], coef[r, 4], coef[r, 5], coef[r, 6],
                           coef[r, 7])
        s = segment_state(seg, taus[r])
        for m in ti.static(range(3)):
            out[r, m] = s[m]


@ti.kernel
def downward_crossings(kind: ti.i32, coef_a: ti.types.ndarray(dtype=ti.f64, ndim=2),
                       coef_b: ti.types.ndarray(dtype=ti.f64, ndim=2), step: ti.types.ndarray(dtype=ti.f64, ndim=2),
                       out: ti.types.ndarray(dtype=ti.f64, ndim=2)):
    """The kernel's event root finder on one step per row: ``out[r]`` = (time, evaluations,
    and the bolster's x, v, a at the time from the root finder's last states, NaN where
    they are not kept).

    ``step[r] = (lo, hi, f_lo, f_hi, d_lo, d_hi, threshold, at_anchor, direction)``; the
    event function is the gap of segments a and b (kind 0) or ``direction * v`` of a.
    """
    for r in range(out.shape[0]):
        seg_a = make_segment(coef_a[r, 0], coef_a[r, 1], coef_a[r, 2], coef_a[r, 3], coef_a[r, 4], coef_a[r, 5],
                             coef_a[r, 6], coef_a[r, 7])
        seg_b = make_segment(coef_b[r, 0], coef_b[r, 1], coef_b[r, 2], coef_b[r, 3], coef_b[r, 4], coef_b[r, 5],
                             coef_b[r, 6], coef_b[r, 7])
        found = first_downward_crossing(kind, seg_a, seg_b, step[r, 8], 0.0, 0.0, 0.0, 0.0, step[r, 0],
                                        step[r, 1], step[r, 2], step[r, 3], step[r, 4], step[r, 5], step[r, 6],
                                        ti.cast(step[r, 7], ti.i32))
        out[r, 0] = found.time
        out[r, 1] = found.evaluations
        for m in ti.static(range(3)):
            out[r, 2 + m] = ti.math.nan
        if found.at != NO_ROOT and found.time != NO_ROOT:
            sa = state_at(seg_a, found, 0)
            for m in ti.static(range(3)):
                out[r, 2 + m] = sa[m]


@ti.kernel
def propagate_steps(blocks: ti.types.ndarray(dtype=ti.f64, ndim=2), start: ti.types.ndarray(dtype=ti.f64, ndim=2),
                    n_steps: ti.i32, out: ti.types.ndarray(dtype=ti.f64, ndim=3)):
    """``n_steps`` propagator steps per row: ``blocks[r]`` = layout.PROPAGATOR_BLOCK then
    ``(cos_step, sin_step)``; ``start[r] = (x, v, phase)``; ``out[r, n] = (x, v, cos, sin)`` after n+1 steps."""
    for r in range(start.shape[0]):
        m = load_propagator(blocks, r, 0)
        inst = Instance(cos_step=blocks[r, 10], sin_step=blocks[r, 11])
        x = start[r, 0]
        v = start[r, 1]
        c = ti.cos(start[r, 2])
        s = ti.sin(start[r, 2])
        for n in range(n_steps):
            p = propagate(m, x, v, c, s)
            rot = rotate(inst, c, s)
            x = p[0]
            v = p[1]
            c = rot[0]
            s = rot[1]
            out[r, n, 0] = x
            out[r, n, 1] = v
            out[r, n, 2] = c
            out[r, n, 3] = s

