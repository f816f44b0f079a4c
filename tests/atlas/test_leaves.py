"""Leaf cells of an adaptive atlas: geometry, statistics from any row stream, the split rule, round plans."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pyarrow as pa
import pytest

from wedgemc.atlas.aggregate import AtlasAxis
from wedgemc.atlas.leaves import LeafGrid, Leaves, leaf_counters, leaf_frame, leaves_to_refine, split_leaves
from wedgemc.atlas.verdicts import STUCK_FREE, STUCK_PRONE, UNDETERMINED
from wedgemc.study.adaptive import plan_round

FREE, PRONE, OPEN = STUCK_FREE, STUCK_PRONE, UNDETERMINED


def grid2(bins=(4, 4), depth=2) -> LeafGrid:
    return LeafGrid((AtlasAxis("theta", 0.0, 1.0, bins[0]), AtlasAxis("mu", 0.0, 2.0, bins[1])), depth)


def verdict_grid(rows: list[str]) -> list[str]:
    """Verdicts of the root cells in C order from rows of letters F/P/U (first axis = row)."""
    return [{"F": FREE, "P": PRONE, "U": OPEN}[ch] for row in rows for ch in row]


def test_roots_split_and_paint_tile_the_box():
    grid = grid2()
    leaves = split_leaves(grid.roots(), np.arange(16) == 5)
    assert len(leaves) == 15 + 4
    painted = grid.paint(leaves)
    assert painted.min() == 0 and set(np.unique(painted)) == set(range(len(leaves)))
    low, high = grid.unit_bounds(leaves)
    assert np.isclose(np.prod(high - low, axis=1).sum(), 1.0)
    bounds = grid.bounds(leaves)
    child = np.flatnonzero(leaves.depth == 1)[0]
    assert (bounds["theta_low"][child], bounds["theta_high"][child]) == (0.25, 0.375)
    assert bounds["mu_high"].max() == 2.0 and bounds["mu_low"].min() == 0.0


def test_leaf_order_is_canonical():
    a = Leaves([1, 0, 1], [[3, 1], [0, 0], [2, 1]])
    b = Leaves([0, 1, 1], [[0, 0], [2, 1], [3, 1]])
    assert np.array_equal(a.depth, b.depth) and np.array_equal(a.coords, b.coords)


def test_uniform_verdicts_mark_nothing():
    grid = grid2()
    assert not leaves_to_refine(grid, grid.roots(), [FREE] * 16).any()


def test_boundary_between_decided_verdicts_marks_both_sides_only():
    grid = grid2()
    verdicts = verdict_grid(["PPFF", "PPFF", "PPFF", "PPFF"])
    marked = leaves_to_refine(grid, grid.roots(), verdicts).reshape(4, 4)
    assert np.array_equal(marked, np.tile([False, True, True, False], (4, 1)))


def test_undetermined_and_empty_cells_mark_themselves_not_their_neighbours():
    grid = grid2()
    verdicts = verdict_grid(["FFFF", "FUFF", "FFFF", "FFFF"])
    verdicts[15] = None  # an empty cell
    marked = leaves_to_refine(grid, grid.roots(), verdicts)
    assert np.flatnonzero(marked).tolist() == [5, 15]


def test_family_boundaries_only_when_asked():
    grid = grid2()
    families = ["A", "A", "B", "B"] * 4
    assert not leaves_to_refine(grid, grid.roots(), [PRONE] * 16).any()
    marked = leaves_to_refine(grid, grid.roots(), [PRONE] * 16, families).reshape(4, 4)
    assert np.array_equal(marked, np.tile([False, True, True, False], (4, 1)))


def test_boundary_across_depths():
    grid = grid2()
    leaves = split_leaves(grid.roots(), np.arange(16) == 0)  # cell (0, 0) split in four
    verdict = [PRONE if d == 1 else FREE for d in leaves.depth]
    marked = leaves_to_refine(grid, leaves, verdict)
    # The four children all border a stuck-free root (two of them on faces); of the roots,
    # (0, 1) and (1, 0) touch the children.
    touching = {(0, (0, 1)), (0, (1, 0)), (1, (0, 1)), (1, (1, 0)), (1, (0, 0)), (1, (1, 1))}
    got = {(int(d), tuple(c)) for d, c in zip(leaves.depth[marked], leaves.coords[marked].tolist())}
    assert got == {(1, (0, 1)), (1, (1, 0)), (1, (1, 1)), (0, (0, 1)), (0, (1, 0))} and got <= touching


def batch(theta, mu, stuck) -> pa.RecordBatch:
    n = len(theta)
    return pa.RecordBatch.from_pydict({
        "theta": np.asarray(theta, float), "mu": np.asarray(mu, float),
        "status": ["periodic"] * n, "structure_family": ["S"] * n, "stuck_prone": np.asarray(stuck, bool),
        "stuck_fraction": np.zeros(n), "stick_fraction": np.zeros(n), "n_impacts": np.ones(n)})


def test_leaf_statistics_from_any_row_stream():
    """The seam for per-point aggregates: the counters only see rows with the atlas columns."""
    grid = grid2(bins=(1, 1), depth=1)
    leaves = split_leaves(grid.roots(), [True])
    rows = [batch([0.1, 0.2, 0.9], [0.1, 0.1, 1.9], [True, True, False]), batch([0.9], [0.1], [False])]
    counters = leaf_counters(grid, leaves, rows)
    frame = leaf_frame(grid, leaves, counters, 0.95, 0.05)
    assert frame["count"].tolist() == [2, 0, 1, 1]  # (0,0) (0,1) (1,0) (1,1)
    assert frame["stuck_prone_fraction"].iloc[0] == 1.0 and pd.isna(frame["verdict"].iloc[1])
    assert frame["theta_high"].iloc[0] == 0.5 and frame["mu_low"].iloc[3] == 1.0
    assert {"depth", "theta_cell", "stuck_prone_fraction_low", "verdict"} <= set(frame.columns)


def leaf_table(verdicts, counts) -> pd.DataFrame:
    return pd.DataFrame({"verdict": np.array(verdicts, dtype=object), "count": counts,
                         "dominant_structure": np.array(["S"] * len(verdicts), dtype=object)})


def test_plan_splits_boundary_cells_and_tops_children_up():
    grid = grid2(bins=(2, 1), depth=1)
    roots = grid.roots()
    # Root (0, 0): 8 points all in its lower-left child; root (1, 0): none counted.
    fine = np.array([[0, 0]] * 8)
    plan = plan_round(grid, roots, leaf_table([PRONE, FREE], [8, 10]), fine, per_cell=5, remaining=100)
    assert len(plan.leaves) == 8 and (plan.leaves.depth == 1).all()
    tasks = {(d, c): n for d, c, n in plan.tasks}
    assert (1, (0, 0)) not in tasks  # inherited 8 >= 5
    assert tasks[(1, (0, 1))] == 5 and tasks[(1, (2, 0))] == 5 and plan.instances == 35


def test_plan_respects_the_budget_whole_splits_only():
    grid = grid2(bins=(2, 1), depth=1)
    plan = plan_round(grid, grid.roots(), leaf_table([OPEN, OPEN], [4, 4]), np.empty((0, 2), int),
                      per_cell=5, remaining=25)
    assert plan.instances == 20 and plan.stopped_by_budget  # one split (4 x 5) fits, the second does not
    assert sorted(plan.leaves.depth.tolist()) == [0, 1, 1, 1, 1]
    nothing = plan_round(grid, grid.roots(), leaf_table([OPEN, OPEN], [4, 4]), np.empty((0, 2), int),
                         per_cell=5, remaining=19)
    assert nothing.instances == 0 and len(nothing.leaves) == 2 and nothing.stopped_by_budget


def test_plan_at_max_depth_resamples_undetermined_and_leaves_decided_boundaries():
    grid = grid2(bins=(3, 1), depth=0)
    plan = plan_round(grid, grid.roots(), leaf_table([PRONE, FREE, OPEN], [9, 9, 9]), np.empty((0, 2), int),
                      per_cell=7, remaining=100)
    assert len(plan.leaves) == 3  # max_depth 0: nothing split
    assert plan.tasks == ((0, (2, 0), 7),) and plan.marked == 3


def test_undetermined_work_comes_before_boundary_work():
    grid = grid2(bins=(4, 1), depth=1)
    table = leaf_table([PRONE, FREE, FREE, OPEN], [9, 9, 9, 9])
    plan = plan_round(grid, grid.roots(), table, np.empty((0, 2), int), per_cell=3, remaining=12)
    assert {c[0] // 2 for _, c, _ in plan.tasks} == {3}  # the undetermined root (3, 0) only


@pytest.mark.parametrize("depth", [0, 1, 2])
def test_splits_never_pass_max_depth(depth):
    grid = grid2(bins=(2, 2), depth=depth)
    leaves = grid.roots()
    for _ in range(4):
        table = leaf_table([OPEN] * len(leaves), [1] * len(leaves))
        leaves = plan_round(grid, leaves, table, np.empty((0, 2), int), per_cell=1, remaining=10**6).leaves
    assert leaves.depth.max() == depth and len(leaves) == 4 * 4**depth
