"""What adaptive refinement saves: ``python -m wedgemc.bench.adaptive`` (README, *Adaptive refinement*).

Runs ``studies/adaptive_quickstart.toml`` (the quick start's theta x mu square, 8 x 8 root
cells, ``max_depth = 3``: leaves down to 1/64 of each axis) and compares its instances with
what a uniform 64 x 64 design needs for the same verdicts at the finest resolution:

* each finest cell inside a decided leaf must reach that leaf's verdict on its own; at
  the leaf's observed share ``p`` that takes ``instances_to_decide(p)`` instances
  (:func:`wedgemc.atlas.intervals.instances_to_decide`; 49 for a share of 0 at the
  quick start's threshold 5 % and confidence 95 %);
* a **uniform design** puts the same number in every cell (it cannot know the shares in
  advance): the largest of those numbers, times 4096 cells;
* its **floor**: a uniform design that certifies even one cell stuck-free puts at least
  ``fewest_to_certify`` (49) instances in every cell, whatever the other cells need;
* the **per-cell lower bound** gives every cell only what it needs (an oracle that knew
  the shares): the sum; the undetermined leaves count with the instances the adaptive run
  spent on them, so they favour neither side.

By default the integration is reduced (``transient_periods = 30``, ``record_periods = 8``,
``steps_per_period = 64``, ``max_period = 4``) so that the run fits a few minutes on two
cores; ``--full`` keeps the study's settings. The verdicts, not the physics, are measured:
both designs are compared on the same classification.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from wedgemc.atlas.aggregate import atlas_levels
from wedgemc.atlas.intervals import instances_to_decide
from wedgemc.atlas.verdicts import STUCK_FREE, STUCK_PRONE, UNDETERMINED, fewest_to_certify
from wedgemc.study.adaptive import read_leaves, run_adaptive_study
from wedgemc.study.config import parse_config

__all__ = ["REDUCED_CLASSIFY", "REDUCED_INTEGRATE", "compare_with_uniform", "main"]

#: The reduced settings of the default measurement (module docstring).
REDUCED_INTEGRATE = {"transient_periods": 30, "record_periods": 8, "steps_per_period": 64}
REDUCED_CLASSIFY = {"max_period": 4}
DEFAULT_CONFIG = Path(__file__).resolve().parents[2] / "studies" / "adaptive_quickstart.toml"


def compare_with_uniform(folder: str | Path, threshold: float, confidence: float) -> dict[str, Any]:
    """The comparison of the module docstring for the adaptive study in ``folder``."""
    found = read_leaves(folder)
    if found is None:
        raise ValueError(f"{folder} has no atlas/leaves.parquet (not an [adaptive] study)")
    leaves, grid = found
    k = len(grid.axes)
    fine_cells = int(np.prod(grid.fine_shape))
    per_leaf_cells = (2 ** (grid.max_depth - leaves["depth"].to_numpy())) ** k
    verdict = leaves["verdict"].to_numpy(dtype=object)
    decided = np.isin(verdict, [STUCK_FREE, STUCK_PRONE])
    share = leaves["stuck_prone_fraction"].to_numpy(float)
    needed = np.asarray(instances_to_decide(np.where(decided, share, np.nan), threshold, confidence), float)
    counts = leaves["count"].to_numpy()
    uniform_per_cell = int(np.nanmax(needed[decided])) if decided.any() else 0
    lower_bound = int(np.nansum(needed[decided] * per_leaf_cells[decided]) + counts[~decided].sum())
    adaptive = int(counts.sum())
    finest = leaves["depth"].to_numpy() == grid.max_depth
    floor = int(fewest_to_certify(threshold, confidence) or 0) if (verdict == STUCK_FREE).any() else 0
    return {
        "finest_width": f"1/{grid.axes[0].bins * 2 ** grid.max_depth} of each axis",
        "adaptive_instances": adaptive,
        "leaves": int(len(leaves)),
        "leaves_by_depth": {int(d): int(n) for d, n in zip(*np.unique(leaves["depth"], return_counts=True))},
        "leaves_by_verdict": {v: int(np.sum(verdict == v)) for v in (STUCK_FREE, UNDETERMINED, STUCK_PRONE)},
        "finest_leaves": int(finest.sum()),
        "finest_leaves_decided": int((finest & decided).sum()),
        "area_decided": float(per_leaf_cells[decided].sum() / fine_cells),
        "uniform_cells": fine_cells,
        "uniform_per_cell": uniform_per_cell,
        "uniform_instances": uniform_per_cell * fine_cells,
        "uniform_over_adaptive": round(uniform_per_cell * fine_cells / adaptive, 2),
        "uniform_floor_per_cell": floor,
        "uniform_floor_instances": floor * fine_cells,
        "uniform_floor_over_adaptive": round(floor * fine_cells / adaptive, 2),
        "lower_bound_instances": lower_bound,
        "lower_bound_over_adaptive": round(lower_bound / adaptive, 2),
    }


def main(argv: list[str] | None = None) -> int:
    """Run the measurement and print its numbers (JSON with ``--json``)."""
    parser = argparse.ArgumentParser(prog="python -m wedgemc.bench.adaptive", description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=DEFAULT_CONFIG)
    parser.add_argument("--output", type=Path, default=Path("runs/bench_adaptive"))
    parser.add_argument("--full", action="store_true", help="keep the study's [integrate] and [classify]")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    with open(args.config, "rb") as stream:
        data = tomllib.load(stream)
    if not args.full:
        data["integrate"], data["classify"] = dict(REDUCED_INTEGRATE), dict(REDUCED_CLASSIFY)
    report = data.pop("report", None) or {}  # no report to build (and no switching points to write)
    if "stuck_free_threshold" in report:  # the atlas still reads its threshold from [report]
        data["report"] = {"stuck_free_threshold": report["stuck_free_threshold"]}
    config = parse_config(data, source=str(args.config))
    confidence, threshold = atlas_levels(config)
    started = time.perf_counter()
    summary = run_adaptive_study(config, args.output, force=True, quiet=True)
    result = {"config": str(args.config), "integrate": data["integrate"], "classify": data.get("classify", {}),
              "seconds": round(time.perf_counter() - started, 1),
              **compare_with_uniform(summary.output, threshold, confidence)}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for key, value in result.items():
            print(f"{key:26s} {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
