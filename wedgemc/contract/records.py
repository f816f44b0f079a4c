"""Record layouts: what an engine hands to the classifier, by name.

An engine integrates a batch of instances and fills :class:`WindowRecords` (NumPy
arrays, one row per instance); :mod:`wedgemc.classify.batch` reads them by the names
defined here and never sees the engine. The integer values are stored in kernel arrays,
so they are part of the contract and must never be renumbered.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from wedgemc.contract.status import Mode

__all__ = [
    "Accumulator", "EVENT_FIELDS", "EventField", "Extreme", "KERNEL_LABEL_PENDING", "KernelFlag", "LABEL_PENDING",
    "MAPPING_LABELS", "MappingLabel", "N_ACCUMULATORS", "N_EVENT_FIELDS", "N_EXTREMES", "N_FLAGS", "N_LABELS",
    "N_SETTLING_FIELDS", "PACK_BASE", "PerPeriodField", "SettlingField", "SettlingRecords", "StartKind",
    "WindowRecords", "mapping_label", "mapping_period", "pack_mapping",
]

class MappingLabel(IntEnum):
    """Label of a mapping, the motion between two consecutive events (README, *Mapping labels*).

    The values are the labels of the structure notation (``P_{65^n 43}``) and of the kernel's
    records; the dissertation's names are P0 .. P6 (7 is not named there).
    """

    STUCK = 0                     #: STUCK, from a stuck onset to the release or separation (P0)
    STICK_UP = 1                  #: STICK moving up, ending at zero velocity (P1)
    STICK_DOWN = 2                #: STICK moving down from zero velocity or release, ending at zero velocity (P2)
    STICK_UP_SEPARATING = 3       #: STICK moving up, ending at separation (P3)
    FREE_AFTER_SEPARATION = 4     #: FREE from a separation (or a non-impact initial state) to the first impact (P4)
    FREE_AFTER_IMPACT = 5         #: FREE from an impact to the next impact, the chatter mapping (P5)
    STICK_DOWN_AFTER_CAPTURE = 6  #: STICK moving down from a capture, ending at zero velocity (P6)
    STICK_DOWN_SEPARATING = 7     #: STICK moving down, ending at separation (any start)

    @property
    def mode(self) -> Mode:
        """Contact mode of the mapping."""
        if self is MappingLabel.STUCK:
            return Mode.STUCK
        return Mode.FREE if self in (MappingLabel.FREE_AFTER_SEPARATION, MappingLabel.FREE_AFTER_IMPACT) else Mode.STICK

    @property
    def direction(self) -> int:
        """Direction of the wedge motion of a STICK mapping (+1 up, -1 down); 0 otherwise."""
        if self.mode != Mode.STICK:
            return 0
        return +1 if self in (MappingLabel.STICK_UP, MappingLabel.STICK_UP_SEPARATING) else -1


#: Mapping labels 0..7 as plain ints; a mapping's label is one of these.
MAPPING_LABELS: tuple[int, ...] = tuple(int(label) for label in MappingLabel)
N_LABELS = len(MAPPING_LABELS)
#: Label of a STICK mapping whose end (and so its label) is not known yet, in Python records.
LABEL_PENDING = -1
#: The same in kernel records (an unsigned 4-bit slot of a packed mapping).
KERNEL_LABEL_PENDING = 15
#: A packed mapping is ``(window_period + 1) * PACK_BASE + label``: labels fit below the base,
#: and mappings that started before the window (period -1) pack to ``0 .. PACK_BASE - 1``.
PACK_BASE = 16


def pack_mapping(window_period, label):
    """The packed value of a mapping starting in forcing period ``window_period`` of the window."""
    return (np.asarray(window_period) + 1) * PACK_BASE + np.asarray(label)


def mapping_period(packed):
    """Window period a packed mapping starts in (-1: before the window)."""
    return np.asarray(packed) // PACK_BASE - 1


def mapping_label(packed):
    """Label of a packed mapping."""
    return np.asarray(packed) % PACK_BASE


class StartKind(IntEnum):
    """What started a mapping (the event at its start)."""

    INITIAL = 0
    IMPACT = 1
    CAPTURE = 2
    SEPARATION = 3
    ZERO_VELOCITY = 4
    RELEASE = 5

    @property
    def label(self) -> str:
        return self.name.lower()


class KernelFlag(IntEnum):
    """Columns of the per-instance flag record (int32)."""

    DIVERGED = 0       #: the state diverged (bound or non-finite)
    OVERFLOW = 1       #: the event budget of a forcing period was exhausted
    WINDOW_LABEL = 2   #: label of the mapping in force at the window start
    MAPPINGS = 3       #: mappings started in and since the window (the ring's write count)
    EVENTS = 4         #: window events recorded
    EVENTS_LOST = 5    #: 1 when window events did not fit the event record
    CLOSED_FORMS = 6   #: closed-form evaluations (one segment at one time) over the whole run


N_FLAGS = len(KernelFlag)


class Accumulator(IntEnum):
    """Columns of the per-forcing-period accumulators of the record window (float64)."""

    STUCK = 0       #: STUCK time in the period
    STICK = 1       #: STICK time in the period
    IMPACTS = 2     #: impacts
    WORK_UP = 3     #: friction work on upward wedge motion
    WORK_DOWN = 4   #: friction work on downward wedge motion


N_ACCUMULATORS = len(Accumulator)


class Extreme(IntEnum):
    """Columns of the per-instance extremes over the record window (float64)."""

    X1_MIN = 0
    X1_MAX = 1
    ACCEL1_MIN = 2
    ACCEL1_MAX = 3


N_EXTREMES = len(Extreme)

#: Fields of one recorded switching event, in record order.
EVENT_FIELDS: tuple[str, ...] = ("t", "kind", "label", "x1", "y1", "x2", "y2", "N", "y1_pre", "y2_pre", "period")
N_EVENT_FIELDS = len(EVENT_FIELDS)
EventField = IntEnum("EventField", {name.upper(): i for i, name in enumerate(EVENT_FIELDS)})
EventField.__doc__ = "Columns of an event record (:data:`EVENT_FIELDS`)."


class SettlingField(IntEnum):
    """Columns of the per-instance settling record of an ``"auto"`` transient (int32).

    README, *Settling: the auto transient*; the fields of
    :class:`wedgemc.reference.settling.SettlingTracker` that the verdict needs."""

    STATES_SEEN = 0      #: index ``n`` of the latest stroboscopic state the rule saw
    BLOCKS = 1           #: completed blocks of the contraction estimate
    SETTLED_PERIOD = 2   #: the ``q`` the instance settled on (0: not settled)
    TRANSIENT_USED = 3   #: first period of the record window (forcing periods before it)


N_SETTLING_FIELDS = len(SettlingField)


class PerPeriodField(IntEnum):
    """Columns of the settling rule's per-candidate-period record (float64, one row per ``q``)."""

    RUN = 0        #: consecutive periods with ``m_q <= tol``
    BLOCK_MAX = 1  #: largest ``m_q`` of the current block
    LAST = 2       #: latest ``m_q``
    HISTORY = 3    #: first of the completed block maxima, oldest first (the rest follow)


