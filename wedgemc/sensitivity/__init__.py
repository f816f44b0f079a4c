"""Sensitivity analysis of a study's instance table (SALib indices, regional sensitivity)."""

from wedgemc.sensitivity.outputs import (
    INDEX_COLUMNS, INDICES_FILE, REGIONAL_FILE, SENSITIVITY_DIR, analyse_indices, read_sensitivity,
    regional_parameters, regional_sensitivity, salib_problem, write_sensitivity,
)

__all__ = ["INDEX_COLUMNS", "INDICES_FILE", "REGIONAL_FILE", "SENSITIVITY_DIR", "analyse_indices",
           "read_sensitivity", "regional_parameters", "regional_sensitivity", "salib_problem", "write_sensitivity"]
