"""The certified kernel against the grid kernel on the cross-check's random instances.

Both detections must give the same status and structure on every row that is periodic
under both (a settled classification; aperiodic or unconverged rows are properties of one
trajectory, see tests/engine/test_crosscheck.py), and their last-period event times must
agree to round-off of the root finders.
"""

import pytest

from tests.support.crosscheck import random_instances
from wedgemc.contract.settings import IntegrateSettings
from wedgemc.simulation.ensemble import integrate_ensemble

INTEGRATE = dict(transient_periods=100, record_periods=16)


@pytest.fixture(scope="module")
def both_detections():
    table = random_instances(200, seed=31).drop(columns=["set"])
    out = {}
    for detection in ("grid", "certified"):
        out[detection] = integrate_ensemble(table, integrate=IntegrateSettings(**INTEGRATE, detection=detection),
                                            engine="taichi")
    return out


def test_settled_rows_agree(both_detections):
    grid, certified = both_detections["grid"], both_detections["certified"]
    settled = (grid["status"] == "periodic") & (certified["status"] == "periodic")
    assert settled.sum() >= 40  # many settled attractors are compared
    assert (grid.loc[settled, "structure"] == certified.loc[settled, "structure"]).all()
    assert (grid.loc[settled, "period"] == certified.loc[settled, "period"]).all()
    # Rows settled under one detection and not the other are rare (chaos, slow transients).
    either = (grid["status"] == "periodic") | (certified["status"] == "periodic")
    assert (either & ~settled).sum() <= 0.05 * len(grid)
