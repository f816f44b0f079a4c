"""``wedgemc study``: the study pipeline (:mod:`wedgemc.study.runner`), then its ``[report]``.

The report sits a layer above the study (it reads the study's files), so the command
that runs both lives here; :func:`run_study` is also the public ``wedgemc.run_study``.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from wedgemc.study import runner
from wedgemc.study.config import StudyConfig, load_config
from wedgemc.study.progress import ProgressArgument
from wedgemc.study.runner import StudyError, StudySummary

__all__ = ["run_study"]


def run_study(config: StudyConfig | str | Path, output: str | Path | None = None, resume: bool = False,
              force: bool = False, engine: str | None = None, progress: ProgressArgument = None,
              quiet: bool = False) -> StudySummary:
    """Run a study end to end and build its report when it has ``[report]``.

    A study with ``[adaptive]`` runs its refinement rounds (:mod:`wedgemc.study.adaptive`).

    Parameters and result as :func:`wedgemc.study.runner.run_study`; ``summary.report`` is
    ``report/index.html``. A :class:`~wedgemc.study.runner.StudyError` (a failed shard with
    ``on_shard_error = "stop"``) still gets the report of the shards on disk first.
    """
    if not isinstance(config, StudyConfig):
        config = load_config(config)
    if config.adaptive is not None:
        from wedgemc.study.adaptive import run_adaptive_study as study_runner
    else:
        study_runner = runner.run_study
    try:
        summary = study_runner(config, output, resume=resume, force=force, engine=engine, progress=progress,
                               quiet=quiet)
    except StudyError as error:
        if error.summary is not None:
            error.summary = _with_report(config, error.summary)
        raise
    return _with_report(config, summary)


def _with_report(config: StudyConfig, summary: StudySummary) -> StudySummary:
    if config.report is None or not sum(summary.counts.values()):
        return summary
    from wedgemc.report.build import build_report

    # ``seconds`` stays the study's own time: the throughput is the engine's, not the plotting's.
    return replace(summary, report=build_report(summary.output, config=config).index)
