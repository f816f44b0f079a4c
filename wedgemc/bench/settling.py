"""Benchmark of the ``"auto"`` transient against fixed transients (README, *Settling: the auto transient*).

Three measurements, each printed with its command-line sizes:

- ``omega8``: the generic set at ``Omega = 8`` from random free states, all defaults:
  share ``periodic`` (Jeffreys 95 % interval) and share of family ``P_{5}``;
- ``random``: random generic instances (theta U(0.1, 1.5), mu U(0, 0.7), e U(0.05, 0.95),
  Omega U(0.3, 25), random free states): the default classification against a fixed
  3000-period transient (share of rows with equal status and family), and the kernel time
  of each (``TaichiEngine.run_batch`` only; the first call compiles and is not timed; the
  CPU-time ratio beside it is less sensitive to other processes); where the auto run's
  periods go (rows and periods per status, chunk launches); and the rows where the two
  differ against a fixed 6000-period transient, to tell which of the two was short;
- ``quickstart``: the first ``n`` instances of ``studies/quickstart.toml``: equal
  ``stuck_prone`` verdicts against a fixed 200-period transient, and both kernel times.

Every share is of settled classifications honestly: the report also gives, per run, the
share of rows whose transient settled. Run::

    python -m wedgemc.bench.settling --omega8 500 --random 1000 --quickstart 4096
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from wedgemc.atlas.intervals import binomial_interval
from wedgemc.bench.study_wall import QUICKSTART_CONFIG
from wedgemc.contract.settings import ClassifySettings, IntegrateSettings
from wedgemc.model.params import PARAMETER_NAMES, PRESETS
from wedgemc.simulation.engines import TaichiEnsembleEngine
from wedgemc.simulation.ensemble import prepare_table

__all__ = ["random_free_states", "run_settling_benchmark", "timed_run"]


def random_free_states(n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Random initial states of the generic set's scale (as ``studies/generic_frequency_sweep.toml``)."""
    return {"t0": np.zeros(n), "x1_0": rng.uniform(0.0, 0.5, n), "y1_0": rng.uniform(-2.0, 2.0, n),
            "x2_0": rng.uniform(-0.5, 0.0, n), "y2_0": rng.uniform(-2.0, 2.0, n)}


def generic_table(n: int, seed: int, *, omega: float | None) -> pd.DataFrame:
    """Generic-set instances: at ``omega``, or with random theta, mu, e, Omega (module docstring)."""
    rng = np.random.default_rng(seed)
    cols: dict[str, Any] = {name: np.full(n, PRESETS["generic"][name]) for name in PARAMETER_NAMES}
    if omega is not None:
        cols["Omega"] = np.full(n, float(omega))
    else:
        cols.update(theta=rng.uniform(0.1, 1.5, n), mu=rng.uniform(0.0, 0.7, n), e=rng.uniform(0.05, 0.95, n),
                    Omega=rng.uniform(0.3, 25.0, n))
    cols.update(random_free_states(n, rng))
    return prepare_table(pd.DataFrame(cols))


def timed_run(prepared: pd.DataFrame, integrate: IntegrateSettings, classify: ClassifySettings,
              launches: list[int] | None = None) -> tuple[pd.DataFrame, float]:
    """Instance columns of a run and the seconds spent in the kernel launches (``run_batch``);
    ``launches`` (if given) receives the rows of every chunk launch of an ``"auto"`` run."""
    from wedgemc.engine import kernels
    from wedgemc.engine.ensemble import TaichiEngine

    spent = [0.0]
    original, chunk = TaichiEngine.run_batch, kernels.integrate_chunk

    def timed(self, *args, **kwargs):
        start = time.perf_counter()
        try:
            return original(self, *args, **kwargs)
        finally:
            spent[0] += time.perf_counter() - start

    def counted(rows, *args):
        launches.append(int(rows))
        return chunk(rows, *args)

    TaichiEngine.run_batch = timed
    if launches is not None:
        kernels.integrate_chunk = counted
    try:
        results, _, _ = TaichiEnsembleEngine(integrate, classify).run(prepared)
    finally:
        TaichiEngine.run_batch, kernels.integrate_chunk = original, chunk
    return pd.DataFrame(results), spent[0]


def share(mask: np.ndarray) -> dict[str, Any]:
    """A share with its Jeffreys 95 % interval."""
    k, n = int(np.count_nonzero(mask)), int(len(mask))
    low, high = binomial_interval(k, n)
    return {"k": k, "n": n, "share": k / n if n else float("nan"), "interval": [float(low), float(high)]}


def settled_share(table: pd.DataFrame) -> dict[str, Any]:
    return share(table["status_reason"].str.startswith("settled").to_numpy())


def omega8(n: int, seed: int, base: IntegrateSettings | None = None) -> dict[str, Any]:
    table, seconds = timed_run(generic_table(n, seed, omega=8.0), base or IntegrateSettings(), ClassifySettings())
    return {"instances": n, "periodic": share((table["status"] == "periodic").to_numpy()),
            "family_P5": share((table["structure_family"] == "P_{5}").to_numpy()),
            "settled": settled_share(table), "kernel_s": seconds,
            "transient_used_median": float(table["transient_used"].median())}


def same_verdict(a: pd.DataFrame, b: pd.DataFrame) -> np.ndarray:
    """Rows whose status and structure family agree."""
    return ((a["status"].to_numpy() == b["status"].to_numpy())
            & (a["structure_family"].to_numpy() == b["structure_family"].to_numpy()))


