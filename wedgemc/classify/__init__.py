"""Attractor classification: stroboscopic records -> status, period, word, statistics.

Pure NumPy functions shared by the reference integrator and the Taichi engine
(README, *Mapping labels*, *Statuses and structures*). ``words`` turns mapping labels into canonical strings; ``attractors``
detects the period and builds the instance columns of one record window.
"""

from wedgemc.classify.attractors import (
    INSTANCE_COLUMNS,
    attractor_status,
    classify_instance,
    detect_period,
    is_still_converging,
    state_scales,
)
from wedgemc.classify.words import (
    CAPTURE_LABELS,
    IMPACT_LABEL,
    canonical_structure,
    label_histogram,
    minimal_rotation,
    minimal_rotation_index,
    parse_structure,
    structure_family,
)

__all__ = [
    "CAPTURE_LABELS",
    "IMPACT_LABEL",
    "INSTANCE_COLUMNS",
    "attractor_status",
    "canonical_structure",
    "classify_instance",
    "detect_period",
    "is_still_converging",
    "label_histogram",
    "minimal_rotation",
    "minimal_rotation_index",
    "parse_structure",
    "state_scales",
    "structure_family",
]
