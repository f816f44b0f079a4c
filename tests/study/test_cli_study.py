"""``wedgemc study`` through the CLI: summaries, JSON, exit codes, and resume after kill -9."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from tests.support.study_kit import ENGINE, instance_table, study_data, write_config
from wedgemc.cli import main
from wedgemc.study.config import load_config
from wedgemc.study.manifest import MANIFEST_NAME
from wedgemc.study.runner import run_study

ROOT = Path(__file__).resolve().parents[2]


def study(config: Path, output: Path, *flags: str) -> list[str]:
    return ["study", str(config), "--output", str(output), "--engine", ENGINE, "--quiet", *flags]


def test_json_summary_and_refusal_exit_codes(tmp_path, capsys):
    config = write_config(tmp_path / "small.toml", study_data())
    out = tmp_path / "out"
    assert main(study(config, out, "--json")) == 0
    captured = capsys.readouterr()
    payload = json.loads(captured.out)  # stdout holds exactly one JSON object
    assert payload["instances"] == 20 and payload["complete"] and payload["output"] == str(out.resolve())
    assert set(payload) >= {"counts", "stuck_prone", "stuck_prone_share", "seconds", "instances_per_second",
                            "atlas", "n_shards", "failed_shards"}
    assert sum(payload["counts"].values()) == 20

    assert main(study(config, out)) == 2
    err = capsys.readouterr().err
    assert "config error" in err and "--resume" in err and "--force" in err
    assert main(study(config, out, "--resume")) == 0
    assert "20 of 20 instances" in capsys.readouterr().out
    assert main(study(config, out, "--force", "--instances", "5")) == 0
    assert "5 of 5 instances" in capsys.readouterr().out
    assert main(study(config, out, "--resume")) == 2  # --instances 5 was another config
    assert "config changed" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        main(study(config, out, "--resume", "--force"))
    assert exit_info.value.code == 2


def test_human_summary_names_counts_runtime_and_folder(tmp_path, capsys):
    config = write_config(tmp_path / "small.toml", study_data(study={"instances": 4}))
    assert main(study(config, tmp_path / "out")) == 0
    out = capsys.readouterr().out
    for text in ("4 of 4 instances", "status", "stuck-prone", "runtime", "instances/s", str(tmp_path / "out")):
        assert text in out


def test_config_errors_exit_2_and_write_nothing(tmp_path, capsys):
    data = study_data()
    data["integrate"]["transient_period"] = 3
    config = write_config(tmp_path / "bad.toml", data)
    assert main(study(config, tmp_path / "out")) == 2
    assert "transient_periods" in capsys.readouterr().err  # the nearest valid key
    assert not (tmp_path / "out").exists()
    config = write_config(tmp_path / "scheduler.toml", study_data())
    assert main(study(config, tmp_path / "out", "--instances", "0")) == 2
    assert "study.instances" in capsys.readouterr().err


def test_failed_shard_exits_1_with_the_range(tmp_path, capsys, monkeypatch):
    from wedgemc.study import runner

    def broken(config, folder, shard, **kwargs):
        raise MemoryError("out of device memory")

    monkeypatch.setattr(runner, "compute_shard", broken)
    config = write_config(tmp_path / "small.toml", study_data())
    assert main(study(config, tmp_path / "out", "--json")) == 1
    captured = capsys.readouterr()
    assert json.loads(captured.out)["complete"] is False
    assert "shard 0 (instances 0..6) failed: MemoryError" in captured.err


def test_resume_after_kill_9_equals_an_uninterrupted_run(tmp_path):
    data = study_data(study={"instances": 80}, execution={"batch_size": 4},
                      integrate={"transient_periods": 10, "record_periods": 4, "steps_per_period": 32})
    config = write_config(tmp_path / "kill.toml", data)
    out = tmp_path / "killed"
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    process = subprocess.Popen([sys.executable, "-m", "wedgemc.cli", *study(config, out)], cwd=tmp_path, env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 300
    shards_at_kill = None
    try:
        while time.monotonic() < deadline and process.poll() is None:
            try:
                shards_at_kill = len(json.loads((out / MANIFEST_NAME).read_text())["shards"])
            except (OSError, ValueError, KeyError):
                shards_at_kill = None  # not written yet (never half-written: atomic)
            if shards_at_kill is not None and shards_at_kill >= 2:
                process.send_signal(signal.SIGKILL)
                break
            time.sleep(0.005)
    finally:
        if process.poll() is None:
            process.kill()
        stderr = process.communicate()[1]
    assert process.returncode == -signal.SIGKILL, stderr.decode()[-2000:]
    assert shards_at_kill is not None and shards_at_kill < 20
    assert b"Taichi kernel" not in stderr and b"kernel ready" not in stderr  # --quiet: no compile notice
    summary = run_study(load_config(config), output=out, resume=True, engine=ENGINE, quiet=True)
    assert summary.complete and summary.shards_kept >= 2
    fresh = run_study(load_config(config), output=tmp_path / "fresh", engine=ENGINE, quiet=True)
    assert fresh.complete
    pd.testing.assert_frame_equal(instance_table(out), instance_table(tmp_path / "fresh"))
    pd.testing.assert_frame_equal(pd.read_parquet(out / "atlas" / "atlas.parquet"),
                                  pd.read_parquet(tmp_path / "fresh" / "atlas" / "atlas.parquet"))
