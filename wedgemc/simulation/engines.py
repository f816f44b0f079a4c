"""The engine registry: every way of integrating an ensemble, behind one protocol.

The shape of scipy's ``solve_ivp(method=...)``: :data:`ENGINES` maps a name to a class
derived from :class:`Engine`; :func:`wedgemc.simulation.ensemble.integrate_ensemble`
and :func:`wedgemc.simulate` look the name up with :func:`engine_class` and call it.
Adding an engine is one class with :func:`register_engine`. An engine integrates a
prepared instance table and returns the result columns (classified), and, when asked,
the window's switching events (:data:`wedgemc.contract.columns.SWITCHING`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np
import pandas as pd

from wedgemc.contract.columns import INSTANCE_INITIAL, INSTANCE_RESULTS, SWITCHING, names
from wedgemc.contract.settings import ClassifySettings, IntegrateSettings
from wedgemc.contract.timing import CLOCK
from wedgemc.errors import ConfigError
from wedgemc.model.initial import InitialState
from wedgemc.model.params import PARAMETER_NAMES, Parameters
from wedgemc.simulation.kernel_verdicts import kernel_verdicts, transient_used

__all__ = ["DEFAULT_ENGINE", "ENGINES", "Engine", "EnsembleRun", "MAX_EVENTS_PER_INSTANCE", "ReferenceEngine",
           "TaichiEnsembleEngine", "empty_events", "engine_class", "event_capacity", "register_engine"]

#: The engine every entry point uses unless told otherwise.
DEFAULT_ENGINE = "taichi"
#: Most window events recorded per instance (a chatter attractor has ~25 per period).
MAX_EVENTS_PER_INSTANCE = 2048
#: Bound of the event buffer of one Taichi launch (instances x capacity x fields x 8 B).
EVENT_BUFFER_BYTES = 256 * 2**20
SWITCHING_COLUMNS = names(SWITCHING)
RESULT_COLUMNS = names(INSTANCE_RESULTS)
INITIAL_COLUMNS = names(INSTANCE_INITIAL)

ENGINES: dict[str, type[Engine]] = {}
ProgressCallback = Callable[[int], None]
EnsembleRun = tuple[dict[str, list], "pd.DataFrame | None", int]


def register_engine(cls: type[Engine]) -> type[Engine]:
    """Class decorator: make ``cls`` available as ``engine=cls.name``."""
    ENGINES[cls.name] = cls
    return cls


def engine_class(name: str) -> type[Engine]:
    """The registered engine ``name``; a :class:`ConfigError` naming the choices otherwise."""
    if name not in ENGINES:
        raise ConfigError("engine", name, "one of " + ", ".join(map(repr, ENGINES)))
    return ENGINES[name]


def event_capacity(integrate: IntegrateSettings) -> int:
    """Window events recorded per instance: every event the budget allows, at most
    :data:`MAX_EVENTS_PER_INSTANCE`."""
    return int(min(MAX_EVENTS_PER_INSTANCE, integrate.max_events_per_period * integrate.record_periods + 2))


def empty_events() -> pd.DataFrame:
    """A switching table with no rows (the contract's dtypes)."""
    dtypes = {c.name: ("object" if c.dtype == "string" else c.dtype) for c in SWITCHING}
    return pd.DataFrame({name: pd.Series(dtype=dtype) for name, dtype in dtypes.items()})


def _concat(parts: list[pd.DataFrame]) -> pd.DataFrame:
    parts = [p for p in parts if len(p)]
    return pd.concat(parts, ignore_index=True)[list(SWITCHING_COLUMNS)] if parts else empty_events()


def _with_capped_rows(results: dict[str, list], capped: np.ndarray, steps: np.ndarray, prepared: pd.DataFrame,
                      max_steps: int) -> dict[str, list]:
    """The result columns of every row of ``prepared``: ``results`` (of the launched rows, in
    order) with the rows over the grid cap (:func:`~wedgemc.classify.verdict.grid_capped_columns`) put back."""
    from wedgemc.classify.verdict import grid_capped_columns

    self_locking = np.tan(prepared["theta"].to_numpy(float)) <= prepared["mu"].to_numpy(float)
    launched = iter(range(int((~capped).sum())))
    out: dict[str, list] = {key: [] for key in results}
    for row, is_capped in enumerate(capped):
        if is_capped:
            columns = grid_capped_columns(steps[row], max_steps, bool(self_locking[row]))
            for key in out:
                out[key].append(columns[key])
        else:
            k = next(launched)
            for key in out:
                out[key].append(results[key][k])
    return out


class Engine(ABC):
    """Protocol of an ensemble engine (subclass it and :func:`register_engine` it).

    ``run`` integrates and classifies every row of a prepared table
    (:func:`~wedgemc.simulation.ensemble.prepare_table`) and returns ``(results, events,
    truncated)``: the result columns by name, the switching events (``None`` unless
    ``record_events``) and the number of instances whose event record was cut.
    ``simulate`` integrates one instance into an :class:`~wedgemc.simulation.orbit.OrbitResult`.
    """

    name: ClassVar[str]

    def __init__(self, integrate: IntegrateSettings, classify: ClassifySettings, *, arch: str = "cpu",
                 batch_size: int = 65536, initial_mode: str = "auto") -> None:
        self.integrate = integrate
        self.classify = classify
        self.arch = arch
        self.batch_size = batch_size
        self.initial_mode = initial_mode

    @abstractmethod
    def run(self, prepared: pd.DataFrame, progress: ProgressCallback | None = None,
            record_events: bool = False) -> EnsembleRun:
        """Result columns, events (or ``None``) and the truncated-record count of ``prepared``."""

    @classmethod
    @abstractmethod
    def simulate(cls, params: Any, initial: InitialState, periods: int | str | None,
                 integrate: IntegrateSettings, classify: ClassifySettings, samples_per_period: int) -> Any:
        """One instance in full, as an :class:`~wedgemc.simulation.orbit.OrbitResult`."""

    @classmethod
    def check_settings(cls, integrate: IntegrateSettings) -> None:
        """Raise a :class:`ConfigError` for settings this engine cannot honour (before any work)."""

    def prepare(self, record_events: bool = False) -> None:
        """Get ready for :meth:`run` (compile what it needs); nothing by default."""


@register_engine
class TaichiEnsembleEngine(Engine):
    """The parallel Taichi kernel (:mod:`wedgemc.engine`), in batches of ``batch_size``."""

    name = "taichi"

    def run(self, prepared: pd.DataFrame, progress: ProgressCallback | None = None,
            record_events: bool = False) -> EnsembleRun:
        from wedgemc.contract.records import N_EVENT_FIELDS, KernelFlag
        from wedgemc.engine.ensemble import TaichiEngine
        from wedgemc.engine.layout import grid_steps

        # Bounded work: rows whose grid exceeds the cap are decided here and never launched.
        steps = grid_steps(prepared, self.integrate)
        capped = self.integrate.grid_capped(steps)
        every = prepared
        if capped.any():
            prepared = prepared.iloc[np.flatnonzero(~capped)]
            if progress is not None:
                progress(int(capped.sum()))
        capacity = event_capacity(self.integrate) if record_events else 0
        launch = min(self.batch_size, max(1, len(prepared)))
        if record_events:
            launch = max(1, min(launch, EVENT_BUFFER_BYTES // (capacity * N_EVENT_FIELDS * 8)))
        engine = TaichiEngine(self.integrate, self.classify, arch=self.arch, batch_size=launch,
                              event_capacity=capacity)
        results: dict[str, list] = {key: [] for key in RESULT_COLUMNS}
        parts, truncated = [], 0
        for start in range(0, len(prepared), launch):
            batch = prepared.iloc[start:start + launch]
            records = engine.run_batch(batch, self.initial_mode)
            with CLOCK.measure("classification"):
                columns = self.classify_batch(records, batch)
            for key, values in columns.items():
                results[key].extend(values)
            if record_events:
                truncated += int(np.count_nonzero(records.flags[:, KernelFlag.EVENTS_LOST]))
                parts.append(self.switching_rows(records, capacity, batch))
            if progress is not None:
                progress(len(batch))
        if capped.any():
            results = _with_capped_rows(results, capped, steps, every, self.integrate.max_steps_per_period)
        return results, (_concat(parts) if record_events else None), truncated

    def prepare(self, record_events: bool = False) -> None:
        """Compile (or load from Taichi's offline cache) the kernel :meth:`run` launches, with no work."""
        from wedgemc.engine.ensemble import TaichiEngine

        TaichiEngine(self.integrate, self.classify, arch=self.arch, batch_size=1,
                     event_capacity=event_capacity(self.integrate) if record_events else 0).warm_up()

    def classify_batch(self, records: Any, prepared: pd.DataFrame) -> dict[str, list]:
        """Instance columns of every row of a batch (the vectorised classifier)."""
        from wedgemc.classify.batch import classify_records

        periods = 2.0 * np.pi / prepared["Omega"].to_numpy(float)
        self_locking = np.tan(prepared["theta"].to_numpy(float)) <= prepared["mu"].to_numpy(float)
        columns = classify_records(records, self.integrate.record_periods, periods, self.classify)
        columns["self_locking"] = self_locking[:records.n].tolist()
        verdicts = kernel_verdicts(records, columns["status"], columns["period"], self.integrate, self.classify)
        # A status the settling rule changed (converging) is also the row's family, as in the reference.
        columns["structure_family"] = [v["status"] if v["status"] != status else family for v, status, family
                                       in zip(verdicts, columns["status"], columns["structure_family"])]
        for key in ("status", "transient_used", "contraction", "status_reason"):
            columns[key] = [v[key] for v in verdicts]
        if self.classify.accelerate:
            self.accelerate_rows(columns, prepared)
        return {key: columns[key] for key in RESULT_COLUMNS}

    def accelerate_rows(self, columns: dict[str, list], prepared: pd.DataFrame) -> None:
        """``[classify] accelerate``: every ``converging`` row is run again by the reference
        engine, whose run hands it to the Newton refinement (:mod:`wedgemc.orbits.accelerate`);
        the row takes that run's columns (README, *Settling: the auto transient*)."""
        rows = [k for k, status in enumerate(columns["status"]) if status == "converging"]
        if not rows:
            return
        results, _, _ = ReferenceEngine(self.integrate, self.classify, initial_mode=self.initial_mode).run(
            prepared.iloc[rows])
        for position, k in enumerate(rows):
            for key in RESULT_COLUMNS:
                if key in columns:
                    columns[key][k] = results[key][position]

    def switching_rows(self, records: Any, capacity: int, batch: pd.DataFrame) -> pd.DataFrame:
        """The recorded window events of a batch as switching rows."""
        from wedgemc.engine.records import EVENT_KIND_LABELS, event_columns, event_phase

        import pyarrow as pa

        owner, ev = event_columns(records, capacity)
        omega = batch["Omega"].to_numpy(float)[owner]
        t0 = batch["t0"].to_numpy(float)[owner]
        # The names from their codes through an Arrow dictionary: pandas gets the string column it
        # would infer, without first making one Python string per event (3-4x cheaper per shard).
        names = pa.DictionaryArray.from_arrays(pa.array(ev["kind"], pa.int32()),
                                               pa.array(EVENT_KIND_LABELS.tolist(), pa.string()))
        return pd.DataFrame({
            "instance_id": batch["instance_id"].to_numpy(np.int64)[owner],
            "event": names.cast(pa.string()).to_pandas(), "label": ev["label"].astype(np.int32), "t": ev["t"],
            "phase": event_phase(ev["t"], ev["period"], omega, t0, transient_used(records, self.integrate)[owner]),
            "x1": ev["x1"], "y1": ev["y1"], "x2": ev["x2"], "y2": ev["y2"], "period": ev["period"].astype(np.int32),
        })

    @classmethod
    def simulate(cls, params, initial, periods, integrate, classify, samples_per_period):
        from wedgemc.simulation.taichi_orbit import simulate_taichi

        return simulate_taichi(params, initial, periods, integrate, classify, samples_per_period)


@register_engine
class ReferenceEngine(Engine):
    """The pure-Python reference integrator, row by row (slow; the cross-check)."""

    name = "reference"

    def run(self, prepared: pd.DataFrame, progress: ProgressCallback | None = None,
            record_events: bool = False) -> EnsembleRun:
        integrate = self.integrate
        results: dict[str, list] = {name: [] for name in RESULT_COLUMNS}
        parts = []
        values = prepared[list(INITIAL_COLUMNS)].to_numpy(float)
        ids = prepared["instance_id"].to_numpy(np.int64)
        for i, (row, (t0, x1, y1, x2, y2)) in enumerate(zip(prepared[list(PARAMETER_NAMES)].to_numpy(float), values)):
            params = Parameters(**dict(zip(PARAMETER_NAMES, row)))
            initial = InitialState(t0=t0, x1=x1, y1=y1, x2=x2, y2=y2, mode=self.initial_mode)
            run = self.simulate(params, initial, None, integrate, self.classify, 400)
            for name in RESULT_COLUMNS:
                results[name].append(run.summary[name])
            if record_events:
                parts.append(self._switching_rows(run.events, ids[i], t0, params.period,
                                                  int(run.summary["transient_used"])))
            if progress is not None:
                progress(1)
        return results, (_concat(parts) if record_events else None), 0

    def _switching_rows(self, ev: pd.DataFrame, instance_id: int, t0: float, period: float,
                        transient_used: int) -> pd.DataFrame:
        t_ref = t0 + transient_used * period
        window = np.floor((ev["t"].to_numpy(float) - t_ref) / period)
        return pd.DataFrame({
            "instance_id": np.full(len(ev), instance_id, np.int64), "event": ev["event"].astype(str).to_numpy(),
            "label": ev["label"].to_numpy(np.int32),
            **{c: ev[c].to_numpy(float) for c in ("t", "phase", "x1", "y1", "x2", "y2")},
            "period": np.clip(window, 0, self.integrate.record_periods - 1).astype(np.int32),
        })

    @classmethod
    def simulate(cls, params, initial, periods, integrate, classify, samples_per_period):
        from wedgemc.simulation.orbit import simulate_reference

        return simulate_reference(params, initial, periods, integrate, classify, samples_per_period)
