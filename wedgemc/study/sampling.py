"""Seeded sampling of study instances: ``(config, start, stop)`` -> rows ``start .. stop-1``.

Reproducibility rule (README, *Commands*, `wedgemc study`): an instance's values depend on the config, the seed and
its *instance index* only, never on how the study is cut into shards, so any batch size,
backend or worker count gives the same rows. Each sampler honours it differently:

``random``
    A counter-based generator: Philox keyed by ``SeedSequence(seed)``. Instance ``i``
    owns counter blocks ``i * B .. i * B + B - 1`` (``B = ceil(d / 4)``, four 64-bit
    words per block, one word per varied dimension), so a shard ``advance``-s the
    counter to its first instance and draws only its own rows.
``sobol``
    Scrambled Sobol' points (:class:`scipy.stats.qmc.Sobol`, scrambling seeded by the
    seed); a shard ``fast_forward``-s to its first point. With ``[sensitivity] method =
    "sobol"`` the study is Saltelli's cross-sampled design instead
    (:func:`SALib.sample.sobol.sample`, scrambled and seeded; rows in SALib's order, which
    :func:`SALib.analyze.sobol.analyze` expects), drawn whole once per process and sliced.
``random`` with ``[sensitivity] method = "morris"``
    Morris' one-at-a-time trajectories (:func:`SALib.sample.morris.sample`, seeded),
    drawn whole once per process and sliced, like LHS.
``lhs``
    A Latin hypercube depends on the number of points, so the whole design is drawn once
    per process from the seed (deterministic) and sliced.
``grid``
    Full factorial of the ``[vary]`` grid axes in C order: the first ``[vary]`` table is
    the slowest axis, the last the fastest.
``table``
    Rows of the ``[study] table`` file (Parquet or CSV); ``study.instances`` = first N rows.

Every distribution is applied as the inverse CDF of a uniform number in (0, 1), so the
quasi-random samplers work for all of them: ``uniform``, ``loguniform`` (uniform in log),
``normal`` (truncated to the parameter's domain, README, *State and parameters* — the rejection sampling the
config promises, done exactly) and ``choice`` (equal weight per listed value).

Initial values come from ``[vary]``, else from ``[initial]``, else from each instance's
static equilibrium (README, *Initial states*, vectorised here, bit-identical to
:func:`wedgemc.model.initial.static_equilibrium`). Sampled states are validated like any
instance table (:func:`wedgemc.simulation.ensemble.prepare_table`); a bad row, e.g. a penetrating
state ``z = x1 - x2 < 0``, is a :class:`~wedgemc.errors.ConfigError` naming the instance.
"""

from __future__ import annotations

import functools
import math
import re
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.special import ndtr, ndtri

from wedgemc.simulation.ensemble import INITIAL_COLUMNS, prepare_table
from wedgemc.errors import ConfigError
from wedgemc.model.initial import CONTACT_TOL
from wedgemc.model.params import PARAMETER_NAMES
from wedgemc.study.config import StudyConfig
from wedgemc.study.config_vary import DOMAINS, VarySpec

#: Largest Sobol' sequence scipy can generate (30-bit direction numbers).
SOBOL_MAX_POINTS = 2**30

#: Rows per chunk of :func:`validate_samples` (bounds its memory).
VALIDATION_CHUNK = 1 << 18

_INITIAL_FIELDS = dict(zip(INITIAL_COLUMNS, ("t0", "x1", "y1", "x2", "y2")))


# --------------------------------------------------------------------------- public API
def study_size(config: StudyConfig) -> int:
    """Number of instances of the study (``study.instances``, or the table's rows; times
    ``[basins] initial_states`` with ``[basins]``)."""
    points = point_count(config)
    return points * config.basins.initial_states if config.basins is not None else points


