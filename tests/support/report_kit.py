"""Small real studies shared by the report and sensitivity tests (run once per test process).

Every study runs on the Taichi engine with a short integration (compiling the kernel
takes ~10 s once per process); each builder caches its folder for the whole session, so
test modules that need the same study share one run.
"""

from __future__ import annotations

import atexit
import functools
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.image import imread

from wedgemc.study.config import load_config, parse_config
from wedgemc.commands.study import run_study

STUDIES = Path(__file__).resolve().parents[2] / "studies"
SHORT = {"transient_periods": 30, "record_periods": 8, "steps_per_period": 64}
_ROOT = Path(tempfile.mkdtemp(prefix="wedgemc-report-tests-"))
atexit.register(shutil.rmtree, _ROOT, True)

#: theta varied beside a parameter that barely matters (wedge damping r2 in a narrow
#: range), a Saltelli design with second order, the report at the end.
THETA_R2: dict[str, Any] = {
    "study": {"name": "theta-r2", "seed": 7, "sampler": "sobol"},
    "model": {"preset": "generic", "Omega": 1.35, "mu": 0.2},
    "vary": {"theta_deg": {"low": 20, "high": 75}, "r2": {"low": 0.09, "high": 0.11}},
    "integrate": SHORT, "classify": {"max_period": 4},
    "sensitivity": {"method": "sobol", "outputs": ["stuck_fraction", "stuck_prone", "n_impacts"],
                    "base_samples": 128, "second_order": True},
    "report": {}, "execution": {"batch_size": 400},
}

#: A theta x mu atlas study *without* [report] (the report is built afterwards, by the CLI).
THETA_MU: dict[str, Any] = {
    "study": {"name": "theta-mu", "seed": 3, "sampler": "sobol", "instances": 256},
    "model": {"preset": "generic", "Omega": 1.35},
    "vary": {"theta_deg": {"low": 20, "high": 75}, "mu": {"low": 0.05, "high": 0.5}},
    "integrate": SHORT, "classify": {"max_period": 4},
    "atlas": {"axes": ["theta", "mu"], "bins": [6, 5]}, "execution": {"batch_size": 128},
}

#: The frequency sweep of studies/generic_frequency_sweep.toml, reduced.
SWEEP_OMEGA = [0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0]


def run(data: dict[str, Any], name: str, **overrides: Any):
    """Run ``data`` (a config mapping) into a fresh folder under the session root."""
    folder = _ROOT / name
    return run_study(parse_config(data), output=folder, force=True, quiet=True, **overrides)


@functools.lru_cache(maxsize=None)
def theta_r2_study() -> Path:
    return run(THETA_R2, "theta-r2").output


@functools.lru_cache(maxsize=None)
def theta_mu_study() -> Path:
    return run(THETA_MU, "theta-mu").output


@functools.lru_cache(maxsize=None)
def sweep_study() -> Path:
    """The reduced sweep: 10 Omega values x ~8 random initial states, [report] on."""
    config = load_config(STUDIES / "generic_frequency_sweep.toml", overrides={
        "instances": 80, "vary.Omega.values": SWEEP_OMEGA, "atlas.bins": [len(SWEEP_OMEGA)],
        "integrate.transient_periods": 40, "integrate.record_periods": 8, "integrate.steps_per_period": 64,
        "classify.max_period": 4, "report.stuck_free_threshold": 0.05, "execution.batch_size": 40})
    return run_study(config, output=_ROOT / "sweep", force=True, quiet=True).output


def pixel_variance(path: Path) -> float:
    """Variance of the RGB pixel values of a PNG (0 for a blank image)."""
    image = imread(path)[..., :3]
    return float(np.var(image))


def ink_share(path: Path) -> float:
    """Share of pixels that are not (nearly) white."""
    image = imread(path)[..., :3]
    return float(np.mean(image.min(axis=-1) < 0.95))


def run_study_resume(data: dict[str, Any], folder: Path):
    """Resume the study ``data`` in ``folder``."""
    return run_study(parse_config(data), output=folder, resume=True, quiet=True)
