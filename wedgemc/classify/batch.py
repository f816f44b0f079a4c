"""Kernel records of a whole batch -> instance columns, vectorised over the rows.

:func:`classify_records` computes, for every row of a batch of kernel records (the
fixed-size arrays of :class:`wedgemc.engine.ensemble.BatchRecords`), exactly what
:func:`wedgemc.engine.ensemble.classify_row` computes for one row through
:func:`wedgemc.classify.attractors.classify_instance` -- which stays the reference, and the
path of the pure-Python integrator. Everything numeric (scales, status, period, window
statistics, stuck-proneness) is done with NumPy over all rows at once; only the strings
are built per *distinct* word (or label histogram), with the memoised builders of
:mod:`wedgemc.classify.words`, because a batch has very few distinct words.

Equality with the per-row path: every float is computed with the same IEEE operations in
the same order, so the columns are identical to the last bit. In particular the window
sums are NumPy sums over C-contiguous rows of the same length, which use the same
pairwise summation as the per-row 1-D sums, and ``max``/``min`` of Python are replaced by
``np.where`` comparisons with the same NaN and signed-zero behaviour.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np

from wedgemc.classify.attractors import (
    _ABSOLUTE_FLOOR, _RELATIVE_FLOOR, INSTANCE_COLUMNS, NO_MOTION_STRUCTURE, STROBE_COLUMNS, STUCK_LABEL,
    strobe_centroid,
)
from wedgemc.classify.words import canonical_structure, label_histogram, structure_family
from wedgemc.contract.records import PACK_BASE, Accumulator, Extreme, KernelFlag, MappingLabel
from wedgemc.contract.status import Mode, Status

__all__ = ["BATCH_COLUMNS", "classify_records"]

#: Keys of the dict returned by :func:`classify_records`: those of the per-row classifier.
BATCH_COLUMNS: tuple[str, ...] = INSTANCE_COLUMNS

# Rows per block of the period search: bounds the temporary (rows, R + 1, 4) arrays to a
# few tens of MB even for batches of 65536 rows and long record windows.
_CHUNK_ROWS = 4096
# Word labels are 0..15 (packed % 16); this pads the compacted word matrix.
_PAD = 255


def _pymax(a: np.ndarray, b: Any) -> np.ndarray:
    """Elementwise Python ``max(a, b)``: ``b`` only if ``b > a`` (so NaN and -0.0 behave alike)."""
    return np.where(b > a, b, a)


def _scales(state: np.ndarray, extremes: np.ndarray, forcing_periods: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-row ``(pos, vel)`` of ``_normalised``, i.e. ``max(state_scales(...), tiny)``.

    Mirrors :func:`classify_instance` (position range ``x1_max - x1_min`` when finite,
    velocity range ``Omega * pos``) followed by :func:`state_scales`; rows must be finite.
    """
    ptp = state.max(axis=1) - state.min(axis=1)
    peak = np.abs(state).max(axis=1)
    x1_range = extremes[:, Extreme.X1_MAX] - extremes[:, Extreme.X1_MIN]
    pos_range = np.where(np.isfinite(x1_range), x1_range, 0.0)
    omega = 2.0 * np.pi / forcing_periods
    vel_range = omega * pos_range
    # ``pos_range or 0.0`` in state_scales: a (signed) zero becomes +0.0.
    pos_range = np.where(pos_range == 0.0, 0.0, pos_range)
    vel_range = np.where(vel_range == 0.0, 0.0, vel_range)
    pos = _pymax(_pymax(ptp[:, 0], ptp[:, 2]), pos_range)
    vel = _pymax(_pymax(ptp[:, 1], ptp[:, 3]), vel_range)
    pos = _pymax(_pymax(pos, _RELATIVE_FLOOR * _pymax(peak[:, 0], peak[:, 2])), _ABSOLUTE_FLOOR)
    vel = _pymax(_pymax(vel, _RELATIVE_FLOOR * _pymax(peak[:, 1], peak[:, 3])), _ABSOLUTE_FLOOR)
    # _normalised floors once more before multiplying by the tolerance.
    return _pymax(pos, _ABSOLUTE_FLOOR), _pymax(vel, _ABSOLUTE_FLOOR)