def point_count(config: StudyConfig) -> int:
    """Number of parameter points of the study (its instances unless ``[basins]``)."""
    if config.study.sampler == "table":
        rows = len(_read_table(config.study.table))
        wanted = config.study.instances
        if wanted is not None and wanted > rows:
            raise ConfigError("study.instances", wanted,
                              f"at most {rows} (the rows of {config.study.table})")
        return rows if wanted is None else wanted
    n = config.study.instances
    assert n is not None  # StudyConfig fills it for every other sampler
    if config.study.sampler == "sobol" and n > SOBOL_MAX_POINTS:
        raise ConfigError("study.instances", n, f"at most 2**30 = {SOBOL_MAX_POINTS} with sampler = 'sobol'")
    return n


def sample_instances(config: StudyConfig, start: int, stop: int) -> pd.DataFrame:
    """Instances ``start .. stop-1`` of a study, ready for :func:`~wedgemc.simulation.ensemble.integrate_ensemble`.

    Parameters
    ----------
    config
        The validated study.
    start, stop
        Global instance range, ``0 <= start <= stop <= study_size(config)``.

    Returns
    -------
    pandas.DataFrame
        ``instance_id`` (the global index, or the table's own ``instance_id`` column),
        the thirteen model parameters and ``t0 x1_0 y1_0 x2_0 y2_0``, all filled.

    Raises
    ------
    ConfigError
        A sampled row is not a valid instance (e.g. ``z < 0``); the message names the
        instance and the column.
    """
    total = study_size(config)
    if not 0 <= start <= stop <= total:
        raise ValueError(f"instance range {start}..{stop} outside 0..{total}")
    if config.basins is not None:
        return _sample_basin_instances(config, start, stop)
    return _sample_points(config, start, stop)


def _sample_basin_instances(config: StudyConfig, start: int, stop: int) -> pd.DataFrame:
    """Instance ``i`` is initial state ``i % K`` of parameter point ``i // K`` (README, *Basins*)."""
    from wedgemc.study.basin_states import draw_initial_states

    k = config.basins.initial_states
    first, last = start // k, (stop - 1) // k + 1 if stop > start else start // k
    points = _point_columns(config, first, last)
    rows = np.arange(start, stop, dtype=np.int64) // k - first
    columns: dict[str, np.ndarray] = {"instance_id": np.arange(start, stop, dtype=np.int64)}
    columns.update({name: np.asarray(points[name], dtype=float)[rows] for name in PARAMETER_NAMES})
    equilibrium = equilibrium_arrays({name: columns[name] for name in PARAMETER_NAMES})
    columns.update(draw_initial_states(config.basins, config.study.seed, start, columns, equilibrium,
                                       transform))
    frame = pd.DataFrame(columns)
    try:
        return prepare_table(frame)
    except ConfigError as error:
        raise _name_instance(error, frame, config, start) from None


def _point_columns(config: StudyConfig, start: int, stop: int) -> dict[str, np.ndarray]:
    """Model parameters of parameter points ``start .. stop-1`` (no initial values)."""
    n = stop - start
    columns: dict[str, np.ndarray] = {}
    base = config.params.as_dict()
    for name in PARAMETER_NAMES:
        columns[name] = np.full(n, base[name], dtype=float)
    u = unit_samples(config, start, stop) if config.study.sampler != "grid" else None
    for j, spec in enumerate(config.vary):
        if u is not None:
            columns[spec.name] = transform(spec, u[:, j])
    if u is None:
        columns.update(grid_values(config, start, stop))
    return columns


def _sample_points(config: StudyConfig, start: int, stop: int) -> pd.DataFrame:
    n = stop - start
    columns: dict[str, np.ndarray] = {"instance_id": np.arange(start, stop, dtype=np.int64)}
    base = config.params.as_dict()
    for name in PARAMETER_NAMES:
        columns[name] = np.full(n, base[name], dtype=float)
    given: set[str] = set()
    if config.study.sampler == "table":
        rows = _read_table(config.study.table).iloc[start:stop]
        for name in rows.columns:
            columns[name] = rows[name].to_numpy()
            given.add(name)
    else:
        u = unit_samples(config, start, stop) if config.study.sampler != "grid" else None
        for j, spec in enumerate(config.vary):
            if u is not None:
                columns[spec.name] = transform(spec, u[:, j])
            given.add(spec.name)
        if u is None:
            columns.update(grid_values(config, start, stop))
    _fill_initial(columns, config, given, n)
    frame = pd.DataFrame(columns)
    try:
        return prepare_table(frame)
    except ConfigError as error:
        raise _name_instance(error, frame, config, start) from None


