"""Kernel against reference on random instances across both parameter sets.

At least 300 instances, theta in (0.1, 1.5), mu in (0, 0.7), e in (0, 1), Omega in (0.3, 25):
status and structure must agree for >= 99 % of them and, for the periodic ones, the
switching times of the last attractor period to 1e-8 relative. The engines differ only
by round-off (~1e-15), so the only admissible disagreements are chaotic instances, whose
trajectories separate exponentially from any round-off difference: there "aperiodic"
versus "unconverged" (did the last state happen to come back near an earlier one?) is
a property of one trajectory, not of the attractor. ``test_disagreement_is_chaos``
shows it for such an instance. Set WEDGEMC_FULL_TESTS=1 for the long-transient version.
"""

import multiprocessing
import os

import numpy as np
import pandas as pd
import pytest

from tests.support.crosscheck import random_instances, reference_orbit
from wedgemc.classify.records import classify_row
from wedgemc.contract.records import KernelFlag
from wedgemc.engine.ensemble import TaichiEngine
from wedgemc.simulation.ensemble import prepare_table
from wedgemc.simulation.taichi_orbit import events_frame
from wedgemc.model.initial import static_equilibrium
from wedgemc.model.params import Parameters
from wedgemc.reference.integrator import integrate_reference
from wedgemc.contract.settings import ClassifySettings, IntegrateSettings

FULL = os.environ.get("WEDGEMC_FULL_TESTS") == "1"
N_INSTANCES = 300
INTEGRATE = dict(transient_periods=400 if FULL else 150, record_periods=16)
NON_PERIODIC = {"aperiodic", "unconverged"}


@pytest.fixture(scope="module")
def both_engines():
    table = random_instances(N_INSTANCES, seed=12)
    rows = table.drop(columns=["set"]).to_dict(orient="records")
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        reference = pool.map(reference_orbit, [(row, INTEGRATE) for row in rows], chunksize=10)
    integrate, classify = IntegrateSettings(**INTEGRATE), ClassifySettings()
    prepared = prepare_table(table.drop(columns=["set"]))
    engine = TaichiEngine(integrate, classify, batch_size=len(prepared), event_capacity=4096)
    records = engine.run_batch(prepared)
    kernel = []
    for k, row in enumerate(rows):
        params = Parameters(**{name: row[name] for name in ("m1", "m2", "r1", "r2", "k1", "k2", "A0", "B0",
                                                           "mu", "theta", "e", "Omega", "g")})
        summary = classify_row(records, k, integrate.record_periods, records.mappings.shape[1], params.period,
                               classify)
        count = min(int(records.flags[k, KernelFlag.EVENTS]), 4096)
        events = events_frame(records.events[k, :count], params, static_equilibrium(params), integrate.transient_periods)
        span = max(int(summary["period"]), 1)
        t_end = prepared["t0"].iloc[k] + (integrate.transient_periods + integrate.record_periods) * params.period
        last = events[events["t"] >= t_end - span * params.period - 1e-12 * t_end]
        complete = not records.flags[k, KernelFlag.EVENTS_LOST]
        kernel.append((summary, last["t"].tolist(), last["label"].tolist(), complete))
    return table, reference, kernel


def test_status_and_structure_agree_for_99_percent(both_engines):
    table, reference, kernel = both_engines
    disagreements = []
    for k, ((ref, _, _), (ker, _, _, _)) in enumerate(zip(reference, kernel)):
        same = ref["status"] == ker["status"] and (ref["status"] != "periodic" or ref["structure"] == ker["structure"])
        if not same:
            disagreements.append((k, ref["status"], ref["structure"], ker["status"], ker["structure"]))
    assert len(disagreements) <= 0.01 * len(reference), disagreements
    # Every disagreement must be of the admissible kind (see the module docstring).
    for k, ref_status, _, ker_status, _ in disagreements:
        assert {ref_status, ker_status} <= NON_PERIODIC, (k, table.iloc[k].to_dict())
    statuses = pd.Series([r[0]["status"] for r in reference]).value_counts()
    assert statuses.get("periodic", 0) >= 60  # the check covers many periodic attractors
    assert len({r[0]["structure_family"] for r in reference}) >= 8  # and many kinds of them


def test_periodic_event_times_agree_to_1e_8(both_engines):
    _, reference, kernel = both_engines
    compared = 0
    for (ref, ref_t, ref_labels), (ker, ker_t, ker_labels, complete) in zip(reference, kernel):
        if ref["status"] != "periodic" or ker["status"] != "periodic" or not complete:
            continue
        assert ker_labels == ref_labels
        assert len(ker_t) == len(ref_t)
        if ref_t:
            err = np.max(np.abs(np.array(ker_t) - np.array(ref_t)) / np.abs(np.array(ref_t)))
            assert err <= 1e-8, (ref["structure"], err)
        for key in ("stuck_fraction", "stick_fraction"):
            assert abs(ref[key] - ker[key]) <= 1e-9
        assert ref["n_impacts"] == ker["n_impacts"]
        compared += 1
    assert compared >= 60


def test_disagreement_is_chaos():
    """An instance on which the engines' verdicts may differ is chaotic: a 1e-13 change of
    the initial state moves the stroboscopic states by O(1) within the run."""
    table = random_instances(N_INSTANCES, seed=12)
    row = table.iloc[250]
    params = Parameters(**{name: float(row[name]) for name in ("m1", "m2", "r1", "r2", "k1", "k2", "A0", "B0",
                                                               "mu", "theta", "e", "Omega", "g")})
    settings = IntegrateSettings(transient_periods=150, record_periods=16)
    start = static_equilibrium(params)
    nudged = start.__class__(t0=start.t0, x1=start.x1 + 1e-13, y1=start.y1, x2=start.x2, y2=start.y2)
    a = integrate_reference(params, start, settings).strobe_state
    b = integrate_reference(params, nudged, settings).strobe_state
    scale = np.ptp(a[:, 0]) + 1e-300
    assert np.max(np.abs(a - b)) > 1e-3 * scale