def _period_and_converging(
    mode: np.ndarray, state: np.ndarray, pos: np.ndarray, vel: np.ndarray, max_period: int, tol: float
) -> tuple[np.ndarray, np.ndarray]:
    """``detect_period`` and ``is_still_converging`` for finite rows, vectorised.

    Two states agree iff their modes are equal and every coordinate divided by
    ``tol * scale`` differs by at most 1 (the per-row code encodes the mode as ``4 * mode``
    in the same max-reduction, which is the same test). The last-state test of
    ``is_still_converging`` at lag ``q`` is also a necessary condition for period ``q``,
    so the full all-pairs test runs only on the rows that pass it and have no smaller
    period yet -- most aperiodic rows never reach it.
    """
    n_rows, n_states = mode.shape
    last = n_states - 1
    period = np.zeros(n_rows, np.int64)
    converging = np.zeros(n_rows, bool)
    q_conv = min(int(max_period), last)
    q_max = min(int(max_period), last // 2)
    if q_conv < 1 or n_rows == 0:
        return period, converging
    divisor = np.maximum(np.stack([tol * pos, tol * vel, tol * pos, tol * vel], axis=1), _ABSOLUTE_FLOOR)[:, None, :]
    # Huge states over tiny scales overflow to inf (and inf - inf is NaN); "<= 1" fails for
    # both, as in the per-row code, so the warnings are noise.
    with np.errstate(over="ignore", invalid="ignore"):
        norm = state / divisor
        lags = last - np.arange(1, q_conv + 1)
        diff = np.abs(norm[:, lags, :] - norm[:, last : last + 1, :])
        last_ok = (diff <= 1.0).all(axis=2) & (mode[:, lags] == mode[:, last : last + 1])
        converging = last_ok.any(axis=1)
        undecided = np.ones(n_rows, bool)
        for q in range(1, q_max + 1):
            rows = np.flatnonzero(undecided & last_ok[:, q - 1])
            if rows.size == 0:
                continue
            sub = norm[rows]
            ok = (np.abs(sub[:, q:] - sub[:, :-q]) <= 1.0).all(axis=(1, 2))
            ok &= (mode[rows, q:] == mode[rows, :-q]).all(axis=1)
            hit = rows[ok]
            period[hit] = q
            undecided[hit] = False
    return period, converging


def _time_ordered_ring(mappings: np.ndarray, count: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Packed ring entries in time order, as ``window_mappings`` reads them.

    Returns ``(packed, valid)``, each ``(rows, capacity)``: entry ``j`` is the ``j``-th
    oldest remembered mapping, ``valid`` marks ``j < min(count, capacity)``. Only rows whose
    ring has wrapped (``count > capacity``) need reordering: a roll by ``count % capacity``.
    """
    capacity = mappings.shape[1]
    packed = np.array(mappings, copy=True)
    j = np.arange(capacity)
    wrapped = np.flatnonzero(count > capacity)
    if wrapped.size:
        slots = (count[wrapped] % capacity)[:, None] + j
        slots %= capacity
        packed[wrapped] = np.take_along_axis(packed[wrapped], slots, axis=1)
    return packed, j < np.minimum(count, capacity)[:, None]


def _first_true(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row: whether ``mask`` has a True, and the column of the first one (0 if none)."""
    return mask.any(axis=1), mask.argmax(axis=1)


def _last_true(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row: whether ``mask`` has a True, and the column of the last one."""
    width = mask.shape[1]
    return mask.any(axis=1), width - 1 - mask[:, ::-1].argmax(axis=1)


def _group_rows(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distinct rows of a 2-D array: ``(representatives, inverse)``, first-seen order.

    Hashes each row's bytes in a dict: with few distinct rows this is much faster than
    ``np.unique(axis=0)``, whose sort compares the long rows of chatter words.
    """
    matrix = np.ascontiguousarray(matrix)
    keys = matrix.view(np.dtype((np.void, matrix.dtype.itemsize * matrix.shape[1]))).ravel().tolist()
    index: dict[bytes, int] = {}
    inverse = np.fromiter((index.setdefault(key, len(index)) for key in keys), np.int64, len(keys))
    first = np.zeros(len(index), np.int64)
    first[inverse[::-1]] = np.arange(len(keys) - 1, -1, -1)
    return matrix[first], inverse


@lru_cache(maxsize=4096)
def _histogram_string(counts: tuple[int, ...]) -> str:
    """``label_histogram`` of the labels counted by the kernel's histogram (memoised)."""
    return label_histogram(np.repeat(np.arange(len(counts)), counts))


def _window_statistics(
    accumulators: np.ndarray, n_stat: np.ndarray, forcing_periods: np.ndarray, acc_index: dict[str, int]
) -> dict[str, np.ndarray]:
    """``attractors._window_statistics`` for every row (sums over the last ``n_stat`` periods).

    Rows are grouped by ``n_stat`` (a handful of values: ``R`` and ``(R // p) * p``) and
    each group is summed over a C-contiguous copy, so every row sees the same pairwise
    summation as the per-row ``values[-n:].sum()``.
    """
    n_rows = accumulators.shape[0]
    sums = {name: np.full(n_rows, np.nan) for name in acc_index}
    for n in np.unique(n_stat).tolist():
        if n <= 0:
            continue  # stays NaN, as in the per-row code
        rows = np.flatnonzero(n_stat == n)
        block = accumulators[rows, -n:, :]
        for name, k in acc_index.items():
            sums[name][rows] = np.ascontiguousarray(block[:, :, k]).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        duration = n_stat * forcing_periods
        out = {
            "n_impacts": sums["impacts"] / n_stat,
            "stuck_fraction": _clip01(sums["stuck"] / duration),
            "stick_fraction": _clip01(sums["stick"] / duration),
            "friction_work_up": sums["work_up"] / n_stat,
            "friction_work_down": sums["work_down"] / n_stat,
        }
    bad = n_stat <= 0
    for values in out.values():
        values[bad] = np.nan
    return out


def _clip01(values: np.ndarray) -> np.ndarray:
    # min(max(v, 0.0), 1.0) of the per-row code; NaN passes through, -0.0 stays -0.0.
    values = np.where(values < 0.0, 0.0, values)
    return np.where(values > 1.0, 1.0, values)


def classify_records(
    records: Any, record_periods: int, forcing_periods: np.ndarray, classify: Any
) -> dict[str, list]:
    """Instance columns of every row of a batch, vectorised (same values as ``classify_row``).

    Parameters
    ----------
    records
        A :class:`wedgemc.contract.records.WindowRecords` (first ``records.n`` rows are used):
        ``strobe_mode (n, R + 1)``, ``strobe_state (n, R + 1, 4)``, ``accumulators (n, R, 5)``,
        ``extremes (n, 4)``, ``flags (n, 6)``, ``mappings (n, C)`` (ring of
        ``(window_period + 1) * 16 + label``) and ``histogram (n, 8)``.
    record_periods
        ``R``.
    forcing_periods
        ``(n,)`` forcing periods ``T = 2 pi / Omega`` (s).
    classify
        :class:`wedgemc.contract.settings.ClassifySettings` (``max_period``, ``periodicity_tol``).

    Returns
    -------
    dict of list
        The keys of :data:`BATCH_COLUMNS`, one Python scalar per row (``word`` a tuple),
        equal -- floats to the last bit -- to what ``classify_row`` returns row by row:
        status precedence diverged > overflow (unconverged) > no_motion > periodic >
        unconverged > aperiodic; a periodic row whose last attractor period the ring has
        forgotten becomes unconverged (keeping its periodic window statistics and
        stuck-proneness, as ``classify_row`` does); non-periodic rows take the histogram
        and stuck-proneness from the kernel's never-forgetting label counters.
    """
    n = int(records.n)
    R = int(record_periods)
    mode = np.asarray(records.strobe_mode[:n])
    state = np.asarray(records.strobe_state[:n], dtype=float)
    acc = np.asarray(records.accumulators[:n], dtype=float)
    extremes = np.asarray(records.extremes[:n], dtype=float)
    flags = np.asarray(records.flags[:n])
    mappings = np.asarray(records.mappings[:n])
    histogram = np.asarray(records.histogram[:n])
    periods_t = np.asarray(forcing_periods, dtype=float)[:n]
    if mode.shape != (n, R + 1) or state.shape != (n, R + 1, 4):
        raise ValueError(f"records hold {mode.shape[1] - 1} record periods: expected record_periods = {R}.")
    capacity = mappings.shape[1]
    count = flags[:, KernelFlag.MAPPINGS].astype(np.int64)
    window_label = flags[:, KernelFlag.WINDOW_LABEL].astype(np.int64)

    # Status, in the precedence of attractor_status.
    finite = np.isfinite(state).all(axis=(1, 2))
    diverged = (flags[:, KernelFlag.DIVERGED] != 0) | ~finite
    overflow = ~diverged & (flags[:, KernelFlag.OVERFLOW] != 0)
    # Whether the ring still holds every window mapping (window_mappings' ``complete``):
    # when it has wrapped, its oldest entry (slot count % C) must predate the window.
    kept = np.minimum(count, capacity)
    oldest = mappings[np.arange(n), np.where(count > 0, count - kept, 0) % capacity].astype(np.int64) // PACK_BASE - 1
    complete = (count <= capacity) | ((kept > 0) & (oldest < 0))

    status = np.full(n, int(Status.APERIODIC), np.int64)
    status[diverged] = int(Status.DIVERGED)
    status[overflow] = int(Status.UNCONVERGED)
    undecided = ~diverged & ~overflow

    # no_motion needs "no window mapping in the ring": only STUCK-at-start rows look.
    maybe_stuck = np.flatnonzero(
        undecided & (mode[:, 0] == int(Mode.STUCK)) & complete & (window_label == MappingLabel.STUCK)
    )
    if maybe_stuck.size:
        packed, valid = _time_ordered_ring(mappings[maybe_stuck], count[maybe_stuck])
        # A window mapping has window period >= 0, i.e. packed >= 16.
        none_in_window = ~(valid & (packed >= PACK_BASE)).any(axis=1)
        stuck_rows = maybe_stuck[none_in_window]
        status[stuck_rows] = int(Status.NO_MOTION)
        undecided[stuck_rows] = False

    period = np.zeros(n, np.int64)
    for start in range(0, n, _CHUNK_ROWS):
        rows = np.flatnonzero(undecided[start : start + _CHUNK_ROWS]) + start
        if rows.size == 0:
            continue
        pos, vel = _scales(state[rows], extremes[rows], periods_t[rows])
        p, converging = _period_and_converging(
            mode[rows], state[rows], pos, vel, classify.max_period, float(classify.periodicity_tol)
        )
        period[rows] = p
        status[rows] = np.where(
            p > 0, int(Status.PERIODIC), np.where(converging, int(Status.UNCONVERGED), int(Status.APERIODIC))
        )

    # Words of the periodic rows: labels of the ring mappings starting in the last ``p``
    # forcing periods, in time order (attractors._periodic_word).
    periodic = np.flatnonzero(status == int(Status.PERIODIC))
    stuck_prone = histogram[:, MappingLabel.STUCK] > 0
    stuck_prone[status == int(Status.NO_MOTION)] = True
    words: list[tuple[int, ...]] = [()] * n
    n_stat = np.full(n, R, np.int64)
    structure = np.empty(n, object)
    family = np.empty(n, object)
    if periodic.size:
        p = period[periodic]
        n_stat[periodic] = (R // p) * p
        block_start = R - p
        packed, valid = _time_ordered_ring(mappings[periodic], count[periodic])
        # Tests on the packed value ``(start + 1) * 16 + label`` (floor division, so exact
        # for any int): start >= b  <=>  packed >= (b + 1) * 16; no div/mod of the whole ring.
        lower = ((block_start + 1) * PACK_BASE)[:, None]
        in_window = valid & (packed >= PACK_BASE)
        in_block = in_window & (packed >= lower) & (packed < (R + 1) * PACK_BASE)
        # No mapping starts in the block: the word is the one in force (the last one that
        # started before it, else the one at t_ref), if known.
        has_before, last_before = _last_true(in_window & (packed < lower))
        rows = np.arange(periodic.size)
        in_force = np.where(has_before, packed[rows, last_before] % PACK_BASE, window_label[periodic])
        # Compact each word to the left of a padded matrix so equal words are equal rows.
        r, c = np.nonzero(in_block)  # row-major: each word's labels in time order
        length = np.bincount(r, minlength=periodic.size)
        single = (length == 0) & (in_force >= 0)
        matrix = np.full((periodic.size, max(int(length.max()), 1)), _PAD, np.uint8)
        matrix[r, np.arange(r.size) - (np.cumsum(length) - length)[r]] = packed[r, c] % PACK_BASE
        matrix[single, 0] = in_force[single]
        distinct, inverse = _group_rows(matrix)
        tuples = [tuple(v for v in row if v != _PAD) for row in distinct.tolist()]
        canon = [canonical_structure(w) for w in tuples]
        fam = [structure_family(w) for w in tuples]
        word_prone = np.array([STUCK_LABEL in w for w in tuples], bool)
        stuck_prone[periodic] = word_prone[inverse]
        # _word_complete: a wrapped ring must still reach back before the last period.
        has_any, first = _first_true(in_window)
        first_start = packed[rows, first] // PACK_BASE - 1
        word_ok = complete[periodic] | (has_any & (first_start < block_start))
        for k, row in enumerate(periodic.tolist()):
            if word_ok[k]:
                w = inverse[k]
                words[row] = tuples[w]
                structure[row] = canon[w]
                family[row] = fam[w]
        lost = periodic[~word_ok]
        status[lost] = int(Status.UNCONVERGED)
        period[lost] = 0

    # Histogram strings (all non-periodic, non-no_motion rows), one per distinct count row.
    other = np.flatnonzero((status != int(Status.PERIODIC)) & (status != int(Status.NO_MOTION)))
    if other.size:
        distinct, inverse = _group_rows(histogram[other])
        strings = np.array([_histogram_string(tuple(row)) for row in distinct.tolist()], object)
        structure[other] = strings[inverse]
    labels_of = {s: Status(s).label for s in np.unique(status).tolist()}
    status_labels = [labels_of[s] for s in status.tolist()]
    for row in other.tolist():
        family[row] = status_labels[row]
    no_motion = status == int(Status.NO_MOTION)
    structure[no_motion] = NO_MOTION_STRUCTURE
    family[no_motion] = NO_MOTION_STRUCTURE

    columns = _columns(status_labels, period, structure, family, stuck_prone, words,
                       _no_motion_statistics(acc, n_stat, periods_t, no_motion), extremes)
    columns.update(_strobe_centroids(state, np.where(status == int(Status.PERIODIC), period, R)))
    return columns


def _strobe_centroids(state: np.ndarray, counts: np.ndarray) -> dict[str, list]:
    """classify_instance's representative states, one group of equal averaging lengths at a time."""
    n, states = state.shape[0], state.shape[1]
    counts = np.clip(counts, 1, states - 1)
    out = np.empty((n, 4))
    with np.errstate(over="ignore", invalid="ignore"):
        for count in np.unique(counts).tolist():
            rows = np.flatnonzero(counts == count)
            out[rows] = strobe_centroid(state[rows], count)
    return {name: out[:, j].tolist() for j, name in enumerate(STROBE_COLUMNS)}

def _no_motion_statistics(acc: np.ndarray, n_stat: np.ndarray, periods_t: np.ndarray,
                          no_motion: np.ndarray) -> dict[str, np.ndarray]:
    """Window statistics of every row, no_motion rows set to classify_instance's constants."""
    stats = _window_statistics(
        acc,
        n_stat,
        periods_t,
        {
            "stuck": Accumulator.STUCK,
            "stick": Accumulator.STICK,
            "impacts": Accumulator.IMPACTS,
            "work_up": Accumulator.WORK_UP,
            "work_down": Accumulator.WORK_DOWN,
        },
    )
    # no_motion: fractions 1, no impacts, no friction work (classify_instance's constants).
    for key, value in (
        ("n_impacts", 0.0),
        ("stuck_fraction", 1.0),
        ("stick_fraction", 1.0),
        ("friction_work_up", 0.0),
        ("friction_work_down", 0.0),
    ):
        stats[key][no_motion] = value

    return stats


def _columns(status_labels: list, period: np.ndarray, structure: np.ndarray, family: np.ndarray,
             stuck_prone: np.ndarray, words: list, stats: dict[str, np.ndarray], extremes: np.ndarray) -> dict:
    return {
        "status": status_labels,
        "period": period.tolist(),
        "structure": structure.tolist(),
        "structure_family": family.tolist(),
        **{key: values.tolist() for key, values in stats.items()},
        "x1_min": extremes[:, Extreme.X1_MIN].tolist(),
        "x1_max": extremes[:, Extreme.X1_MAX].tolist(),
        "accel1_min": extremes[:, Extreme.ACCEL1_MIN].tolist(),
        "accel1_max": extremes[:, Extreme.ACCEL1_MAX].tolist(),
        "stuck_prone": stuck_prone.tolist(),
        "word": words,
    }
