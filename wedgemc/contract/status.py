"""Per-instance status, mode and event codes.

Kernels never raise: every per-instance outcome is an integer code that travels in a
fixed-size array and is turned into a string only when the instance row is written.
The integer values are part of the engine/classifier contract (they are stored in
Taichi fields and NumPy records), so they must never be renumbered.
"""

from __future__ import annotations

from enum import IntEnum

__all__ = ["EventKind", "Mode", "Status", "status_label"]


class Status(IntEnum):
    """Outcome of one instance (README, *Statuses and structures*; the ``status`` column).

    Attributes
    ----------
    PERIODIC
        A stroboscopic period ``p <= max_period`` was found.
    APERIODIC
        No period, and no sign of convergence: with the ``"auto"`` transient, no geometric
        decay of the stroboscopic mismatch within ``max_periods`` (chaotic or
        quasi-periodic, or of a period above ``max_period``); with a fixed transient it
        may also be a slow transient.
    NO_MOTION
        STUCK for the whole record window (the dissertation's "NM").
    DIVERGED
        Non-finite or unbounded states.
    UNCONVERGED
        No period yet, but the last state repeats an earlier one (still converging), or the
        event budget per forcing period was exceeded.
    CONVERGING
        ``"auto"`` transient only: not settled at ``max_periods``, but the mismatch at some
        period decays geometrically (a slow transient towards a periodic attractor; see
        the ``contraction`` and ``status_reason`` columns).
    """

    PERIODIC = 0
    APERIODIC = 1
    NO_MOTION = 2
    DIVERGED = 3
    UNCONVERGED = 4
    CONVERGING = 5

    @property
    def label(self) -> str:
        """The string written to the ``status`` column, e.g. ``"no_motion"``."""
        return self.name.lower()


def status_label(code: int) -> str:
    """The ``status`` string of an integer status code.

    Parameters
    ----------
    code
        One of the values of :class:`Status` (a plain ``int`` from a kernel array is fine).

    Returns
    -------
    str
        ``"periodic"``, ``"aperiodic"``, ``"no_motion"``, ``"diverged"``, ``"unconverged"`` or
        ``"converging"``.

    Raises
    ------
    ValueError
        If ``code`` is not a status code (a programming error, not a per-instance failure).
    """
    return Status(int(code)).label


class Mode(IntEnum):
    """Contact mode of the bolster/wedge pair (README, *Forces and modes*), as stored in stroboscopic records.

    Attributes
    ----------
    FREE
        Bodies move independently (``z > 0`` or separating).
    STICK
        Bolster and wedges move together with wall friction acting on the wedges.
    STUCK
        STICK with ``y = 0`` held by wall friction.
    """

    FREE = 0
    STICK = 1
    STUCK = 2

    @property
    def label(self) -> str:
        """Lower-case name, e.g. ``"stick"``."""
        return self.name.lower()


# One-letter event codes of README, *Events and transitions* (``code`` column of event tables).
_EVENT_CODES = ("I", "C", "Z", "L", "S")


class EventKind(IntEnum):
    """Kind of a switching event (README, *Events and transitions*).

    Attributes
    ----------
    IMPACT
        ``z`` reaches 0 with ``v < 0``; listed with post-impact velocities (code ``I``).
    CAPTURE
        Stick onset after an impact (code ``C``), listed at the same instant as its impact.
    ZERO_VELOCITY
        ``y`` reaches 0 in STICK, a passage or the onset of STUCK (code ``Z``).
    RELEASE
        End of STUCK into STICK (code ``L``).
    SEPARATION
        Stick vanishing (``N = 0``) into FREE (code ``S``).
    """

    IMPACT = 0
    CAPTURE = 1
    ZERO_VELOCITY = 2
    RELEASE = 3
    SEPARATION = 4

    @property
    def label(self) -> str:
        """The ``kind`` string of event tables, e.g. ``"zero_velocity"``."""
        return self.name.lower()

    @property
    def code(self) -> str:
        """The one-letter ``code`` of event tables: ``I``, ``C``, ``Z``, ``L`` or ``S``."""
        return _EVENT_CODES[self.value]
