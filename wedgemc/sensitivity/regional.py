"""Regional sensitivity (Monte-Carlo filtering) of a 0/1 outcome: ``sample`` and ``analyze``,
the face of :mod:`.sobol` and :mod:`.morris`.

Stuck-proneness is a 0/1 outcome, which variance-based indices describe poorly (a step in
theta gives a large ST but says nothing about *where* the step is). Hornberger and Spear's
Monte-Carlo filtering (1981) answers that on any sampled study: it splits the instances
into stuck-prone and stuck-free and compares each parameter's distribution in the two
groups with the two-sample Kolmogorov-Smirnov statistic (0: the parameter does not separate
them; 1: complete separation), and a profile of the stuck-prone share per range of the
parameter shows which ranges are stuck-prone. SALib's ``rsa`` function is *not* used: it
bins the output (or a parameter) by percentiles and skips every bin whose output is
constant, which for a 0/1 indicator is every bin of the output and every pure bin of a
parameter, and its Cramér-von Mises statistic is not valid for the tied 0/1 values
(checked with SALib 1.6).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from wedgemc.study.config_vary import VarySpec
from wedgemc.study.sampling import philox_uniform

__all__ = ["MAX_DISCRETE_VALUES", "REGIONAL_BINS", "analyze", "empty_profile", "sample"]

NAME = "rsa"

#: Parameter ranges of a profile (a discrete axis with at most :data:`MAX_DISCRETE_VALUES`
#: values gets one bin per value instead).
REGIONAL_BINS = 10
MAX_DISCRETE_VALUES = 60


def sample(seed: int, d: int, n: int) -> np.ndarray:
    """A plain random design of ``n`` points in the ``d``-dimensional unit cube.

    Monte-Carlo filtering needs no special design: any sampled study will do (this is the
    study's ``random`` sampler, :func:`wedgemc.study.sampling.philox_uniform`).
    """
    return philox_uniform(seed, 0, n, d)


def analyze(problem: dict, design: np.ndarray, y: np.ndarray, *, specs: Sequence[VarySpec] = (),
            bins: int = REGIONAL_BINS, output: str = "stuck_prone", **_: object) -> tuple[list[dict], pd.DataFrame]:
    """Kolmogorov-Smirnov rows per parameter and the profile of the 0/1 outcome ``y``.

    Parameters
    ----------
    problem
        SALib problem; its ``names`` are the columns of ``design``.
    design
        ``(n, d)`` parameter values (in their own units: the profile's ranges are); a
        non-finite value leaves that instance out for that parameter.
    y
        ``(n,)`` outcome, true for the filtered group (stuck-prone).
    specs
        ``[vary]`` specs of some parameters: their ranges (and log scale) set the bins.
    bins
        Ranges per continuous parameter in the profile.
    output
        Name of the outcome in the rows.

    Returns
    -------
    rows : list of dict
        One per parameter: ``method = "rsa"``, ``output``, ``parameter``, ``ks`` (the
        distance between the parameter's distribution over ``y`` true and ``y`` false),
        ``ks_pvalue``, ``n`` (the instances), ``n_imputed`` 0, ``output_std``.
    profile : pandas.DataFrame
        ``method``, ``parameter``, ``bin``, ``low``, ``high``, ``centre``, ``count``,
        ``stuck_prone_share``, and the parameter's ``ks`` / ``ks_pvalue`` on each row.
    """
    from scipy.stats import ks_2samp

    by_name = {spec.name: spec for spec in specs}
    prone = np.asarray(y, dtype=bool)
    rows, profiles = [], []
    for j, name in enumerate(problem["names"]):
        x = np.asarray(design[:, j], dtype=float)
        ok = np.isfinite(x)
        a, b = x[ok & prone], x[ok & ~prone]
        ks = pvalue = math.nan
        if len(a) and len(b):
            test = ks_2samp(a, b)
            ks, pvalue = float(test.statistic), float(test.pvalue)
        rows.append({"method": NAME, "output": output, "parameter": name, "ks": ks, "ks_pvalue": pvalue,
                     "n": int(ok.sum()), "n_imputed": 0,
                     "output_std": float(np.std(prone[ok])) if ok.any() else math.nan})
        profile = _profile(name, x[ok], prone[ok], by_name.get(name), bins)
        profile["ks"], profile["ks_pvalue"] = ks, pvalue  # the profile file stands alone
        profiles.append(profile)
    return rows, pd.concat(profiles, ignore_index=True) if profiles else empty_profile()


def empty_profile() -> pd.DataFrame:
    """A profile without rows, with the columns and dtypes of one."""
    return pd.DataFrame({"method": pd.Series(dtype=object), "parameter": pd.Series(dtype=object),
                         "bin": pd.Series(dtype=np.int32),
                         **{c: pd.Series(dtype=float) for c in ("low", "high", "centre")},
                         "count": pd.Series(dtype=np.int64),
                         **{c: pd.Series(dtype=float) for c in ("stuck_prone_share", "ks", "ks_pvalue")}})


def _profile(name: str, x: np.ndarray, prone: np.ndarray, spec: VarySpec | None, bins: int) -> pd.DataFrame:
    values = np.unique(x)
    if len(values) == 0:
        return empty_profile()
    designed = spec is not None and (spec.dist == "choice" or spec.n is not None)
    if len(values) <= bins or (designed and len(values) <= MAX_DISCRETE_VALUES):
        # A discrete axis (choice, grid): one bin per value, centred on it.
        index = np.searchsorted(values, x)
        low = high = centre = values
    else:
        log = spec is not None and spec.dist == "loguniform"
        lo, hi = (spec.low, spec.high) if spec is not None and spec.dist in ("uniform", "loguniform") \
            else (float(values[0]), float(values[-1]))
        edges = np.geomspace(lo, hi, bins + 1) if log else np.linspace(lo, hi, bins + 1)
        index = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, bins - 1)
        low, high = edges[:-1], edges[1:]
        centre = np.sqrt(low * high) if log else 0.5 * (low + high)
    count = np.bincount(index, minlength=len(low))
    hits = np.bincount(index, weights=prone.astype(float), minlength=len(low))
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.where(count > 0, hits / np.maximum(count, 1), np.nan)
    return pd.DataFrame({"method": NAME, "parameter": name, "bin": np.arange(len(low), dtype=np.int32),
                         "low": low, "high": high, "centre": centre, "count": count.astype(np.int64),
                         "stuck_prone_share": share})
