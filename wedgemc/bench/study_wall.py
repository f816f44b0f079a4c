"""Wall time of the quick start's study as a user runs it (README, *Quick start*, *Performance*).

``wedgemc study studies/quickstart.toml`` in a child process, twice, into a temporary
folder: the first run fills Taichi's kernel cache (if it was not warm), the second is the
figure, start-up, kernel, classification, I/O and report included.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

__all__ = ["QUICKSTART_CONFIG", "time_study"]

#: The study README's quick start runs.
QUICKSTART_CONFIG = Path(__file__).resolve().parents[2] / "studies" / "quickstart.toml"
_MAIN = "import sys; from wedgemc.cli import main; sys.exit(main(sys.argv[1:]))"


def time_study(config: Path = QUICKSTART_CONFIG, detection: str = "grid", arch: str = "cpu",
               runs: int = 2) -> dict[str, Any]:
    """Wall seconds of each of ``runs`` runs of ``wedgemc study config`` (the last is on a warm
    kernel cache); ``error`` instead if a run fails or the config is missing."""
    if not Path(config).exists():
        return {"config": str(config), "error": "config not found"}
    seconds = []
    with tempfile.TemporaryDirectory(prefix="wedgemc-bench-study-") as folder:
        for _ in range(runs):
            command = [sys.executable, "-c", _MAIN, "study", str(config), "--output", str(Path(folder) / "run"),
                       "--force", "--quiet", "--arch", arch, "--set", f'integrate.detection="{detection}"']
            start = time.perf_counter()
            done = subprocess.run(command, capture_output=True, text=True, check=False)
            seconds.append(time.perf_counter() - start)
            if done.returncode != 0:
                return {"config": str(config), "seconds": seconds,
                        "error": f"exit code {done.returncode}: {done.stderr.strip()[-300:]}"}
    return {"config": str(config), "detection": detection, "seconds": seconds, "warm_seconds": seconds[-1]}
