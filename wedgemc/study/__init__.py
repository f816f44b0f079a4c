"""Studies: configuration (TOML -> :class:`StudyConfig`), sampling and running.

Public names of the configuration loader; see :mod:`wedgemc.study.config` for the rules.
"""

from wedgemc.study.config import (
    HASH_EXCLUDED, OVERRIDE_KEYS, TABLES, StudyConfig, dumps_toml, load_config, parse_config,
)
from wedgemc.study.config_sections import (
    SAMPLERS, SENSITIVITY_OUTPUTS, SENSITIVITY_SAMPLERS, AtlasSection, ExecutionSection,
    OutputSection, ReportSection, SensitivitySection, StudySection,
)
from wedgemc.study.config_vary import DISTRIBUTIONS, DOMAINS, INITIAL_NAMES, VARY_NAMES, VarySpec

__all__ = [
    "StudyConfig", "load_config", "parse_config", "dumps_toml",
    "StudySection", "VarySpec", "AtlasSection", "SensitivitySection", "ReportSection",
    "OutputSection", "ExecutionSection",
    "TABLES", "OVERRIDE_KEYS", "HASH_EXCLUDED", "SAMPLERS", "SENSITIVITY_OUTPUTS",
    "SENSITIVITY_SAMPLERS", "DISTRIBUTIONS", "DOMAINS", "INITIAL_NAMES", "VARY_NAMES",
]
