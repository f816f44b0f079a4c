"""Random instances for the kernel-vs-reference cross-check."""

from __future__ import annotations

import numpy as np
import pandas as pd

from wedgemc.model.params import PARAMETER_NAMES, PRESETS

SCALED = ("m1", "m2", "r1", "r2", "k1", "k2", "A0", "B0")


def random_instances(n: int, seed: int) -> pd.DataFrame:
    """Half generic-like, half field-like; wide theta, mu, e, Omega ranges.

    Masses, dampings, stiffnesses and loads of the preset are scaled by factors in
    [0.5, 2]; theta in (0.1, 1.5), mu in (0, 0.7), e in (0, 1), Omega in (0.3, 25) (wider
    than the validation cases of tests/data). Initial state: the static equilibrium.
    """
    rng = np.random.default_rng(seed)
    rows = []
    for k in range(n):
        base = PRESETS["generic" if k % 2 == 0 else "field"]
        row = {name: base[name] for name in PARAMETER_NAMES}
        for name in SCALED:
            row[name] = base[name] * rng.uniform(0.5, 2.0)
        row["theta"] = rng.uniform(0.1, 1.5)
        row["mu"] = rng.uniform(0.0, 0.7)
        row["e"] = rng.uniform(0.0, 1.0)
        row["Omega"] = rng.uniform(0.3, 25.0)
        row["set"] = "generic" if k % 2 == 0 else "field"
        rows.append(row)
    return pd.DataFrame(rows)


def reference_orbit(args: tuple[dict, dict]) -> tuple[dict, list[float], list[int]]:
    """Reference summary and last-period event times/labels of one instance (for a process pool)."""
    from wedgemc.model.initial import static_equilibrium
    from wedgemc.model.params import Parameters
    from wedgemc.simulation.api import simulate

    row, integrate = args
    params = Parameters(**{name: row[name] for name in PARAMETER_NAMES})
    result = simulate(params, static_equilibrium(params), engine="reference", integrate=integrate)
    events = result.last_period_events()
    summary = {key: result.summary[key] for key in ("status", "period", "structure", "structure_family",
                                                     "n_impacts", "stuck_fraction", "stick_fraction")}
    return summary, events["t"].tolist(), events["label"].tolist()