def validate_samples(config: StudyConfig, chunk: int = VALIDATION_CHUNK) -> int:
    """Sample the whole study in chunks and validate every row; return the study size.

    Run before any work starts, so that a bad sampled state stops the study with a
    :class:`ConfigError` and nothing written.
    """
    total = study_size(config)
    for start in range(0, total, chunk):
        sample_instances(config, start, min(start + chunk, total))
    return total


# --------------------------------------------------------------------------- unit cube
def unit_samples(config: StudyConfig, start: int, stop: int) -> np.ndarray:
    """Points of the unit cube for instances ``start .. stop-1``, shape ``(n, d)``.

    ``d`` is the number of ``[vary]`` tables; only the random, sobol and lhs samplers
    have a unit cube.
    """
    d, n, seed = len(config.vary), stop - start, config.study.seed
    sampler = config.study.sampler
    if d == 0 or n == 0:
        return np.empty((n, d))
    sensitivity = config.sensitivity
    if sensitivity is not None:
        # The method's design *is* the study (config rules pair method and sampler).
        if sensitivity.method == "sobol":
            design = saltelli_design(seed, d, sensitivity.base_samples, sensitivity.second_order)
        else:
            design = morris_design(seed, d, sensitivity.base_samples, sensitivity.num_levels)
        return design[start:stop]
    if sampler == "random":
        return philox_uniform(seed, start, n, d)
    if sampler == "sobol":
        engine = _qmc(_sobol_class(), d, seed)
        with warnings.catch_warnings():
            # Unbalanced sizes are fine here: the design is cut into shards anyway.
            warnings.filterwarnings("ignore", message=".*balance properties.*")
            if start:
                engine.fast_forward(start)
            return engine.random(n)
    if sampler == "lhs":
        return _lhs_design(seed, d, point_count(config))[start:stop]
    raise ValueError(f"sampler {sampler!r} has no unit cube")


def philox_uniform(seed: int, start: int, n: int, d: int) -> np.ndarray:
    """Uniform numbers in (0, 1) of instances ``start .. start+n-1``, ``d`` per instance.

    Counter-based: the values of instance ``i`` are a pure function of ``(seed, i)``.
    """
    blocks = math.ceil(d / 4)  # one Philox counter value yields four 64-bit words
    key = np.random.SeedSequence(seed).generate_state(2, np.uint64)
    bit_generator = np.random.Philox(key=key)
    bit_generator.advance(start * blocks)
    raw = bit_generator.random_raw(n * blocks * 4).reshape(n, blocks * 4)[:, :d]
    # 52 random bits and a half-step offset: strictly inside (0, 1), 1.0 is never reached.
    return ((raw >> np.uint64(12)).astype(np.float64) + 0.5) * 2.0**-52


def _sobol_class():
    from scipy.stats import qmc

    return qmc.Sobol


def _qmc(cls, d: int, seed: int):
    rng = np.random.default_rng(seed)
    try:
        return cls(d, scramble=True, rng=rng)
    except TypeError:  # scipy < 1.15 calls it `seed`
        return cls(d, scramble=True, seed=rng)


@functools.lru_cache(maxsize=2)
def _lhs_design(seed: int, d: int, n: int) -> np.ndarray:
    from scipy.stats import qmc

    design = _qmc(qmc.LatinHypercube, d, seed).random(n)
    design.setflags(write=False)
    return design


def _unit_problem(d: int) -> dict:
    # The designs live in the unit cube: the study maps them through the inverse CDFs, as
    # every other sampler, so loguniform parameters are sampled evenly in log space.
    return {"num_vars": d, "names": [f"u{j}" for j in range(d)], "bounds": [[0.0, 1.0]] * d}


