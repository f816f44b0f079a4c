"""Loader of the validation cases in tests/data (provenance and tolerances: tests/data/README.md)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from wedgemc.model.initial import InitialState
from wedgemc.model.params import PARAMETER_NAMES, Parameters
from wedgemc.contract.settings import ClassifySettings, IntegrateSettings

# The data folder of the test tree, found by name so that this loader may live at any depth under tests/.
DATA = next(folder for folder in Path(__file__).resolve().parents if folder.name == "tests") / "data"


@dataclass(frozen=True)
class GoldenCase:
    case_id: str
    row: pd.Series
    events: pd.DataFrame
    params: Parameters
    initial: InitialState
    integrate: IntegrateSettings
    classify: ClassifySettings

    @property
    def field_like(self) -> bool:
        return self.case_id.startswith("F")


def load_cases() -> list[GoldenCase]:
    cases = pd.read_csv(DATA / "golden_public.csv", keep_default_na=False)
    events = pd.read_csv(DATA / "golden_public_events.csv")
    out = []
    for _, row in cases.iterrows():
        params = Parameters(**{name: float(row[name]) for name in PARAMETER_NAMES})
        initial = InitialState(t0=float(row["t0"]), x1=float(row["x1_0"]), y1=float(row["y1_0"]),
                               x2=float(row["x2_0"]), y2=float(row["y2_0"]), mode=row["mode"])
        integrate = IntegrateSettings(transient_periods=int(row["transient_periods"]),
                                      record_periods=int(row["record_periods"]),
                                      v_stick_tol=float(row["v_stick_tol"]))
        classify = ClassifySettings(max_period=int(row["max_period"]))
        out.append(GoldenCase(row["case_id"], row, events[events["case_id"] == row["case_id"]].reset_index(drop=True),
                              params, initial, integrate, classify))
    return out


def assert_matches_golden(case: GoldenCase, summary: dict, last_events: pd.DataFrame | None) -> None:
    """Compare a summary (and, unless None, the last period's events) within the tolerances of tests/data/README.md."""
    row = case.row
    assert summary["status"] == row["status"]
    assert summary["period"] == int(row["period"])
    assert summary["self_locking"] == (str(row["self_locking"]) == "True")
    if row["status"] != "periodic":
        return  # only status and period are comparable for aperiodic cases (tests/data/README.md)
    assert summary["structure"] == row["structure"]
    assert summary["structure_family"] == row["structure_family"]
    assert summary["stuck_prone"] == (str(row["stuck_prone"]) == "True")
    if "word" in summary:
        assert ",".join(map(str, summary["word"])) == str(row["word_application_order"])
    assert summary["n_impacts"] == float(row["n_impacts"])
    for key in ("stuck_fraction", "stick_fraction"):
        assert abs(summary[key] - float(row[key])) <= 1e-6, key
    for key in ("friction_work_up", "friction_work_down"):
        expected = float(row[key])
        assert abs(summary[key] - expected) <= 1e-4 * abs(expected) + 1e-12, key
    x_range = float(row["x1_max"]) - float(row["x1_min"])
    for key in ("x1_min", "x1_max"):
        assert abs(summary[key] - float(row[key])) <= 1e-7 * x_range, key
    a_range = float(row["accel1_max"]) - float(row["accel1_min"])
    for key in ("accel1_min", "accel1_max"):
        assert abs(summary[key] - float(row[key])) <= 1e-6 * a_range, key
    if last_events is None:
        return
    expected = case.events
    assert len(last_events) == int(row["n_events_last_period"]) == len(expected)
    got = last_events.reset_index(drop=True)
    assert list(got["event"]) == list(expected["kind"])
    assert list(got["label"]) == list(expected["label"])
    state_tol = 1e-7 * (x_range if case.field_like else 1.0)
    for column, tol in (("t", 1e-7), ("x1", state_tol), ("y1", state_tol), ("x2", state_tol), ("y2", state_tol)):
        diff = (got[column] - expected[column]).abs().max()
        assert diff <= tol, f"{column}: max difference {diff:.3g} > {tol:.3g}"
