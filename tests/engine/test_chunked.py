"""A run cut into chunks of forcing periods, with the unfinished rows compacted between
launches, gives the one-launch kernel's outputs bit for bit."""

import numpy as np
import pandas as pd
import pytest

from tests.support.crosscheck import random_instances
from wedgemc.bench.suite import workload_table
from wedgemc.engine import layout
from wedgemc.engine.runtime import ensure_taichi
from wedgemc.simulation.ensemble import prepare_table
from wedgemc.contract.settings import IntegrateSettings

SETTINGS = IntegrateSettings(transient_periods=12, record_periods=8)
OUTPUTS = ("strobe_mode", "strobe_state", "accumulators", "extremes", "flags", "mappings", "histogram", "events")


@pytest.fixture(scope="module")
def kernels():
    ensure_taichi("cpu")
    from wedgemc.engine import kernels

    return kernels


@pytest.fixture(scope="module")
def instances():
    mixed = prepare_table(random_instances(40, seed=5).drop(columns=["set"]))
    chatter = prepare_table(workload_table("b", 10, seed=3))  # capture, stick, stuck
    contact = prepare_table(workload_table("c", 10, seed=3))
    return pd.concat([mixed, chatter, contact], ignore_index=True)


def buffers(kernels, n: int) -> dict[str, np.ndarray]:
    R = SETTINGS.record_periods
    return dict(strobe_mode=np.zeros((n, R + 1), np.int32), strobe_state=np.zeros((n, R + 1, 4)),
                accumulators=np.zeros((n, R, kernels.N_ACC)), extremes=np.zeros((n, 4)),
                flags=np.zeros((n, kernels.N_FLAGS), np.int32), mappings=np.zeros((n, 24), np.int32),
                histogram=np.zeros((n, 8), np.int32), events=np.zeros((n, 96, kernels.N_EVENT_FIELDS)))


def one_launch(kernels, consts):
    out = buffers(kernels, len(consts))
    kernels.integrate_instances(len(consts), SETTINGS.transient_periods, SETTINGS.record_periods,
                                SETTINGS.max_events_per_period, consts, *(out[name] for name in OUTPUTS))
    return out


def chunked(kernels, consts, chunk: int):
    n = len(consts)
    out = buffers(kernels, n)
    real = np.zeros((n, len(kernels.REAL_STATE_FIELDS)))
    ints = np.zeros((n, len(kernels.INT_STATE_FIELDS)), np.int32)
    running = kernels.INT_STATE_FIELDS.index("running")
    active = np.arange(n)
    start = 0
    while len(active):
        # Compact: the unfinished rows, last first, so every row moves between launches.
        rows = active[::-1]
        part = {name: np.ascontiguousarray(array[rows]) for name, array in out.items()}
        r, i = np.ascontiguousarray(real[rows]), np.ascontiguousarray(ints[rows])
        kernels.integrate_chunk(len(rows), SETTINGS.transient_periods, SETTINGS.record_periods,
                                SETTINGS.max_events_per_period, start, chunk, r, i,
                                np.ascontiguousarray(consts[rows]), *(part[name] for name in OUTPUTS))
        for name, array in out.items():
            array[rows] = part[name]
        real[rows], ints[rows] = r, i
        active = rows[i[:, running] != 0]
        start += chunk
        assert start < 10 * (SETTINGS.transient_periods + SETTINGS.record_periods)
    return out, start


@pytest.mark.parametrize("chunk", [1, 5, 64])
def test_chunked_run_equals_one_launch(kernels, instances, chunk):
    consts = np.ascontiguousarray(layout.pack_instances(instances, SETTINGS))
    whole = one_launch(kernels, consts)
    cut, periods = chunked(kernels, consts, chunk)
    for name in OUTPUTS:
        assert np.array_equal(whole[name], cut[name], equal_nan=True), name
    if chunk == 1:
        assert periods > SETTINGS.transient_periods + SETTINGS.record_periods  # some close past the window
    histogram = whole["histogram"].sum(axis=0)
    assert histogram[0] > 0 and histogram[5] > 0 and histogram[1] + histogram[2] > 0  # stuck, impact, stick
