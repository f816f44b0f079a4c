"""Leaf cells of an adaptively refined atlas: geometry, statistics and the split rule.

The root cells are the bins of the ``[atlas]`` axes (depth 0). A leaf at depth ``d``
with integer coordinates ``c`` (one per axis, ``0 <= c < bins * 2**d``) covers the
unit-coordinate box ``[c / (bins 2**d), (c + 1) / (bins 2**d))`` of each axis (in log
space on a log axis); splitting it halves every axis (a binary tree on one axis, a
quadtree on two, an octree on three). Nothing here depends on how instances were drawn:
statistics come from per-leaf counters over any stream of rows with the atlas columns
(:func:`leaf_counters`), through :func:`wedgemc.atlas.aggregate.cell_statistics`, the
same shares, intervals and verdicts as a grid atlas (README, *Adaptive refinement*).

The split rule (:func:`leaves_to_refine`) marks a leaf when its verdict is undetermined,
when it is empty, or when a face-neighbour has another decided verdict (stuck-free next to
stuck-prone; with ``families``, also another dominant structure family): the places
where more instances change the answer.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pyarrow as pa

from wedgemc.atlas.aggregate import _MEAN_COLUMNS, AtlasAxis, _CellCounters, cell_statistics
from wedgemc.atlas.verdicts import UNDETERMINED

__all__ = ["LEAF_ROW_COLUMNS", "LeafGrid", "Leaves", "leaf_counters", "leaf_frame", "leaves_to_refine",
           "split_leaves"]

#: Columns a row stream must carry for :func:`leaf_counters` (besides the axis columns):
#: per instance, or per parameter point with ``[basins]`` (:func:`wedgemc.atlas.basins.point_leaf_rows`).
LEAF_ROW_COLUMNS: tuple[str, ...] = ("status", "structure_family", "stuck_prone", *_MEAN_COLUMNS.values())


@dataclass(frozen=True)
class Leaves:
    """A set of disjoint leaf cells: ``depth`` (n,) and ``coords`` (n, k), in a canonical order."""

    depth: np.ndarray
    coords: np.ndarray

    def __post_init__(self) -> None:
        depth = np.asarray(self.depth, dtype=np.int64).reshape(-1)
        coords = np.asarray(self.coords, dtype=np.int64).reshape(len(depth), -1)
        # Canonical order: by depth, then coordinates (C order): independent of how they were made.
        order = np.lexsort((*coords.T[::-1], depth))
        object.__setattr__(self, "depth", depth[order])
        object.__setattr__(self, "coords", coords[order])

    def __len__(self) -> int:
        return len(self.depth)


@dataclass(frozen=True)
class LeafGrid:
    """The root axes and the deepest level; maps values to the finest grid."""

    axes: tuple[AtlasAxis, ...]
    max_depth: int

    @property
    def fine_shape(self) -> tuple[int, ...]:
        return tuple(axis.bins * 2**self.max_depth for axis in self.axes)

    def roots(self) -> Leaves:
        """Every root cell (depth 0)."""
        grid = np.indices(tuple(axis.bins for axis in self.axes)).reshape(len(self.axes), -1).T
        return Leaves(np.zeros(len(grid), np.int64), grid)

    def fine_index(self, values: Sequence[np.ndarray]) -> np.ndarray:
        """Finest-grid coordinates ``(n, k)`` of points given per axis in the axes' units (clipped inside)."""
        out = []
        for axis, v, n in zip(self.axes, values, self.fine_shape):
            lo, hi = axis._scaled(axis.low), axis._scaled(axis.high)
            t = (axis._scaled(np.asarray(v, dtype=float)) - lo) / (hi - lo) if hi > lo else np.zeros(len(v))
            out.append(np.clip(np.floor(t * n), 0, n - 1).astype(np.int64))
        return np.stack(out, axis=1) if out else np.empty((0, 0), np.int64)

    def paint(self, leaves: Leaves) -> np.ndarray:
        """The finest grid with each cell holding the id (row) of the leaf that covers it (-1: none)."""
        painted = np.full(self.fine_shape, -1, dtype=np.int64)
        for i, (d, c) in enumerate(zip(leaves.depth.tolist(), leaves.coords.tolist())):
            s = 2 ** (self.max_depth - d)
            painted[tuple(slice(x * s, (x + 1) * s) for x in c)] = i
        return painted

    def unit_bounds(self, leaves: Leaves) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper unit coordinates ``(n, k)`` of each leaf (0..1 along each root axis box)."""
        cells = np.array([axis.bins for axis in self.axes], dtype=float) * 2.0 ** leaves.depth[:, None]
        return leaves.coords / cells, (leaves.coords + 1) / cells

    def bounds(self, leaves: Leaves) -> dict[str, np.ndarray]:
        """``<axis>_low``, ``<axis>``, ``<axis>_high`` of each leaf in the axes' units (centre: log-mid on a log axis)."""
        low, high = self.unit_bounds(leaves)
        out: dict[str, np.ndarray] = {}
        for j, axis in enumerate(self.axes):
            lo, hi = axis._scaled(axis.low), axis._scaled(axis.high)

            def to_axis(t: np.ndarray) -> np.ndarray:
                x = lo + (hi - lo) * t
                return np.exp(x) if axis.log else x

            out[f"{axis.name}_low"], out[axis.name] = to_axis(low[:, j]), to_axis((low[:, j] + high[:, j]) / 2)
            out[f"{axis.name}_high"] = to_axis(high[:, j])
            # Exact ends, as a grid atlas has them.
            out[f"{axis.name}_low"][low[:, j] == 0] = axis.low
            out[f"{axis.name}_high"][high[:, j] == 1] = axis.high
        return out