@functools.lru_cache(maxsize=2)
def saltelli_design(seed: int, d: int, base_samples: int, second_order: bool) -> np.ndarray:
    """Saltelli's design for Sobol' indices in the unit cube, ``N (D + 2)`` (or ``N (2D + 2)``) rows.

    :func:`SALib.sample.sobol.sample` with scrambling seeded by ``seed``: a pure function
    of its arguments, so every shard of every process slices the same design. Read-only.
    """
    from SALib.sample import sobol as sobol_sample

    with warnings.catch_warnings():
        # SALib warns when N is not a power of two; the config documents that choice.
        warnings.filterwarnings("ignore", message=".*balance properties.*")
        warnings.filterwarnings("ignore", message=".*power of 2.*")
        design = sobol_sample.sample(_unit_problem(d), base_samples, calc_second_order=second_order,
                                     scramble=True, seed=seed)
    design = np.ascontiguousarray(design, dtype=float)
    design.setflags(write=False)
    return design


@functools.lru_cache(maxsize=2)
def morris_design(seed: int, d: int, trajectories: int, num_levels: int) -> np.ndarray:
    """Morris trajectories in the unit cube, ``trajectories * (D + 1)`` rows (levels ``k / (p - 1)``).

    :func:`SALib.sample.morris.sample` seeded by ``seed`` (a NumPy ``Generator``, no
    global state): deterministic, so shards slice the same design. Read-only.
    """
    from SALib.sample import morris as morris_sample

    design = morris_sample.sample(_unit_problem(d), trajectories, num_levels=num_levels, seed=seed)
    design = np.ascontiguousarray(design, dtype=float)
    design.setflags(write=False)
    return design


# --------------------------------------------------------------------------- distributions
def transform(spec: VarySpec, u: np.ndarray) -> np.ndarray:
    """Map uniform numbers ``u`` in [0, 1] to draws of ``spec`` (inverse CDF; 1 comes only from Morris levels)."""
    u = np.asarray(u, dtype=float)
    if spec.dist == "uniform":
        return spec.low + u * (spec.high - spec.low)
    if spec.dist == "loguniform":
        log_low, log_high = math.log(spec.low), math.log(spec.high)
        return np.clip(np.exp(log_low + u * (log_high - log_low)), spec.low, spec.high)
    if spec.dist == "choice":
        values = np.asarray(spec.values, dtype=float)
        return values[np.minimum((u * len(values)).astype(np.int64), len(values) - 1)]
    return _truncated_normal(spec, u)


def _truncated_normal(spec: VarySpec, u: np.ndarray) -> np.ndarray:
    domain = DOMAINS[spec.name]
    mean, std = spec.mean, spec.std
    lo = ndtr((domain.low - mean) / std) if math.isfinite(domain.low) else 0.0
    hi = ndtr((domain.high - mean) / std) if math.isfinite(domain.high) else 1.0
    # u = 0 (possible from Sobol') would give -inf on an unbounded side.
    u = np.clip(u, 2.0**-53, 1.0 - 2.0**-53)
    x = mean + std * ndtri(lo + u * (hi - lo))
    # Rounding in ndtr/ndtri can put a draw on (or just past) a bound: pull it inside.
    low_edge = np.nextafter(domain.low, np.inf) if domain.low_open else domain.low
    high_edge = np.nextafter(domain.high, -np.inf) if domain.high_open else domain.high
    return np.clip(x, low_edge, high_edge)


def grid_values(config: StudyConfig, start: int, stop: int) -> dict[str, np.ndarray]:
    """Values of the grid axes for instances ``start .. stop-1`` (C order, first axis slowest)."""
    axes = [spec.grid_axis() for spec in config.vary]
    index = np.unravel_index(np.arange(start, stop, dtype=np.int64), tuple(len(a) for a in axes))
    return {spec.name: axis[i] for spec, axis, i in zip(config.vary, axes, index)}


