"""Taichi device functions: the closed-form segment and event-function evaluation.

A line-by-line port of :mod:`wedgemc.model.segments` (same splitting, same series near
the critical discriminant, same overflow-free over-damped form), so the kernels and the
reference integrator evaluate the same exact solution; ``tests/engine`` holds them equal.
Only :mod:`wedgemc.engine.runtime` starts Taichi; importing this module does not.
The larger helpers are ``ti.real_func`` (compiled once, called) rather than inlined
``ti.func``: inlining them at every call site made the kernel take minutes to compile.
"""


import taichi as ti

SERIES_THRESHOLD = 0.1  # as wedgemc.model.segments.SERIES_THRESHOLD

Segment = ti.types.struct(
    lam=ti.f64, disc=ti.f64, root=ti.f64, mu1=ti.f64, om=ti.f64, phase0=ti.f64,
    beta0=ti.f64, beta1=ti.f64, beta2=ti.f64, Ph=ti.f64, Rh=ti.f64, G=ti.f64, H=ti.f64,
    p0=ti.f64, q0=ti.f64, p1=ti.f64, q1=ti.f64, p2=ti.f64, q2=ti.f64, c=ti.f64, k=ti.f64, Q=ti.f64,
)

# Event-function kinds (each event is a downward zero crossing of F).
Vec3 = ti.types.vector(3, ti.f64)
Vec2 = ti.types.vector(2, ti.f64)

KIND_GAP = 0      # FREE: F = z = x1 - x2 (impact)
KIND_SPEED = 1    # STICK: F = s y (zero velocity)
KIND_HOLD = 2     # STICK: F = -(a1f - a2f) (separation)
KIND_VELOCITY = 3  # F = bolster velocity (extremes of x1)
KIND_JERK = 4     # F = bolster jerk (extremes of the acceleration)


@ti.real_func
def make_segment(c: ti.f64, k: ti.f64, b: ti.f64, Q: ti.f64, om: ti.f64, phase0: ti.f64,
                 x0: ti.f64, v0: ti.f64) -> Segment:
    """Coefficients of ``x'' + c x' + k x = b + Q cos(phase0 + om tau)`` from (x0, v0)."""
    lam = 0.5 * c
    disc = lam * lam - k
    root = ti.sqrt(ti.abs(disc))
    mu1 = 0.0
    if disc > 0.0:
        mu1 = -k / (lam + root)
    beta0 = 0.0
    beta1 = 0.0
    beta2 = 0.0
    if k > 0.0:
        beta0 = b / k
    elif c > 0.0:
        beta1 = b / c
    else:
        beta2 = b
    cp = ti.cos(phase0)
    sp = ti.sin(phase0)
    d = k - om * om
    e = c * om
    scale = ti.max(ti.abs(d), ti.abs(e))
    Ph = 0.0
    Rh = 0.0
    G = 0.0
    H = 0.0
    if scale > 0.0:
        dn = d / scale
        en = e / scale
        h = scale * ti.sqrt(dn * dn + en * en)
        P = Q * (d / h) / h
        R = Q * (e / h) / h
        Ph = P * cp + R * sp
        Rh = R * cp - P * sp
    else:  # exact resonance
        G = Q * sp / (2.0 * om)
        H = Q * cp / (2.0 * om)
    u0 = x0 - (beta0 + Ph)
    u1 = v0 - (beta1 + G + om * Rh)
    u2 = -c * u1 - k * u0
    return Segment(lam=lam, disc=disc, root=root, mu1=mu1, om=om, phase0=phase0, beta0=beta0,
                   beta1=beta1, beta2=beta2, Ph=Ph, Rh=Rh, G=G, H=H, p0=u0, q0=u1 + lam * u0,
                   p1=u1, q1=-(lam * u1 + k * u0), p2=u2, q2=-(lam * u2 + k * u1), c=c, k=k, Q=Q)


