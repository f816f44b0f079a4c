"""Sensitivity analysis of a study's instance table (SALib indices, regional sensitivity).

One module per method with the same face, SALib's: ``sample`` (the unit-cube design) and
``analyze`` (index rows): :mod:`wedgemc.sensitivity.sobol`, :mod:`wedgemc.sensitivity.morris`
and :mod:`wedgemc.sensitivity.regional` (Monte-Carlo filtering of the stuck-prone indicator);
:mod:`wedgemc.sensitivity.outputs` dispatches on ``[sensitivity] method``, runs the regional
analysis on every sampled study and writes the files.
"""

from wedgemc.sensitivity.outputs import (
    INDEX_COLUMNS, INDICES_FILE, REGIONAL_FILE, SENSITIVITY_DIR, analyse_indices, read_sensitivity,
    regional_parameters, regional_sensitivity, salib_problem, write_sensitivity,
)

__all__ = ["INDEX_COLUMNS", "INDICES_FILE", "REGIONAL_FILE", "SENSITIVITY_DIR", "analyse_indices",
           "read_sensitivity", "regional_parameters", "regional_sensitivity", "salib_problem", "write_sensitivity"]
