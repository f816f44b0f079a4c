"""``wedgemc bench``: the quick benchmark end to end, its JSON line, and its parts."""

import json
import math
import time

import numpy as np
import pytest

from wedgemc.bench import WORKLOADS, parse_periods, parse_sizes, run_benchmark, run_million, workload_table
from wedgemc.bench_report import format_report, json_line
from wedgemc.bench_scipy import simulate_scipy
from wedgemc.cli import main
from wedgemc.ensemble import iter_parameters, prepare_table
from wedgemc.errors import ConfigError
from wedgemc.model.initial import InitialState
from wedgemc.orbit import simulate
from wedgemc.settings import ClassifySettings, IntegrateSettings

SIZE_FIELDS = {"n", "kernel_s", "kernel_cpu_use", "classify_s", "roofline_s", "kernel_rate", "engine_rate", "roofline_rate",
               "engine_vs_roofline", "ns_per_step", "roofline_ns_per_step", "ns_per_event", "statuses"}
WORKLOAD_FIELDS = {"description", "steps_per_period_mean", "events_per_instance_period", "closed_form_ns",
                   "sizes", "reference", "scipy", "engine_vs_scipy", "engine_vs_reference", "engine_vs_roofline",
                   "event_in_closed_forms", "scaling", "scaling_sizes", "breakdown", "peak_rss_bytes"}
TARGETS = {"engine_1000x_scipy", "a_half_of_roofline", "event_cost_few_closed_forms", "linear_scaling_1_3",
           "million_under_4_gib"}


@pytest.fixture(scope="module")
def quick_result():
    start = time.perf_counter()
    result = run_benchmark(quick=True)
    return result, time.perf_counter() - start


def test_quick_benchmark_runs_in_under_a_minute_with_every_field(quick_result):
    result, seconds = quick_result
    assert seconds < 60
    assert set(result) >= {"machine", "settings", "workloads", "million", "peak_rss_bytes", "targets", "seconds"}
    assert result["machine"]["cores"] >= 1 and result["machine"]["cpu"]
    assert set(result["workloads"]) == set(WORKLOADS)
    assert result["million"] is None  # quick: no 1e6 run
    assert set(result["targets"]) == TARGETS
    for key, workload in result["workloads"].items():
        assert set(workload) >= WORKLOAD_FIELDS, key
        assert [row["n"] for row in workload["sizes"]] == [200, 2000]
        for row in workload["sizes"]:
            assert set(row) >= SIZE_FIELDS
            assert row["kernel_rate"] > 0 and row["roofline_rate"] > 0 and row["ns_per_step"] > 0
            assert sum(row["statuses"].values()) == row["n"]
        for name in ("reference", "scipy"):
            baseline = workload[name]
            assert baseline["n"] == 2 and baseline["rate"] > 0
            assert 0.0 <= baseline["equal_classification"] <= 1.0
        assert workload["events_per_instance_period"] > 0
        assert workload["peak_rss_bytes"] > 0


def test_scipy_loop_classifies_like_the_engine_on_the_quick_workloads(quick_result):
    result, _ = quick_result
    for key, workload in result["workloads"].items():
        assert workload["scipy"]["equal_family"] == 1.0, key
        assert workload["reference"]["equal_classification"] == 1.0, key


def test_report_and_json_line(quick_result):
    result, _ = quick_result
    text = format_report(result)
    assert "instance-periods per second" in text and "targets (issue 6)" in text
    for key in WORKLOADS:
        assert f"({key})" in text
    line = json_line(result)
    assert "\n" not in line
    parsed = json.loads(line)
    assert parsed["workloads"]["a"]["sizes"][0]["n"] == 200


def test_cli_bench_json_prints_exactly_one_json_line(capsys):
    code = main(["bench", "--quick", "--json", "--sizes", "40,80", "--periods", "4,4"])
    assert code == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1
    parsed = json.loads(lines[0])
    assert parsed["settings"]["sizes"] == [40, 80]
    assert parsed["settings"]["transient_periods"] == 4


def test_million_run_path_in_batches_in_a_child_process():
    out = run_million(300, IntegrateSettings(transient_periods=2, record_periods=2), ClassifySettings(), "cpu",
                      batch_size=128)
    assert "error" not in out, out
    assert out["n"] == 300 and out["batch_size"] == 128
    assert sum(out["statuses"].values()) == 300
    assert 0 < out["peak_rss_bytes"] < 4 * 1024 ** 3


@pytest.mark.parametrize("key", sorted(WORKLOADS))
def test_workload_tables_are_valid_nested_and_not_identical(key):
    big = workload_table(key, 50, seed=1)
    small = workload_table(key, 10, seed=1)
    assert big.iloc[:10].equals(small)
    prepared = prepare_table(big)  # validates every row (no penetration)
    assert len(prepared) == 50
    assert big["x1_0"].nunique() > 40
    z = big["x1_0"] - big["x2_0"]
    assert (z >= 0).all()
    if key == "d":
        assert big["Omega"].between(0.3, 25).all() and big["theta"].between(0.1, 1.5).all()
        assert big["mu"].between(0, 0.7).all() and big["e"].between(0, 1).all()


def test_scipy_loop_matches_the_reference_on_a_chatter_instance():
    prepared = prepare_table(workload_table("b", 1, seed=3))
    params = next(iter_parameters(prepared))
    row = prepared.iloc[0]
    initial = InitialState(t0=row.t0, x1=row.x1_0, y1=row.y1_0, x2=row.x2_0, y2=row.y2_0)
    integrate = IntegrateSettings(transient_periods=20, record_periods=8)
    ours, run = simulate_scipy(params, initial, integrate, ClassifySettings())
    reference = simulate(params, initial, engine="reference", integrate=integrate).summary
    assert ours["status"] == reference["status"] and ours["structure"] == reference["structure"]
    assert math.isclose(ours["n_impacts"], reference["n_impacts"])
    assert math.isclose(ours["stuck_fraction"], reference["stuck_fraction"], rel_tol=1e-6)
    assert np.isclose(ours["friction_work_up"], reference["friction_work_up"], rtol=1e-6)
    assert run.events > 20 * 28  # chatter: many events per period


def test_bad_sizes_and_periods_are_config_errors():
    assert parse_sizes("1000,1e4") == (1000, 10000)
    assert parse_periods("0,16") == (0, 16)
    for text in ("", "a,b", "0,10"):
        with pytest.raises(ConfigError):
            parse_sizes(text)
    for text in ("50", "50,1", "-1,16"):
        with pytest.raises(ConfigError):
            parse_periods(text)
    assert main(["bench", "--sizes", "x"]) == 2