@ti.real_func
def segment_state(seg: Segment, tau: ti.f64) -> Vec3:
    """``(x, v, a)`` at local time ``tau`` (the port of ``Segment.state``)."""
    om = seg.om
    cw = ti.cos(om * tau)
    sw = ti.sin(om * tau)
    A = seg.Ph + tau * seg.G
    B = seg.Rh + tau * seg.H
    xh = A * cw + B * sw
    vh = seg.G * cw + seg.H * sw + om * (B * cw - A * sw)
    ah = 2.0 * om * (seg.H * cw - seg.G * sw) - om * om * xh
    z = seg.disc * tau * tau
    ec = 0.0
    es = 0.0
    if -SERIES_THRESHOLD < z < SERIES_THRESHOLD:
        damp = ti.exp(-seg.lam * tau)
        ec = damp * (1.0 + z / 2.0 * (1.0 + z / 12.0 * (1.0 + z / 30.0 * (1.0 + z / 56.0 * (
            1.0 + z / 90.0 * (1.0 + z / 132.0))))))
        es = damp * tau * (1.0 + z / 6.0 * (1.0 + z / 20.0 * (1.0 + z / 42.0 * (1.0 + z / 72.0 * (
            1.0 + z / 110.0 * (1.0 + z / 156.0))))))
    elif seg.disc < 0.0:
        damp = ti.exp(-seg.lam * tau)
        arg = seg.root * tau
        ec = damp * ti.cos(arg)
        es = damp * ti.sin(arg) / seg.root
    else:
        slow = ti.exp(seg.mu1 * tau)
        fast = expm1(-2.0 * seg.root * tau)
        ec = slow * (1.0 + 0.5 * fast)
        es = -slow * fast / (2.0 * seg.root)
    x = seg.beta0 + tau * (seg.beta1 + 0.5 * tau * seg.beta2) + xh + (seg.p0 * ec + seg.q0 * es)
    v = seg.beta1 + tau * seg.beta2 + vh + (seg.p1 * ec + seg.q1 * es)
    a = seg.beta2 + ah + (seg.p2 * ec + seg.q2 * es)
    return Vec3(x, v, a)


@ti.func
def expm1(x: ti.f64) -> ti.f64:
    """``exp(x) - 1`` without cancellation for small |x| (Taichi has no expm1)."""
    result = 0.0
    if ti.abs(x) < 1e-5:
        result = x * (1.0 + x * (0.5 + x / 6.0))
    else:
        u = ti.exp(x)
        if u == 1.0:
            result = x
        elif u - 1.0 == -1.0:
            result = -1.0
        else:
            result = (u - 1.0) * x / ti.log(u)  # Kahan's trick: exact to a few ulp
    # exp(x) < 1e-300 leaves exactly -1; the test is also needed because the CPU may flush
    # a subnormal exp(x) (x < -708) to zero inside a real function, where the quotient
    # above then gives -0 (found by tests/engine/test_twins.py).
    return ti.select(x < -700.0, -1.0, result)


@ti.func
def jerk(seg: Segment, tau: ti.f64, v: ti.f64, a: ti.f64) -> ti.f64:
    """Time derivative of the acceleration along a segment."""
    phase = seg.phase0 + seg.om * tau
    return -seg.Q * seg.om * ti.sin(phase) - seg.c * a - seg.k * v


@ti.func
def event_function(kind: ti.i32, seg_a: Segment, seg_b: Segment, direction: ti.f64,
                   gx: ti.f64, gy: ti.f64, g0: ti.f64, gq: ti.f64, tau: ti.f64) -> Vec3:
    """``(F, F', F'')`` of an event function at ``tau`` (see the ``KIND_*`` constants).

    ``seg_a`` is the bolster (FREE) or the joined bodies (STICK); ``seg_b`` the wedges.
    """
    sa = segment_state(seg_a, tau)
    sb = Vec3(0.0, 0.0, 0.0)
    if kind == KIND_GAP:
        sb = segment_state(seg_b, tau)
    return event_of_states(kind, seg_a, sa, sb, direction, gx, gy, g0, gq, tau)


@ti.func
def event_of_states(kind: ti.i32, seg_a: Segment, sa: Vec3, sb: Vec3, direction: ti.f64,
                    gx: ti.f64, gy: ti.f64, g0: ti.f64, gq: ti.f64, tau: ti.f64) -> Vec3:
    """:func:`event_function` from the states ``sa`` (and ``sb``, the gap only) at ``tau``."""
    out = Vec3(0.0, 0.0, 0.0)
    if kind == KIND_GAP:
        out = sa - sb
    elif kind == KIND_SPEED:
        out = direction * Vec3(sa[1], sa[2], jerk(seg_a, tau, sa[1], sa[2]))
    elif kind == KIND_HOLD:
        phase = seg_a.phase0 + seg_a.om * tau
        j = jerk(seg_a, tau, sa[1], sa[2])
        om = seg_a.om
        out = -Vec3(gx * sa[0] + gy * sa[1] + g0 + gq * ti.cos(phase),
                            gx * sa[1] + gy * sa[2] - gq * om * ti.sin(phase),
                            gx * sa[2] + gy * j - gq * om * om * ti.cos(phase))
    elif kind == KIND_VELOCITY:
        out = Vec3(sa[1], sa[2], jerk(seg_a, tau, sa[1], sa[2]))
    else:  # KIND_JERK
        j = jerk(seg_a, tau, sa[1], sa[2])
        phase = seg_a.phase0 + seg_a.om * tau
        snap = -seg_a.Q * seg_a.om * seg_a.om * ti.cos(phase) - seg_a.c * j - seg_a.k * sa[2]
        out = Vec3(j, snap, 0.0)
    return out