@dataclass
class SettlingRecords:
    """What the settling rule leaves per instance (first ``n`` rows valid).

    Attributes
    ----------
    fields
        ``(n, N_SETTLING_FIELDS)`` int32, columns :class:`SettlingField`.
    per_period
        ``(n, q_max + 1, HISTORY + blocks kept)`` float64, columns :class:`PerPeriodField`
        (row ``q``; row 0 unused).
    """

    fields: np.ndarray
    per_period: np.ndarray


@dataclass
class WindowRecords:
    """What an engine records per instance over the record window (first ``n`` rows valid).

    Attributes
    ----------
    strobe_mode, strobe_state
        ``(n, R + 1)`` modes (:class:`~wedgemc.contract.status.Mode`) and ``(n, R + 1, 4)``
        states ``x1 y1 x2 y2`` at the stroboscopic instants of the window.
    accumulators
        ``(n, R, N_ACCUMULATORS)``, columns :class:`Accumulator`.
    extremes
        ``(n, N_EXTREMES)``, columns :class:`Extreme`.
    flags
        ``(n, N_FLAGS)`` int32, columns :class:`KernelFlag`.
    mappings
        ``(n, capacity)`` ring of packed mappings (:func:`pack_mapping`); write count in
        ``flags[:, KernelFlag.MAPPINGS]``.
    histogram
        ``(n, N_LABELS)`` counts of every window mapping's label (never forgets).
    events
        ``(n, event_capacity, N_EVENT_FIELDS)`` event records, columns :class:`EventField`.
    settling
        The settling rule's record of an ``"auto"`` transient (``None``: a fixed transient).
    """

    n: int
    strobe_mode: np.ndarray
    strobe_state: np.ndarray
    accumulators: np.ndarray
    extremes: np.ndarray
    flags: np.ndarray
    mappings: np.ndarray
    histogram: np.ndarray
    events: np.ndarray
    settling: SettlingRecords | None = None
