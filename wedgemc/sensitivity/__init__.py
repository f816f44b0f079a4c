"""Sensitivity analysis of a study's instance table (SALib indices, regional sensitivity).

One module per SALib method with the same face, ``sample`` (the unit-cube design) and
``analyze`` (index rows): :mod:`wedgemc.sensitivity.sobol`, :mod:`wedgemc.sensitivity.morris`;
:mod:`wedgemc.sensitivity.outputs` dispatches on ``[sensitivity] method``, adds the regional
(Monte-Carlo filtering) analysis and writes the files.
"""

from wedgemc.sensitivity.outputs import (
    INDEX_COLUMNS, INDICES_FILE, REGIONAL_FILE, SENSITIVITY_DIR, analyse_indices, read_sensitivity,
    regional_parameters, regional_sensitivity, salib_problem, write_sensitivity,
)

__all__ = ["INDEX_COLUMNS", "INDICES_FILE", "REGIONAL_FILE", "SENSITIVITY_DIR", "analyse_indices",
           "read_sensitivity", "regional_parameters", "regional_sensitivity", "salib_problem", "write_sensitivity"]
