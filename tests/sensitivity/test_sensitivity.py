"""Sensitivity analysis (wedgemc.sensitivity) and the designs the study samples for it.

The analytic checks run the same path as a study: the config's design is sampled by
:func:`wedgemc.study.sampling.sample_instances` (inverse CDFs included), an output column
is filled with a known function of the sampled parameters, and
:func:`wedgemc.sensitivity.analyse_indices` analyses that table.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from tests.support import report_kit as kit
from wedgemc.sensitivity import (
    INDEX_COLUMNS, analyse_indices, morris, read_sensitivity, regional, regional_sensitivity, salib_problem, sobol,
)
from wedgemc.study.config import parse_config
from wedgemc.study.sampling import morris_design, sample_instances, saltelli_design, unit_samples

PI = math.pi
# Ishigami-Homma, a = 7, b = 0.1 (Saltelli et al. 2008, Sobol' and Levitan 1999).
A, B = 7.0, 0.1
_V = A**2 / 8 + B * PI**4 / 5 + B**2 * PI**8 / 18 + 0.5
ISHIGAMI_S1 = {"A0": (B * PI**4 / 5 + B**2 * PI**8 / 50 + 0.5) / _V, "B0": A**2 / 8 / _V, "g": 0.0}
ISHIGAMI_S13 = (B**2 * PI**8 * (1 / 18 - 1 / 50)) / _V
ISHIGAMI_ST = {"A0": ISHIGAMI_S1["A0"] + ISHIGAMI_S13, "B0": ISHIGAMI_S1["B0"], "g": ISHIGAMI_S13}


def _config(method: str, seed: int = 5, **sensitivity):
    # A0, B0 and g take any finite value: three free inputs on [-pi, pi] for the test functions.
    data = {"study": {"name": "analytic", "seed": seed, "sampler": "sobol" if method == "sobol" else "random"},
            "model": {"preset": "generic"},
            "vary": {name: {"low": -PI, "high": PI} for name in ("A0", "B0", "g")},
            "sensitivity": {"method": method, "outputs": ["stuck_fraction"], **sensitivity}}
    return parse_config(data)


def _ishigami(table: pd.DataFrame) -> np.ndarray:
    x1, x2, x3 = table["A0"], table["B0"], table["g"]
    return (np.sin(x1) + A * np.sin(x2) ** 2 + B * x3**4 * np.sin(x1)).to_numpy()


def test_ishigami_sobol_indices_are_reproduced():
    config = _config("sobol", base_samples=1024, second_order=True)
    table = sample_instances(config, 0, config.study.instances)
    assert len(table) == 1024 * (2 * 3 + 2)
    table["stuck_fraction"] = _ishigami(table)
    result = analyse_indices(table.sample(frac=1.0, random_state=1), config)  # row order must not matter
    assert list(result.columns) == list(INDEX_COLUMNS)
    first = result[result["parameter_2"].isna()].set_index("parameter")
    for name in ("A0", "B0", "g"):
        assert first.loc[name, "S1"] == pytest.approx(ISHIGAMI_S1[name], abs=0.06)
        assert first.loc[name, "ST"] == pytest.approx(ISHIGAMI_ST[name], abs=0.06)
        assert 0 < first.loc[name, "ST_conf"] < 0.15
    pairs = result[result["parameter_2"].notna()].set_index(["parameter", "parameter_2"])
    assert pairs.loc[("A0", "g"), "S2"] == pytest.approx(ISHIGAMI_S13, abs=0.1)
    assert abs(pairs.loc[("A0", "B0"), "S2"]) < 0.1
    assert (result["method"] == "sobol").all() and (result["n"] == len(table)).all()


def test_morris_effects_of_a_linear_function_are_exact():
    config = _config("morris", base_samples=20, num_levels=4)
    table = sample_instances(config, 0, config.study.instances)
    table["stuck_fraction"] = 2.0 * table["A0"] - 0.5 * table["B0"]
    result = analyse_indices(table, config).set_index("parameter")
    # Effects are per whole range (2 pi here): mu* = |slope| * range, no spread.
    assert result.loc["A0", "mu_star"] == pytest.approx(2.0 * 2 * PI, rel=1e-9)
    assert result.loc["B0", "mu_star"] == pytest.approx(0.5 * 2 * PI, rel=1e-9)
    assert result.loc["B0", "mu"] == pytest.approx(-0.5 * 2 * PI, rel=1e-9)
    assert result.loc["g", "mu_star"] == pytest.approx(0.0, abs=1e-12)
    assert result["sigma"].abs().max() < 1e-9


@pytest.mark.parametrize("method", ["sobol", "morris"])
def test_designs_are_reproducible_and_independent_of_sharding(method):
    config = _config(method, base_samples=8)
    n = config.study.instances
    whole = sample_instances(config, 0, n)
    pieces = pd.concat([sample_instances(config, a, min(a + 5, n)) for a in range(0, n, 5)], ignore_index=True)
    pd.testing.assert_frame_equal(whole, pieces)
    saltelli_design.cache_clear(), morris_design.cache_clear()  # a fresh process draws the same design
    pd.testing.assert_frame_equal(whole, sample_instances(config, 0, n))
    unit = unit_samples(config, 0, n)
    np.testing.assert_allclose(whole["A0"], -PI + unit[:, 0] * 2 * PI)
    assert not np.array_equal(unit, unit_samples(_config(method, seed=6, base_samples=8), 0, n))


def test_saltelli_rows_follow_salib_cross_sampling():
    config = _config("sobol", base_samples=4)
    unit = unit_samples(config, 0, config.study.instances).reshape(4, 5, 3)  # N blocks of A, AB_1..3, B
    for block in unit:
        a, b = block[0], block[-1]
        for j in range(3):
            expected = a.copy()
            expected[j] = b[j]
            np.testing.assert_array_equal(block[1 + j], expected)


def test_plain_sobol_sampler_without_sensitivity_is_unchanged():
    config = parse_config({"study": {"name": "plain", "seed": 5, "sampler": "sobol", "instances": 16},
                           "vary": {"theta": {"low": 0.3, "high": 1.2}}})
    from scipy.stats import qmc

    expected = qmc.Sobol(1, scramble=True, rng=np.random.default_rng(5)).random(16)[:, 0]
    np.testing.assert_allclose(unit_samples(config, 0, 16)[:, 0], expected)


def test_incomplete_design_and_missing_values():
    config = _config("sobol", base_samples=16)
    table = sample_instances(config, 0, config.study.instances)
    table["stuck_fraction"] = table["A0"]
    with pytest.raises(ValueError, match="complete"):
        analyse_indices(table.iloc[:-1], config)
    table.loc[3, "stuck_fraction"] = np.nan
    result = analyse_indices(table, config)
    assert (result["n_imputed"] == 1).all() and result["S1"].notna().all()
    no_bootstrap = analyse_indices(table, _config("sobol", base_samples=16, bootstrap=0))
    assert no_bootstrap["S1_conf"].isna().all()
    np.testing.assert_allclose(no_bootstrap["S1"], result["S1"])


def test_regional_sensitivity_finds_the_separating_parameter():
    rng = np.random.default_rng(0)
    table = pd.DataFrame({"theta": rng.uniform(0.3, 1.3, 4000), "r2": rng.uniform(0.09, 0.11, 4000)})
    table["stuck_prone"] = table["theta"] < 0.8
    config = parse_config({"study": {"name": "r", "seed": 1},
                           "vary": {"theta": {"low": 0.3, "high": 1.3}, "r2": {"low": 0.09, "high": 0.11}}})
    summary, profile = regional_sensitivity(table, ["theta", "r2"], config.vary, bins=10)
    ks = summary.set_index("parameter")["ks"]
    assert ks["theta"] == pytest.approx(1.0) and ks["r2"] < 0.1
    theta = profile[profile["parameter"] == "theta"]
    assert theta["count"].sum() == 4000
    assert list(profile.columns[:2]) == ["method", "parameter"] and (profile["method"] == "rsa").all()
    assert pd.api.types.is_integer_dtype(profile["count"])
    np.testing.assert_allclose(theta["stuck_prone_share"].to_numpy()[:5], 1.0)
    np.testing.assert_allclose(theta["stuck_prone_share"].to_numpy()[5:], 0.0)
    np.testing.assert_allclose(theta["low"].to_numpy(), np.linspace(0.3, 1.3, 11)[:-1])


def test_every_method_module_has_the_same_face():
    for module in (sobol, morris, regional):
        assert callable(module.sample) and callable(module.analyze) and isinstance(module.NAME, str)
    # Monte-Carlo filtering on its own: any random design, the study's random sampler.
    config = parse_config({"study": {"name": "r", "seed": 3, "instances": 2000, "sampler": "random"},
                           "vary": {"theta": {"low": 0.3, "high": 1.3}, "r2": {"low": 0.09, "high": 0.11}}})
    design = regional.sample(3, 2, 2000)
    np.testing.assert_array_equal(design, unit_samples(config, 0, 2000))
    rows, profile = regional.analyze(salib_problem(["theta", "r2"]), design, design[:, 0] < 0.3, bins=5)
    ks = {row["parameter"]: row["ks"] for row in rows}
    assert ks["theta"] == pytest.approx(1.0) and ks["r2"] < 0.1
    theta = profile[profile["parameter"] == "theta"]["stuck_prone_share"].to_numpy()
    assert theta[0] == 1.0 and (theta[2:] == 0.0).all() and 0.0 < theta[1] < 1.0


def test_theta_has_the_larger_total_index_in_a_real_study():
    folder = kit.theta_r2_study()
    indices, regional = read_sensitivity(folder)
    sobol = indices[(indices["method"] == "sobol") & indices["parameter_2"].isna()]
    for output in ("stuck_fraction", "stuck_prone", "n_impacts"):
        st = sobol[sobol["output"] == output].set_index("parameter")["ST"]
        assert st["theta"] > 0.5 > 0.1 > st["r2"], (output, st.to_dict())
    assert len(indices[indices["parameter_2"].notna()]) == 3  # one (theta, r2) pair per output
    rsa = indices[indices["method"] == "rsa"].set_index("parameter")
    assert rsa.loc["theta", "ks"] > 0.8 > 0.2 > rsa.loc["r2", "ks"]
    assert set(regional["parameter"]) == {"theta", "r2"}
    # The file as README documents it: `method` rows "rsa", integer counts.
    assert (regional["method"] == "rsa").all() and pd.api.types.is_integer_dtype(regional["count"])
    empty = regional_sensitivity(pd.DataFrame({"theta": [], "stuck_prone": []}), ["theta"])[1]
    assert "method" in empty and pd.api.types.is_integer_dtype(empty["count"])
