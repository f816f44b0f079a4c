"""The leaf map of an adaptive atlas: leaves at their true bounds, 1 to 3 axes, empty leaves included."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from matplotlib.image import imread

from wedgemc.atlas.aggregate import AtlasAxis
from wedgemc.atlas.leaves import LeafGrid, leaf_counters, leaf_frame, split_leaves
from wedgemc.report.leaf_figures import plot_leaf_verdicts

AXES = (AtlasAxis("theta", 0.3, 1.3, 2), AtlasAxis("mu", 0.05, 0.6, 2), AtlasAxis("Omega", 1.0, 4.0, 2, log=True))


def synthetic_leaves(k: int) -> tuple[pd.DataFrame, LeafGrid]:
    import pyarrow as pa

    grid = LeafGrid(AXES[:k], 2)
    leaves = split_leaves(grid.roots(), np.arange(2**k) == 0)
    rng = np.random.default_rng(1)
    n = 400
    values = {a.name: rng.uniform(a.low, a.high, n) for a in grid.axes}
    stuck = values["theta"] < 0.6
    batch = pa.RecordBatch.from_pydict({**values, "status": ["periodic"] * n, "structure_family": ["S"] * n,
                                        "stuck_prone": stuck, "stuck_fraction": stuck * 0.5,
                                        "stick_fraction": np.zeros(n), "n_impacts": np.ones(n)})
    return leaf_frame(grid, leaves, leaf_counters(grid, leaves, [batch]), 0.95, 0.05), grid


@pytest.mark.parametrize("k", [1, 2, 3])
def test_leaf_map_draws_every_layout(tmp_path, k):
    leaves, grid = synthetic_leaves(k)
    leaves.loc[len(leaves) - 1, ["count", "verdict"]] = [0, None]  # an empty leaf gets the background colour
    path = plot_leaf_verdicts(leaves, grid.axes, tmp_path / f"leaves{k}.png", threshold=0.05)
    image = imread(path)
    assert image.shape[0] > 300 and image.shape[1] > 300
    # Both verdict colours are on the figure (blue stuck-free, red stuck-prone).
    rgb = (image[..., :3] * 255).round().astype(int).reshape(-1, 3)
    assert (np.abs(rgb - [0x2C, 0x7B, 0xB6]).sum(axis=1) < 12).any()
    assert (np.abs(rgb - [0xD7, 0x30, 0x1F]).sum(axis=1) < 12).any()
