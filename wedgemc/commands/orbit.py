"""``wedgemc orbit``: one config -> one simulated instance -> files on disk.

Writes into the output folder: ``events.parquet`` (switching events of the record
window), ``timeseries.parquet`` (dense samples of the plotted periods), ``summary.json``
(the ``--json`` object) and the figures ``histories.png``, ``phase_planes.png`` and
``friction_loop.png``. Files are written under a temporary name and renamed, so an
interrupted run never leaves a truncated file behind.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from wedgemc.atlas.shards import atomic_write, atomic_write_text
from wedgemc.contract.columns import ORBIT_EVENTS, ORBIT_TIMESERIES, annotate_table
from wedgemc.simulation.api import simulate
from wedgemc.simulation.engines import DEFAULT_ENGINE
from wedgemc.simulation.orbit import OrbitResult


def default_engine() -> str:
    """The default engine (:data:`wedgemc.simulation.engines.DEFAULT_ENGINE`)."""
    return DEFAULT_ENGINE


def run_orbit_command(config_path: Path, *, periods: int | None = None, engine: str | None = None,
                      output: Path | None = None, figures: bool = True,
                      refine: bool = False) -> tuple[OrbitResult, Path, list[Path]]:
    """Load ``config_path``, simulate its ``[model]``/``[initial]`` instance and write the outputs.

    ``refine`` (or ``[classify] refine = true``) adds Newton refinement and stability
    (``wedgemc.orbits``) to the result's fields. Returns the result, the output folder
    and the files written.
    """
    from wedgemc.study.config import load_config

    config = load_config(config_path)
    engine = engine or default_engine()
    result = simulate(config.params, config.initial, periods="auto" if periods is None else periods,
                      engine=engine, integrate=config.integrate, classify=config.classify)
    if refine or config.classify.refine:
        from wedgemc.commands.continuation import refine_orbit

        result.extra.update(refine_orbit(result))
    folder = Path(output) if output is not None else Path("runs") / f"orbit-{config.study.name}"
    folder.mkdir(parents=True, exist_ok=True)
    files = [
        _write_parquet(result.events, folder / "events.parquet", ORBIT_EVENTS),
        _write_parquet(result.timeseries, folder / "timeseries.parquet", ORBIT_TIMESERIES),
        _write_text(json.dumps(result.to_json_dict(), indent=2), folder / "summary.json"),
    ]
    if figures:
        from wedgemc.report.orbit_figures import write_orbit_figures

        info = {"title": _title(result), "units": _units(config.model_table)}
        shown = result.events[result.events["t"] >= result.timeseries["t"].min()]
        files.extend(write_orbit_figures(result.timeseries, shown, info, folder))
    return result, folder, files


def _title(result: OrbitResult) -> str:
    s = result.summary
    return f"{s['structure']}   period {s['period']}   {s['status']}   (Omega = {result.params.Omega:g})"


def _units(model_table: dict) -> str:
    return "SI" if model_table.get("preset", "generic") == "field" else "dimensionless"


def _write_parquet(frame: pd.DataFrame, path: Path, columns) -> Path:
    table = annotate_table(pa.Table.from_pandas(frame, preserve_index=False), columns)
    return atomic_write(path, lambda stream: pq.write_table(table, stream))


def _write_text(text: str, path: Path) -> Path:
    return atomic_write_text(path, text + "\n")
