"""The extreme-range workload of ``wedgemc bench``: valid but far-apart parameters (README, *Performance*).

Masses ``m1, m2`` log-uniform in [0.01, 1e5], stiffnesses ``k1, k2`` log-uniform in
[1, 1e7], dampings log-uniform in [1e-3, 1e3], ``Omega`` log-uniform in [0.01, 25],
``theta`` U(0.1, 1.5), ``mu`` U(0, 0.7), ``e`` U(0, 1), forcing ``A0 = k1 U(0.1, 2)`` and
load ``B0 = -k1 U(0, 2)`` (so displacements stay of order one), from the static
equilibrium, a fixed transient of 12 + 16 record periods. Every row must end with one of
the statuses (README, *Statuses and structures*); how long the batch takes is the figure.
The ``[integrate] max_steps_per_period`` cap of the given settings applies (default 16384):
rows whose detection grid exceeds it are not integrated and end ``unconverged`` (README,
*Configuration*); how many were capped is reported beside the time.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pandas as pd

from wedgemc.contract.status import Status

__all__ = ["EXTREME_PERIODS", "extreme_table", "run_extreme"]

#: Transient and record periods of the extreme-range workload (28 periods per instance).
EXTREME_PERIODS = (12, 16)


def _log_uniform(rng: np.random.Generator, low: float, high: float, n: int) -> np.ndarray:
    return np.exp(rng.uniform(np.log(low), np.log(high), n))


def extreme_table(n: int, seed: int = 0) -> pd.DataFrame:
    """``n`` instances over the extreme ranges of the module docstring (nested in ``n``)."""
    rng = np.random.default_rng([seed, 28])
    draws = {name: rng.uniform(size=n) for name in ("theta", "mu", "e", "A0", "B0")}
    k1 = _log_uniform(rng, 1.0, 1e7, n)
    return pd.DataFrame({
        "m1": _log_uniform(rng, 0.01, 1e5, n), "m2": _log_uniform(rng, 0.01, 1e5, n),
        "r1": _log_uniform(rng, 1e-3, 1e3, n), "r2": _log_uniform(rng, 1e-3, 1e3, n),
        "k1": k1, "k2": _log_uniform(rng, 1.0, 1e7, n),
        "A0": k1 * (0.1 + 1.9 * draws["A0"]), "B0": -k1 * 2.0 * draws["B0"], "g": np.zeros(n),
        "mu": 0.7 * draws["mu"], "theta": 0.1 + 1.4 * draws["theta"], "e": draws["e"],
        "Omega": _log_uniform(rng, 0.01, 25.0, n),
    })


def run_extreme(n: int, integrate: Any, classify: Any, arch: str = "cpu", seed: int = 0) -> dict[str, Any]:
    """Wall seconds (kernel and classification, excluding compilation), statuses and the number of
    rows over ``max_steps_per_period`` of ``n`` extreme-range instances with ``integrate``'s
    detection settings and a 12 + 16-period fixed transient."""
    from dataclasses import replace

    from wedgemc.engine.layout import grid_steps
    from wedgemc.simulation.engines import TaichiEnsembleEngine
    from wedgemc.simulation.ensemble import prepare_table

    settings = replace(integrate, transient_periods=EXTREME_PERIODS[0], record_periods=EXTREME_PERIODS[1])
    prepared = prepare_table(extreme_table(n, seed))
    capped = int(settings.grid_capped(grid_steps(prepared, settings)).sum())
    engine = TaichiEnsembleEngine(settings, classify, arch=arch)
    engine.run(prepared.iloc[:2])  # compile (or load) outside the timing
    start = time.perf_counter()
    results, _, _ = engine.run(prepared)
    seconds = time.perf_counter() - start
    statuses = pd.Series(results["status"]).value_counts().to_dict()
    labels = {status.label for status in Status}
    return {"n": n, "periods": sum(EXTREME_PERIODS), "seconds": seconds,
            "rate": n * sum(EXTREME_PERIODS) / seconds if seconds > 0 else float("nan"),
            "statuses": {str(k): int(v) for k, v in statuses.items()},
            "capped": capped, "max_steps_per_period": settings.max_steps_per_period,
            "valid_statuses": int(sum(v for k, v in statuses.items() if k in labels))}
