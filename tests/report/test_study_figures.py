"""Study figures and tables on synthetic atlases (no engine): shapes, colours, answers."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from tests.support.synthetic_atlas import write_synthetic_shards
from tests.support import report_kit as kit
from wedgemc.atlas.aggregate import AtlasAxis, aggregate_atlas
from wedgemc.atlas.shards import read_instances
from wedgemc.report import atlas_figures, sensitivity_figures, style, sweep_figures, tables
from wedgemc.report.html import structure_html, table_html


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    folder = tmp_path_factory.mktemp("synthetic")
    paths = write_synthetic_shards(folder, 3000, 1500)
    return read_instances(paths), paths


def _atlas(paths, axes):
    return aggregate_atlas(paths, axes)


def _blank_free(path):
    assert kit.pixel_variance(path) > 1e-3 and kit.ink_share(path) > 0.02


@pytest.mark.parametrize("n_axes", [1, 2, 3])
def test_atlas_figures_for_one_two_and_three_axes(synthetic, tmp_path, n_axes):
    instances, paths = synthetic
    axes = [AtlasAxis("theta", 0.2, 1.4, 8), AtlasAxis("mu", 0.05, 0.6, 5),
            AtlasAxis("Omega", 0.5, 20.0, 5, log=True)][:n_axes]
    atlas = _atlas(paths, axes)
    colors = style.FamilyColors(instances["structure_family"].value_counts())
    for quantity in atlas_figures.QUANTITIES:
        _blank_free(atlas_figures.plot_atlas_quantity(atlas, axes, quantity, tmp_path / f"{quantity}.png",
                                                      threshold=0.3, units="dimensionless", context="synthetic",
                                                      fixed={"mu": 0.4}))
    _blank_free(atlas_figures.plot_structure_map(atlas, axes, colors, tmp_path / "structures.png",
                                                 instances=instances if n_axes == 1 else None))


def test_family_colours_are_stable_and_distinct():
    counts = {"P_{65^n 430}": 50, "P_{5}": 70, "NM": 90, "aperiodic": 10, "P_{210}": 50}
    colors = style.FamilyColors(counts)
    again = style.FamilyColors(dict(reversed(list(counts.items()))))
    words = ["P_{5}", "P_{210}", "P_{65^n 430}"]  # by count, ties by name
    assert [f for f in colors.order if f in words] == words
    assert [colors.color(f) for f in words] == list(style.FAMILY_PALETTE[:3])
    assert all(colors.color(f) == again.color(f) for f in counts)
    assert colors.color("NM") == style.SPECIAL_FAMILY_COLORS["NM"]
    many = style.FamilyColors({f"P_{{5^{k}}}": 100 - k for k in range(2, 20)})
    assert many.key("P_{5^19}") == style.OTHER_FAMILY and many.color("P_{5^19}") == style.OTHER_FAMILY_COLOR
    assert "(stuck)" in colors.label("P_{65^n 430}") and "(stuck)" not in colors.label("P_{5}")


@pytest.mark.parametrize("family, stuck", [("P_{65^n 430}", True), ("P_{5^10}", False), ("P_{210}", True),
                                           ("NM", True), ("aperiodic", False), ("P_{15^n 43}", False)])
def test_stuck_prone_families(family, stuck):
    assert style.family_is_stuck_prone(family) is stuck


def test_structure_strings_become_html():
    assert structure_html("P_{65^20 430}") == "P<sub>65<sup>20</sup> 430</sub>"
    assert structure_html("P_{65^n 43020}") == "P<sub>65<sup>n</sup> 43020</sub>"
    assert structure_html("{4:3, 5:199}") == "{4:3, 5:199}"
    assert structure_html("<b>") == "&lt;b&gt;"
    table = table_html(pd.DataFrame({"family": ["P_{210}"], "share": [0.25], "stuck": [True]}),
                       {"share": "share", "family": "family"}, structure_columns=("family",),
                       percent_columns=("share",), stuck_column="stuck")
    assert table.index("share") < table.index("family")  # the headers' order
    assert "25.0%" in table and 'class="stuck"' in table


def _hand_atlas(shares: np.ndarray, families: np.ndarray, axes) -> pd.DataFrame:
    return pd.DataFrame({"count": np.where(np.isnan(shares.ravel()), 0, 10),
                         "stuck_prone_fraction": shares.ravel(), "dominant_structure": families.ravel()})


def test_design_window_lists_the_stuck_free_theta_ranges():
    theta = AtlasAxis("theta", math.radians(20), math.radians(70), 5)  # 10 degree bins
    mu = AtlasAxis("mu", 0.1, 0.3, 2)
    shares = np.array([[1.0, 1.0], [0.5, 1.0], [0.0, 0.8], [0.01, 0.0], [0.02, np.nan]])  # theta slowest
    families = np.full(shares.shape, "P_{5}", dtype=object)
    window, axis = tables.design_window(_hand_atlas(shares, families, [theta, mu]), [theta, mu], 0.05)
    assert axis == "theta"
    assert window["range_mu"].tolist() == ["0.1–0.2", "0.2–0.3"]
    assert window["stuck_free"].tolist() == ["40–70°", "50–60°"]
    np.testing.assert_allclose(window["widest"], [30.0, 10.0])
    assert window["industry_angle_free"].tolist() == [False, False]  # 37.5 deg lies in the 30-40 deg bin
    none, _ = tables.design_window(_hand_atlas(np.ones((5, 2)), families, [theta, mu]), [theta, mu], 0.05)
    assert (none["stuck_free"] == "none").all()


def test_structure_regions_and_intervals():
    x = AtlasAxis("Omega", 0.0, 6.0, 6)
    families = np.array(["P_{5}", "P_{5}", "P_{210}", "P_{5}", "P_{5}", None], dtype=object)
    atlas = pd.DataFrame({"count": [3, 3, 3, 3, 3, 0], "dominant_structure": families,
                          "stuck_prone_fraction": [0.0] * 6})
    intervals = sweep_figures.structure_intervals(atlas, x)
    assert intervals["family"].tolist() == ["P_{5}", "P_{210}", "P_{5}"]
    assert intervals[["low", "high"]].to_numpy().tolist() == [[0, 2], [2, 3], [3, 5]]
    regions, left_out = tables.structure_regions(atlas, [x], units="dimensionless")
    assert left_out == 0 and sorted(regions["cells"].tolist()) == [1, 2, 2]
    assert set(regions["range_Omega"]) == {"0–2", "2–3", "3–5"}
    y = AtlasAxis("mu", 0.0, 1.0, 2)
    grid = np.array([["A", "A"], ["B", "A"], ["A", "B"]], dtype=object)  # (x, y): A touches A by faces
    atlas2 = pd.DataFrame({"count": np.full(6, 2), "dominant_structure": grid.ravel()})
    regions2, _ = tables.structure_regions(atlas2, [AtlasAxis("theta", 0.2, 0.5, 3), y])
    assert sorted(regions2[regions2["family"] == "A"]["cells"]) == [1, 3]
    assert sorted(regions2[regions2["family"] == "B"]["cells"]) == [1, 1]


def test_sensitivity_figures_for_morris_and_regional(tmp_path):
    indices = pd.DataFrame({"method": "morris", "output": ["n_impacts"] * 3 + ["stuck_fraction"] * 3,
                            "parameter": ["theta", "mu", "e"] * 2, "parameter_2": None,
                            "mu_star": [3.0, 1.0, 0.2, 0.4, 0.1, 0.0], "mu_star_conf": [0.3, 0.2, 0.1] * 2,
                            "sigma": [1.0, 0.5, 0.1, 0.2, 0.1, 0.0], "output_std": 1.0})
    _blank_free(sensitivity_figures.plot_sensitivity_indices(indices, tmp_path / "morris.png"))
    regional = pd.DataFrame({"parameter": ["Omega"] * 3 + ["x1_0"] * 2, "bin": [0, 1, 2, 0, 1],
                             "low": [1.0, 2.0, 3.0, 0.0, 0.5], "high": [1.0, 2.0, 3.0, 0.5, 1.0],
                             "centre": [1.0, 2.0, 3.0, 0.25, 0.75], "count": [4.0] * 5,
                             "stuck_prone_share": [1.0, 0.0, 0.5, 0.4, 0.6], "ks": [0.9] * 3 + [0.1] * 2})
    _blank_free(sensitivity_figures.plot_regional(regional, 0.5, tmp_path / "regional.png"))


def test_bifurcation_diagram_from_synthetic_switching_points(tmp_path):
    rng = np.random.default_rng(3)
    omega = np.repeat([1.0, 2.0, 3.0, 4.0], 5)
    instances = pd.DataFrame({"instance_id": np.arange(20), "Omega": omega,
                              "structure_family": ["P_{65^n 430}"] * 10 + ["P_{5}"] * 10})
    events = pd.DataFrame({"instance_id": np.repeat(np.arange(20), 4),
                           "event": ["impact", "capture", "zero_velocity", "release"] * 20,
                           "phase": rng.uniform(0, 2 * np.pi, 80), "x1": rng.normal(0, 0.1, 80)})
    axis = AtlasAxis("Omega", 0.5, 4.5, 4)
    atlas = pd.DataFrame({"count": [5] * 4, "dominant_structure": ["P_{65^n 430}"] * 2 + ["P_{5}"] * 2})
    colors = style.FamilyColors(instances["structure_family"].value_counts())
    _blank_free(sweep_figures.plot_bifurcation(events, instances, atlas, axis, colors, tmp_path / "b.png",
                                               units="dimensionless", last_periods=4))
    _blank_free(sweep_figures.plot_bifurcation(events.iloc[:0], instances, atlas, axis, colors,
                                               tmp_path / "empty.png"))
