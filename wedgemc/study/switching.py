"""Switching points of the record window per instance: ``switching/part-NNNNN.parquet``.

Enabled by ``[report]`` (the bifurcation diagrams need them) or ``[output] switching =
true``. One file per shard, next to the instance shard of the same index, with one row
per switching event of the record window (INTERFACE.md "Output folder"):
``instance_id`` (int64), ``event`` (``impact`` ``capture`` ``zero_velocity`` ``release``
``separation``), ``label`` (the mapping that starts there, int32), ``t``, ``phase`` =
``mod(Omega t, 2 pi)``, ``x1 y1 x2 y2`` (post-impact velocities at an impact) and
``period`` (forcing period of the window it falls in, 0 .. R-1, int32).

The Taichi kernel records the events while it integrates (``event_capacity`` > 0); the
record has a fixed size per instance, :func:`event_capacity`, so an instance with more
window events than that (heavy chatter over a long window) keeps its *first* events and
counts as truncated (``truncated_instances`` in the file metadata). The event buffer of
one launch is bounded by :data:`EVENT_BUFFER_BYTES`: with switching on, a shard is
integrated in launches of fewer instances, which changes nothing in the results.

Safety is that of the instance shards: written atomically *before* the instance shard of
the same index, with its identity in the Parquet metadata; on ``--resume``
:func:`reconcile_switching` keeps a finished shard only if its switching file verifies.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from wedgemc.atlas.shards import atomic_write, shard_name, shard_path, stray_temporary_files
from wedgemc.ensemble import INITIAL_COLUMNS, assemble_instance_table, iter_parameters, prepare_table
from wedgemc.status import EventKind

SWITCHING_DIR = "switching"
#: Key of the shard identity in the Parquet key-value metadata.
METADATA_KEY = b"wedgemc_switching"
#: Most window events recorded per instance (a chatter attractor has ~25 per period).
MAX_EVENTS_PER_INSTANCE = 2048
#: Bound of the event buffer of one engine launch (instances x capacity x fields x 8 B).
EVENT_BUFFER_BYTES = 256 * 2**20

#: Arrow schema of a switching shard, in column order.
SWITCHING_SCHEMA = pa.schema([
    pa.field("instance_id", pa.int64(), nullable=False), pa.field("event", pa.string(), nullable=False),
    pa.field("label", pa.int32(), nullable=False),
    *[pa.field(name, pa.float64(), nullable=False) for name in ("t", "phase", "x1", "y1", "x2", "y2")],
    pa.field("period", pa.int32(), nullable=False),
])
SWITCHING_COLUMNS: tuple[str, ...] = tuple(SWITCHING_SCHEMA.names)
_EVENT_LABELS = np.array([kind.label for kind in EventKind], dtype=object)


def switching_enabled(config: Any) -> bool:
    """Whether a study writes switching shards (``[report]`` or ``[output] switching``)."""
    return bool(config.output.switching or config.report is not None)


def switching_path(folder: str | Path, index: int) -> Path:
    """``switching/part-NNNNN.parquet`` of shard ``index`` in a study folder."""
    return Path(folder) / SWITCHING_DIR / shard_name(index)


def event_capacity(integrate: Any) -> int:
    """Window events recorded per instance: every event the budget allows, at most
    :data:`MAX_EVENTS_PER_INSTANCE`."""
    return int(min(MAX_EVENTS_PER_INSTANCE, integrate.max_events_per_period * integrate.record_periods + 2))


def empty_events() -> pd.DataFrame:
    """A switching table with no rows (the schema's dtypes)."""
    return SWITCHING_SCHEMA.empty_table().to_pandas()


# --------------------------------------------------------------------------- integration
def initial_mode(config: Any) -> str:
    """``[initial] mode`` of a study (``"auto"`` without an ``[initial]`` table)."""
    return config.initial.mode if config.initial is not None else "auto"


def integrate_with_switching(samples: pd.DataFrame, config: Any, engine: str,
                             progress: Callable[[int], None] | None = None
                             ) -> tuple[pd.DataFrame, pd.DataFrame, int]:
    """Integrate a shard's instances and keep their window events.

    Parameters
    ----------
    samples
        Sampled instances (:func:`wedgemc.study.sampling.sample_instances`).
    config
        The study (``[integrate]``, ``[classify]``, ``[execution]``).
    engine
        ``"taichi"`` or ``"reference"``.
    progress
        Called with each number of instances finished.

    Returns
    -------
    table : pandas.DataFrame
        The instance table, as :func:`wedgemc.ensemble.integrate_ensemble` returns it.
    events : pandas.DataFrame
        :data:`SWITCHING_COLUMNS`, instance by instance, time ordered.
    truncated : int
        Instances whose event record was cut at :func:`event_capacity`.
    """
    prepared = prepare_table(samples)
    if engine == "taichi":
        results, events, truncated = _run_taichi(prepared, config, progress)
    else:
        results, events, truncated = _run_reference(prepared, config, progress)
    return assemble_instance_table(prepared, results), events, truncated


def _run_taichi(prepared: pd.DataFrame, config: Any, progress: Callable[[int], None] | None):
    from wedgemc.engine.ensemble import _RESULT_KEYS, TaichiEngine
    from wedgemc.engine.runtime import ensure_taichi

    ensure_taichi(config.execution.arch, config.execution.cpu_threads)
    from wedgemc.engine import kernels

    integrate = config.integrate
    capacity = event_capacity(integrate)
    per_instance = capacity * kernels.N_EVENT_FIELDS * 8
    launch = max(1, min(config.execution.batch_size, EVENT_BUFFER_BYTES // per_instance, len(prepared)))
    engine = TaichiEngine(integrate, config.classify, arch=config.execution.arch, batch_size=launch,
                          event_capacity=capacity)
    results: dict[str, list] = {key: [] for key in _RESULT_KEYS}
    parts, truncated = [], 0
    for start in range(0, len(prepared), launch):
        batch = prepared.iloc[start:start + launch]
        records = engine.run_batch(batch, initial_mode(config))
        for key, values in engine.classify_batch(records, batch).items():
            results[key].extend(values)
        counts = np.minimum(records.flags[:, kernels.FLAG_EVENTS], capacity)
        truncated += int(np.count_nonzero(records.flags[:, kernels.FLAG_EVENTS_LOST]))
        parts.append(_kernel_events(records.events, counts, batch, integrate.transient_periods))
        if progress is not None:
            progress(len(batch))
    return results, _concat(parts), truncated


def _kernel_events(raw: np.ndarray, counts: np.ndarray, batch: pd.DataFrame, transient: int) -> pd.DataFrame:
    """Kernel event records of one launch -> switching rows (vectorised
    :func:`wedgemc.engine.single.events_frame`)."""
    keep = np.arange(raw.shape[1])[None, :] < counts[:, None]
    rows = raw[keep]  # row-major: instance by instance, each in time order
    owner = np.repeat(np.arange(len(counts)), counts)
    omega = batch["Omega"].to_numpy(float)[owner]
    t0 = batch["t0"].to_numpy(float)[owner]
    period = 2.0 * np.pi / omega
    # The phase from the time inside the forcing period, as the kernel computes it.
    local = rows[:, 0] - t0 - (transient + rows[:, 10]) * period
    phase = np.mod(np.fmod(omega * t0, 2.0 * np.pi) + omega * local, 2.0 * np.pi)
    return pd.DataFrame({
        "instance_id": batch["instance_id"].to_numpy(np.int64)[owner],
        "event": _EVENT_LABELS[rows[:, 1].astype(np.int64)], "label": rows[:, 2].astype(np.int32),
        "t": rows[:, 0], "phase": phase, "x1": rows[:, 3], "y1": rows[:, 4], "x2": rows[:, 5],
        "y2": rows[:, 6], "period": rows[:, 10].astype(np.int32),
    })


def _run_reference(prepared: pd.DataFrame, config: Any, progress: Callable[[int], None] | None):
    from wedgemc.ensemble import RESULT_COLUMNS
    from wedgemc.model.initial import InitialState
    from wedgemc.orbit import simulate

    integrate = config.integrate
    results: dict[str, list] = {name: [] for name in RESULT_COLUMNS}
    parts = []
    values = prepared[list(INITIAL_COLUMNS)].to_numpy(float)
    ids = prepared["instance_id"].to_numpy(np.int64)
    for i, (params, (t0, x1, y1, x2, y2)) in enumerate(zip(iter_parameters(prepared), values)):
        initial = InitialState(t0=t0, x1=x1, y1=y1, x2=x2, y2=y2, mode=initial_mode(config))
        run = simulate(params, initial, engine="reference", integrate=integrate, classify=config.classify)
        for name in RESULT_COLUMNS:
            results[name].append(run.summary[name])
        ev = run.events
        t_ref = run.t_ref
        window = np.floor((ev["t"].to_numpy(float) - t_ref) / params.period)
        parts.append(pd.DataFrame({
            "instance_id": np.full(len(ev), ids[i], np.int64), "event": ev["event"].astype(str).to_numpy(),
            "label": ev["label"].to_numpy(np.int32), **{c: ev[c].to_numpy(float) for c in
                                                        ("t", "phase", "x1", "y1", "x2", "y2")},
            "period": np.clip(window, 0, integrate.record_periods - 1).astype(np.int32),
        }))
        if progress is not None:
            progress(1)
    return results, _concat(parts), 0


def _concat(parts: list[pd.DataFrame]) -> pd.DataFrame:
    parts = [p for p in parts if len(p)]
    return pd.concat(parts, ignore_index=True)[list(SWITCHING_COLUMNS)] if parts else empty_events()


# --------------------------------------------------------------------------- files
def write_switching_shard(events: pd.DataFrame, path: str | Path, identity: dict[str, Any]) -> Path:
    """Write one switching shard atomically with ``identity`` (plus counts) in its metadata."""
    arrays = [pa.array(events[name].to_numpy(), type=SWITCHING_SCHEMA.field(name).type)
              for name in SWITCHING_COLUMNS]
    meta = {METADATA_KEY: json.dumps(dict(identity), sort_keys=True).encode()}
    table = pa.Table.from_arrays(arrays, schema=SWITCHING_SCHEMA.with_metadata(meta))
    return atomic_write(path, lambda stream: pq.write_table(table, stream, compression="zstd"))


def read_switching_identity(path: str | Path) -> dict[str, Any] | None:
    """The identity of a switching shard (``rows`` added), or ``None`` when unreadable."""
    try:
        schema = pq.read_schema(path)
        rows = pq.read_metadata(path).num_rows
        raw = (schema.metadata or {}).get(METADATA_KEY)
        if raw is None or schema.remove_metadata() != SWITCHING_SCHEMA:
            return None
        identity = json.loads(raw)
    except (OSError, pa.ArrowException, ValueError):
        return None
    if not isinstance(identity, dict):
        return None
    identity["rows"] = rows
    return identity


def reconcile_switching(manifest: Any) -> None:
    """Make a resumed manifest's shards agree with the switching files on disk.

    A finished shard whose switching file is missing or does not verify is dropped
    (its instance shard deleted, so that both are recomputed together); switching files
    of shards that are not finished, and stray temporary files, are deleted.
    """
    folder = Path(manifest.folder)
    directory = folder / SWITCHING_DIR
    for stray in stray_temporary_files(directory):
        stray.unlink(missing_ok=True)
    for index in sorted(manifest.shards):
        record = manifest.shards[index]
        identity = read_switching_identity(switching_path(folder, index))
        wanted = {"config_sha256": manifest.config_sha256, "index": index, "start": record.start,
                  "stop": record.stop}
        if identity is None or {k: identity.get(k) for k in wanted} != wanted:
            del manifest.shards[index]
            shard_path(folder, index).unlink(missing_ok=True)
            continue
        record.switching = f"{SWITCHING_DIR}/{shard_name(index)}"
        record.switching_events = int(identity["rows"])
    if directory.is_dir():
        for path in directory.glob("part-*.parquet"):
            index = _index(path)
            if index is None or index not in manifest.shards:
                path.unlink(missing_ok=True)


def _index(path: Path) -> int | None:
    stem = path.name[len("part-"):-len(".parquet")]
    return int(stem) if stem.isdigit() else None


def switching_files(folder: str | Path) -> list[Path]:
    """Switching shards of a study folder in index order."""
    directory = Path(folder) / SWITCHING_DIR
    if not directory.is_dir():
        return []
    found = [(i, p) for p in directory.glob("part-*.parquet") if (i := _index(p)) is not None]
    return [p for _, p in sorted(found)]


def read_switching(folder: str | Path, columns: list[str] | None = None,
                   last_periods: int | None = None, record_periods: int | None = None) -> pd.DataFrame:
    """All switching rows of a study folder (``columns`` only; empty when none were written).

    ``last_periods`` with ``record_periods`` keeps only events of the last forcing periods
    of the window (what a bifurcation diagram plots), filtered while reading.
    """
    paths = switching_files(folder)
    if not paths:
        return empty_events() if columns is None else empty_events()[columns]
    filters = None
    if last_periods is not None and record_periods is not None:
        filters = [("period", ">=", max(0, record_periods - last_periods))]
    tables = [pq.read_table(p, columns=columns, filters=filters) for p in paths]
    return pa.concat_tables(tables).replace_schema_metadata(None).to_pandas()


__all__ = ["EVENT_BUFFER_BYTES", "MAX_EVENTS_PER_INSTANCE", "SWITCHING_COLUMNS", "SWITCHING_DIR",
           "SWITCHING_SCHEMA", "empty_events", "event_capacity", "integrate_with_switching", "read_switching",
           "reconcile_switching", "switching_enabled", "switching_files", "switching_path",
           "write_switching_shard", "read_switching_identity"]