def leaf_counters(grid: LeafGrid, leaves: Leaves, batches: Iterable[pa.RecordBatch]) -> _CellCounters:
    """Per-leaf counters over a stream of rows (axis columns and :data:`LEAF_ROW_COLUMNS`).

    The rows may be instances or per-point aggregates with the same columns: the leaf
    statistics only see the stream.
    """
    painted = grid.paint(leaves)
    counters = _CellCounters(len(leaves))
    for batch in batches:
        if batch.num_rows == 0:
            continue
        fine = grid.fine_index([batch.column(a.name).to_numpy(zero_copy_only=False) for a in grid.axes])
        cell = painted[tuple(fine.T)]
        if np.any(cell < 0):
            raise ValueError("a row lies outside every leaf (the leaves must tile the atlas box)")
        counters.add(cell, batch)
    return counters


def leaf_frame(grid: LeafGrid, leaves: Leaves, counters: _CellCounters, confidence: float,
               threshold: float) -> pd.DataFrame:
    """The leaf table: ``depth``, per axis ``<axis>_cell`` (coordinate at the leaf's depth),
    ``<axis>``, ``<axis>_low``, ``<axis>_high``, then :func:`cell_statistics`."""
    out: dict[str, np.ndarray] = {"depth": leaves.depth.astype(np.int32)}
    bounds = grid.bounds(leaves)
    for j, axis in enumerate(grid.axes):
        out[f"{axis.name}_cell"] = leaves.coords[:, j].astype(np.int64)
        for key in (axis.name, f"{axis.name}_low", f"{axis.name}_high"):
            out[key] = bounds[key]
    out.update(cell_statistics(counters, confidence, threshold))
    frame = pd.DataFrame(out)
    for column in ("dominant_structure", "verdict"):
        frame[column] = frame[column].astype(object)
    return frame


def leaves_to_refine(grid: LeafGrid, leaves: Leaves, verdict: Sequence[object],
                     dominant: Sequence[object] | None = None) -> np.ndarray:
    """Boolean mask of the leaves where more instances can change the answer (module docstring).

    ``verdict`` per leaf (``None``: empty); ``dominant`` per leaf (``None`` to ignore
    family boundaries).
    """
    verdict = _none_for_missing(verdict)
    marked = np.array([v is None or v == UNDETERMINED for v in verdict], dtype=bool)
    painted = grid.paint(leaves)
    keys = [verdict] if dominant is None else [verdict, _none_for_missing(dominant)]
    for axis in range(painted.ndim):
        n = painted.shape[axis]
        a = np.take(painted, range(n - 1), axis=axis).reshape(-1)
        b = np.take(painted, range(1, n), axis=axis).reshape(-1)
        pairs = np.unique(np.stack([a, b], axis=1)[a != b], axis=0)
        for key in keys:
            # Between two known values only: an undetermined or empty leaf is marked itself.
            differ = np.array([_known(key[i]) and _known(key[j]) and key[i] != key[j]
                               for i, j in pairs.tolist()], dtype=bool)
            if differ.any():
                marked[pairs[differ, 0]] = True
                marked[pairs[differ, 1]] = True
    return marked


def _none_for_missing(values: Sequence[object]) -> np.ndarray:
    """Object array with ``None`` where a value is missing (pandas reads a null string as NaN)."""
    return np.array([None if v is None or (isinstance(v, float) and np.isnan(v)) else v for v in values],
                    dtype=object)


def _known(value: object) -> bool:
    return value is not None and value != UNDETERMINED


def split_leaves(leaves: Leaves, split: np.ndarray) -> Leaves:
    """``leaves`` with each leaf where ``split`` is true replaced by its ``2**k`` children."""
    split = np.asarray(split, dtype=bool)
    k = leaves.coords.shape[1]
    offsets = np.indices((2,) * k).reshape(k, -1).T  # (2**k, k)
    parents = leaves.coords[split]
    children = (2 * parents[:, None, :] + offsets[None, :, :]).reshape(-1, k)
    depth = np.concatenate([leaves.depth[~split], np.repeat(leaves.depth[split] + 1, 2**k)])
    return Leaves(depth, np.concatenate([leaves.coords[~split], children]))