# --------------------------------------------------------------------------- initial values
def equilibrium_arrays(columns: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Static equilibrium per row (README, *Initial states*), vectorised.

    The same operations in the same order as
    :func:`wedgemc.model.initial.static_equilibrium`, so the results are bit-identical.
    """
    m1, m2, k1, k2 = columns["m1"], columns["m2"], columns["k1"], columns["k2"]
    A0, B0, g = columns["A0"], columns["B0"], columns["g"]
    x1 = (B0 - m1 * g) / (4 * k1)
    x2 = 0.0 - m2 * g / k2
    scale = (np.abs(A0) + np.abs(B0) + (m1 + 2 * m2) * np.abs(g)) / (4 * k1)
    tolerance = CONTACT_TOL * np.where(scale > 0, scale, 1.0)
    free = x1 - x2 >= -tolerance
    contact = (B0 - (m1 + 2 * m2) * g) / (4 * k1 + 2 * k2)
    zero = np.zeros_like(x1)
    return {"t0": zero, "x1_0": np.where(free, x1, contact), "y1_0": zero,
            "x2_0": np.where(free, x2, contact), "y2_0": zero.copy()}


def _fill_initial(columns: dict[str, np.ndarray], config: StudyConfig, given: set[str], n: int) -> None:
    missing = [name for name in INITIAL_COLUMNS if name not in given]
    if not missing:
        return
    if config.initial is not None:
        for name in missing:
            columns[name] = np.full(n, getattr(config.initial, _INITIAL_FIELDS[name]), dtype=float)
        return
    equilibrium = equilibrium_arrays({k: np.asarray(columns[k], dtype=float) for k in PARAMETER_NAMES})
    for name in missing:
        columns[name] = equilibrium[name]


# --------------------------------------------------------------------------- errors and tables
def _name_instance(error: ConfigError, frame: pd.DataFrame, config: StudyConfig, start: int) -> ConfigError:
    """Turn prepare_table's ``row R: column`` into ``instance I: column`` with a hint."""
    match = re.fullmatch(r"row (\d+): (\w+)", error.key)
    if match is None:
        return error
    row, column = int(match.group(1)), match.group(2)
    instance = int(frame["instance_id"].iloc[row])
    if config.study.sampler == "table":
        hint = f"The instance is row {start + row} of {config.study.table} (counting from 0)."
    else:
        source = ", ".join(f"[{spec.table}] (dist {spec.dist})" for spec in config.vary) or "[model]"
        hint = (f"Sampled from {source}: narrow the distributions so that every draw is valid"
                + (" (x2_0 <= x1_0: no penetration, README, *Initial states*)." if column in INITIAL_COLUMNS else "."))
    return ConfigError(f"instance {instance}: {column}", error.value, error.allowed, hint)


def _read_table(path: Path | None) -> pd.DataFrame:
    if path is None:
        raise ConfigError("study.table", "(missing)", "a Parquet or CSV file with sampler = 'table'")
    path = Path(path)
    try:
        stat = path.stat()
    except OSError as error:
        raise ConfigError("study.table", str(path), "a readable Parquet or CSV file",
                          f"({error.strerror or error})") from None
    return _read_table_cached(str(path), stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=2)
def _read_table_cached(path: str, mtime_ns: int, size: int) -> pd.DataFrame:
    # mtime and size in the key: an edited table is read again, not served stale.
    del mtime_ns, size
    try:
        if path.lower().endswith(".csv"):
            frame = pd.read_csv(path)
        else:
            frame = pd.read_parquet(path)
    except Exception as error:  # pandas/pyarrow raise many kinds for a bad file
        raise ConfigError("study.table", path, "a readable Parquet or CSV file of instances",
                          f"Reading it failed: {error}") from None
    if len(frame) == 0:
        raise ConfigError("study.table", path, "a table with at least one row")
    return frame.reset_index(drop=True)


__all__ = ["SOBOL_MAX_POINTS", "equilibrium_arrays", "grid_values", "morris_design", "philox_uniform", "point_count",
           "saltelli_design", "sample_instances", "study_size", "transform", "unit_samples", "validate_samples"]
