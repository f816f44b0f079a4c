"""``integrate_ensemble``: a table of instances in, the instance table out.

The one entry point shared by studies, benchmarks and users: every row of the input
(model parameters and initial values) is integrated and classified, and the result
has the instance columns of INTERFACE.md in the same row order. ``engine="taichi"``
runs the parallel kernels (``wedgemc.engine``); ``engine="reference"`` runs the
pure-Python integrator row by row (slow; the cross-check and the fallback).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import pandas as pd

from wedgemc.errors import ConfigError
from wedgemc.model.initial import INITIAL_MODES, InitialState, contact_tolerance, static_equilibrium
from wedgemc.model.params import PARAMETER_NAMES, PRESETS, Parameters
from wedgemc.settings import ClassifySettings, IntegrateSettings, coerce_settings

#: Initial-value columns of the input and output tables.
INITIAL_COLUMNS: tuple[str, ...] = ("t0", "x1_0", "y1_0", "x2_0", "y2_0")
#: Result columns after the parameters and initial values (INTERFACE.md).
RESULT_COLUMNS: tuple[str, ...] = (
    "status", "period", "structure", "structure_family", "n_impacts", "stuck_fraction",
    "stick_fraction", "stuck_prone", "self_locking", "x1_min", "x1_max", "accel1_min",
    "accel1_max", "friction_work_up", "friction_work_down", "transient_used", "contraction", "status_reason",
)
#: Every column of the instance table, in order.
INSTANCE_TABLE_COLUMNS: tuple[str, ...] = ("instance_id", *PARAMETER_NAMES, *INITIAL_COLUMNS, *RESULT_COLUMNS)
ENGINES = ("taichi", "reference")

ProgressCallback = Callable[[int], None]


def prepare_table(table: pd.DataFrame, preset: str | None = None) -> pd.DataFrame:
    """Complete and validate an instance table (parameters, initial values, ids).

    Missing parameter columns come from ``preset`` (default ``"generic"``); missing
    initial values default to each row's static equilibrium (MODEL.md §9). Every row is
    validated as :class:`~wedgemc.model.params.Parameters`; a bad row raises
    :class:`~wedgemc.errors.ConfigError` naming the row and the column.
    """
    preset = preset or "generic"
    if preset not in PRESETS:
        raise ConfigError("preset", preset, "one of " + ", ".join(map(repr, PRESETS)))
    known = {"instance_id", *PARAMETER_NAMES, *INITIAL_COLUMNS}
    unknown = [c for c in table.columns if c not in known]
    if unknown:
        from wedgemc.errors import nearest_key_hint

        raise ConfigError(f"table column {unknown[0]!r}", unknown[0],
                          "a model parameter (" + " ".join(PARAMETER_NAMES) + ") or an initial value ("
                          + " ".join(INITIAL_COLUMNS) + ")", nearest_key_hint(unknown[0], sorted(known)))
    n = len(table)
    out = pd.DataFrame(index=range(n))
    out["instance_id"] = (table["instance_id"].to_numpy(np.int64) if "instance_id" in table
                          else np.arange(n, dtype=np.int64))
    for name in PARAMETER_NAMES:
        values = table[name].to_numpy(float) if name in table else np.full(n, PRESETS[preset][name])
        out[name] = values
    _validate_rows(out)
    for name in INITIAL_COLUMNS:
        if name in table:
            out[name] = table[name].to_numpy(float)
    missing = [c for c in INITIAL_COLUMNS if c not in table]
    if missing:
        equilibria = [static_equilibrium(params) for params in iter_parameters(out)]
        fields = dict(zip(INITIAL_COLUMNS, ("t0", "x1", "y1", "x2", "y2")))
        for name in missing:
            out[name] = np.array([getattr(e, fields[name]) for e in equilibria], dtype=float)
    _validate_initial(out)
    return out[["instance_id", *PARAMETER_NAMES, *INITIAL_COLUMNS]]


def _validate_rows(frame: pd.DataFrame) -> None:
    """Vectorised domain checks, so a million rows validate quickly; first bad row named."""
    values = {name: frame[name].to_numpy(float) for name in PARAMETER_NAMES}
    rules = [
        ("m1", values["m1"] > 0, "a mass > 0"), ("m2", values["m2"] > 0, "a mass > 0"),
        ("k1", values["k1"] > 0, "a stiffness > 0"), ("k2", values["k2"] > 0, "a stiffness > 0"),
        ("r1", values["r1"] >= 0, "a damping >= 0"), ("r2", values["r2"] >= 0, "a damping >= 0"),
        ("theta", (values["theta"] > 0) & (values["theta"] < np.pi / 2), "an angle in (0, pi/2) radians"),
        ("mu", values["mu"] >= 0, "a friction coefficient >= 0"),
        ("e", (values["e"] >= 0) & (values["e"] <= 1), "a restitution coefficient in [0, 1]"),
        ("Omega", values["Omega"] > 0, "a frequency > 0"),
    ]
    for name in PARAMETER_NAMES:
        bad = ~np.isfinite(values[name])
        if bad.any():
            row = int(np.argmax(bad))
            raise ConfigError(f"row {row}: {name}", float(values[name][row]), "a finite number")
    for name, ok, allowed in rules:
        if not ok.all():
            row = int(np.argmax(~ok))
            raise ConfigError(f"row {row}: {name}", float(values[name][row]), allowed)


def _validate_initial(frame: pd.DataFrame) -> None:
    for name in INITIAL_COLUMNS:
        column = frame[name].to_numpy(float)
        if not np.isfinite(column).all():
            row = int(np.argmax(~np.isfinite(column)))
            raise ConfigError(f"row {row}: {name}", float(column[row]), "a finite number")
    z = frame["x1_0"].to_numpy() - frame["x2_0"].to_numpy()
    scale = (frame["A0"].abs() + frame["B0"].abs() + (frame["m1"] + 2 * frame["m2"]) * frame["g"].abs()) / (4 * frame["k1"])
    tolerance = 1e-12 * np.where(scale > 0, scale, 1.0)
    bad = z < -tolerance
    if bad.any():
        row = int(np.argmax(bad))
        raise ConfigError(f"row {row}: x2_0", float(frame["x2_0"].iloc[row]),
                          f"x2_0 <= x1_0 (z = {z[row]:.6g} < 0: the bolster would penetrate the wedges)")


def iter_parameters(frame: pd.DataFrame):
    """Parameters of each row of a prepared table."""
    columns = [frame[name].to_numpy(float) for name in PARAMETER_NAMES]
    for row in zip(*columns):
        yield Parameters(**dict(zip(PARAMETER_NAMES, row)))


def integrate_ensemble(
    table: pd.DataFrame,
    integrate: IntegrateSettings | Mapping[str, Any] | None = None,
    classify: ClassifySettings | Mapping[str, Any] | None = None,
    engine: str = "taichi",
    arch: str = "cpu",
    preset: str | None = None,
    batch_size: int = 65536,
    progress: ProgressCallback | None = None,
    initial_mode: str = "auto",
) -> pd.DataFrame:
    """Integrate and classify every row of ``table`` (INTERFACE.md Python API).

    Parameters
    ----------
    table
        One row per instance: any model parameter column (missing ones from ``preset``,
        default generic) and the initial values ``t0 x1_0 y1_0 x2_0 y2_0`` (missing:
        static equilibrium). An ``instance_id`` column is kept, else the row number is used.
    integrate, classify
        ``[integrate]`` / ``[classify]`` settings, as objects or dicts of their keys.
    engine
        ``"taichi"`` (parallel kernels) or ``"reference"`` (pure Python, row by row).
    arch
        Taichi architecture, ``"cpu"`` or ``"cuda"``.
    batch_size
        Instances per kernel launch (memory is bounded by one batch).
    progress
        Called with the number of instances finished since the last call.
    initial_mode
        How every row's initial state is read (MODEL.md §9): ``"auto"`` (default),
        ``"free"`` or ``"stick"`` (``[initial] mode``).

    Returns
    -------
    pandas.DataFrame
        :data:`INSTANCE_TABLE_COLUMNS`, one row per input row, same order.
    """
    integrate = coerce_settings(IntegrateSettings, integrate)
    classify = coerce_settings(ClassifySettings, classify)
    if engine not in ENGINES:
        raise ConfigError("engine", engine, "one of " + ", ".join(map(repr, ENGINES)))
    if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
        raise ConfigError("batch_size", batch_size, "an integer >= 1")
    if initial_mode not in INITIAL_MODES:
        raise ConfigError("initial.mode", initial_mode, "one of " + ", ".join(map(repr, INITIAL_MODES)))
    prepared = prepare_table(table, preset)
    if engine == "taichi":
        from wedgemc.engine.ensemble import run_taichi_ensemble

        results = run_taichi_ensemble(prepared, integrate, classify, arch=arch, batch_size=batch_size,
                                      progress=progress, initial_mode=initial_mode)
    else:
        results = _run_reference(prepared, integrate, classify, progress, initial_mode)
    return assemble_instance_table(prepared, results)


def assemble_instance_table(prepared: pd.DataFrame, results: Mapping[str, Any]) -> pd.DataFrame:
    """Join a prepared input table with result columns, with the INTERFACE.md dtypes."""
    out = prepared.copy()
    for name in RESULT_COLUMNS:
        out[name] = results[name]
    return out.astype({
        "status": str, "structure": str, "structure_family": str, "period": np.int32,
        "n_impacts": float, "stuck_fraction": float, "stick_fraction": float,
        "stuck_prone": bool, "self_locking": bool, "x1_min": float, "x1_max": float,
        "accel1_min": float, "accel1_max": float, "friction_work_up": float,
        "friction_work_down": float, "transient_used": np.int32, "contraction": float, "status_reason": str,
    })[list(INSTANCE_TABLE_COLUMNS)]


def _run_reference(prepared: pd.DataFrame, integrate: IntegrateSettings, classify: ClassifySettings,
                   progress: ProgressCallback | None, initial_mode: str = "auto") -> dict[str, list]:
    from wedgemc.orbit import simulate

    results: dict[str, list] = {name: [] for name in RESULT_COLUMNS}
    initial_values = prepared[list(INITIAL_COLUMNS)].to_numpy(float)
    for params, (t0, x1, y1, x2, y2) in zip(iter_parameters(prepared), initial_values):
        initial = InitialState(t0=t0, x1=x1, y1=y1, x2=x2, y2=y2, mode=initial_mode)
        summary = simulate(params, initial, engine="reference", integrate=integrate, classify=classify).summary
        for name in RESULT_COLUMNS:
            results[name].append(summary[name])
        if progress is not None:
            progress(1)
    return results


__all__ = ["INSTANCE_TABLE_COLUMNS", "INITIAL_COLUMNS", "RESULT_COLUMNS", "contact_tolerance",
           "integrate_ensemble", "prepare_table"]
