"""The settling rule of the ``"auto"`` transient: when has an instance found its attractor?

README, *Settling: the auto transient*. After every forcing period ``n`` the integrator
hands the stroboscopic state ``s_n = (mode, x1, y1, x2, y2)`` and the range of ``x1`` over
that period to a :class:`SettlingTracker`, which compares ``s_n`` with ``s_{n-q}`` for
``q = 1 .. q_max``:

    m_q(n) = max(|x1_n - x1_{n-q}| / P, |x2_n - x2_{n-q}| / P,
                 |y1_n - y1_{n-q}| / V, |y2_n - y2_{n-q}| / V)   (inf if the modes differ)

with the running scales ``P = max(r, 1e-12 max(|x1_n|, |x2_n|), tiny)`` and
``V = max(Omega r, 1e-12 max(|y1_n|, |y2_n|), tiny)``, where ``r`` is the range of ``x1``
over the last ``q_max`` forcing periods (detection-grid and event values). These are the
scales of the classifier's periodicity test (:mod:`wedgemc.classify.attractors`: the
range of the continuous motion over the window), taken over the most recent periods
instead of the future window, and from grid samples, which can only make them smaller.
So the rule is never laxer than the classifier: once an instance has settled on ``q``, its
record window (which starts right there, and on a contracting orbit only gets closer) is
classified ``periodic`` with ``q`` or a divisor of it.

Settled on ``q`` when ``m_q <= SETTLE_FRACTION * periodicity_tol`` for :func:`confirmation_periods` ``(q) =
max(2 q, 4)`` consecutive periods (``3 q`` states: every phase of the cycle repeats at
least twice); the smallest such ``q`` that completes its confirmation first wins. One
exception keeps the rule from settling on a multiple of the true period: an orbit that
spirals into a period-``d`` orbit (complex multipliers turning by about ``2 pi d / q``)
repeats sooner at lag ``q`` than at lag ``d``. So ``q`` is deferred while a proper divisor
``d`` of it still contracts: ``m_d(n) <= DIVISOR_WATCH * tol`` and the block maxima of
``m_d`` (below) still fall, the last completed one below :data:`DIVISOR_BLOCK_DECAY` times
the one before (presumed before two blocks are complete). A genuine period-``q`` orbit has
steady block maxima of ``m_d`` and settles after at most two blocks.

Contraction. The periods are cut into blocks of :attr:`SettlingRule.block_length`
(``max(q_max, ceil(max_periods / 40))``); for each ``q`` the largest ``m_q`` of each
block is kept for the last :data:`HISTORY_BLOCKS` blocks. The mismatch at ``q`` *decays
geometrically* when those block maxima are finite, strictly decreasing, fall by at least
:data:`MIN_TOTAL_DECAY` overall, and no block decays less than half as fast (in log) as the
average (:func:`geometric_decay`). Its per-period factor is
``(M_last / M_first) ** (1 / (B (k - 1)))``. Chaotic and quasi-periodic motion gives
block maxima that stay put, so it is rarely taken for a slow transient: only when its kept
block maxima happen to fall strictly and steadily (independent random states do so about
once in 1000 sequences, ``tests/reference/test_settling.py``), and then the row ends
``converging``, never ``periodic`` (that needs the tolerance itself).

No decay: an early end. Once :data:`NO_DECAY_BLOCKS` blocks are complete, the transient
ends at the first completed block after which the mismatch may decay at no ``q``
(:func:`mismatch_falls` false for every ``q``: the last :data:`FALL_BLOCKS` block maxima
do not both strictly decrease and fall by :data:`NO_DECAY_FALL`). The instance is then
recorded from there, as at ``max_periods``. This is the complement of a looser decay test
than the one of ``converging`` (fewer blocks, no per-block share, a smaller total fall):
every ``q`` that would count as decaying geometrically also falls, so a slow transient is
run on; the block maxima of a chaotic or quasi-periodic orbit's mismatch stay near the
attractor's extent and do not keep falling, and repeated mode changes (``inf``) never fall.

Memory is fixed per instance: ``2 q_max + 1`` states, ``q_max`` per-period ranges, one run
length and ``HISTORY_BLOCKS + 1`` block maxima per ``q``; every step is a loop over ``q``
with no allocation, so a kernel can run exactly this per thread. This module imports only
NumPy, by design.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "HISTORY_BLOCKS", "MIN_CONFIRMATION", "MIN_TOTAL_DECAY", "NO_DECAY_BLOCKS", "SettlingOutcome", "SettlingRule",
    "SettlingTracker", "confirmation_periods", "geometric_decay", "mismatch_falls",
]

#: A divisor's mismatch below this many tolerances that still decreases defers a multiple.
DIVISOR_WATCH = 1e4
#: A divisor still decreases while its last block maximum is below this fraction of the one before
#: (on a period-q orbit the block maxima of m_d agree to about 2 tol / m_d).
DIVISOR_BLOCK_DECAY = 0.99
#: The confirmation counts periods with m_q below this fraction of the tolerance: a decaying
#: mismatch oscillates (complex multipliers), and the record window after it must stay below tol.
SETTLE_FRACTION = 0.1
#: Shortest confirmation window, in forcing periods.
MIN_CONFIRMATION = 4
#: Block maxima of the mismatch kept per candidate period.
HISTORY_BLOCKS = 6
#: Blocks per ``max_periods``: the block length is ``ceil(max_periods / BLOCKS_PER_CAP)``.
BLOCKS_PER_CAP = 40
#: The kept block maxima must fall at least by this factor to count as a geometric decay.
MIN_TOTAL_DECAY = 0.9
#: Completed blocks before a transient may end for lack of decay (``NO_DECAY_BLOCKS / BLOCKS_PER_CAP``
#: of ``max_periods``, when ``max_periods / 40 >= q_max``).
NO_DECAY_BLOCKS = 12
#: The last this many block maxima decide whether a mismatch may still decay (:func:`mismatch_falls`)...
FALL_BLOCKS = 4
#: ... and they must fall at least by this factor (looser than MIN_TOTAL_DECAY over HISTORY_BLOCKS).
NO_DECAY_FALL = 0.97
#: Every block must decay at least this fraction (in log) of the average decay.
MIN_BLOCK_DECAY_SHARE = 0.5
# Floors of the scales, as in the classifier (a constant coordinate compares equal).
_RELATIVE_FLOOR = 1e-12
_ABSOLUTE_FLOOR = float(np.finfo(float).tiny)


def confirmation_periods(q: int) -> int:
    """Consecutive periods with ``m_q <= tol`` that confirm period ``q``: ``max(2 q, 4)``."""
    return max(2 * int(q), MIN_CONFIRMATION)


def geometric_decay(maxima: np.ndarray) -> float:
    """Per-block decay ratio of a sequence of block maxima, or NaN if it does not decay.

    Parameters
    ----------
    maxima
        Block maxima of the mismatch, oldest first (at least 3 for a verdict).

    Returns
    -------
    float
        ``(M_last / M_first) ** (1 / (k - 1))`` when the maxima are finite and positive,
        strictly decreasing, fall by at least :data:`MIN_TOTAL_DECAY` overall and every
        ratio ``M_{i+1} / M_i`` is at most ``mean_ratio ** MIN_BLOCK_DECAY_SHARE``;
        otherwise NaN.
    """
    m = np.asarray(maxima, dtype=float)
    if m.size < 3 or not np.all(np.isfinite(m)) or not np.all(m > 0.0):
        return math.nan
    ratios = m[1:] / m[:-1]
    total = m[-1] / m[0]
    if not np.all(ratios < 1.0) or total > MIN_TOTAL_DECAY:
        return math.nan
    mean_ratio = total ** (1.0 / ratios.size)
    if np.any(ratios > mean_ratio ** MIN_BLOCK_DECAY_SHARE):
        return math.nan
    return float(mean_ratio)


def mismatch_falls(maxima: np.ndarray) -> bool:
    """Whether the mismatch may still decay: the last :data:`FALL_BLOCKS` kept block maxima
    (oldest first) strictly decrease and the last is at most :data:`NO_DECAY_FALL` times the
    first of them; also true while any is missing (NaN), so no early end.

    ``inf`` (modes differ) repeated never falls; a finite maximum after an ``inf`` does. A
    sequence that :func:`geometric_decay` accepts always falls (its last three ratios multiply
    to at most ``MIN_TOTAL_DECAY ** 0.3 < NO_DECAY_FALL``)."""
    m = np.asarray(maxima, dtype=float)[-FALL_BLOCKS:]
    if m.size < FALL_BLOCKS or np.any(np.isnan(m)):
        return True
    return bool(np.all(m[1:] < m[:-1]) and m[-1] <= NO_DECAY_FALL * m[0])


@dataclass(frozen=True)
class SettlingRule:
    """Constants of the rule for one instance.

    Attributes
    ----------
    max_period
        ``q_max``: the largest period compared, ``min(classify.max_period,
        record_periods // 2)`` (the classifier finds no period above ``R // 2``).
    tol
        ``classify.periodicity_tol``.
    max_periods
        Cap of the transient (``integrate.max_periods``).
    omega
        Forcing frequency (the velocity scale is ``Omega`` times the position range).
    """

    max_period: int
    tol: float
    max_periods: int
    omega: float

    def __post_init__(self) -> None:
        if self.max_period < 1:
            raise ValueError(f"`max_period` = {self.max_period!r} is not allowed: expected an integer >= 1.")
        if not 0.0 < self.tol < 1.0:
            raise ValueError(f"`tol` = {self.tol!r} is not allowed: expected a tolerance in (0, 1).")

    @classmethod
    def for_instance(cls, max_period: int, record_periods: int, tol: float, max_periods: int,
                     omega: float) -> "SettlingRule":
        """The rule with ``q_max = min(max_period, record_periods // 2)``."""
        return cls(min(int(max_period), int(record_periods) // 2), float(tol), int(max_periods), float(omega))

    @property
    def block_length(self) -> int:
        """Periods per block of the contraction estimate: ``max(q_max, ceil(max_periods / 40))``."""
        return max(self.max_period, -(-self.max_periods // BLOCKS_PER_CAP))


@dataclass(frozen=True)
class SettlingOutcome:
    """What the rule says about one transient.

    Attributes
    ----------
    settled
        The states repeated with ``period`` over a confirmation window.
    period
        The settled ``q`` (0 unless settled).
    transient_used
        Forcing periods integrated before the record window.
    contraction
        Per-period decay factor of the mismatch at the best ``q`` (the settled one, or the
        decaying one closest to the tolerance); NaN where no geometric decay was seen.
    best_period
        That ``q`` (0 if none).
    periods_needed
        For an unsettled, decaying instance: estimated further periods until it would
        settle (mismatch reaching the tolerance plus the confirmation window); else 0.
    """

    settled: bool
    period: int
    transient_used: int
    contraction: float
    best_period: int
    periods_needed: int

    @property
    def decaying(self) -> bool:
        """Unsettled, but the mismatch at some ``q`` decays geometrically: ``converging``."""
        return not self.settled and math.isfinite(self.contraction)


class SettlingTracker:
    """The per-instance state of the rule (fixed-size arrays; see the module docstring)."""

    def __init__(self, rule: SettlingRule) -> None:
        self.rule = rule
        q_max = rule.max_period
        self.size = 2 * q_max + 1
        self.modes = np.zeros(self.size, np.int64)  # ring of the last 2 q_max + 1 states
        self.states = np.zeros((self.size, 4))
        self.lows = np.zeros(q_max)  # ring of the per-period x1 ranges
        self.highs = np.zeros(q_max)
        self.runs = np.zeros(q_max + 1, np.int64)  # index q: consecutive periods with m_q <= tol
        self.block_max = np.zeros(q_max + 1)  # index q: largest m_q of the current block
        self.history = np.full((q_max + 1, HISTORY_BLOCKS), math.nan)  # completed block maxima, oldest first
        self.blocks = 0  # completed blocks
        self.last = np.full(q_max + 1, math.nan)  # m_q of the latest state
        self.n = -1  # index of the latest state
        self.period = 0  # settled q
        self.stalled = False  # no decay at any q after NO_DECAY_BLOCKS blocks: the transient ends

    @property
    def settled(self) -> bool:
        return self.period > 0

    @property
    def done(self) -> bool:
        """Settled, or stalled (no decay at any ``q``, see the module docstring): the transient ends."""
        return self.settled or self.stalled

    def observe(self, mode: int, x1: float, y1: float, x2: float, y2: float, x1_low: float,
                x1_high: float) -> bool:
        """Add the state ``s_n`` at the end of period ``n`` (``n = 0``: the initial state).

        ``x1_low, x1_high`` bound ``x1`` over forcing period ``n - 1`` (for ``n = 0``: pass
        ``x1`` twice). Returns whether the instance has settled (it stays settled).
        """
        rule, q_max = self.rule, self.rule.max_period
        self.n += 1
        n = self.n
        slot = n % self.size
        self.modes[slot] = int(mode)
        self.states[slot] = (x1, y1, x2, y2)
        self.lows[n % q_max], self.highs[n % q_max] = x1_low, x1_high
        kept = min(n + 1, q_max)
        x1_range = float(self.highs[:kept].max() - self.lows[:kept].min())
        pos = max(x1_range, _RELATIVE_FLOOR * max(abs(x1), abs(x2)), _ABSOLUTE_FLOOR)
        vel = max(rule.omega * x1_range, _RELATIVE_FLOOR * max(abs(y1), abs(y2)), _ABSOLUTE_FLOOR)
        for q in range(1, min(n, q_max) + 1):
            m = self.mismatch(n, q, pos, vel)
            self.last[q] = m
            self.runs[q] = self.runs[q] + 1 if m <= SETTLE_FRACTION * rule.tol else 0
            self.block_max[q] = max(self.block_max[q], m)
            if self.period == 0 and self.runs[q] >= confirmation_periods(q) and not self.divisor_contracts(n, q, pos, vel):
                self.period = q
        if n > 0 and n % rule.block_length == 0:
            self.history[:, :-1] = self.history[:, 1:]
            self.history[:, -1] = self.block_max
            self.block_max[:] = 0.0
            self.blocks += 1
            if self.period == 0 and self.blocks >= NO_DECAY_BLOCKS:
                self.stalled = not any(mismatch_falls(self.history[q]) for q in range(1, q_max + 1))
        return self.settled

    def mismatch(self, n: int, q: int, pos: float, vel: float) -> float:
        """``m_q(n)``: scaled distance of ``s_n`` from ``s_{n-q}`` (both in the ring), inf if the modes differ."""
        later, earlier = n % self.size, (n - q) % self.size
        if self.modes[earlier] != self.modes[later]:
            return math.inf
        a, b = self.states[later], self.states[earlier]
        m = max(abs(a[0] - b[0]) / pos, abs(a[2] - b[2]) / pos, abs(a[1] - b[1]) / vel, abs(a[3] - b[3]) / vel)
        return m if m == m else math.inf  # NaN (a diverging state) never agrees

    def divisor_contracts(self, n: int, q: int, pos: float, vel: float) -> bool:
        """Whether a proper divisor ``d`` of ``q`` is still contracting (module docstring)."""
        for d in range(1, q):
            if q % d == 0 and n - q - d >= 0:
                if self.last[d] <= DIVISOR_WATCH * self.rule.tol and self.block_decays(d):
                    return True
        return False

    def block_decays(self, d: int) -> bool:
        """The block maxima of ``m_d`` still fall (the last completed one below
        :data:`DIVISOR_BLOCK_DECAY` times the one before); unknown, so presumed, before two blocks.

        Block maxima, not ``m_d(n)`` against ``m_d(n - q)``: once ``m_q <= tol`` the two differ
        by at most ``2 tol``, so single values cannot tell a slow spiral from a period-``q`` orbit."""
        if self.blocks < 2:
            return True
        return bool(self.history[d, -1] < DIVISOR_BLOCK_DECAY * self.history[d, -2])

    def outcome(self) -> SettlingOutcome:
        """The verdict at the current state (call it when the transient ends)."""
        rule = self.rule
        kept = min(self.blocks, HISTORY_BLOCKS)
        per_block = rule.block_length
        best_q, best_factor, best_needed = 0, math.nan, 0
        candidates = [self.period] if self.settled else range(1, rule.max_period + 1)
        for q in candidates:
            # Blocks before period q hold no comparison at q (their maximum is 0): skipped.
            maxima = self.history[q, HISTORY_BLOCKS - kept:]
            ratio = geometric_decay(maxima[maxima > 0.0])
            if not math.isfinite(ratio):
                continue
            factor = ratio ** (1.0 / per_block)
            since = self.n - self.blocks * per_block  # periods since the last completed block
            needed = max(0, math.ceil(math.log(SETTLE_FRACTION * rule.tol / maxima[-1]) / math.log(factor)) - since)
            needed += confirmation_periods(q)
            if best_q == 0 or needed < best_needed:
                best_q, best_factor, best_needed = q, factor, needed
        return SettlingOutcome(
            settled=self.settled, period=self.period, transient_used=max(self.n, 0), contraction=best_factor,
            best_period=best_q if best_q else self.period, periods_needed=0 if self.settled else best_needed,
        )