def where_time_goes(table: pd.DataFrame, launches: list[int], record_periods: int) -> dict[str, Any]:
    """Per status: rows, forcing periods integrated (transient + window), median transient; the launches."""
    periods = table["transient_used"].to_numpy(float) + record_periods
    by_status = {}
    for status, rows in table.groupby("status").groups.items():
        used = periods[table.index.get_indexer(rows)]
        by_status[str(status)] = {"rows": int(len(rows)), "periods": int(used.sum()),
                                  "median_transient": float(np.median(used) - record_periods)}
    return {"by_status": by_status, "periods": int(periods.sum()), "chunk_launches": len(launches),
            "rows_launched": int(sum(launches))}


def random_generic(n: int, seed: int, longer: int = 6000, base: IntegrateSettings | None = None) -> dict[str, Any]:
    """The random mix against a fixed 3000-period transient; the rows where they differ also
    against a fixed ``longer``-period one (which of the two was short). ``base``: the auto
    run's settings (default: all defaults); the fixed runs differ only in the transient."""
    base = base or IntegrateSettings()
    prepared = generic_table(n, seed, omega=None)
    launches: list[int] = []
    cpu = time.process_time()
    auto, auto_s = timed_run(prepared, base, ClassifySettings(), launches)
    auto_cpu, cpu = time.process_time() - cpu, time.process_time()
    fixed, fixed_s = timed_run(prepared, replace(base, transient_periods=3000), ClassifySettings())
    fixed_cpu = time.process_time() - cpu
    same = same_verdict(auto, fixed)
    differ = np.flatnonzero(~same)
    out = {"instances": n, "equal_status_and_family": share(same),
           "auto_settled": settled_share(auto), "auto_kernel_s": auto_s, "fixed3000_kernel_s": fixed_s,
           "time_ratio": auto_s / fixed_s, "cpu_ratio": auto_cpu / fixed_cpu,
           "auto_status": auto["status"].value_counts().to_dict(),
           "fixed3000_status": fixed["status"].value_counts().to_dict(),
           "transient_used_median": float(auto["transient_used"].median()),
           "auto_time": where_time_goes(auto, launches, base.record_periods),
           "fixed_periods": int(n * (3000 + base.record_periods))}
    if longer and len(differ):
        rows = prepared.iloc[differ].reset_index(drop=True)
        long_run, long_s = timed_run(rows, replace(base, transient_periods=longer), ClassifySettings())
        auto_rows, fixed_rows = auto.iloc[differ].reset_index(drop=True), fixed.iloc[differ].reset_index(drop=True)
        out[f"disagreements_vs_fixed{longer}"] = {
            "rows": int(len(differ)), "auto_equal": int(same_verdict(auto_rows, long_run).sum()),
            "fixed3000_equal": int(same_verdict(fixed_rows, long_run).sum()), "kernel_s": long_s,
            f"fixed{longer}_status": long_run["status"].value_counts().to_dict()}
    return out


def quickstart(n: int, config_path: str, detection: str | None = None) -> dict[str, Any]:
    from wedgemc.study.config import load_config
    from wedgemc.study.sampling import sample_instances

    config = load_config(config_path)
    prepared = sample_instances(config, 0, n)
    settings = config.integrate if detection is None else replace(config.integrate, detection=detection)
    auto, auto_s = timed_run(prepared, settings, config.classify)
    fixed_settings = replace(settings, transient_periods=200)
    fixed, fixed_s = timed_run(prepared, fixed_settings, config.classify)
    same = auto["stuck_prone"].to_numpy() == fixed["stuck_prone"].to_numpy()
    return {"instances": n, "equal_stuck_prone": share(same), "auto_settled": settled_share(auto),
            "auto_kernel_s": auto_s, "fixed200_kernel_s": fixed_s, "time_ratio": auto_s / fixed_s,
            "transient_used_median": float(auto["transient_used"].median())}


def run_settling_benchmark(omega8_n: int, random_n: int, quickstart_n: int, seed: int = 7,
                           quickstart_config: str | Path = QUICKSTART_CONFIG,
                           integrate: IntegrateSettings | None = None, longer: int = 6000) -> dict[str, Any]:
    """All three measurements (0 skips one); the Taichi kernel is compiled first, untimed.
    ``integrate``: the auto runs' settings (default: all defaults; the bench passes its detection)."""
    integrate = integrate or IntegrateSettings()
    warm = generic_table(2, seed, omega=8.0)
    # Both kernels (the chunked one of the auto runs, the one-launch one of the fixed
    # transients) are compiled or loaded here, so no timing below includes it.
    timed_run(warm, integrate, ClassifySettings())
    timed_run(warm, replace(integrate, transient_periods=2, record_periods=2), ClassifySettings())
    out: dict[str, Any] = {"command": (f"python -m wedgemc.bench.settling --omega8 {omega8_n} --random {random_n} "
                                       f"--quickstart {quickstart_n} --seed {seed} --longer {longer}")}
    if omega8_n:
        out["omega8"] = omega8(omega8_n, seed, integrate)
    if random_n:
        out["random"] = random_generic(random_n, seed, longer, integrate)
    if quickstart_n and Path(quickstart_config).exists():
        out["quickstart"] = quickstart(quickstart_n, str(quickstart_config), integrate.detection)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m wedgemc.bench.settling", description=__doc__.split("\n")[0])
    parser.add_argument("--omega8", type=int, default=500, help="random states at Omega = 8 (default 500)")
    parser.add_argument("--random", type=int, default=1000, help="random generic instances (default 1000)")
    parser.add_argument("--quickstart", type=int, default=4096, help="quickstart instances (default 4096)")
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--longer", type=int, default=6000,
                        help="fixed transient of the re-run of the random mix's disagreements (default 6000; 0 skips)")
    args = parser.parse_args(argv)
    from wedgemc.engine.runtime import ensure_taichi

    ensure_taichi("cpu")
    print(json.dumps(run_settling_benchmark(args.omega8, args.random, args.quickstart, args.seed, longer=args.longer),
                     indent=1, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
