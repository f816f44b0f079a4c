"""The vectorised batch classifier equals the per-row one (``classify_row``) exactly."""

import math

import numpy as np
import pytest

from tests.support.crosscheck import random_instances
from tests.engine.test_engine_golden import case_table
from tests.support.golden import load_cases
from wedgemc.classify.batch import BATCH_COLUMNS, classify_records
from wedgemc.classify.records import classify_row
from wedgemc.classify.verdict import settling_columns
from wedgemc.contract.records import KernelFlag
from wedgemc.engine.ensemble import BatchRecords, TaichiEngine
from wedgemc.simulation.engines import TaichiEnsembleEngine
from wedgemc.simulation.ensemble import prepare_table
from wedgemc.contract.settings import ClassifySettings, IntegrateSettings



def same_value(a, b) -> bool:
    """Equal type and value; floats to the last bit (NaN equal to NaN, signed zeros distinct)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, float):
        return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1.0, a) == math.copysign(1.0, b))
    return a == b


def assert_batch_equals_rows(records, record_periods, periods, classify) -> list[str]:
    """Compare every column of every row; returns the statuses seen."""
    batch = classify_records(records, record_periods, periods, classify)
    assert set(batch) == set(BATCH_COLUMNS)
    statuses = []
    for row in range(records.n):
        expected = classify_row(records, row, record_periods, records.mappings.shape[1], float(periods[row]),
                                classify)
        for key in BATCH_COLUMNS:
            assert same_value(batch[key][row], expected[key]), (row, key, batch[key][row], expected[key])
        statuses.append(expected["status"])
    return statuses


def engine_records(table, integrate, classify):
    prepared = prepare_table(table)
    engine = TaichiEngine(integrate, classify, batch_size=len(prepared))
    records = engine.run_batch(prepared)
    return records, 2.0 * np.pi / prepared["Omega"].to_numpy(float)


def test_golden_cases():
    cases = load_cases()
    integrate, classify = cases[0].integrate, cases[0].classify
    records, periods = engine_records(case_table(cases), integrate, classify)
    statuses = assert_batch_equals_rows(records, integrate.record_periods, periods, classify)
    assert "periodic" in statuses


@pytest.mark.parametrize("seed", [5, 21])
def test_random_instances(seed):
    integrate, classify = IntegrateSettings(transient_periods=30, record_periods=16), ClassifySettings()
    table = random_instances(200, seed).drop(columns=["set"])
    records, periods = engine_records(table, integrate, classify)
    statuses = set(assert_batch_equals_rows(records, integrate.record_periods, periods, classify))
    assert {"periodic", "aperiodic", "unconverged"} <= statuses, statuses


def test_classify_batch_uses_the_batch_path():
    integrate, classify = IntegrateSettings(transient_periods=30, record_periods=16), ClassifySettings()
    prepared = prepare_table(random_instances(40, 3).drop(columns=["set"]))
    engine = TaichiEngine(integrate, classify, batch_size=len(prepared))
    records = engine.run_batch(prepared)
    columns = TaichiEnsembleEngine(integrate, classify).classify_batch(records, prepared)
    periods = 2.0 * np.pi / prepared["Omega"].to_numpy(float)
    for row in range(records.n):
        expected = classify_row(records, row, 16, records.mappings.shape[1], float(periods[row]), classify)
        # The engine adds the settling columns of a fixed transient to the classifier's.
        expected.update(settling_columns(expected["status"], expected["period"], integrate.transient_periods,
                                         auto=False, event_overflow=bool(records.flags[row, KernelFlag.OVERFLOW]),
                                         max_period=classify.max_period))
        for key in columns:
            if key not in ("self_locking", "transient_used", "contraction", "status_reason"):  # settling columns
                assert same_value(columns[key][row], expected[key]), (row, key)


def periodic_state(n_rows: int, R: int, p: int, rng) -> np.ndarray:
    base = rng.normal(size=(n_rows, p, 4))
    return np.concatenate([base] * (R // p + 2), axis=1)[:, : R + 1]


def synthetic_records(seed: int = 0, R: int = 12, capacity: int = 16) -> BatchRecords:
    """Hand-built records: every status, ring wrap-around, overflow, NaNs, zero ranges."""
    rng = np.random.default_rng(seed)
    blocks = []

    def add(mode, state, flags, mappings, hist, extremes=None):
        blocks.append((mode, state, flags, mappings, hist, extremes))

    n_each = 8
    for p in (1, 2, 3, 4):
        state = periodic_state(n_each, R, p, rng)
        mode = np.tile(np.array([1, 3, 1, 4])[np.arange(R + 1) % p], (n_each, 1))
        # Ring: a few mappings per period, some rows wrapped (count > capacity).
        counts = rng.integers(0, 3 * capacity, n_each)
        mappings = np.zeros((n_each, capacity), np.int64)
        for r in range(n_each):
            for k in range(counts[r]):
                period = min(R - 1, k * R // max(counts[r], 1)) - rng.integers(0, 2)
                mappings[r, k % capacity] = (period + 1) * 16 + rng.integers(0, 8)
        flags = np.zeros((n_each, 6), np.int64)
        flags[:, 3] = counts
        flags[:, 2] = rng.integers(-1, 8, n_each)
        # Wrapped ring holding only the last forcing period: the word may be lost (row 0,
        # downgraded to unconverged when p >= 2) or still reach back (row 1, oldest slot).
        flags[:2, 3] = capacity + 5
        mappings[:2] = R * 16 + rng.integers(0, 8, (2, capacity))
        mappings[1, 5] = (R - 4) * 16 + 2
        add(mode, state, flags, mappings, rng.integers(0, 4, (n_each, 8)))
    # Aperiodic / still converging: random states, the last one equal to an earlier one in half.
    state = rng.normal(size=(n_each, R + 1, 4))
    state[: n_each // 2, -1] = state[: n_each // 2, -3]
    add(np.ones((n_each, R + 1), int), state, np.zeros((n_each, 6), int), np.zeros((n_each, capacity), int),
        rng.integers(0, 4, (n_each, 8)))
    # Diverged by flag, by NaN state, overflow; inf extremes.
    state = rng.normal(size=(n_each, R + 1, 4))
    state[1, 3, 2] = np.nan
    state[2, 0, 0] = np.inf
    flags = np.zeros((n_each, 6), int)
    flags[0, 0] = 1
    flags[3:6, 1] = 1
    extremes = rng.normal(size=(n_each, 4))
    extremes[6] = [np.inf, -np.inf, 0.0, 0.0]
    add(np.ones((n_each, R + 1), int), state, flags, np.zeros((n_each, capacity), int),
        rng.integers(0, 4, (n_each, 8)), extremes)
    # STUCK at rest: no_motion; zero ranges; ring with only pre-window mappings; wrapped ring.
    state = np.zeros((n_each, R + 1, 4))
    state[4:] = 0.25
    mode = np.full((n_each, R + 1), 2)
    flags = np.zeros((n_each, 6), int)
    mappings = np.zeros((n_each, capacity), int)
    flags[1, 3] = 2
    mappings[1, :2] = [0 * 16 + 0, 0 * 16 + 3]  # pre-window only: still no_motion
    flags[2, 3] = 1
    mappings[2, 0] = 5 * 16 + 0  # a window mapping: periodic
    flags[3, 2] = 3  # another mapping in force: periodic
    flags[5, 3] = capacity + 3  # wrapped ring, oldest in the window: not complete
    mappings[5] = 3 * 16 + 0
    flags[6, 3] = capacity + 3  # wrapped ring, oldest before the window: complete
    mappings[6] = 0
    flags[7, 2] = -1
    extremes = np.zeros((n_each, 4))
    extremes[4:, :2] = 0.25
    add(mode, state, flags, mappings, np.zeros((n_each, 8), int), extremes)

    mode = np.concatenate([b[0] for b in blocks]).astype(np.int32)
    n = len(mode)
    state = np.concatenate([b[1] for b in blocks])
    flags = np.concatenate([b[2] for b in blocks]).astype(np.int32)
    mappings = np.concatenate([b[3] for b in blocks]).astype(np.int32)
    hist = np.concatenate([b[4] for b in blocks]).astype(np.int32)
    extremes = np.concatenate([
        b[5] if b[5] is not None else np.sort(rng.normal(size=(len(b[0]), 2, 2)), axis=2).reshape(-1, 4)
        for b in blocks])
    acc = rng.uniform(0.0, 0.2, (n, R, 5))
    acc[:, :, 3:] *= -1.0
    acc[::7, :, 0] = 10.0  # fractions above 1 are clipped
    acc[::11, :, 1] = -1e-3  # and below 0
    return BatchRecords(n=n, strobe_mode=mode, strobe_state=state, accumulators=acc, extremes=extremes,
                        flags=flags, mappings=mappings, histogram=hist, events=np.zeros((n, 1, 11)))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_synthetic_records(seed):
    R = 12
    records = synthetic_records(seed, R)
    periods = np.random.default_rng(seed).uniform(0.2, 20.0, records.n)
    statuses = set(assert_batch_equals_rows(records, R, periods, ClassifySettings(max_period=6)))
    assert {"periodic", "aperiodic", "unconverged", "diverged", "no_motion"} <= statuses, statuses


def test_synthetic_records_in_small_chunks(monkeypatch):
    """The chunked period search gives the same result whatever the chunk size."""
    import wedgemc.classify.batch as batch

    monkeypatch.setattr(batch, "_CHUNK_ROWS", 5)
    records = synthetic_records(4)
    periods = np.full(records.n, 1.5)
    assert_batch_equals_rows(records, 12, periods, ClassifySettings(max_period=6))


def test_empty_batch():
    records = synthetic_records(0)
    empty = BatchRecords(n=0, **{k: getattr(records, k)[:0] for k in (
        "strobe_mode", "strobe_state", "accumulators", "extremes", "flags", "mappings", "histogram", "events")})
    out = classify_records(empty, 12, np.zeros(0), ClassifySettings())
    assert all(len(v) == 0 for v in out.values())
