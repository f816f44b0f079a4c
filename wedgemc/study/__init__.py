"""Studies: configuration (TOML -> :class:`StudyConfig`), sampling and running.

Public names of the configuration loader (:mod:`wedgemc.study.config` has the rules), of
the samplers (:mod:`wedgemc.study.sampling`) and of the runner (:func:`run_study`).
"""

from wedgemc.study.config import (
    HASH_EXCLUDED, OVERRIDE_KEYS, TABLES, StudyConfig, dumps_toml, load_config, parse_config,
)
from wedgemc.study.config_sections import (
    SAMPLERS, SENSITIVITY_OUTPUTS, SENSITIVITY_SAMPLERS, AtlasSection, ExecutionSection,
    OutputSection, ReportSection, SensitivitySection, StudySection,
)
from wedgemc.study.config_vary import DISTRIBUTIONS, DOMAINS, INITIAL_NAMES, VARY_NAMES, VarySpec
from wedgemc.study.manifest import MANIFEST_NAME, Manifest
from wedgemc.study.runner import StudyError, StudySummary, compute_shard, format_summary, run_study
from wedgemc.study.sampling import sample_instances, study_size, validate_samples

__all__ = [
    "StudyConfig", "load_config", "parse_config", "dumps_toml",
    "StudySection", "VarySpec", "AtlasSection", "SensitivitySection", "ReportSection",
    "OutputSection", "ExecutionSection",
    "TABLES", "OVERRIDE_KEYS", "HASH_EXCLUDED", "SAMPLERS", "SENSITIVITY_OUTPUTS",
    "SENSITIVITY_SAMPLERS", "DISTRIBUTIONS", "DOMAINS", "INITIAL_NAMES", "VARY_NAMES",
    "run_study", "StudySummary", "StudyError", "compute_shard", "format_summary", "Manifest", "MANIFEST_NAME",
    "sample_instances", "study_size", "validate_samples",
]
